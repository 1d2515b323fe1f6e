// TsdfMap: a semantic TSDF stored as 8x8x8 voxel blocks in a hash map, allocated only near
// observed surfaces. The map owns storage only; integrate/ writes into it and mesh/ reads it.
//
// Geometry: global voxel v = (i, j, k) has its centre at v * voxel_size (world frame, metres).
// Block b holds the voxels 8*b .. 8*b + 7 on each axis; voxel (x, y, z) of a block has the
// linear index x + 8*y + 64*z.
//
// Per-voxel storage (structure of arrays per block), bytes per voxel = 7 + 2 * num_classes,
// i.e. 25 bytes with the default 9 classes:
//   distance    int16   truncated signed distance in units of voxel_size / 512
//                       (resolution 0.06 mm at 3 cm voxels; |distance| <= 64 voxels)
//   weight      uint16  TSDF weight in units of 1/64 observation (max 1023.98)
//   sem_weight  uint16  semantic evidence weight, same units (0 = no class evidence)
//   views       uint8   the frames that updated the voxel (saturates at 255; 0 in maps read from
//                       format versions 1-2, which did not count them): the evidence filter's
//                       view rule (TsdfMapOptions::evidence_views)
//   scores      uint16 x C, voxel-major (scores[voxel * C + c]):
//                 SemanticFusion::kAverage   weighted running average of the class
//                                            probabilities, 65535 = probability 1
//                 SemanticFusion::kBayesian  log posterior relative to the most likely class:
//                                            65535 + 2048 * (log p_c - max log p), clamped at 0
//                                            (i.e. at 32 nats below the best class)
//               In both encodings a larger value means a more likely class, so the fused label
//               is the argmax of the stored values.
// A voxel with weight 0 is unobserved.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "geosem/map/block_hash.h"

namespace geosem {

enum class SemanticFusion {
  kAverage = 0,   // running average of class probabilities (one-hot for hard labels)
  kBayesian = 1,  // sum of log probabilities (recursive Bayesian update), normalised
};
const char* SemanticFusionName(SemanticFusion f);

struct TsdfMapOptions {
  // Voxel edge length in metres (> 0). Default 3 cm, the paper's setting.
  double voxel_size = 0.03;
  // ClassTable ids fused, channel c <-> class_ids[c]; empty = geometry only. Default: ids 1..9
  // (ClassTable::FusedIds()). Ids must be distinct, at most 64 of them.
  std::vector<uint8_t> class_ids = DefaultClassIds();
  // How class scores are fused (and so how they are stored). Default: running average.
  SemanticFusion semantic_fusion = SemanticFusion::kAverage;
  // The evidence filter's view rule: a voxel seen in at least `evidence_views` frames also
  // passes a threshold T when its weight plus evidence_views_bonus (observations) reaches T. 0 = off (the
  // weight alone decides). With uncertainty-weighted fusion one view of a far, uncertain surface
  // weighs a small fraction of an observation, so a surface that many views agree on needs the
  // rule to reach the threshold (docs/pipeline.md, "The view rule"). Stored with the map, so
  // every tool that filters it (map mesh, raster, esdf, query) reads its evidence the same way.
  int evidence_views = 0;
  double evidence_views_bonus = 0.0;

  static std::vector<uint8_t> DefaultClassIds();
  void Check() const;  // throws geosem::Error naming the bad field
  std::string ToString() const;
};

class TsdfMap {
 public:
  static constexpr int kBlockSide = 8;
  static constexpr int kBlockVoxels = 512;
  static constexpr float kDistanceUnitsPerVoxel = 512.0f;
  static constexpr float kWeightUnits = 64.0f;  // stored units per observation
  static constexpr uint16_t kMaxStoredWeight = 65535;
  static constexpr float kScoreOne = 65535.0f;
  static constexpr float kLogScoreUnits = 2048.0f;  // Bayesian encoding: units per nat

  explicit TsdfMap(const TsdfMapOptions& options = {});
  TsdfMap(const TsdfMap& other);
  TsdfMap& operator=(const TsdfMap& other);
  TsdfMap(TsdfMap&&) noexcept = default;
  TsdfMap& operator=(TsdfMap&&) noexcept = default;

  const TsdfMapOptions& options() const { return options_; }
  double voxel_size() const { return options_.voxel_size; }
  double block_size() const { return options_.voxel_size * kBlockSide; }
  int num_classes() const { return static_cast<int>(options_.class_ids.size()); }
  const std::vector<uint8_t>& class_ids() const { return options_.class_ids; }
  SemanticFusion semantic_fusion() const { return options_.semantic_fusion; }
  // Sets the evidence filter's view rule (TsdfMapOptions::evidence_views; checked).
  void SetEvidenceRule(int views, double bonus);

  // Number of allocated blocks; slots are 0 .. num_blocks()-1.
  int32_t num_blocks() const { return static_cast<int32_t>(keys_.size()); }
  // Slot of a block, or -1 when it is not allocated. Thread safe without concurrent writers.
  int32_t FindBlock(uint64_t key) const { return table_.Find(key); }
  int32_t FindBlock(const Eigen::Vector3i& b) const { return table_.Find(PackBlockKey(b)); }
  // Allocates a zeroed (unobserved) block if absent; returns its slot. Not thread safe.
  int32_t AllocateBlock(uint64_t key) { return AllocateBlock(key, true); }
  // zero = false leaves a NEW block's voxels uninitialised (for callers that zero many blocks in
  // parallel): ZeroBlock(slot) must run before anything reads the block.
  int32_t AllocateBlock(uint64_t key, bool zero);
  void ZeroBlock(int32_t slot);
  int32_t AllocateBlock(const Eigen::Vector3i& b) { return AllocateBlock(PackBlockKey(b)); }

  uint64_t block_key(int32_t slot) const { return keys_[slot]; }
  Eigen::Vector3i block_index(int32_t slot) const { return UnpackBlockKey(keys_[slot]); }

  // Per-block arrays (kBlockVoxels entries; scores: kBlockVoxels * num_classes()).
  int16_t* distance(int32_t slot) { return dist_chunks_[slot >> kChunkShift].get() + Off(slot); }
  const int16_t* distance(int32_t slot) const { return dist_chunks_[slot >> kChunkShift].get() + Off(slot); }
  uint16_t* weight(int32_t slot) { return weight_chunks_[slot >> kChunkShift].get() + Off(slot); }
  const uint16_t* weight(int32_t slot) const { return weight_chunks_[slot >> kChunkShift].get() + Off(slot); }
  uint16_t* sem_weight(int32_t slot) { return semw_chunks_[slot >> kChunkShift].get() + Off(slot); }
  const uint16_t* sem_weight(int32_t slot) const { return semw_chunks_[slot >> kChunkShift].get() + Off(slot); }
  uint8_t* views(int32_t slot) { return views_chunks_[slot >> kChunkShift].get() + Off(slot); }
  const uint8_t* views(int32_t slot) const { return views_chunks_[slot >> kChunkShift].get() + Off(slot); }
  uint16_t* scores(int32_t slot) { return score_chunks_[slot >> kChunkShift].get() + Off(slot) * num_classes(); }
  const uint16_t* scores(int32_t slot) const {
    return score_chunks_[slot >> kChunkShift].get() + Off(slot) * num_classes();
  }

  // Dirty flags: set by integration for every block it changed; cleared by the mesher.
  bool dirty(int32_t slot) const { return dirty_[slot] != 0; }
  void SetDirty(int32_t slot, bool d = true) { dirty_[slot] = d ? 1 : 0; }
  std::vector<int32_t> DirtyBlocks() const;
  void ClearDirty();

  // Conversions between stored units and metres / observations.
  float DistanceMetres(int16_t q) const { return q * static_cast<float>(options_.voxel_size / kDistanceUnitsPerVoxel); }
  static float WeightObservations(uint16_t w) { return w / kWeightUnits; }

  // Voxel lookup by global voxel index; false if its block is not allocated.
  bool FindVoxel(const Eigen::Vector3i& voxel, int32_t* slot, int* index) const;
  // Global voxel index whose centre is nearest to a world point.
  Eigen::Vector3i VoxelOf(const Eigen::Vector3d& point_in_world) const;
  // Distance in metres at a global voxel; false if unobserved (weight 0) or not allocated.
  bool DistanceAt(const Eigen::Vector3i& voxel, float* distance_m, float* weight_obs = nullptr) const;
  // Fused class id at a global voxel (argmax of the stored scores); 0 if none.
  uint8_t LabelAt(const Eigen::Vector3i& voxel) const;
  // Argmax channel of a voxel's stored scores, or -1 if it has no semantic evidence.
  int ArgmaxChannel(int32_t slot, int index) const;

  // Memory accounting.
  size_t bytes_per_voxel() const { return 7 + 2 * static_cast<size_t>(num_classes()); }
  size_t num_voxels_allocated() const { return static_cast<size_t>(num_blocks()) * kBlockVoxels; }
  size_t num_voxels_observed() const;  // weight > 0
  size_t voxel_bytes() const { return num_voxels_allocated() * bytes_per_voxel(); }
  // Everything the map holds: the voxel arrays of the allocated blocks, keys, hash table, flags.
  // (Storage is reserved in chunks of kChunkBlocks blocks but backed only as it is touched.)
  size_t memory_bytes() const;

  // Removes blocks that hold no observed voxel; keeps the order of the remaining slots.
  // Returns the number of blocks removed. Slots change: any stored slot numbers are invalid.
  size_t PruneEmptyBlocks();
  void Clear();
  // Pre-allocates (and touches, so no page faults happen later) storage for `blocks` blocks and
  // sizes the hash table for them, like a fixed-capacity voxel-block buffer. Optional.
  void Reserve(size_t blocks);

  // Slots sorted by block key (a canonical order, independent of allocation order).
  std::vector<int32_t> SortedSlots() const;
  // Counts the calls that can remove blocks (PruneEmptyBlocks, Clear, assignment): a consumer
  // that caches per-block results (the incremental mesher) looks for removed blocks only when it
  // changed, so its per-frame cost follows what changed, not the map's size.
  uint64_t removal_generation() const { return removal_generation_; }

 private:
  // Storage grows in chunks of 2048 blocks: each per-voxel array of a chunk is a whole number of
  // 2 MB pages, allocated 2 MB-aligned with MADV_HUGEPAGE (Linux), so first touching new blocks
  // costs one page fault per 2 MB instead of one per 4 KB (a few us each in a VM). Memory is
  // backed only as blocks are used.
  static constexpr int kChunkShift = 11;
  static constexpr int kChunkBlocks = 1 << kChunkShift;
  struct ChunkFree {
    void operator()(void* p) const;
  };
  template <class T>
  using ChunkArray = std::unique_ptr<T[], ChunkFree>;
  template <class T>
  static ChunkArray<T> AllocChunkArray(size_t count);
  static size_t Off(int32_t slot) { return static_cast<size_t>(slot & (kChunkBlocks - 1)) * kBlockVoxels; }
  void AddChunk();

  TsdfMapOptions options_;
  uint64_t removal_generation_ = 0;
  BlockHashTable table_;
  std::vector<uint64_t> keys_;
  std::vector<uint8_t> dirty_;
  std::vector<ChunkArray<int16_t>> dist_chunks_;
  std::vector<ChunkArray<uint16_t>> weight_chunks_;
  std::vector<ChunkArray<uint16_t>> semw_chunks_;
  std::vector<ChunkArray<uint8_t>> views_chunks_;
  std::vector<ChunkArray<uint16_t>> score_chunks_;
};

// The evidence filter: voxels whose TSDF weight is below `min_weight` observations become
// unobserved (weight, views, semantic weight, distance and scores zeroed); blocks left without
// an observed voxel are removed. With the map's view rule on (TsdfMapOptions::evidence_views), a
// voxel seen in at least that many views is kept when its weight plus the bonus reaches
// `min_weight`. Changed blocks are marked dirty. Returns the number of voxels cleared.
// min_weight <= 0 changes nothing.
size_t FilterLowWeightVoxels(TsdfMap* map, double min_weight);
// How many observed voxels FilterLowWeightVoxels(map, min_weight) would keep (same rule).
size_t CountVoxelsWithWeightAtLeast(const TsdfMap& map, double min_weight);

}  // namespace geosem
