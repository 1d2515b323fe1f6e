#include "geosem/core/output_guard.h"

#include <filesystem>
#include <mutex>

#include "geosem/core/error.h"

namespace geosem {
namespace fs = std::filesystem;

namespace {

// Physical resolution of an absolute, lexically normal path: every existing component that is a
// symbolic link is replaced by its target (dangling links too, so that a link to a folder that
// does not exist yet resolves to where the folder would be created); "." and ".." are applied to
// the resolved prefix; components that do not exist are kept as written.
fs::path ResolvePhysical(const fs::path& abs, int depth = 0) {
  fs::path cur = abs.root_path();
  std::vector<fs::path> parts;
  for (const auto& part : abs.relative_path()) parts.push_back(part);
  for (size_t i = 0; i < parts.size(); ++i) {
    const fs::path& part = parts[i];
    if (part.empty() || part == ".") continue;
    if (part == "..") {
      cur = cur.parent_path();
      continue;
    }
    const fs::path next = cur / part;
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(next, ec);
    if (!ec && fs::is_symlink(st) && depth < 40) {
      fs::path target = fs::read_symlink(next, ec);
      if (!ec) {
        if (target.is_relative()) target = cur / target;
        for (size_t j = i + 1; j < parts.size(); ++j) target /= parts[j];
        return ResolvePhysical(target.lexically_normal(), depth + 1);
      }
    }
    cur = next;
  }
  return cur;
}

std::string Trimmed(std::string s) {
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

std::string Absolute(const std::string& path) {
  std::error_code ec;
  fs::path abs = fs::absolute(path.empty() ? fs::path(".") : fs::path(path), ec);
  if (ec) return path;
  return Trimmed(abs.lexically_normal().string());
}

// What Check() armed for the rest of the process.
struct ArmedEntry {
  std::string lexical;   // absolute, lexically normal, as given
  std::string resolved;  // ResolvePath
  std::string what;
  std::string path;  // as given
  bool folder = false;
};
struct Armed {
  std::mutex mu;
  std::vector<ArmedEntry> inputs, outputs;
};
Armed& TheArmed() {
  static Armed a;
  return a;
}

// True when no component of `abs` from `from` (a prefix of it) down to its end is a symbolic link.
bool NoLinkBelow(const fs::path& abs, const fs::path& from) {
  fs::path cur = from;
  const fs::path rel = abs.lexically_relative(from);
  for (const auto& part : rel) {
    if (part.empty() || part == ".") continue;
    if (part == "..") return false;
    cur /= part;
    std::error_code ec;
    if (fs::is_symlink(fs::symlink_status(cur, ec))) return false;
  }
  return true;
}

}  // namespace

std::string ResolvePath(const std::string& path) {
  const std::string abs = Absolute(path);
  if (abs.empty() || abs[0] != '/') return abs;
  return Trimmed(ResolvePhysical(fs::path(abs)).lexically_normal().string());
}

bool PathIsInside(const std::string& inner, const std::string& outer) {
  if (inner == outer) return true;
  if (outer == "/") return true;
  return inner.size() > outer.size() && inner.compare(0, outer.size(), outer) == 0 && inner[outer.size()] == '/';
}

void OutputGuard::InputFile(const std::string& path, const std::string& what) {
  inputs_.push_back({path, ResolvePath(path), what, false});
}
void OutputGuard::InputFolder(const std::string& path, const std::string& what) {
  inputs_.push_back({path, ResolvePath(path), what, true});
}
void OutputGuard::OutputFile(const std::string& path, const std::string& what) {
  outputs_.push_back({path, ResolvePath(path), what, false});
}
void OutputGuard::OutputFolder(const std::string& path, const std::string& what) {
  outputs_.push_back({path, ResolvePath(path), what, true});
}

void OutputGuard::Check(bool arm) const {
  for (const Entry& out : outputs_) {
    for (const Entry& in : inputs_) {
      if (out.resolved == in.resolved)
        Fail(out.what, " ", out.path, " is the input ", in.what, " ", in.path,
             ": it would be overwritten; choose another output path");
      if (in.folder && PathIsInside(out.resolved, in.resolved))
        Fail(out.what, " ", out.path, " lies inside the input ", in.what, " ", in.path,
             ": writing there would change the input; choose an output outside it");
    }
  }
  for (size_t i = 0; i < outputs_.size(); ++i)
    for (size_t j = i + 1; j < outputs_.size(); ++j) {
      const Entry& a = outputs_[i];
      const Entry& b = outputs_[j];
      if (a.resolved == b.resolved)
        Fail(a.what, " ", a.path, " and ", b.what, " ", b.path,
             " are the same file: one output would overwrite the other");
    }
  // Armed for every later write of this process (CheckWriteTarget).
  if (!arm) return;
  Armed& armed = TheArmed();
  std::lock_guard<std::mutex> lock(armed.mu);
  for (const Entry& in : inputs_) armed.inputs.push_back({Absolute(in.path), in.resolved, in.what, in.path, in.folder});
  for (const Entry& out : outputs_)
    if (out.folder) armed.outputs.push_back({Absolute(out.path), out.resolved, out.what, out.path, true});
}

void CheckWriteTarget(const std::string& path, bool directory) {
  Armed& armed = TheArmed();
  std::lock_guard<std::mutex> lock(armed.mu);
  if (armed.inputs.empty() && armed.outputs.empty()) return;
  const std::string abs = Absolute(path);
  if (abs.empty() || abs[0] != '/') return;
  const fs::path abs_path(abs);
  std::string resolved;
  if (directory || !abs_path.has_parent_path()) {
    resolved = ResolvePath(abs);
  } else {
    resolved = Trimmed((fs::path(ResolvePath(abs_path.parent_path().string())) / abs_path.filename()).string());
  }
  const std::string via = resolved == abs ? std::string() : std::string(" (it resolves to ") + resolved + ")";
  for (const ArmedEntry& in : armed.inputs) {
    if (!in.folder) {
      if (resolved == in.resolved && !directory)
        Fail(path, via, " is the input ", in.what, " ", in.path,
             ": refusing to overwrite it (a symbolic link inside the output?)");
      continue;
    }
    const bool lex_in_lexical = PathIsInside(abs, in.lexical), lex_in_resolved = PathIsInside(abs, in.resolved);
    if (!lex_in_lexical && !lex_in_resolved && !PathIsInside(resolved, in.resolved)) continue;
    // A write that concerns this input folder: allowed only into a cache folder of it (its own,
    // or a sequence's inside it when the input is a root of sequences: <input>/<seq>/.geosem-cache),
    // reached from the input without any link (a cache folder that is a link leads somewhere else).
    std::string cache;
    if (PathIsInside(resolved, in.resolved)) {
      const std::string rel = resolved.substr(in.resolved.size());
      const std::string name = "/.geosem-cache";
      const size_t at = rel.find(name);
      if (at != std::string::npos && (at + name.size() == rel.size() || rel[at + name.size()] == '/'))
        cache = in.resolved + rel.substr(0, at + name.size());
    }
    const bool in_cache = !cache.empty() && PathIsInside(resolved, cache) && resolved != cache;
    const fs::path base(lex_in_lexical ? in.lexical : in.resolved);
    if (in_cache && (lex_in_lexical || lex_in_resolved) && NoLinkBelow(abs_path, base)) continue;
    Fail(path, via, " lies inside the input ", in.what, " ", in.path,
         ": refusing to write there (a symbolic link inside the output folder or the cache leads into the input or out of it)");
  }
  for (const ArmedEntry& out : armed.outputs) {
    if (!PathIsInside(abs, out.lexical) && !PathIsInside(abs, out.resolved)) continue;
    if (!PathIsInside(resolved, out.resolved))
      Fail(path, via, " lies outside the output folder ", out.what, " ", out.path,
           ": a symbolic link inside the output folder leads elsewhere; geosem does not write through links there");
  }
}

void DisarmWriteGuard() {
  Armed& armed = TheArmed();
  std::lock_guard<std::mutex> lock(armed.mu);
  armed.inputs.clear();
  armed.outputs.clear();
}

}  // namespace geosem
