#include "geosem/map/tsdf_map.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <new>
#if defined(__linux__)
#include <sys/mman.h>
#endif
#include <numeric>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"

namespace geosem {

const char* SemanticFusionName(SemanticFusion f) {
  switch (f) {
    case SemanticFusion::kAverage:
      return "average";
    case SemanticFusion::kBayesian:
      return "bayesian";
  }
  return "invalid";
}

std::vector<uint8_t> TsdfMapOptions::DefaultClassIds() { return ClassTable::FusedIds(); }

void TsdfMapOptions::Check() const {
  // 1 mm .. 1 m: below a millimetre a single camera ray crosses millions of voxels (a map of 1e-9 m
  // voxels ends with no surface at all); above a metre there is no surface detail left.
  GEOSEM_CHECK(std::isfinite(voxel_size) && voxel_size >= 0.001 && voxel_size <= 1.0,
               "--voxel (TsdfMapOptions.voxel_size) must be 0.001 to 1 metres, got ", voxel_size);
  GEOSEM_CHECK(class_ids.size() <= 64, "TsdfMapOptions.class_ids: at most 64 classes, got ", class_ids.size());
  std::vector<uint8_t> sorted = class_ids;
  std::sort(sorted.begin(), sorted.end());
  GEOSEM_CHECK(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end(),
               "TsdfMapOptions.class_ids: ids must be distinct");
  GEOSEM_CHECK(semantic_fusion == SemanticFusion::kAverage || semantic_fusion == SemanticFusion::kBayesian,
               "TsdfMapOptions.semantic_fusion: expected average or bayesian");
  GEOSEM_CHECK(evidence_views >= 0 && evidence_views <= 255,
               "--evidence-views (TsdfMapOptions.evidence_views) must be 0 (off) to 255 views, got ", evidence_views);
  GEOSEM_CHECK(std::isfinite(evidence_views_bonus) && evidence_views_bonus >= 0 && evidence_views_bonus <= 1000,
               "--evidence-views-bonus (TsdfMapOptions.evidence_views_bonus) must be 0 to 1000 observations, got ",
               evidence_views_bonus);
}

std::string TsdfMapOptions::ToString() const {
  std::ostringstream os;
  os << "voxel_size=" << voxel_size << " classes=[";
  for (size_t i = 0; i < class_ids.size(); ++i) os << (i ? "," : "") << int(class_ids[i]);
  os << "] semantic_fusion=" << SemanticFusionName(semantic_fusion);
  if (evidence_views > 0) os << " evidence_views=" << evidence_views << " evidence_views_bonus=" << evidence_views_bonus;
  return os.str();
}

TsdfMap::TsdfMap(const TsdfMapOptions& options) : options_(options) { options_.Check(); }

TsdfMap::TsdfMap(const TsdfMap& o) { *this = o; }

void TsdfMap::SetEvidenceRule(int views, double bonus) {
  TsdfMapOptions o = options_;
  o.evidence_views = views;
  o.evidence_views_bonus = bonus;
  o.Check();
  options_ = o;
}

TsdfMap& TsdfMap::operator=(const TsdfMap& o) {
  if (this == &o) return *this;
  options_ = o.options_;
  removal_generation_ = std::max(removal_generation_, o.removal_generation_) + 1;
  table_ = o.table_;
  keys_ = o.keys_;
  dirty_ = o.dirty_;
  dist_chunks_.clear();
  weight_chunks_.clear();
  semw_chunks_.clear();
  views_chunks_.clear();
  score_chunks_.clear();
  for (size_t c = 0; c < o.dist_chunks_.size(); ++c) {
    AddChunk();
    // Only the blocks in use (the rest of a chunk is never read before AllocateBlock zeroes it).
    const size_t first = c * kChunkBlocks;
    const size_t used = std::min<size_t>(kChunkBlocks, keys_.size() > first ? keys_.size() - first : 0);
    const size_t n = used * kBlockVoxels;
    std::memcpy(dist_chunks_[c].get(), o.dist_chunks_[c].get(), n * sizeof(int16_t));
    std::memcpy(weight_chunks_[c].get(), o.weight_chunks_[c].get(), n * sizeof(uint16_t));
    std::memcpy(semw_chunks_[c].get(), o.semw_chunks_[c].get(), n * sizeof(uint16_t));
    std::memcpy(views_chunks_[c].get(), o.views_chunks_[c].get(), n * sizeof(uint8_t));
    if (num_classes() > 0)
      std::memcpy(score_chunks_[c].get(), o.score_chunks_[c].get(), n * num_classes() * sizeof(uint16_t));
  }
  return *this;
}

void TsdfMap::ChunkFree::operator()(void* p) const { std::free(p); }

template <class T>
TsdfMap::ChunkArray<T> TsdfMap::AllocChunkArray(size_t count) {
  constexpr size_t kHuge = size_t{2} << 20;
  const size_t bytes = count * sizeof(T);
  const bool huge = bytes >= kHuge;
  const size_t align = huge ? kHuge : 64;
  const size_t size = (bytes + align - 1) / align * align;
  void* p = std::aligned_alloc(align, size);
  if (p == nullptr) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (huge) madvise(p, size, MADV_HUGEPAGE);  // advisory; ignored where THP is off
#endif
  return ChunkArray<T>(static_cast<T*>(p));
}

void TsdfMap::AddChunk() {
  const size_t n = static_cast<size_t>(kChunkBlocks) * kBlockVoxels;
  dist_chunks_.push_back(AllocChunkArray<int16_t>(n));
  weight_chunks_.push_back(AllocChunkArray<uint16_t>(n));
  semw_chunks_.push_back(AllocChunkArray<uint16_t>(n));
  views_chunks_.push_back(AllocChunkArray<uint8_t>(n));
  score_chunks_.push_back(num_classes() > 0 ? AllocChunkArray<uint16_t>(n * num_classes()) : ChunkArray<uint16_t>());
}

int32_t TsdfMap::AllocateBlock(uint64_t key, bool zero) {
  const int32_t slot = num_blocks();
  auto [value, inserted] = table_.Insert(key, slot);
  if (!inserted) return value;
  if ((slot >> kChunkShift) >= static_cast<int32_t>(dist_chunks_.size())) AddChunk();
  keys_.push_back(key);
  dirty_.push_back(0);
  if (zero) ZeroBlock(slot);
  return slot;
}

void TsdfMap::ZeroBlock(int32_t slot) {
  std::memset(distance(slot), 0, kBlockVoxels * sizeof(int16_t));
  std::memset(weight(slot), 0, kBlockVoxels * sizeof(uint16_t));
  std::memset(sem_weight(slot), 0, kBlockVoxels * sizeof(uint16_t));
  std::memset(views(slot), 0, kBlockVoxels * sizeof(uint8_t));
  if (num_classes() > 0) std::memset(scores(slot), 0, kBlockVoxels * num_classes() * sizeof(uint16_t));
}

std::vector<int32_t> TsdfMap::DirtyBlocks() const {
  std::vector<int32_t> out;
  for (int32_t s = 0; s < num_blocks(); ++s)
    if (dirty_[s]) out.push_back(s);
  return out;
}

void TsdfMap::ClearDirty() { std::fill(dirty_.begin(), dirty_.end(), 0); }

bool TsdfMap::FindVoxel(const Eigen::Vector3i& voxel, int32_t* slot, int* index) const {
  const Eigen::Vector3i b(voxel.x() >> 3, voxel.y() >> 3, voxel.z() >> 3);  // arithmetic shift = floor
  const int32_t s = FindBlock(b);
  if (s < 0) return false;
  *slot = s;
  *index = (voxel.x() & 7) + 8 * (voxel.y() & 7) + 64 * (voxel.z() & 7);
  return true;
}

Eigen::Vector3i TsdfMap::VoxelOf(const Eigen::Vector3d& p) const {
  const double inv = 1.0 / options_.voxel_size;
  return {static_cast<int>(std::floor(p.x() * inv + 0.5)), static_cast<int>(std::floor(p.y() * inv + 0.5)),
          static_cast<int>(std::floor(p.z() * inv + 0.5))};
}

bool TsdfMap::DistanceAt(const Eigen::Vector3i& voxel, float* distance_m, float* weight_obs) const {
  int32_t slot;
  int index;
  if (!FindVoxel(voxel, &slot, &index)) return false;
  const uint16_t w = weight(slot)[index];
  if (w == 0) return false;
  *distance_m = DistanceMetres(distance(slot)[index]);
  if (weight_obs) *weight_obs = WeightObservations(w);
  return true;
}

int TsdfMap::ArgmaxChannel(int32_t slot, int index) const {
  if (num_classes() == 0 || sem_weight(slot)[index] == 0) return -1;
  const uint16_t* s = scores(slot) + static_cast<size_t>(index) * num_classes();
  int best = 0;
  for (int c = 1; c < num_classes(); ++c)
    if (s[c] > s[best]) best = c;
  return best;
}

uint8_t TsdfMap::LabelAt(const Eigen::Vector3i& voxel) const {
  int32_t slot;
  int index;
  if (!FindVoxel(voxel, &slot, &index)) return 0;
  const int c = ArgmaxChannel(slot, index);
  return c < 0 ? 0 : options_.class_ids[c];
}

size_t TsdfMap::num_voxels_observed() const {
  size_t n = 0;
  for (int32_t s = 0; s < num_blocks(); ++s) {
    const uint16_t* w = weight(s);
    for (int i = 0; i < kBlockVoxels; ++i) n += w[i] != 0;
  }
  return n;
}

size_t TsdfMap::memory_bytes() const {
  return keys_.size() * kBlockVoxels * bytes_per_voxel() + keys_.capacity() * sizeof(uint64_t) + dirty_.capacity() +
         table_.size() * 2 * (sizeof(uint64_t) + sizeof(int32_t));
}

std::vector<int32_t> TsdfMap::SortedSlots() const {
  std::vector<int32_t> slots(num_blocks());
  std::iota(slots.begin(), slots.end(), 0);
  std::sort(slots.begin(), slots.end(), [&](int32_t a, int32_t b) { return keys_[a] < keys_[b]; });
  return slots;
}

size_t TsdfMap::PruneEmptyBlocks() {
  ++removal_generation_;
  int32_t out = 0;
  const int32_t n = num_blocks();
  const int C = num_classes();
  for (int32_t s = 0; s < n; ++s) {
    const uint16_t* w = weight(s);
    bool any = false;
    for (int i = 0; i < kBlockVoxels && !any; ++i) any = w[i] != 0;
    if (!any) continue;
    if (out != s) {
      std::memcpy(distance(out), distance(s), kBlockVoxels * sizeof(int16_t));
      std::memcpy(weight(out), weight(s), kBlockVoxels * sizeof(uint16_t));
      std::memcpy(sem_weight(out), sem_weight(s), kBlockVoxels * sizeof(uint16_t));
      std::memcpy(views(out), views(s), kBlockVoxels * sizeof(uint8_t));
      if (C > 0) std::memcpy(scores(out), scores(s), kBlockVoxels * C * sizeof(uint16_t));
      keys_[out] = keys_[s];
      dirty_[out] = dirty_[s];
    }
    ++out;
  }
  const size_t removed = static_cast<size_t>(n - out);
  if (removed == 0) return 0;
  keys_.resize(out);
  dirty_.resize(out);
  dist_chunks_.resize((out + kChunkBlocks - 1) >> kChunkShift);
  weight_chunks_.resize(dist_chunks_.size());
  semw_chunks_.resize(dist_chunks_.size());
  views_chunks_.resize(dist_chunks_.size());
  score_chunks_.resize(dist_chunks_.size());
  table_ = BlockHashTable(static_cast<size_t>(out) * 2);
  for (int32_t s = 0; s < out; ++s) table_.Insert(keys_[s], s);
  return removed;
}

void TsdfMap::Reserve(size_t blocks) {
  while (dist_chunks_.size() * kChunkBlocks < blocks) AddChunk();
  // Touch the storage of the unused slots below `blocks` (used slots hold data).
  for (size_t lo = keys_.size(); lo < blocks;) {
    const size_t hi = std::min(blocks, (lo / kChunkBlocks + 1) * kChunkBlocks);
    const int32_t slot = static_cast<int32_t>(lo);
    const size_t n = (hi - lo) * kBlockVoxels;
    std::memset(distance(slot), 0, n * sizeof(int16_t));
    std::memset(weight(slot), 0, n * sizeof(uint16_t));
    std::memset(sem_weight(slot), 0, n * sizeof(uint16_t));
    std::memset(views(slot), 0, n * sizeof(uint8_t));
    if (num_classes() > 0) std::memset(scores(slot), 0, n * num_classes() * sizeof(uint16_t));
    lo = hi;
  }
  keys_.reserve(blocks);
  dirty_.reserve(blocks);
  table_.Reserve(blocks);
}

void TsdfMap::Clear() {
  ++removal_generation_;
  table_ = BlockHashTable();
  keys_.clear();
  dirty_.clear();
  dist_chunks_.clear();
  weight_chunks_.clear();
  semw_chunks_.clear();
  views_chunks_.clear();
  score_chunks_.clear();
}

namespace {

// The evidence filter's test of one voxel (TsdfMapOptions::evidence_views): its weight reaches the
// threshold, or it was seen in at least evidence_views views and its weight plus the bonus does.
struct EvidenceTest {
  uint16_t threshold = 1;  // weight units
  uint8_t views = 0;       // 0: no view rule
  float bonus = 0;  // weight units
  EvidenceTest(const TsdfMap& map, double min_weight, const char* what) {
    GEOSEM_CHECK(std::isfinite(min_weight), what, ": min_weight must be finite");
    const double units = std::ceil(std::max(min_weight, 0.0) * TsdfMap::kWeightUnits - 1e-9);
    threshold = static_cast<uint16_t>(std::clamp(units, 1.0, 65535.0));
    views = static_cast<uint8_t>(map.options().evidence_views);
    bonus = static_cast<float>(map.options().evidence_views_bonus * TsdfMap::kWeightUnits);
  }
  bool Keeps(uint16_t w, uint8_t v) const {
    return w >= threshold || (views > 0 && v >= views && static_cast<float>(w) + bonus >= threshold);
  }
};

}  // namespace

size_t CountVoxelsWithWeightAtLeast(const TsdfMap& map, double min_weight) {
  const EvidenceTest test(map, min_weight, "CountVoxelsWithWeightAtLeast");
  size_t n = 0;
  for (int32_t s = 0; s < map.num_blocks(); ++s) {
    const uint16_t* w = map.weight(s);
    const uint8_t* v = map.views(s);
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) n += w[i] != 0 && test.Keeps(w[i], v[i]);
  }
  return n;
}

size_t FilterLowWeightVoxels(TsdfMap* map, double min_weight) {
  GEOSEM_CHECK(map != nullptr, "FilterLowWeightVoxels: map is null");
  GEOSEM_CHECK(std::isfinite(min_weight), "FilterLowWeightVoxels: min_weight must be finite");
  if (min_weight <= 0) return 0;
  const EvidenceTest test(*map, min_weight, "FilterLowWeightVoxels");
  const int C = map->num_classes();
  size_t cleared = 0;
  for (int32_t s = 0; s < map->num_blocks(); ++s) {
    uint16_t* w = map->weight(s);
    uint8_t* v = map->views(s);
    bool changed = false;
    for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
      if (w[i] == 0 || test.Keeps(w[i], v[i])) continue;
      w[i] = 0;
      v[i] = 0;
      map->distance(s)[i] = 0;
      map->sem_weight(s)[i] = 0;
      if (C > 0) std::memset(map->scores(s) + static_cast<size_t>(i) * C, 0, C * sizeof(uint16_t));
      ++cleared;
      changed = true;
    }
    if (changed) map->SetDirty(s);
  }
  map->PruneEmptyBlocks();
  return cleared;
}

}  // namespace geosem
