#include "geosem/core/fs.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "geosem/core/error.h"
#include "geosem/core/output_guard.h"

namespace geosem {
namespace fs = std::filesystem;

std::vector<uint8_t> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, ": cannot open (", std::strerror(errno), ")");
  in.seekg(0, std::ios::end);
  const std::streamoff n = in.tellg();
  in.seekg(0);
  std::vector<uint8_t> data(static_cast<size_t>(std::max<std::streamoff>(n, 0)));
  if (n > 0 && !in.read(reinterpret_cast<char*>(data.data()), n)) Fail(path, ": read failed");
  return data;
}

std::string ReadFileText(const std::string& path) {
  auto bytes = ReadFileBytes(path);
  return std::string(bytes.begin(), bytes.end());
}

// "<path>.tmp-<pid>-<n>": unique per process and per call, so two threads writing the same path
// never share a temporary; io/run_folder.cc recognises the pattern to remove those of dead processes.
static std::string TempName(const std::string& path) {
  static std::atomic<uint64_t> counter{0};
  return path + ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(counter.fetch_add(1));
}

void WriteFileAtomicVia(const std::string& path, const std::function<void(const std::string&)>& writer) {
  CheckWriteTarget(path);  // resolved now, links included: never into an input, never out of the output
  const std::string tmp = TempName(path);
  try {
    writer(tmp);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    Fail(path, ": cannot write (rename failed: ", ec.message(), ")");
  }
}

void WriteFileAtomic(const std::string& path, const std::function<void(std::ostream&)>& writer) {
  WriteFileAtomicVia(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) Fail(path, ": cannot write (", std::strerror(errno), ")");
    writer(out);
    out.flush();
    if (!out) Fail(path, ": write failed (disk full?)");
  });
}

void WriteFileAtomic(const std::string& path, const void* data, size_t size) {
  WriteFileAtomic(path, [&](std::ostream& out) { out.write(static_cast<const char*>(data), size); });
}

void EnsureDirectory(const std::string& path) {
  CheckWriteTarget(path, /*directory=*/true);
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec || !fs::is_directory(path)) {
    // Name a dangling link on the way, the usual reason for "File exists".
    fs::path cur;
    std::error_code ec2;
    for (const auto& part : fs::path(path)) {
      cur /= part;
      if (fs::is_symlink(fs::symlink_status(cur, ec2)) && !fs::exists(cur, ec2))
        Fail(path, ": cannot create output directory: ", cur.string(), " is a symbolic link to ",
             fs::read_symlink(cur, ec2).string(), ", which does not exist");
    }
    Fail(path, ": cannot create output directory (", ec.message(), ")");
  }
  if (access(path.c_str(), W_OK) != 0) Fail(path, ": output directory is not writable");
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

void RequireRegularFile(const std::string& path, const std::string& what) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_regular_file(st)) return;
  if (!fs::exists(st)) {
    if (fs::is_symlink(fs::symlink_status(path, ec))) Fail(path, ": ", what, " is a dangling symbolic link");
    Fail(path, ": ", what, " does not exist");
  }
  if (fs::is_directory(st)) Fail(path, ": ", what, " is a directory, not a file");
  if (fs::is_fifo(st)) Fail(path, ": ", what, " is a named pipe (FIFO), not a file");
  if (fs::is_character_file(st) || fs::is_block_file(st)) Fail(path, ": ", what, " is a device, not a file");
  if (fs::is_socket(st)) Fail(path, ": ", what, " is a socket, not a file");
  Fail(path, ": ", what, " is not a regular file");
}

}  // namespace geosem
