// File helpers: atomic output (write to a temporary name, then rename), whole-file reads with
// errors that name the file.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

namespace geosem {

// Reads a whole file; throws geosem::Error "<path>: cannot open (reason)" on failure.
std::vector<uint8_t> ReadFileBytes(const std::string& path);
std::string ReadFileText(const std::string& path);

// Every write below first calls CheckWriteTarget (core/output_guard.h): once a command's
// OutputGuard is checked, a path that resolves into an input or out of an output folder (through
// a symbolic link planted there) is refused at the moment of writing.
//
// Writes `path` atomically: `writer` fills a stream opened on "<path>.tmp-<pid>-<n>"; on success the
// temporary is renamed over `path`; on any exception it is removed and the exception rethrown,
// so `path` is either the old file or the complete new one, never a truncated one.
void WriteFileAtomic(const std::string& path, const std::function<void(std::ostream&)>& writer);
void WriteFileAtomic(const std::string& path, const void* data, size_t size);

// For writers that need a file name (libpng, OpenCV): calls `writer(tmp_path)` and renames.
void WriteFileAtomicVia(const std::string& path, const std::function<void(const std::string& tmp_path)>& writer);

// Creates a directory and its parents; throws geosem::Error if it cannot be created or written.
void EnsureDirectory(const std::string& path);

bool FileExists(const std::string& path);

// Throws geosem::Error "<path>: <what> does not exist" / "is a directory, not a file" / "is a
// named pipe (FIFO)..." / "is a device..." unless `path` is a regular file (links followed).
// `what` names the role, e.g. "model file".
void RequireRegularFile(const std::string& path, const std::string& what);

}  // namespace geosem
