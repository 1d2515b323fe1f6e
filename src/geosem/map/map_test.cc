#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <cstring>
#include <random>
#include <unordered_map>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/map/map_io.h"
#include "geosem/map/tsdf_map.h"

namespace geosem {
namespace {

TEST(BlockKey, PackUnpackRoundTrip) {
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> d(-(1 << 20), (1 << 20) - 1);
  for (int i = 0; i < 10000; ++i) {
    Eigen::Vector3i b(d(rng), d(rng), d(rng));
    EXPECT_EQ(UnpackBlockKey(PackBlockKey(b)), b);
    EXPECT_NE(PackBlockKey(b), BlockHashTable::kEmpty);
  }
}

TEST(BlockHashTable, AgreesWithUnorderedMap) {
  std::mt19937 rng(2);
  std::uniform_int_distribution<int> d(-50, 50);
  BlockHashTable table(4);
  std::unordered_map<uint64_t, int32_t> ref;
  for (int i = 0; i < 20000; ++i) {
    const uint64_t key = PackBlockKey(d(rng), d(rng), d(rng));
    auto [v, inserted] = table.Insert(key, i);
    auto [it, ref_inserted] = ref.emplace(key, i);
    EXPECT_EQ(inserted, ref_inserted);
    EXPECT_EQ(v, it->second);
  }
  EXPECT_EQ(table.size(), ref.size());
  for (int i = 0; i < 5000; ++i) {
    const uint64_t key = PackBlockKey(d(rng) * 3, d(rng), d(rng));
    auto it = ref.find(key);
    EXPECT_EQ(table.Find(key), it == ref.end() ? -1 : it->second);
  }
  size_t visited = 0;
  table.ForEach([&](uint64_t k, int32_t v) {
    ++visited;
    EXPECT_EQ(ref.at(k), v);
  });
  EXPECT_EQ(visited, ref.size());
}

// Fills a map with pseudo-random blocks and voxels.
TsdfMap RandomMap(int blocks, unsigned seed, const TsdfMapOptions& opts = {}) {
  TsdfMap map(opts);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> bd(-20, 20);
  std::uniform_int_distribution<int> u16(0, 65535);
  while (map.num_blocks() < blocks) {
    const int32_t s = map.AllocateBlock(Eigen::Vector3i(bd(rng), bd(rng), bd(rng)));
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
      if (u16(rng) % 3 == 0) continue;  // leave some voxels unobserved
      map.distance(s)[i] = static_cast<int16_t>(u16(rng) - 32768);
      map.weight(s)[i] = static_cast<uint16_t>(1 + u16(rng) % 65535);
      map.sem_weight(s)[i] = static_cast<uint16_t>(u16(rng));
      map.views(s)[i] = static_cast<uint8_t>(1 + u16(rng) % 255);
      for (int c = 0; c < map.num_classes(); ++c) map.scores(s)[i * map.num_classes() + c] = u16(rng);
    }
  }
  return map;
}

void ExpectSameMaps(const TsdfMap& a, const TsdfMap& b) {
  ASSERT_EQ(a.num_blocks(), b.num_blocks());
  ASSERT_EQ(a.num_classes(), b.num_classes());
  EXPECT_EQ(a.voxel_size(), b.voxel_size());
  EXPECT_EQ(a.class_ids(), b.class_ids());
  EXPECT_EQ(a.semantic_fusion(), b.semantic_fusion());
  EXPECT_EQ(a.options().evidence_views, b.options().evidence_views);
  EXPECT_EQ(a.options().evidence_views_bonus, b.options().evidence_views_bonus);
  for (int32_t s = 0; s < a.num_blocks(); ++s) {
    const int32_t t = b.FindBlock(a.block_key(s));
    ASSERT_GE(t, 0);
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
      ASSERT_EQ(a.distance(s)[i], b.distance(t)[i]);
      ASSERT_EQ(a.weight(s)[i], b.weight(t)[i]);
      ASSERT_EQ(a.sem_weight(s)[i], b.sem_weight(t)[i]);
      ASSERT_EQ(a.views(s)[i], b.views(t)[i]);
      for (int c = 0; c < a.num_classes(); ++c)
        ASSERT_EQ(a.scores(s)[i * a.num_classes() + c], b.scores(t)[i * b.num_classes() + c]);
    }
  }
}

TEST(TsdfMap, AllocationLookupAndBytes) {
  TsdfMap map;
  EXPECT_EQ(map.num_classes(), 9);
  EXPECT_EQ(map.bytes_per_voxel(), 25u);  // 2 + 2 + 2 + 1 (views) + 2 x 9
  const int32_t s = map.AllocateBlock(Eigen::Vector3i(-1, 2, 3));
  EXPECT_EQ(map.AllocateBlock(Eigen::Vector3i(-1, 2, 3)), s);
  EXPECT_EQ(map.num_blocks(), 1);
  // Voxel (-8, 16, 24) is voxel 0 of block (-1, 2, 3); (-1, 23, 31) is voxel 7 + 8*7 + 64*7.
  int32_t slot;
  int index;
  ASSERT_TRUE(map.FindVoxel(Eigen::Vector3i(-8, 16, 24), &slot, &index));
  EXPECT_EQ(index, 0);
  ASSERT_TRUE(map.FindVoxel(Eigen::Vector3i(-1, 23, 31), &slot, &index));
  EXPECT_EQ(index, 511);
  EXPECT_FALSE(map.FindVoxel(Eigen::Vector3i(0, 16, 24), &slot, &index));
  EXPECT_EQ(map.VoxelOf(Eigen::Vector3d(-0.016, 0.014, 0.046)), Eigen::Vector3i(-1, 0, 2));
  float d;
  EXPECT_FALSE(map.DistanceAt(Eigen::Vector3i(-8, 16, 24), &d));  // allocated but unobserved
  map.weight(s)[0] = 64;
  map.distance(s)[0] = -256;  // -0.5 voxel
  ASSERT_TRUE(map.DistanceAt(Eigen::Vector3i(-8, 16, 24), &d));
  EXPECT_NEAR(d, -0.015, 1e-7);
  EXPECT_EQ(map.num_voxels_observed(), 1u);

  TsdfMapOptions geo;
  geo.class_ids.clear();
  EXPECT_EQ(TsdfMap(geo).bytes_per_voxel(), 7u);
}

TEST(TsdfMap, OptionsCheck) {
  TsdfMapOptions o;
  o.voxel_size = 0;
  EXPECT_THROW(TsdfMap{o}, Error);
  o.voxel_size = -0.1;
  EXPECT_THROW(o.Check(), Error);
  o.voxel_size = 0.05;
  o.class_ids = {1, 2, 2};
  EXPECT_THROW(o.Check(), Error);
  o.class_ids = {1, 2, 3};
  EXPECT_NO_THROW(o.Check());
}

TEST(TsdfMap, FilterAndPrune) {
  TsdfMap map;
  const int32_t a = map.AllocateBlock(Eigen::Vector3i(0, 0, 0));
  const int32_t b = map.AllocateBlock(Eigen::Vector3i(1, 0, 0));
  map.AllocateBlock(Eigen::Vector3i(2, 0, 0));  // stays unobserved
  map.weight(a)[5] = 64 * 3;                    // 3 observations
  map.weight(a)[6] = 64;                        // 1 observation
  map.sem_weight(a)[6] = 64;
  map.weight(b)[7] = 32;  // half an observation
  const size_t cleared = FilterLowWeightVoxels(&map, 2.0);
  EXPECT_EQ(cleared, 2u);
  EXPECT_EQ(map.num_blocks(), 1);  // b became empty, c was empty
  const int32_t s = map.FindBlock(Eigen::Vector3i(0, 0, 0));
  ASSERT_EQ(s, 0);
  EXPECT_EQ(map.weight(s)[5], 64 * 3);
  EXPECT_EQ(map.weight(s)[6], 0);
  EXPECT_EQ(map.sem_weight(s)[6], 0);
  EXPECT_TRUE(map.dirty(s));
  EXPECT_LT(map.FindBlock(Eigen::Vector3i(1, 0, 0)), 0);
}

// The view rule: a voxel seen in at least 8 frames passes a threshold of 0.75 observations at
// 0.75 - 0.5 = 0.25 with a bonus of 0.5; the weight alone decides for the others and with the rule off.
TEST(TsdfMap, EvidenceViewRule) {
  for (int views_rule : {8, 0}) {
    TsdfMapOptions o;
    o.evidence_views = views_rule;
    o.evidence_views_bonus = 0.5;
    TsdfMap map(o);
    const int32_t a = map.AllocateBlock(Eigen::Vector3i(0, 0, 0));
    struct V { int i; uint16_t w; uint8_t views; bool kept_with_rule; };
    const V voxels[] = {{0, 48, 1, true},     // 0.75 observations: the threshold itself
                        {1, 47, 200, true},   // just below it, many views: 47 + 32 >= 48
                        {2, 16, 8, true},     // 0.25 observations in 8 views: 16 + 32 = 48
                        {3, 16, 7, false},    // the same in 7 views
                        {4, 15, 255, false},  // more than the bonus below the threshold, however many views
                        {5, 47, 1, false}};   // just below, one view
    for (const V& v : voxels) {
      map.weight(a)[v.i] = v.w;
      map.views(a)[v.i] = v.views;
      map.distance(a)[v.i] = 100;
    }
    size_t expect_kept = 0;
    for (const V& v : voxels) expect_kept += views_rule ? v.kept_with_rule : v.w >= 48;
    EXPECT_EQ(CountVoxelsWithWeightAtLeast(map, 0.75), expect_kept);
    EXPECT_EQ(FilterLowWeightVoxels(&map, 0.75), 6 - expect_kept);
    for (const V& v : voxels) {
      const bool kept = views_rule ? v.kept_with_rule : v.w >= 48;
      EXPECT_EQ(map.weight(0)[v.i], kept ? v.w : 0) << "voxel " << v.i << " rule " << views_rule;
      EXPECT_EQ(map.views(0)[v.i], kept ? v.views : 0) << "voxel " << v.i;
    }
  }
  TsdfMapOptions bad;
  bad.evidence_views = 256;
  EXPECT_THROW(bad.Check(), Error);
  bad.evidence_views = 8;
  bad.evidence_views_bonus = -0.5;
  EXPECT_THROW(bad.Check(), Error);
  bad.evidence_views_bonus = std::nan("");
  EXPECT_THROW(bad.Check(), Error);
}

// A version-2 file (no view counts, no view rule) still loads: views 0, rule off, the rest as
// saved. The file is made from a version-3 one by removing what version 3 added.
TEST(MapIo, ReadsVersion2Files) {
  TsdfMapOptions opts;
  opts.evidence_views = 8;
  opts.evidence_views_bonus = 0.5;
  const TsdfMap map = RandomMap(6, 5, opts);
  const std::string meta = "{\"provenance\": []}";
  const std::vector<uint8_t> v3 = SerializeMap(map, meta);
  const int C = map.num_classes();
  const size_t head = 40 + C + 4 + meta.size();
  std::vector<uint8_t> v2(v3.begin(), v3.begin() + head);
  v2[8] = 2;
  const uint32_t rest = static_cast<uint32_t>(head - 16);
  std::memcpy(v2.data() + 12, &rest, 4);
  const size_t block3 = 12 + 512 * (7 + 2 * C);
  for (size_t off = head + 12; off + block3 <= v3.size() - 4; off += block3) {
    v2.insert(v2.end(), v3.begin() + off, v3.begin() + off + 12 + 512 * 6);                   // index, distance, weights
    v2.insert(v2.end(), v3.begin() + off + 12 + 512 * 7, v3.begin() + off + block3);          // scores
  }
  const uint32_t crc = Crc32(v2.data(), v2.size());
  v2.resize(v2.size() + 4);
  std::memcpy(v2.data() + v2.size() - 4, &crc, 4);
  std::string meta_read;
  const TsdfMap old = DeserializeMap(v2, "v2", &meta_read);
  EXPECT_EQ(meta_read, meta);
  EXPECT_EQ(old.options().evidence_views, 0);
  ASSERT_EQ(old.num_blocks(), map.num_blocks());
  for (int32_t s = 0; s < map.num_blocks(); ++s) {
    const int32_t t = old.FindBlock(map.block_key(s));
    ASSERT_GE(t, 0);
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
      ASSERT_EQ(old.weight(t)[i], map.weight(s)[i]);
      ASSERT_EQ(old.distance(t)[i], map.distance(s)[i]);
      ASSERT_EQ(old.views(t)[i], 0);
      for (int c = 0; c < C; ++c) ASSERT_EQ(old.scores(t)[i * C + c], map.scores(s)[i * C + c]);
    }
  }
}

TEST(MapIo, SaveLoadRoundTrip) {
  const testing::TempDir tmp("map_io");
  const std::string& dir = tmp.path();
  for (SemanticFusion f : {SemanticFusion::kAverage, SemanticFusion::kBayesian}) {
    TsdfMapOptions opts;
    opts.voxel_size = 0.05;
    opts.semantic_fusion = f;
    opts.class_ids = {1, 2, 4, 9};
    opts.evidence_views = f == SemanticFusion::kAverage ? 8 : 0;  // the view rule travels with the map
    opts.evidence_views_bonus = f == SemanticFusion::kAverage ? 0.25 : 0.0;
    const TsdfMap map = RandomMap(37, 7, opts);
    const std::string path = dir + "/map.gstsdf";
    SaveMap(path, map);
    const TsdfMap loaded = LoadMap(path);
    ExpectSameMaps(map, loaded);
    // Canonical bytes: saving the loaded map (different slot order is possible) gives the same file.
    EXPECT_EQ(SerializeMap(loaded), ReadFileBytes(path));
  }
  {
    // A map of several MB with metadata: SaveMap streams it in pieces, and the file is still
    // exactly SerializeMap's bytes (header, metadata, blocks, CRC).
    const TsdfMap big = RandomMap(300, 11, TsdfMapOptions{});
    const std::string path = dir + "/big.gstsdf";
    SaveMap(path, big, "{\"provenance\": []}");
    EXPECT_GT(ReadFileBytes(path).size(), 3u << 20);
    EXPECT_EQ(SerializeMap(big, "{\"provenance\": []}"), ReadFileBytes(path));
    std::string meta;
    ExpectSameMaps(big, LoadMap(path, &meta));
    EXPECT_EQ(meta, "{\"provenance\": []}");
  }
  TsdfMapOptions geo;
  geo.class_ids.clear();
  const TsdfMap g = RandomMap(5, 3, geo);
  ExpectSameMaps(g, DeserializeMap(SerializeMap(g), "geo"));
}

TEST(MapIo, CorruptAndTruncatedFilesFail) {
  const testing::TempDir tmp("map_io");
  const std::string& dir = tmp.path();
  const TsdfMap map = RandomMap(4, 11);
  const std::vector<uint8_t> good = SerializeMap(map);
  auto expect_error = [&](const std::vector<uint8_t>& bytes, const std::string& what) {
    const std::string path = dir + "/bad.gstsdf";
    WriteFileAtomic(path, bytes.data(), bytes.size());
    try {
      LoadMap(path);
      ADD_FAILURE() << "no error for " << what;
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  };
  // Truncated anywhere: header, body, footer.
  for (size_t len : {size_t{0}, size_t{10}, size_t{30}, good.size() / 2, good.size() - 1})
    expect_error(std::vector<uint8_t>(good.begin(), good.begin() + len), "truncated");
  // One flipped bit in the body -> checksum.
  std::vector<uint8_t> flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  expect_error(flipped, "checksum");
  std::vector<uint8_t> magic = good;
  magic[0] = 'X';
  expect_error(magic, "magic");
  std::vector<uint8_t> version = good;
  version[8] = 99;
  expect_error(version, "version");
  std::vector<uint8_t> trailing = good;
  trailing.push_back(0);
  expect_error(trailing, "trailing");
  EXPECT_THROW(LoadMap(dir + "/does-not-exist.gstsdf"), Error);
}

TEST(MapIo, Crc32KnownValue) {
  const char* s = "123456789";
  EXPECT_EQ(Crc32(reinterpret_cast<const uint8_t*>(s), 9), 0xCBF43926u);  // the standard check value
}

}  // namespace
}  // namespace geosem
