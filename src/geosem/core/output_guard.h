// OutputGuard: the one check, made before a command reads or computes anything, that none of its
// outputs can destroy one of its inputs or another of its outputs.
//
//   OutputGuard g;
//   g.InputFolder(seq, "--sequence");      // a dataset / sequence folder: nothing may be written inside
//   g.InputFile(left, "--left");
//   g.OutputFile(out, "--out");            // main outputs and side files alike
//   g.OutputFile(StemPng(out), "--out (its preview PNG)");
//   g.OutputFolder(dir, "--out");          // a folder the command writes files into
//   g.Check();                             // throws geosem::Error naming both paths and flags
//
// Paths are resolved (absolute, symlinks followed, "." and ".." removed; parts that do not exist
// yet are kept as written) before they are compared. Refused, each with one line naming both
// flags and both paths:
//   - an output (file or folder) that is an input (file or folder);
//   - an output that lies inside an input folder (a sequence, a dataset root, a run folder read);
//   - two outputs of the same run that are the same file.
// An input that lies inside an output folder is allowed: the output folder's own rules
// (io/run_folder.h: only an empty folder, or one holding a finished geosem run replaced with
// --overwrite, is written into) keep it from being touched.
//
// Check() also arms the same rules for the rest of the process, at the moment of every write:
// WriteFileAtomic / WriteFileAtomicVia / EnsureDirectory (core/fs.h) call CheckWriteTarget(),
// which resolves the path again, symbolic links included, just before the file is created. A
// link planted inside an output folder (OUT/vcam_0 -> SEQ/vcam_0), or one that appears while the
// command runs, can therefore never carry a write into an input or out of the output folder:
//   - a write that resolves to an input file, or into an input folder, is refused; the one
//     exception is the input folder's own cache, <input>/.geosem-cache/ (io/run_folder.h), when no
//     part of the path below the input is a link;
//   - a write whose path lies inside an armed output folder must resolve inside that folder.
#pragma once

#include <string>
#include <vector>

namespace geosem {

// The resolved form of `path` used for every comparison (std::filesystem::weakly_canonical of
// the absolute path). Never throws: a path that cannot be resolved is returned made absolute.
std::string ResolvePath(const std::string& path);

// True when `inner` (resolved) is `outer` or lies below it.
bool PathIsInside(const std::string& inner, const std::string& outer);

// The write-time check (see above): throws geosem::Error naming `path`, what it resolves to and
// the input or output folder it would break. `directory`: `path` is a folder to be created (it is
// resolved whole); otherwise a file (its folder is resolved, the file name kept, since writes
// rename a temporary over the name and never write through a link in the last component).
// Does nothing before an OutputGuard has been checked in this process.
void CheckWriteTarget(const std::string& path, bool directory = false);
// Forgets every armed input and output folder (tests that run several commands in one process).
void DisarmWriteGuard();

class OutputGuard {
 public:
  void InputFile(const std::string& path, const std::string& what);
  void InputFolder(const std::string& path, const std::string& what);
  void OutputFile(const std::string& path, const std::string& what);
  void OutputFolder(const std::string& path, const std::string& what);
  // Throws geosem::Error on the first conflict (see above); then, with `arm`, keeps the rules for
  // every later write of the process (CheckWriteTarget). arm = false: a check of paths only (e.g.
  // a side file that must not land in a folder the command itself is about to write).
  void Check(bool arm = true) const;

 private:
  struct Entry {
    std::string path;      // as given
    std::string resolved;  // ResolvePath(path)
    std::string what;      // the flag, e.g. "--out"
    bool folder = false;
  };
  std::vector<Entry> inputs_, outputs_;
};

}  // namespace geosem
