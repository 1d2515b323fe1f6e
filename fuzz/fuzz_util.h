// Shared by the libFuzzer targets: geosem's parsers read files, so each input is written to one
// scratch file (in /dev/shm when it exists) and parsed from there. geosem::Error is the expected
// outcome of a bad input; anything else (another exception, a sanitizer report, a crash) is a
// finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "geosem/core/error.h"

namespace geosem::fuzz {

inline std::string ScratchPath(const char* ext) {
  const char* dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  return std::string(dir) + "/geosem-fuzz-" + std::to_string(getpid()) + ext;
}

inline void WriteScratch(const std::string& path, const uint8_t* data, size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
}

// Runs `parse`; a geosem::Error is fine, any other exception aborts (a finding).
template <typename F>
void Expect(F&& parse) {
  try {
    parse();
  } catch (const geosem::Error&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: unexpected exception: %s\n", e.what());
    std::abort();
  }
}

}  // namespace geosem::fuzz
