#include "geosem/io/class_scores.h"

#include <cmath>
#include <cstring>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"

namespace geosem::io {

namespace {
constexpr char kMagic[4] = {'G', 'S', 'C', 'S'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeader = 24;

void PutU32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = uint8_t(v >> (8 * i));
}
uint32_t GetU32(const std::vector<uint8_t>& b, size_t at) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= uint32_t(b[at + i]) << (8 * i);
  return v;
}
}  // namespace

void WriteClassScores(const std::string& path, const ClassScores& s, int first_class_id) {
  GEOSEM_CHECK(s.width > 0 && s.height > 0 && s.num_classes > 0, path, ": empty class scores");
  GEOSEM_CHECK(s.data.size() == size_t(s.width) * s.height * s.num_classes, path, ": class scores hold ", s.data.size(),
               " values, expected ", size_t(s.width) * s.height * s.num_classes);
  GEOSEM_CHECK(first_class_id >= 0 && first_class_id < 256, path, ": bad first class id ", first_class_id);
  std::vector<uint8_t> b(kHeader + s.data.size());
  std::memcpy(b.data(), kMagic, 4);
  PutU32(b, 4, kVersion);
  PutU32(b, 8, uint32_t(s.width));
  PutU32(b, 12, uint32_t(s.height));
  PutU32(b, 16, uint32_t(s.num_classes));
  PutU32(b, 20, uint32_t(first_class_id));
  for (size_t i = 0; i < s.data.size(); ++i) {
    float p = s.data[i];
    if (!(p >= 0)) p = 0;  // NaN and negatives
    if (p > 1) p = 1;
    b[kHeader + i] = uint8_t(std::lround(p * 255.f));
  }
  WriteFileAtomic(path, b.data(), b.size());
}

ClassScores ReadClassScores(const std::string& path, int* first_class_id) {
  const std::vector<uint8_t> b = ReadFileBytes(path);
  GEOSEM_CHECK(b.size() >= kHeader, path, ": truncated class-scores file (", b.size(), " bytes, header is ", kHeader, ")");
  GEOSEM_CHECK(std::memcmp(b.data(), kMagic, 4) == 0, path, ": not a geosem class-scores file (bad magic)");
  GEOSEM_CHECK(GetU32(b, 4) == kVersion, path, ": class-scores version ", GetU32(b, 4), ", this geosem reads ", kVersion);
  const uint32_t w = GetU32(b, 8), h = GetU32(b, 12), c = GetU32(b, 16);
  GEOSEM_CHECK(w > 0 && h > 0 && c > 0 && w <= 16384 && h <= 16384 && c <= 255, path, ": bad class-scores size ", w, "x",
               h, "x", c);
  const size_t n = size_t(w) * h * c;
  GEOSEM_CHECK(b.size() == kHeader + n, path, ": class-scores file has ", b.size(), " bytes, a ", w, "x", h, "x", c,
               " file has ", kHeader + n, b.size() < kHeader + n ? " (truncated)" : "");
  ClassScores s(static_cast<int>(w), static_cast<int>(h), static_cast<int>(c));
  const uint8_t* q = b.data() + kHeader;
  for (size_t p = 0; p < size_t(w) * h; ++p) {
    uint32_t sum = 0;
    for (uint32_t k = 0; k < c; ++k) sum += q[p * c + k];
    for (uint32_t k = 0; k < c; ++k)
      s.data[p * c + k] = sum ? float(q[p * c + k]) / float(sum) : 1.f / float(c);
  }
  if (first_class_id) *first_class_id = int(GetU32(b, 20));
  return s;
}

}  // namespace geosem::io
