#include "geosem/map/map_io.h"

#include <array>
#include <cstring>
#include <functional>
#include <ostream>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"

namespace geosem {
namespace {

constexpr char kMagic[8] = {'G', 'S', 'T', 'S', 'D', 'F', '\r', '\n'};
constexpr size_t kFixedHeader = 40;  // bytes up to the class ids

const std::array<uint32_t, 256>& CrcTable() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

template <typename T>
void Put(std::vector<uint8_t>* out, const T& v) {
  const size_t n = out->size();
  out->resize(n + sizeof(T));
  std::memcpy(out->data() + n, &v, sizeof(T));  // little-endian hosts (x86-64, aarch64)
}

template <typename T>
T Get(const std::vector<uint8_t>& in, size_t offset) {
  T v;
  std::memcpy(&v, in.data() + offset, sizeof(T));
  return v;
}

size_t BlockBytes(int num_classes, uint32_t version) {
  return 12 + TsdfMap::kBlockVoxels * (2 + 2 + 2 + (version >= 3 ? 1 : 0) + 2 * static_cast<size_t>(num_classes));
}
constexpr size_t kEvidenceRuleBytes = 4 + 8;  // version 3: evidence_views, evidence_views_bonus

}  // namespace

uint32_t Crc32(const uint8_t* data, size_t size, uint32_t crc) {
  const auto& t = CrcTable();
  crc = ~crc;
  for (size_t i = 0; i < size; ++i) crc = t[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

uint32_t WriteMapBytes(const TsdfMap& map, const std::string& metadata,
                       const std::function<void(const uint8_t*, size_t)>& sink) {
  const int C = map.num_classes();
  GEOSEM_CHECK(metadata.size() < (1u << 30), "map metadata of ", metadata.size(), " bytes is too large");
  uint32_t crc = 0;
  std::vector<uint8_t> buf;
  auto flush = [&] {
    crc = Crc32(buf.data(), buf.size(), crc);
    if (sink) sink(buf.data(), buf.size());
    buf.clear();
  };
  buf.resize(8);
  std::memcpy(buf.data(), kMagic, 8);
  Put<uint32_t>(&buf, kMapFormatVersion);
  Put<uint32_t>(&buf, static_cast<uint32_t>(kFixedHeader - 16 + C + 4 + metadata.size() + kEvidenceRuleBytes));
  Put<double>(&buf, map.voxel_size());
  Put<uint32_t>(&buf, static_cast<uint32_t>(map.semantic_fusion()));
  Put<uint32_t>(&buf, static_cast<uint32_t>(C));
  Put<uint64_t>(&buf, static_cast<uint64_t>(map.num_blocks()));
  for (uint8_t id : map.class_ids()) buf.push_back(id);
  Put<uint32_t>(&buf, static_cast<uint32_t>(metadata.size()));
  buf.insert(buf.end(), metadata.begin(), metadata.end());
  Put<uint32_t>(&buf, static_cast<uint32_t>(map.options().evidence_views));
  Put<double>(&buf, map.options().evidence_views_bonus);
  auto append = [&](const void* p, size_t bytes) {
    const auto* u = static_cast<const uint8_t*>(p);
    buf.insert(buf.end(), u, u + bytes);
  };
  for (int32_t slot : map.SortedSlots()) {
    const Eigen::Vector3i b = map.block_index(slot);
    Put<int32_t>(&buf, b.x());
    Put<int32_t>(&buf, b.y());
    Put<int32_t>(&buf, b.z());
    append(map.distance(slot), TsdfMap::kBlockVoxels * sizeof(int16_t));
    append(map.weight(slot), TsdfMap::kBlockVoxels * sizeof(uint16_t));
    append(map.sem_weight(slot), TsdfMap::kBlockVoxels * sizeof(uint16_t));
    append(map.views(slot), TsdfMap::kBlockVoxels * sizeof(uint8_t));
    if (C > 0) append(map.scores(slot), TsdfMap::kBlockVoxels * C * sizeof(uint16_t));
    if (buf.size() >= (1u << 20)) flush();
  }
  flush();
  const uint32_t body_crc = crc;
  Put<uint32_t>(&buf, body_crc);
  if (sink) sink(buf.data(), buf.size());
  return body_crc;
}

std::vector<uint8_t> SerializeMap(const TsdfMap& map, const std::string& metadata) {
  std::vector<uint8_t> out;
  out.reserve(kFixedHeader + map.num_classes() + 4 + metadata.size() +
              kEvidenceRuleBytes + map.num_blocks() * BlockBytes(map.num_classes(), kMapFormatVersion) + 4);
  WriteMapBytes(map, metadata, [&](const uint8_t* p, size_t n) { out.insert(out.end(), p, p + n); });
  return out;
}

TsdfMap DeserializeMap(const std::vector<uint8_t>& in, const std::string& name, std::string* metadata) {
  GEOSEM_CHECK(in.size() >= 16, name, ": truncated map file (", in.size(), " bytes, shorter than the header)");
  GEOSEM_CHECK(std::memcmp(in.data(), kMagic, 8) == 0, name, ": not a geosem map file (bad magic)");
  const uint32_t version = Get<uint32_t>(in, 8);
  GEOSEM_CHECK(version >= 1 && version <= 3, name, ": map format version ", version,
               " is not supported (this geosem reads versions 1 to 3)");
  const uint32_t header_rest = Get<uint32_t>(in, 12);
  GEOSEM_CHECK(header_rest >= kFixedHeader - 16 && in.size() >= 16 + static_cast<size_t>(header_rest),
               name, ": truncated map file (header)");
  const double voxel_size = Get<double>(in, 16);
  const uint32_t fusion = Get<uint32_t>(in, 24);
  const uint32_t C = Get<uint32_t>(in, 28);
  const uint64_t N = Get<uint64_t>(in, 32);
  GEOSEM_CHECK(C <= 64, name, ": corrupt header (num_classes ", C, ")");
  size_t meta_bytes = 0, meta_field = 0;
  if (version >= 2) {
    meta_field = 4;
    GEOSEM_CHECK(header_rest >= kFixedHeader - 16 + C + 4, name, ": corrupt header (no metadata length)");
    meta_bytes = Get<uint32_t>(in, kFixedHeader + C);
  }
  const size_t rule_bytes = version >= 3 ? kEvidenceRuleBytes : 0;
  GEOSEM_CHECK(header_rest == kFixedHeader - 16 + C + meta_field + meta_bytes + rule_bytes, name,
               ": corrupt header (num_classes ", C, ", metadata ", meta_bytes, " bytes)");
  const size_t block_bytes = BlockBytes(static_cast<int>(C), version);
  GEOSEM_CHECK(N <= (in.size() / block_bytes), name, ": truncated map file (header says ", N, " blocks)");
  const size_t expected = kFixedHeader + C + meta_field + meta_bytes + rule_bytes + N * block_bytes + 4;
  GEOSEM_CHECK(in.size() >= expected, name, ": truncated map file (", in.size(), " bytes, expected ", expected, ")");
  GEOSEM_CHECK(in.size() == expected, name, ": map file has ", in.size() - expected, " unexpected trailing bytes");
  const uint32_t stored_crc = Get<uint32_t>(in, expected - 4);
  const uint32_t crc = Crc32(in.data(), expected - 4);
  GEOSEM_CHECK(stored_crc == crc, name, ": checksum mismatch (file is corrupt)");
  GEOSEM_CHECK(fusion <= 1, name, ": corrupt header (semantic fusion ", fusion, ")");

  TsdfMapOptions opts;
  opts.voxel_size = voxel_size;
  opts.semantic_fusion = static_cast<SemanticFusion>(fusion);
  opts.class_ids.assign(in.begin() + kFixedHeader, in.begin() + kFixedHeader + C);
  if (version >= 3) {
    const size_t at = kFixedHeader + C + meta_field + meta_bytes;
    const uint32_t views = Get<uint32_t>(in, at);
    opts.evidence_views = views > 255 ? -1 : static_cast<int>(views);  // -1: refused by Check below
    opts.evidence_views_bonus = Get<double>(in, at + 4);
  }
  try {
    opts.Check();
  } catch (const Error& e) {
    Fail(name, ": invalid map options in header: ", e.what());
  }
  if (metadata != nullptr)
    metadata->assign(reinterpret_cast<const char*>(in.data()) + kFixedHeader + C + meta_field, meta_bytes);
  TsdfMap map(opts);
  size_t off = kFixedHeader + C + meta_field + meta_bytes + rule_bytes;
  for (uint64_t i = 0; i < N; ++i) {
    const int32_t x = Get<int32_t>(in, off), y = Get<int32_t>(in, off + 4), z = Get<int32_t>(in, off + 8);
    GEOSEM_CHECK(BlockIndexInRange(x, y, z), name, ": block ", i, " has an out-of-range index");
    const int32_t before = map.num_blocks();
    const int32_t slot = map.AllocateBlock(Eigen::Vector3i(x, y, z));
    GEOSEM_CHECK(slot == before, name, ": block (", x, ", ", y, ", ", z, ") appears twice");
    off += 12;
    auto copy = [&](void* dst, size_t bytes) {
      std::memcpy(dst, in.data() + off, bytes);
      off += bytes;
    };
    copy(map.distance(slot), TsdfMap::kBlockVoxels * sizeof(int16_t));
    copy(map.weight(slot), TsdfMap::kBlockVoxels * sizeof(uint16_t));
    copy(map.sem_weight(slot), TsdfMap::kBlockVoxels * sizeof(uint16_t));
    if (version >= 3) copy(map.views(slot), TsdfMap::kBlockVoxels * sizeof(uint8_t));  // else zeroed by AllocateBlock
    if (C > 0) copy(map.scores(slot), TsdfMap::kBlockVoxels * C * sizeof(uint16_t));
    map.SetDirty(slot);
  }
  return map;
}

void SaveMap(const std::string& path, const TsdfMap& map, const std::string& metadata) {
  // Streamed in pieces of about 1 MB: saving a whole-garden map costs no second copy of it.
  WriteFileAtomic(path, [&](std::ostream& os) {
    WriteMapBytes(map, metadata, [&](const uint8_t* p, size_t n) {
      os.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(n));
    });
  });
}

TsdfMap LoadMap(const std::string& path, std::string* metadata) {
  RequireRegularFile(path, "map file");
  return DeserializeMap(ReadFileBytes(path), path, metadata);
}

}  // namespace geosem
