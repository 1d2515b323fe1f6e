#include "geosem/io/run_folder.h"

#include <signal.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/timing.h"
#include "geosem/io/json_number.h"

namespace geosem::io {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// "<name>.tmp-<pid>" or "<name>.tmp-<pid>-<n>" (core/fs.cc's temporaries); returns the pid or -1.
long TemporaryPid(const std::string& name) {
  static const std::regex re(R"(.*\.tmp-([0-9]+)(-[0-9]+)?$)");
  std::smatch m;
  if (!std::regex_match(name, m, re)) return -1;
  try {
    return std::stol(m[1].str());
  } catch (const std::exception&) {
    return -1;
  }
}

bool ProcessAlive(long pid) {
  if (pid <= 0) return false;
  if (pid == static_cast<long>(getpid())) return true;
  return kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

std::string NowUtc() { return UtcNowIso8601(); }

// Every file below `dir` that a manifest lists: relative '/'-separated paths, sorted. Skips the
// manifest, the journal, .geosem-cache/ and temporaries.
std::vector<std::string> ListRunFiles(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec), end;
  for (; !ec && it != end; it.increment(ec)) {
    const fs::path& p = it->path();
    const std::string name = p.filename().string();
    // A symbolic link is listed as an entry of its own, never followed (Finish refuses it).
    if (!it->is_symlink(ec) && it->is_directory(ec)) {
      if (name == ".geosem-cache") it.disable_recursion_pending();
      continue;
    }
    const std::string rel = p.lexically_relative(dir).generic_string();  // never through a link
    if (rel == kManifestName || rel == kJournalName) continue;
    if (TemporaryPid(name) >= 0) continue;
    out.push_back(rel);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string Hex32(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", v);
  return buf;
}

json ReadJsonFile(const std::string& path) {
  const std::string text = ReadFileText(path);
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  GEOSEM_CHECK(!j.is_discarded() && j.is_object(), path, ": not a valid JSON object (damaged or not written by geosem)");
  return j;
}

// The nearest folder at or above `p` (8 levels at most) that holds a run: `finished` when it has a
// manifest, not when it has only the journal of a run in progress (or killed).
struct RunRoot {
  fs::path dir;
  bool finished = false;
};
std::optional<RunRoot> NearestRunRoot(fs::path p) {
  for (int up = 0; up < 8; ++up) {
    if (FileExists((p / kManifestName).string())) return RunRoot{p, true};
    if (FileExists((p / kJournalName).string())) return RunRoot{p, false};
    if (!p.has_parent_path() || p.parent_path() == p) break;
    p = p.parent_path();
  }
  return std::nullopt;
}

// Commands whose folders are the same kind of output: `demo` renders its sequence as `synth` does.
std::string OutputKind(const std::string& command) {
  if (command == "demo") return "synth";
  return command;
}
bool SameOutputKind(const std::string& a, const std::string& b) { return OutputKind(a) == OutputKind(b); }

// Removes DIR/REL unless a component of REL (below DIR) is a symbolic link, or it is a folder.
void RemoveNoFollow(const std::string& dir, const std::string& rel) {
  fs::path cur(dir);
  std::error_code ec;
  for (const auto& part : fs::path(rel)) {
    cur /= part;
    GEOSEM_CHECK(!fs::is_symlink(fs::symlink_status(cur, ec)), dir, ": ", cur.string(),
                 " is a symbolic link: geosem never removes through a link (nothing further removed)");
  }
  if (fs::is_regular_file(fs::symlink_status(cur, ec))) fs::remove(cur, ec);
}

}  // namespace

uint32_t FileCrc32(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  GEOSEM_CHECK(in.good(), path, ": cannot open (", std::strerror(errno), ")");
  std::vector<char> buf(1 << 20);
  uLong crc = crc32(0L, Z_NULL, 0);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const std::streamsize n = in.gcount();
    if (n > 0) crc = crc32(crc, reinterpret_cast<const Bytef*>(buf.data()), static_cast<uInt>(n));
  }
  GEOSEM_CHECK(in.eof(), path, ": read failed");
  return static_cast<uint32_t>(crc);
}

int RemoveStaleTemporaries(const std::string& dir) {
  int removed = 0;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return 0;
  std::vector<fs::path> stale;
  fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec), end;
  for (; !ec && it != end; it.increment(ec)) {
    if (it->is_directory(ec)) continue;
    const long pid = TemporaryPid(it->path().filename().string());
    if (pid >= 0 && !ProcessAlive(pid)) stale.push_back(it->path());
  }
  for (const auto& p : stale) removed += fs::remove(p, ec) ? 1 : 0;
  return removed;
}

Manifest ReadManifest(const std::string& dir) {
  const std::string path = dir + "/" + kManifestName;
  GEOSEM_CHECK(FileExists(path), dir, ": no ", kManifestName,
               ": not a finished geosem run (killed, failed, or written by something else); rerun the command that writes it");
  const json j = ReadJsonFile(path);
  Manifest m;
  try {
    m.format = JsonInteger<int>(j.at("format"), "format");
    GEOSEM_CHECK(m.format == kManifestFormat, path, ": manifest format ", m.format, ", this geosem reads ", kManifestFormat);
    GEOSEM_CHECK(j.at("complete").get<bool>(), path, ": says the run is not complete");
    m.info.command = j.at("command").get<std::string>();
    m.info.command_line = j.value("command_line", "");
    m.info.options = j.value("options", "");
    m.info.version = j.value("geosem_version", "");
    m.finished = j.value("finished", "");
    for (const auto& f : j.at("files")) {
      ManifestEntry e;
      e.path = f.at("path").get<std::string>();
      // Only plain relative paths below the folder: --overwrite removes listed files, so a
      // damaged or hostile manifest must not name anything outside it.
      const fs::path rel(e.path);
      bool ok = !e.path.empty() && rel.is_relative() && e.path.find('\0') == std::string::npos;
      for (const auto& part : rel) ok = ok && part != ".." && part != "." && !part.empty();
      GEOSEM_CHECK(ok, path, ": lists '", e.path, "', which is not a plain relative path inside the folder");
      e.size = JsonInteger<uint64_t>(f.at("size"), "size");
      e.crc32 = static_cast<uint32_t>(std::stoul(f.at("crc32").get<std::string>(), nullptr, 16));
      m.files.push_back(std::move(e));
    }
  } catch (const geosem::Error&) {
    throw;
  } catch (const std::exception& e) {
    Fail(path, ": malformed manifest (", e.what(), ")");
  }
  return m;
}

void RefuseLinksBelow(const std::string& dir, const std::string& flag) {
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec), end;
       !ec && it != end; it.increment(ec)) {
    if (!it->is_symlink(ec)) continue;
    std::error_code ec2;
    const fs::path target = fs::read_symlink(it->path(), ec2);
    Fail(flag, " ", dir, " holds the symbolic link ", it->path().lexically_relative(dir).generic_string(), " -> ",
         target.string(), ": geosem never writes or removes through a link inside an output folder; remove the "
         "link, or choose another folder");
  }
}

RunFolder RunFolder::Begin(const std::string& dir, const RunInfo& info, bool overwrite, const std::string& flag) {
  {
    const std::string outer = FindEnclosingRunFolder(dir + "/.");
    const std::string self = ResolvePath(dir);
    GEOSEM_CHECK(outer.empty() || outer == self, flag, " ", dir, " lies inside the finished run folder ", outer,
                 ": its results would no longer match its manifest; choose a folder outside it");
  }
  EnsureDirectory(dir);
  RefuseLinksBelow(dir, flag);
  const int stale = RemoveStaleTemporaries(dir);
  if (stale > 0) std::fprintf(stderr, "geosem: %s: removed %d temporary file(s) left by dead processes\n", dir.c_str(), stale);

  const std::string manifest = dir + "/" + kManifestName;
  const std::string journal = dir + "/" + kJournalName;
  const std::vector<std::string> files = ListRunFiles(dir);
  std::error_code ec;
  if (FileExists(manifest)) {
    const Manifest m = ReadManifest(dir);
    if (!overwrite)
      Fail(flag, " ", dir, " already holds a finished run of 'geosem ", m.info.command, "' (", kManifestName,
           "); pass --overwrite to replace it, or choose another folder");
    // --overwrite replaces a run of the same kind only: a report never removes a sequence, a
    // stereo run never removes a fused map, an adopted folder (geosem manifest) is never removed.
    GEOSEM_CHECK(SameOutputKind(m.info.command, info.command), flag, " ", dir, " holds a finished run of 'geosem ",
                 m.info.command, "', not of 'geosem ", info.command, "': --overwrite replaces only a run of the same "
                 "command, so nothing was removed; choose another folder");
    std::vector<std::string> listed;
    for (const auto& e : m.files) listed.push_back(e.path);
    std::sort(listed.begin(), listed.end());
    for (const auto& f : files)
      if (!std::binary_search(listed.begin(), listed.end(), f))
        Fail(flag, " ", dir, " holds ", f, ", which its manifest does not list (not written by that run): ",
             "--overwrite removes only a run's own files; move it, or choose another folder");
    for (const auto& f : listed) RemoveNoFollow(dir, f);
    fs::remove(manifest, ec);
  } else if (FileExists(journal)) {
    long pid = -1;
    std::string command = "?";
    try {
      const json j = ReadJsonFile(journal);
      if (j.contains("pid")) pid = JsonInteger<long>(j["pid"], "pid");
      command = j.value("command", "?");
    } catch (const std::exception&) {
      // A damaged journal is still the mark of an unfinished run.
    }
    GEOSEM_CHECK(!ProcessAlive(pid) || pid == static_cast<long>(getpid()), flag, " ", dir,
                 ": another geosem process (pid ", pid, ", 'geosem ", command, "') is writing there now");
    if (!files.empty())
      std::fprintf(stderr, "geosem: %s: removing %zu file(s) of an unfinished 'geosem %s' run, starting over\n",
                   dir.c_str(), files.size(), command.c_str());
    for (const auto& f : files) RemoveNoFollow(dir, f);
  } else if (!files.empty()) {
    Fail(flag, " ", dir, " is not empty and holds no geosem run (e.g. ", files.front(),
         "); choose an empty or new folder");
  }
  // Empty subfolders a removed run left are removed too (deepest first); ours are recreated.
  std::vector<fs::path> dirs;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_directory(ec) && it->path().filename() != ".geosem-cache") dirs.push_back(it->path());
  std::sort(dirs.rbegin(), dirs.rend());
  for (const auto& d : dirs)
    if (fs::is_empty(d, ec)) fs::remove(d, ec);

  json j;
  j["command"] = info.command;
  j["command_line"] = info.command_line;
  j["pid"] = static_cast<long>(getpid());
  j["started"] = NowUtc();
  const std::string text = j.dump(2) + "\n";
  WriteFileAtomic(journal, text.data(), text.size());
  return RunFolder(dir, info);
}

void RunFolder::Adopt(const std::string& dir, const RunInfo& info) {
  std::error_code ec;
  GEOSEM_CHECK(fs::is_directory(dir, ec), dir, ": not a folder");
  GEOSEM_CHECK(!FileExists(dir + "/" + kManifestName), dir, ": already has a ", kManifestName);
  GEOSEM_CHECK(!FileExists(dir + "/" + kJournalName), dir, ": holds an unfinished geosem run (", kJournalName,
               "); rerun the command that writes it instead");
  RunFolder(dir, info).Finish();
}

void RunFolder::Finish() {
  json files = json::array();
  for (const auto& rel : ListRunFiles(dir_)) {
    const std::string p = dir_ + "/" + rel;
    std::error_code ec;
    GEOSEM_CHECK(!fs::is_symlink(fs::symlink_status(p, ec)), p,
                 ": a symbolic link appeared in the output folder while the run worked; it is not a result of the "
                 "run (the run stays unfinished)");
    const auto size = fs::file_size(p, ec);
    GEOSEM_CHECK(!ec, p, ": cannot stat (", ec.message(), ")");
    files.push_back({{"path", rel}, {"size", static_cast<uint64_t>(size)}, {"crc32", Hex32(FileCrc32(p))}});
  }
  json j;
  j["format"] = kManifestFormat;
  j["complete"] = true;
  j["geosem_version"] = info_.version;
  j["command"] = info_.command;
  j["command_line"] = info_.command_line;
  j["options"] = info_.options;
  j["finished"] = NowUtc();
  j["files"] = std::move(files);
  const std::string text = j.dump(2) + "\n";
  WriteFileAtomic(dir_ + "/" + kManifestName, text.data(), text.size());
  std::error_code ec;
  fs::remove(dir_ + "/" + kJournalName, ec);
}

namespace {
// Replaces or adds `rel`'s entry (an annex) in DIR's manifest.
void ListAnnex(const std::string& dir, const std::string& rel, uint64_t size, uint32_t crc) {
  const std::string mpath = dir + "/" + kManifestName;
  json j = ReadJsonFile(mpath);
  GEOSEM_CHECK(j.contains("files") && j["files"].is_array(), mpath, ": malformed manifest (no files list)");
  json files = json::array();
  for (const auto& f : j["files"]) {
    if (f.value("path", "") == rel) {
      GEOSEM_CHECK(f.value("annex", false), dir, "/", rel,
                   " is one of the run's own results, not a report about it: refusing to replace it");
      continue;
    }
    files.push_back(f);
  }
  files.push_back({{"path", rel}, {"size", size}, {"crc32", Hex32(crc)}, {"annex", true}});
  j["files"] = std::move(files);
  const std::string text = j.dump(2) + "\n";
  WriteFileAtomic(mpath, text.data(), text.size());
}

}  // namespace

void WriteRunFolderAnnex(const std::string& dir, const std::string& rel, const std::string& contents) {
  CheckAnnexable(dir + "/" + rel);  // before the write: an own result is never replaced
  WriteFileAtomic(dir + "/" + rel, contents.data(), contents.size());
  AddRunFolderAnnex(dir, dir + "/" + rel);
}

void AddRunFolderAnnex(const std::string& dir, const std::string& file) {
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(fs::absolute(dir), ec);
  const fs::path f = fs::weakly_canonical(fs::absolute(file), ec);
  const std::string rel = fs::relative(f, root, ec).generic_string();
  GEOSEM_CHECK(!ec && !rel.empty() && rel.rfind("..", 0) != 0, file, ": not inside the run folder ", dir);
  const auto size = fs::file_size(f, ec);
  GEOSEM_CHECK(!ec, file, ": cannot stat (", ec.message(), ")");
  ListAnnex(dir, rel, size, FileCrc32(f.string()));
}

std::string FindEnclosingRunFolder(const std::string& path) {
  // Resolved physically, dangling links included (a link to a folder not yet made inside a run).
  const fs::path p(ResolvePath(path));
  if (!p.has_parent_path()) return "";
  const auto root = NearestRunRoot(p.parent_path());
  return root && root->finished ? root->dir.string() : "";
}

void CheckAnnexable(const std::string& file) {
  const std::string root = FindEnclosingRunFolder(file);
  if (root.empty()) return;
  std::error_code ec;
  const std::string rel =
      fs::relative(fs::weakly_canonical(fs::absolute(file), ec), fs::path(root), ec).generic_string();
  const json j = ReadJsonFile(root + "/" + kManifestName);
  if (j.contains("files") && j["files"].is_array())
    for (const auto& f : j["files"])
      GEOSEM_CHECK(f.value("path", "") != rel || f.value("annex", false), file, " is one of the run's own results (run folder ",
                   root, "), not a report about it: refusing to replace it (write the report elsewhere)");
}

void AnnexIfInsideRunFolder(const std::string& file) {
  const std::string root = FindEnclosingRunFolder(file);
  if (!root.empty()) AddRunFolderAnnex(root, file);
}

void VerifyRunFolder(const std::string& dir_in, const std::string& what, bool checksums) {
  std::error_code ec;
  std::string dir = dir_in;
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  GEOSEM_CHECK(fs::is_directory(dir, ec), what, " ", dir, ": not a folder");
  // A folder inside a run folder (e.g. OUT/<sequence>/ of `geosem infer` over a root) is checked
  // against the enclosing run's manifest, over its own part only.
  std::string root = dir, prefix;
  const fs::path abs = fs::absolute(dir, ec).lexically_normal();
  if (const auto r = NearestRunRoot(abs); r && r->dir != abs) {
    root = r->dir.string();
    prefix = fs::relative(abs, r->dir, ec).generic_string() + "/";
  }
  GEOSEM_CHECK(!FileExists(root + "/" + kJournalName) || FileExists(root + "/" + kManifestName), what, " ", dir,
               ": an unfinished geosem run (", root, "/", kJournalName, ", no ", kManifestName,
               "): it was killed or failed; rerun the command that writes it");
  Manifest m;
  try {
    m = ReadManifest(root);
  } catch (const geosem::Error& e) {
    Fail(what, " ", e.what());
  }
  std::vector<std::string> listed;
  for (const auto& e : m.files) {
    if (!prefix.empty() && e.path.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string p = root + "/" + e.path;
    GEOSEM_CHECK(FileExists(p), what, " ", root, ": ", e.path, " is listed in its manifest but missing");
    const auto size = fs::file_size(p, ec);
    GEOSEM_CHECK(!ec && size == e.size, what, " ", root, ": ", e.path, " has ", ec ? 0 : size,
                 " bytes, its manifest says ", e.size, " (changed or truncated after the run)");
    if (checksums)
      GEOSEM_CHECK(FileCrc32(p) == e.crc32, what, " ", root, ": ", e.path,
                   " differs from the file its run wrote (CRC-32 mismatch): changed after the run");
    listed.push_back(e.path.substr(prefix.size()));
  }
  std::sort(listed.begin(), listed.end());
  for (const auto& f : ListRunFiles(dir))
    GEOSEM_CHECK(std::binary_search(listed.begin(), listed.end(), f), what, " ", dir, ": ", f,
                 " is not in its run's manifest (added after the run, e.g. stale results of another run)");
}

bool VerifyIfGeosemFolder(const std::string& dir, const std::string& what, bool checksums) {
  if (!FileExists(dir + "/" + kManifestName) && !FileExists(dir + "/" + kJournalName)) return false;
  VerifyRunFolder(dir, what, checksums);
  return true;
}

}  // namespace geosem::io
