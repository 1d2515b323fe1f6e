// Run folders: a folder of outputs is complete only when its manifest says so.
//
// Every geosem command that writes a folder of results (stereo, infer, synth's sequence, fuse,
// run, report, render --out DIR...) goes through RunFolder:
//
//   io::RunFolder rf = io::RunFolder::Begin(out, info, overwrite);   // before anything is computed
//   ... write files under out (WriteFileAtomic) ...
//   rf.Finish();                                                     // the manifest, written last
//
// Begin() creates the folder, refuses it when anything below it is a symbolic link (writes and
// removals never follow links: RefuseLinksBelow; every later write is also checked when it
// happens, core/output_guard.h), and removes temporaries ("<file>.tmp-<pid>[-<n>]") that dead
// processes left anywhere below it. Then, by what the folder holds:
//   - nothing: it is used;
//   - a finished run (geosem-manifest.json): refused unless `overwrite` and the run is of the same
//     command as this one (a report never replaces a sequence; demo counts as synth; a folder
//     adopted with `geosem manifest` is never replaced); then the files that manifest lists are
//     removed and nothing else; files the manifest does not list are never removed, and their
//     presence is refused (move them, or choose another folder);
//   - an unfinished run (.geosem-incomplete, no manifest: a killed or failed geosem run): its files
//     are partial results of a process that is gone, so they are removed and the run starts over
//     (a note on stderr says so); refused while that process is still alive;
//   - anything else (files geosem did not write): refused, overwrite or not.
// While the run is in progress the folder holds .geosem-incomplete (command, pid, start time).
// Finish() writes geosem-manifest.json atomically: format version, geosem version, the command
// line, every option's value, the finish time, and every file below the folder with its size and
// CRC-32; then it removes the journal. A run folder never looks finished before it is.
//
// Readers of run folders (fuse --depth/--labels DIR, eval depth/semantics --pred, report --run /
// --pred) call VerifyRunFolder(): a folder without a complete manifest, or whose files do not
// match it (missing, other size or content, or extra files such as stale results of an earlier
// run), is refused. Dataset folders, which may come from elsewhere, are checked with
// VerifyIfGeosemFolder(): verified when geosem wrote them (synth), accepted as they are otherwise.
//
// Not listed and not checked: the manifest and journal themselves, ".geosem-cache/" (caches that
// readers add beside data, e.g. the network's raw-depth cache) and living temporaries.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace geosem::io {

inline constexpr const char* kManifestName = "geosem-manifest.json";
inline constexpr const char* kJournalName = ".geosem-incomplete";
inline constexpr int kManifestFormat = 1;

// What produced a run folder.
struct RunInfo {
  std::string command;       // "stereo", "eval mesh"
  std::string command_line;  // the command line as typed (argv joined)
  std::string options;       // every option with its value (TOML-like text from CLI11)
  std::string version;       // geosem version
};

struct ManifestEntry {
  std::string path;  // relative to the folder, '/' separated
  uint64_t size = 0;
  uint32_t crc32 = 0;
};

struct Manifest {
  int format = 0;
  RunInfo info;
  std::string finished;  // UTC, ISO 8601
  std::vector<ManifestEntry> files;
};

// CRC-32 (zlib's) of a whole file; throws geosem::Error when it cannot be read.
uint32_t FileCrc32(const std::string& path);

// Throws geosem::Error (naming `flag`, the link and its target) when anything below `dir` is a
// symbolic link: writes and removals in an output folder never follow one (Begin calls it; so do
// commands whose output folder is not a run folder, e.g. experiment).
void RefuseLinksBelow(const std::string& dir, const std::string& flag);

// Removes temporaries of dead processes below `dir`; returns how many were removed.
int RemoveStaleTemporaries(const std::string& dir);

// Reads DIR/geosem-manifest.json; throws geosem::Error naming the file when it is missing or
// malformed.
Manifest ReadManifest(const std::string& dir);

class RunFolder {
 public:
  // `flag` names the option that gave `dir` (for messages).
  static RunFolder Begin(const std::string& dir, const RunInfo& info, bool overwrite,
                         const std::string& flag = "--out");
  // Writes the manifest listing every file below the folder, then removes the journal.
  void Finish();
  // For results made outside geosem (another stereo tool's depth maps, a hand-made mesh): writes
  // a manifest for the files `dir` holds now, so geosem's readers accept the folder. Refused when
  // `dir` already has a manifest or an unfinished run's journal.
  static void Adopt(const std::string& dir, const RunInfo& info);
  const std::string& dir() const { return dir_; }

 private:
  RunFolder(std::string dir, RunInfo info) : dir_(std::move(dir)), info_(std::move(info)) {}
  std::string dir_;
  RunInfo info_;
};

// Adds a report about a finished run to its folder (e.g. `eval depth` writes <pred>/eval_depth.json
// by default): writes DIR/rel atomically and lists it in the manifest as an annex, so the folder
// still verifies. Refused when `rel` is one of the run's own files (not an annex).
void WriteRunFolderAnnex(const std::string& dir, const std::string& rel, const std::string& contents);
// Lists an already written file below finished run folder `dir` as an annex (same rules).
void AddRunFolderAnnex(const std::string& dir, const std::string& file);
// The finished run folder that `path` (a file or folder, existing or not) lies in: the nearest
// ancestor holding a manifest, "" when there is none or when an unfinished run (journal) is
// nearer (its files become part of that run when it finishes).
std::string FindEnclosingRunFolder(const std::string& path);
// Refuses (geosem::Error) when `file` lies inside a finished run folder and is one of that run's
// own results; call it before writing a report that AnnexIfInsideRunFolder will list.
void CheckAnnexable(const std::string& file);
// For reports written about a run's results (eval mesh's JSON and heat maps, render's PNG): when
// `file` lies inside a finished run folder, lists it there as an annex so the folder still
// verifies; otherwise does nothing.
void AnnexIfInsideRunFolder(const std::string& file);

// Throws geosem::Error (naming `what` and `dir`) unless `dir` is a finished run folder whose
// files all match its manifest. With `checksums` false only presence and sizes are compared.
void VerifyRunFolder(const std::string& dir, const std::string& what, bool checksums = true);

// A dataset folder: verified like a run folder when it holds a manifest; refused when it holds
// only a journal (an unfinished geosem run); accepted otherwise. Returns whether it was verified.
bool VerifyIfGeosemFolder(const std::string& dir, const std::string& what, bool checksums = true);

}  // namespace geosem::io
