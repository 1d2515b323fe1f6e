#include "geosem/io/npy.h"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "geosem/core/error.h"
#include "geosem/core/testing.h"

namespace geosem::io {
namespace {
using testing::TempDir;

// The layout NumPy's format spec gives: magic, version 1.0, a header padded with spaces to a
// multiple of 64 bytes ending in '\n', then the data; the header reads back.
TEST(Npy, WritesTheVersion1LayoutAndReadsItsHeaderBack) {
  TempDir dir("npy");
  const std::string path = dir.path() + "/a.npy";
  std::vector<uint8_t> data(2 * 3 * 4);
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<uint8_t>(i);
  WriteNpy(path, data.data(), data.size(), "|u1", {2, 3, 4});
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_EQ(bytes.substr(0, 6), "\x93NUMPY");
  EXPECT_EQ(bytes[6], 1);
  EXPECT_EQ(bytes[7], 0);
  const size_t len =
      static_cast<uint8_t>(bytes[8]) | (static_cast<size_t>(static_cast<uint8_t>(bytes[9])) << 8);
  EXPECT_EQ((10 + len) % 64, 0u);
  EXPECT_EQ(bytes[10 + len - 1], '\n');
  EXPECT_NE(bytes.find("{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3, 4), }"), std::string::npos);
  ASSERT_EQ(bytes.size(), 10 + len + data.size());
  EXPECT_EQ(static_cast<uint8_t>(bytes[10 + len + 23]), 23);
  std::string dtype;
  std::vector<size_t> shape;
  size_t off = 0;
  ReadNpyHeader(path, &dtype, &shape, &off);
  EXPECT_EQ(dtype, "|u1");
  EXPECT_EQ(shape, (std::vector<size_t>{2, 3, 4}));
  EXPECT_EQ(off, 10 + len);
  const float f[3] = {1, 2, 3};
  WriteNpy(path, f, sizeof f, "<f4", {3});
  ReadNpyHeader(path, &dtype, &shape, &off);
  EXPECT_EQ(dtype, "<f4");
  EXPECT_EQ(shape, (std::vector<size_t>{3}));
  EXPECT_THROW(WriteNpy(path, f, sizeof f, "<f4", {4}), Error);  // shape does not match the data
  EXPECT_THROW(WriteNpy(path, f, sizeof f, "<f8", {3}), Error);
}

}  // namespace
}  // namespace geosem::io
