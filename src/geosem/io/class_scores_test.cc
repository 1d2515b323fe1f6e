#include "geosem/io/class_scores.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"

namespace geosem::io {
namespace {

ClassScores RandomScores(int w, int h, int c, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  ClassScores s(w, h, c);
  for (int p = 0; p < w * h; ++p) {
    float sum = 0;
    for (int k = 0; k < c; ++k) sum += (s.data[p * c + k] = U(rng) * U(rng));
    for (int k = 0; k < c; ++k) s.data[p * c + k] /= sum;
  }
  return s;
}

TEST(ClassScores, RoundTripWithinQuantisationAndNormalised) {
  geosem::testing::TempDir dir("scores");
  const ClassScores s = RandomScores(13, 7, 9, 3);
  const std::string path = dir.path() + "/a_scores.bin";
  WriteClassScores(path, s, 1);
  int first = -1;
  const ClassScores r = ReadClassScores(path, &first);
  EXPECT_EQ(first, 1);
  ASSERT_EQ(r.width, 13);
  ASSERT_EQ(r.height, 7);
  ASSERT_EQ(r.num_classes, 9);
  // Exact file size: 24-byte header + one byte per score.
  EXPECT_EQ(ReadFileBytes(path).size(), 24u + 13 * 7 * 9);
  for (int p = 0; p < 13 * 7; ++p) {
    double sum = 0;
    int arg_s = 0, arg_r = 0;
    for (int k = 0; k < 9; ++k) {
      sum += r.data[p * 9 + k];
      // q/sum(q) vs p: quantisation 0.5/255 per value plus renormalisation of the sum.
      EXPECT_NEAR(r.data[p * 9 + k], s.data[p * 9 + k], 0.02);
      if (s.data[p * 9 + k] > s.data[p * 9 + arg_s]) arg_s = k;
      if (r.data[p * 9 + k] > r.data[p * 9 + arg_r]) arg_r = k;
    }
    EXPECT_NEAR(sum, 1.0, 1e-5);
    // The winning class survives unless two scores were within a quantisation step.
    if (std::fabs(s.data[p * 9 + arg_s] - s.data[p * 9 + arg_r]) > 2.0 / 255) {
      EXPECT_EQ(arg_s, arg_r);
    }
  }
}

TEST(ClassScores, BadFilesAreNamedErrors) {
  geosem::testing::TempDir dir("scores");
  const std::string path = dir.path() + "/b_scores.bin";
  WriteClassScores(path, RandomScores(4, 3, 5, 1));
  std::vector<uint8_t> bytes = ReadFileBytes(path);
  // Truncated.
  const std::string t = dir.path() + "/t_scores.bin";
  WriteFileAtomic(t, bytes.data(), bytes.size() - 1);
  try {
    ReadClassScores(t);
    FAIL() << "truncated file accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(t), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
  // Bad magic.
  bytes[0] = 'X';
  const std::string m = dir.path() + "/m_scores.bin";
  WriteFileAtomic(m, bytes.data(), bytes.size());
  EXPECT_THROW(ReadClassScores(m), Error);
  EXPECT_THROW(ReadClassScores(dir.path() + "/missing_scores.bin"), Error);
  // All-zero pixel reads back uniform; NaN is written as 0.
  ClassScores z(1, 1, 4);
  z.data = {NAN, 0.f, 0.f, 0.f};
  WriteClassScores(path, z);
  const ClassScores r = ReadClassScores(path);
  for (float v : r.data) EXPECT_FLOAT_EQ(v, 0.25f);
}

}  // namespace
}  // namespace geosem::io
