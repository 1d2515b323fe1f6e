#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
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
  for (int32_t s = 0; s < a.num_blocks(); ++s) {
    const int32_t t = b.FindBlock(a.block_key(s));
    ASSERT_GE(t, 0);
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
      ASSERT_EQ(a.distance(s)[i], b.distance(t)[i]);
      ASSERT_EQ(a.weight(s)[i], b.weight(t)[i]);
      ASSERT_EQ(a.sem_weight(s)[i], b.sem_weight(t)[i]);
      for (int c = 0; c < a.num_classes(); ++c)
        ASSERT_EQ(a.scores(s)[i * a.num_classes() + c], b.scores(t)[i * b.num_classes() + c]);
    }
  }
}

TEST(TsdfMap, AllocationLookupAndBytes) {
  TsdfMap map;
  EXPECT_EQ(map.num_classes(), 9);
  EXPECT_EQ(map.bytes_per_voxel(), 24u);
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
  EXPECT_EQ(TsdfMap(geo).bytes_per_voxel(), 6u);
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

TEST(MapIo, SaveLoadRoundTrip) {
  const testing::TempDir tmp("map_io");
  const std::string& dir = tmp.path();
  for (SemanticFusion f : {SemanticFusion::kAverage, SemanticFusion::kBayesian}) {
    TsdfMapOptions opts;
    opts.voxel_size = 0.05;
    opts.semantic_fusion = f;
    opts.class_ids = {1, 2, 4, 9};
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
