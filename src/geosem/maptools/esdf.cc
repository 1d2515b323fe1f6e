#include "geosem/maptools/esdf.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/timing.h"
#include "geosem/eval/point_index.h"

namespace geosem::maptools {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// Voxel indices are packed like block keys (21 bits per axis), so they must lie in +-2^20 less a
// margin for the reach of the field.
constexpr double kMaxVoxelIndex = double(int64_t{1} << 20) - 4096;

inline int BlockOf(int v) { return v >= 0 ? v / 8 : -((-v + 7) / 8); }
inline int LocalOf(int v, int b) { return v - 8 * b; }

}  // namespace

Esdf::Esdf(std::vector<Eigen::Vector3f> sites, std::vector<uint8_t> site_labels, double voxel_size,
           double max_distance, int connectivity)
    : voxel_size_(voxel_size),
      max_distance_(max_distance),
      connectivity_(connectivity),
      sites_(std::move(sites)),
      labels_(std::move(site_labels)) {
  GEOSEM_CHECK(connectivity == 6 || connectivity == 18 || connectivity == 26, "--connectivity expects 6, 18 or 26, got ",
               connectivity);
  GEOSEM_CHECK(std::isfinite(voxel_size) && voxel_size > 0, "ESDF voxel size must be > 0 metres, got ",
               voxel_size);
  GEOSEM_CHECK(std::isfinite(max_distance) && max_distance > 0, "--max-distance must be > 0 metres, got ",
               max_distance);
  GEOSEM_CHECK(max_distance / voxel_size <= 4096, "--max-distance ", max_distance,
               " m is more than 4096 voxels of ", voxel_size, " m");
  if (labels_.size() != sites_.size()) labels_.assign(sites_.size(), 0);
  Build();
}

void Esdf::Build() {
  Stopwatch sw;
  const double h = voxel_size_;
  const float hf = static_cast<float>(h);
  const double reach = max_distance_ + 1.8 * h;
  const float reach2 = static_cast<float>(reach * reach);
  // Bucket width of the queue: one voxel. Narrower buckets (a quarter voxel) gave the same field
  // with 3 % fewer relaxations and took 25 % longer on a whole-loop map.
  const double width = h;
  const size_t num_buckets = static_cast<size_t>(std::ceil(reach / width)) + 2;
  const auto bucket_of = [&](float d2) {
    return std::min(num_buckets - 1, static_cast<size_t>(std::sqrt(d2) / width));
  };
  // While building, a voxel is a cell: squared distance from its centre to its site, and the site.
  struct Cell {
    float d2;
    int32_t site;
  };
  std::vector<std::array<Cell, kVoxels>> cells;
  std::vector<Eigen::Vector3i> origin;  // per slot: global index of the block's voxel 0
  std::vector<std::array<int32_t, 27>>
      neighbours;  // per slot: slots of the 3x3x3 blocks around (-2: not looked up)
  const auto slot_for = [&](int bx, int by, int bz) -> int32_t {
    const auto [slot, inserted] = table_.Insert(PackBlockKey(bx, by, bz), static_cast<int32_t>(cells.size()));
    if (inserted) {
      GEOSEM_CHECK(cells.size() < (size_t{1} << 23),
                   "the ESDF needs more than 2^23 blocks; give a smaller --max-distance");
      cells.emplace_back().fill(Cell{kInf, -1});
      origin.emplace_back(bx * kSide, by * kSide, bz * kSide);
      neighbours.emplace_back().fill(-2);
      neighbours.back()[13] = slot;
    }
    return slot;
  };
  // A queue entry: block slot << 9 | voxel index, and the squared distance it was queued with
  // (stale when the voxel has improved since).
  struct Entry {
    uint32_t slot_voxel;
    float d2;
  };
  std::vector<std::vector<Entry>> buckets(num_buckets);

  // Seeds: every voxel within one voxel of a site (the 3x3x3 around the voxel holding it) takes
  // the nearest of those sites, measured directly. Seeding only the voxel holding a site would
  // drop all but one of the several sites per voxel that a surface gives, and the nearest site of
  // a neighbour is often one of the dropped ones.
  for (size_t i = 0; i < sites_.size(); ++i) {
    const Eigen::Vector3f& s = sites_[i];
    GEOSEM_CHECK(s.allFinite(), "ESDF site ", i, " is not finite");
    const Eigen::Vector3d f = s.cast<double>() / h;
    GEOSEM_CHECK(f.cwiseAbs().maxCoeff() < kMaxVoxelIndex, "ESDF site ", i, " (", s.x(), ", ", s.y(), ", ",
                 s.z(), ") is too far from the origin for voxels of ", h, " m");
    const int cx = static_cast<int>(std::lround(f.x())), cy = static_cast<int>(std::lround(f.y())),
              cz = static_cast<int>(std::lround(f.z()));
    for (int z = cz - 1; z <= cz + 1; ++z)
      for (int y = cy - 1; y <= cy + 1; ++y)
        for (int x = cx - 1; x <= cx + 1; ++x) {
          const int bx = BlockOf(x), by = BlockOf(y), bz = BlockOf(z);
          const int32_t slot = slot_for(bx, by, bz);
          const int idx = LocalOf(x, bx) + kSide * LocalOf(y, by) + kSide * kSide * LocalOf(z, bz);
          const float ex = x * hf - s.x(), ey = y * hf - s.y(), ez = z * hf - s.z();
          const float d2 = ex * ex + ey * ey + ez * ez;
          Cell& c = cells[slot][idx];
          if (d2 < c.d2) c = Cell{d2, static_cast<int32_t>(i)};
        }
  }
  for (size_t slot = 0; slot < cells.size(); ++slot)
    for (int idx = 0; idx < kVoxels; ++idx)
      if (cells[slot][idx].site >= 0)
        buckets[bucket_of(cells[slot][idx].d2)].push_back(
            {static_cast<uint32_t>(slot << 9 | idx), cells[slot][idx].d2});

  struct Offset {
    int dx, dy, dz, didx;
  };
  std::array<Offset, 26> offsets;
  int num_offsets = 0;
  {
    const int conn = connectivity_;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int k = std::abs(dx) + std::abs(dy) + std::abs(dz);
          if (k == 0 || (conn == 6 && k > 1) || (conn == 18 && k > 2)) continue;
          offsets[num_offsets++] = {dx, dy, dz, dx + kSide * dy + kSide * kSide * dz};
        }
  }
  // Propagation in order of distance, bucket by bucket (label-correcting within a bucket; what a
  // bucket's voxels add to the bucket itself is processed in the same pass). Sorting each pass by
  // block for locality was tried: no faster.
  for (size_t b = 0; b < num_buckets; ++b) {
    {
      for (size_t k = 0; k < buckets[b].size(); ++k) {
        const Entry e = buckets[b][k];
        const int32_t slot = static_cast<int32_t>(e.slot_voxel >> 9);
        const int idx = static_cast<int>(e.slot_voxel & 511);
        const Cell cur = cells[slot][idx];
        if (cur.d2 < e.d2) continue;  // improved since it was queued
        const int32_t site = cur.site;
        const int lx = idx % kSide, ly = (idx / kSide) % kSide, lz = idx / (kSide * kSide);
        const Eigen::Vector3i o = origin[slot];
        // From the site to this voxel's centre.
        const float ex = (o.x() + lx) * hf - sites_[site].x(), ey = (o.y() + ly) * hf - sites_[site].y(),
                    ez = (o.z() + lz) * hf - sites_[site].z();
        const bool interior =
            lx > 0 && lx < kSide - 1 && ly > 0 && ly < kSide - 1 && lz > 0 && lz < kSide - 1;
        for (int oi = 0; oi < num_offsets; ++oi) {
          const Offset& off = offsets[oi];
          const float fx = ex + off.dx * hf, fy = ey + off.dy * hf, fz = ez + off.dz * hf;
          const float c2 = fx * fx + fy * fy + fz * fz;
          // Only outwards: a neighbour nearer to this site than this voxel was reached first.
          if (c2 > reach2 || c2 < cur.d2) continue;
          int32_t ns = slot;
          int nidx = idx + off.didx;
          if (!interior) {
            const int nlx = lx + off.dx, nly = ly + off.dy, nlz = lz + off.dz;
            const int ox = nlx < 0 ? 0 : (nlx >= kSide ? 2 : 1), oy = nly < 0 ? 0 : (nly >= kSide ? 2 : 1),
                      oz = nlz < 0 ? 0 : (nlz >= kSide ? 2 : 1);
            const int which = ox + 3 * oy + 9 * oz;
            ns = neighbours[slot][which];
            if (ns == -2) {
              ns = slot_for(o.x() / kSide + ox - 1, o.y() / kSide + oy - 1, o.z() / kSide + oz - 1);
              neighbours[slot][which] = ns;
            }
            nidx = (nlx - kSide * (ox - 1)) + kSide * (nly - kSide * (oy - 1)) +
                   kSide * kSide * (nlz - kSide * (oz - 1));
          }
          Cell& n = cells[ns][nidx];
          if (c2 < n.d2 && n.site != site) {
            n = Cell{c2, site};
            ++relaxations_;
            buckets[std::max(b, bucket_of(c2))].push_back(
                {static_cast<uint32_t>(ns) << 9 | static_cast<uint32_t>(nidx), c2});
          }
        }
      }
    }
    std::vector<Entry>().swap(buckets[b]);
  }
  site_of_.resize(cells.size());
  for (size_t slot = 0; slot < cells.size(); ++slot)
    for (int idx = 0; idx < kVoxels; ++idx) {
      site_of_[slot][idx] = cells[slot][idx].site;
      num_voxels_ += cells[slot][idx].site >= 0;
    }

  // Extent of the allocated blocks.
  bool first = true;
  table_.ForEach([&](uint64_t key, int32_t) {
    const Eigen::Vector3i bl = UnpackBlockKey(key) * kSide, bh = bl + Eigen::Vector3i::Constant(kSide - 1);
    min_voxel_ = first ? bl : min_voxel_.cwiseMin(bl);
    max_voxel_ = first ? bh : max_voxel_.cwiseMax(bh);
    first = false;
  });
  build_ms_ = sw.ElapsedMs();
}

int32_t Esdf::VoxelSite(const Eigen::Vector3i& v) const {
  const int bx = BlockOf(v.x()), by = BlockOf(v.y()), bz = BlockOf(v.z());
  if (!BlockIndexInRange(bx, by, bz)) return -1;
  const int32_t slot = table_.Find(PackBlockKey(bx, by, bz));
  if (slot < 0) return -1;
  return site_of_[slot][LocalOf(v.x(), bx) + kSide * LocalOf(v.y(), by) + kSide * kSide * LocalOf(v.z(), bz)];
}

float Esdf::VoxelDistance(const Eigen::Vector3i& v) const {
  const int32_t s = VoxelSite(v);
  if (s < 0) return kInf;
  return (v.cast<float>() * static_cast<float>(voxel_size_) - sites_[s]).norm();
}

Esdf::Result Esdf::Nearest(const Eigen::Vector3d& p) const {
  Result r;
  r.distance = static_cast<float>(max_distance_);
  if (!p.allFinite()) return r;
  const Eigen::Vector3d f = p / voxel_size_;
  if (f.cwiseAbs().maxCoeff() >= kMaxVoxelIndex) return r;
  const Eigen::Vector3i c(static_cast<int>(std::lround(f.x())), static_cast<int>(std::lround(f.y())),
                          static_cast<int>(std::lround(f.z())));
  double best = kInf;
  int32_t best_site = -1;
  for (int z = -1; z <= 1; ++z)
    for (int y = -1; y <= 1; ++y)
      for (int x = -1; x <= 1; ++x) {
        const int32_t s = VoxelSite(c + Eigen::Vector3i(x, y, z));
        if (s < 0 || s == best_site) continue;
        const double d = (p - sites_[s].cast<double>()).norm();
        if (d < best) best = d, best_site = s;
      }
  if (best_site < 0 || best > max_distance_) return r;
  r.known = true;
  r.distance = static_cast<float>(best);
  r.site = best_site;
  r.nearest_class = labels_[best_site];
  return r;
}

size_t Esdf::memory_bytes() const {
  // Site index per voxel, the block table (two slots per block at load <= 1/2: key + value) and
  // the sites themselves (position + class).
  return site_of_.size() * sizeof(site_of_[0]) + 2 * table_.size() * (sizeof(uint64_t) + sizeof(int32_t)) +
         sites_.size() * (sizeof(Eigen::Vector3f) + 1);
}

ImageRgb EsdfSliceImage(const Esdf& field, double z, double* origin_x, double* origin_y) {
  const Eigen::Vector3i lo = field.min_voxel(), hi = field.max_voxel();
  const int w = field.num_blocks() ? hi.x() - lo.x() + 1 : 1,
            h = field.num_blocks() ? hi.y() - lo.y() + 1 : 1;
  GEOSEM_CHECK(static_cast<double>(w) * h <= 1 << 26, "the ESDF slice would be ", w, "x", h, " pixels");
  ImageRgb img(w, h, Rgb8{0, 0, 0});
  *origin_x = lo.x() * field.voxel_size();
  *origin_y = lo.y() * field.voxel_size();
  if (!field.num_blocks()) return img;
  for (int row = 0; row < h; ++row)
    for (int col = 0; col < w; ++col) {
      const Eigen::Vector3d p((lo.x() + col) * field.voxel_size(), (hi.y() - row) * field.voxel_size(), z);
      const Esdf::Result r = field.Nearest(p);
      if (!r.known) continue;
      const double t = std::clamp(1.0 - r.distance / field.max_distance(), 0.0, 1.0);
      const Rgb8 c = ClassTable::Color(r.nearest_class);
      const double g = 0.15 + 0.85 * t;  // never quite black inside the field
      img(col, row) =
          Rgb8{static_cast<uint8_t>(c.r * g), static_cast<uint8_t>(c.g * g), static_cast<uint8_t>(c.b * g)};
    }
  return img;
}

std::vector<uint8_t> SiteOccupancy(const Esdf& field, Eigen::Vector3i* lo, Eigen::Vector3i* dims) {
  *lo = field.min_voxel();
  *dims = field.num_blocks()
              ? Eigen::Vector3i(field.max_voxel() - field.min_voxel() + Eigen::Vector3i::Ones())
              : Eigen::Vector3i::Zero();
  const double n = static_cast<double>(dims->x()) * dims->y() * dims->z();
  GEOSEM_CHECK(n <= 4e9, "the dense occupancy grid would hold ", n, " voxels");
  std::vector<uint8_t> occ(static_cast<size_t>(n), 0);
  const double h = field.voxel_size();
  for (const Eigen::Vector3f& s : field.sites()) {
    const Eigen::Vector3i v(static_cast<int>(std::lround(s.x() / h)),
                            static_cast<int>(std::lround(s.y() / h)),
                            static_cast<int>(std::lround(s.z() / h)));
    const Eigen::Vector3i q = v - *lo;
    occ[(static_cast<size_t>(q.z()) * dims->y() + q.y()) * dims->x() + q.x()] = 1;
  }
  return occ;
}

EsdfComparison CompareWithExact(const Esdf& field, const std::vector<Eigen::Vector3f>& sites, size_t max_voxels) {
  EsdfComparison c;
  Stopwatch kb;
  const eval::PointIndex index(sites);
  c.kd_build_ms = kb.ElapsedMs();
  std::vector<Eigen::Vector3i> voxels;
  voxels.reserve(field.num_voxels());
  field.ForEachVoxel([&](const Eigen::Vector3i& v, int32_t) { voxels.push_back(v); });
  std::mt19937 rng(1);
  if (voxels.size() > max_voxels) {
    std::shuffle(voxels.begin(), voxels.end(), rng);
    voxels.resize(max_voxels);
  }
  const float h = static_cast<float>(field.voxel_size());
  std::vector<float> ref(voxels.size());
  Stopwatch kq;
  for (size_t i = 0; i < voxels.size(); ++i) ref[i] = index.Nearest(voxels[i].cast<float>() * h).distance;
  const double kd_query_ms = kq.ElapsedMs();
  size_t equal = 0, within_tenth = 0, within_voxel = 0;
  double worst = 0;
  for (size_t i = 0; i < voxels.size(); ++i) {
    if (ref[i] > field.max_distance()) continue;
    const double e = field.VoxelDistance(voxels[i]) - ref[i];
    ++c.voxels_compared;
    equal += e <= 1e-5;
    within_tenth += e <= 0.1 * h;
    within_voxel += e <= h;
    worst = std::max(worst, e);
  }
  const double n = static_cast<double>(c.voxels_compared);
  c.kd_query_us = kd_query_ms * 1000.0 / std::max<size_t>(1, voxels.size());
  c.kd_all_voxels_ms = c.kd_build_ms + c.kd_query_us * field.num_voxels() / 1000.0;
  c.fraction_equal = n > 0 ? equal / n : 0.0;
  c.fraction_within_tenth_voxel = n > 0 ? within_tenth / n : 0.0;
  c.fraction_within_voxel = n > 0 ? within_voxel / n : 0.0;
  c.worst_voxels = worst / h;
  return c;
}

}  // namespace geosem::maptools
