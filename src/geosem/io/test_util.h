// Helpers shared by the io tests (not part of the library).
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "geosem/core/error.h"
#include "geosem/core/testing.h"

namespace geosem::io::testing {

// Temporary folders: core/testing.h.
using ::geosem::testing::TempDir;

inline std::vector<uint8_t> Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

inline void WriteBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

// Cuts a file down to `keep` bytes.
inline void Truncate(const std::string& path, size_t keep) {
  auto b = Bytes(path);
  if (b.size() > keep) b.resize(keep);
  WriteBytes(path, b);
}

// Runs `f`, expects a geosem::Error whose message contains `path` (and `what`, if given).
template <typename F>
void ExpectErrorNaming(F&& f, const std::string& path, const std::string& what = "") {
  try {
    f();
    ADD_FAILURE() << "expected geosem::Error naming " << path;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << "message does not name the file: " << msg;
    if (!what.empty()) {
      EXPECT_NE(msg.find(what), std::string::npos) << "message lacks '" << what << "': " << msg;
    }
  }
}

inline std::string SharedData(const std::string& rel) { return std::string(GEOSEM_SHARED_DATA) + "/" + rel; }

}  // namespace geosem::io::testing
