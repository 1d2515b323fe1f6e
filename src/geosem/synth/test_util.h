// Helpers shared by the synth tests (not part of the library): a temporary folder and a
// nanoflann KD-tree over a point cloud.
#pragma once

#include <unistd.h>

#include <Eigen/Core>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nanoflann.hpp>
#include <string>
#include <vector>

#include "geosem/core/testing.h"

namespace geosem::synth::testing {

// Temporary folders: core/testing.h.
using ::geosem::testing::TempDir;

// Nearest-neighbour queries on a fixed set of points (nanoflann).
class PointIndex {
 public:
  explicit PointIndex(std::vector<Eigen::Vector3f> points) : adaptor_{std::move(points)} {
    tree_ = std::make_unique<Tree>(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  }
  // Index of and distance to the nearest point.
  size_t Nearest(const Eigen::Vector3f& q, float* distance) const {
    uint32_t idx = 0;
    float d2 = 0;
    tree_->knnSearch(q.data(), 1, &idx, &d2);
    *distance = std::sqrt(d2);
    return idx;
  }
  size_t size() const { return adaptor_.pts.size(); }

 private:
  struct Adaptor {
    std::vector<Eigen::Vector3f> pts;
    size_t kdtree_get_point_count() const { return pts.size(); }
    float kdtree_get_pt(size_t i, size_t d) const { return pts[i][d]; }
    template <class B>
    bool kdtree_get_bbox(B&) const {
      return false;
    }
  };
  using Tree =
      nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, uint32_t>;
  Adaptor adaptor_;
  std::unique_ptr<Tree> tree_;
};

inline std::vector<uint8_t> ReadBytes(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  std::vector<uint8_t> out;
  if (!f) return out;
  uint8_t buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) out.insert(out.end(), buf, buf + n);
  std::fclose(f);
  return out;
}

}  // namespace geosem::synth::testing
