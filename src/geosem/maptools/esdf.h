// A Euclidean distance field (ESDF) on a map's voxel grid: for every voxel whose centre lies
// within the maximum distance of a surface point, the nearest surface point ("site") and so the
// Euclidean distance to it. One field per class gives the distance to the nearest hedge, or
// grass, not only to any surface (geosem map query --class, geosem map esdf).
//
// Sites are surface points with a class: the vertices of the map's labelled mesh (the TSDF's
// zero crossings, on the edges between voxel centres), all of them or those of one class. The
// field is sparse, in 8x8x8 blocks like the map, allocated only within reach of a site.
//
// How it is computed: in one pass after mapping, not incrementally. Every voxel within one voxel
// of a site is seeded with the nearest such site, measured directly; then sites spread to the
// 26 (or 6) neighbours in order of distance (a
// bucketed Dijkstra over the grid that carries the site, not a distance, so the distance stays
// Euclidean instead of a chamfer sum: "vector propagation", as nvblox and FIESTA do). A voxel
// keeps a neighbour's site when that site is nearer to its centre than its own. This is exact
// except where the nearest site reaches a voxel only through voxels that prefer another site, a
// rare configuration whose error is a fraction of a voxel; MapTools tests bound it against
// brute force. Why one pass: geosem maps are saved and queried after (or between) runs, and a
// one-pass field over a whole-loop map costs seconds once (docs/maps.md), where an incremental
// field would add its update to every pair of the online pipeline for consumers that query only
// afterwards.
//
// A query point (not only a voxel centre) takes the nearest of the sites of the 27 voxels around
// it, measured from the point itself, so distances are not rounded to voxel centres.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "geosem/core/image.h"
#include "geosem/map/block_hash.h"

namespace geosem::maptools {

class Esdf {
 public:
  // `sites` in world metres, `site_labels` their class ids (same length, or empty: class 0);
  // `voxel_size` > 0 and `max_distance` > 0 in metres. Voxels are filled up to max_distance plus
  // 1.8 voxels from a site, so every query point within max_distance has the voxels it reads.
  // `connectivity`: the neighbours a site spreads to, 26 (faces, edges and corners) or 6 (faces
  // only: 1.7x faster on a whole-loop map, voxel-centre distances up to 0.3 voxel long instead of
  // 0.14; docs/maps.md) or 18.
  Esdf(std::vector<Eigen::Vector3f> sites, std::vector<uint8_t> site_labels, double voxel_size, double max_distance,
       int connectivity = 26);

  struct Result {
    float distance = 0;         // metres, unsigned; max_distance when !known
    uint8_t nearest_class = 0;  // class of the nearest site (0 when !known)
    bool known = false;         // a site within max_distance
    int32_t site = -1;          // index into sites()
  };
  Result Nearest(const Eigen::Vector3d& p) const;
  // Distance from the centre of voxel `v` (global index, centre v * voxel_size) to its site, or
  // +infinity where no site reaches it.
  float VoxelDistance(const Eigen::Vector3i& v) const;
  int32_t VoxelSite(const Eigen::Vector3i& v) const;  // -1 where none

  double voxel_size() const { return voxel_size_; }
  double max_distance() const { return max_distance_; }
  const std::vector<Eigen::Vector3f>& sites() const { return sites_; }
  size_t num_blocks() const { return site_of_.size(); }
  size_t num_voxels() const { return num_voxels_; }  // voxels with a site
  size_t memory_bytes() const;                       // what the field keeps after the build
  double build_ms() const { return build_ms_; }
  size_t relaxations() const { return relaxations_; }  // neighbour updates made by the build
  // Global voxel indices of the allocated blocks' voxels span [min_voxel, max_voxel].
  Eigen::Vector3i min_voxel() const { return min_voxel_; }
  Eigen::Vector3i max_voxel() const { return max_voxel_; }
  // Calls f(global voxel index, site index) for every voxel with a site.
  template <typename F>
  void ForEachVoxel(F&& f) const {
    table_.ForEach([&](uint64_t key, int32_t slot) {
      const Eigen::Vector3i b0 = UnpackBlockKey(key) * kSide;
      for (int i = 0; i < kVoxels; ++i)
        if (site_of_[slot][i] >= 0)
          f(Eigen::Vector3i(b0.x() + i % kSide, b0.y() + (i / kSide) % kSide, b0.z() + i / (kSide * kSide)),
            site_of_[slot][i]);
    });
  }

 private:
  static constexpr int kSide = 8, kVoxels = 512;
  void Build();

  double voxel_size_, max_distance_;
  int connectivity_;
  std::vector<Eigen::Vector3f> sites_;
  std::vector<uint8_t> labels_;
  BlockHashTable table_;
  std::vector<std::array<int32_t, kVoxels>> site_of_;
  size_t num_voxels_ = 0, relaxations_ = 0;
  double build_ms_ = 0;
  Eigen::Vector3i min_voxel_ = Eigen::Vector3i::Zero(), max_voxel_ = Eigen::Vector3i::Zero();
};

// A horizontal slice of the field through height z (metres): one pixel per voxel column of the
// field's extent, row 0 = the largest y (north up); the class colour of the nearest site, darker
// with distance (full colour at the surface, black at max_distance and where unknown).
// *origin_x, *origin_y: world x, y of the centre of the lower-left pixel (col 0, last row).
ImageRgb EsdfSliceImage(const Esdf& field, double z, double* origin_x, double* origin_y);

// The occupancy grid the field starts from, dense over its extent: 1 for a voxel whose centre is
// the nearest to a site (round(site / voxel)), else 0. C order (z slowest, x fastest); *lo: the
// global index of element 0, *dims: (nx, ny, nz). For comparing with a dense Euclidean distance
// transform on the same grid (scripts/bench_esdf.sh, SciPy's distance_transform_edt).
std::vector<uint8_t> SiteOccupancy(const Esdf& field, Eigen::Vector3i* lo, Eigen::Vector3i* dims);

// The field against the exact reference: a k-d tree over the same sites, queried at (up to
// `max_voxels`, a random sample of) the field's voxel centres within its maximum distance.
struct EsdfComparison {
  double kd_build_ms = 0, kd_query_us = 0;
  double kd_all_voxels_ms = 0;  // build + queries at all of the field's voxels (extrapolated)
  size_t voxels_compared = 0;
  double fraction_equal = 0, fraction_within_tenth_voxel = 0, fraction_within_voxel = 0;
  double worst_voxels = 0;  // the largest ESDF - exact, in voxels
};
EsdfComparison CompareWithExact(const Esdf& field, const std::vector<Eigen::Vector3f>& sites,
                                size_t max_voxels = 2000000);

}  // namespace geosem::maptools
