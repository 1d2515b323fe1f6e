#include "geosem/eval/point_index.h"

#include <cmath>
#include <nanoflann.hpp>

#include "geosem/core/parallel.h"

namespace geosem::eval {

namespace {
struct CloudAdaptor {
  const std::vector<Eigen::Vector3f>* pts;
  size_t kdtree_get_point_count() const { return pts->size(); }
  float kdtree_get_pt(size_t i, size_t dim) const { return (*pts)[i][static_cast<int>(dim)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor, float, uint32_t>,
                                                 CloudAdaptor, 3, uint32_t>;
}  // namespace

struct PointIndex::Impl {
  CloudAdaptor adaptor;
  Tree tree;
  explicit Impl(const std::vector<Eigen::Vector3f>* pts)
      : adaptor{pts}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}  // builds the tree
};

PointIndex::PointIndex(const std::vector<Eigen::Vector3f>& points) : points_(points) {
  if (!points_.empty()) impl_ = std::make_unique<Impl>(&points_);
}

PointIndex::~PointIndex() = default;

Neighbor PointIndex::Nearest(const Eigen::Vector3f& p) const {
  Neighbor n;
  if (!impl_) return n;
  uint32_t idx = 0;
  float d2 = 0;
  nanoflann::KNNResultSet<float, uint32_t> rs(1);
  rs.init(&idx, &d2);
  impl_->tree.findNeighbors(rs, p.data(), nanoflann::SearchParams());
  n.index = idx;
  // Recompute the distance in double from the stored point: exact for the returned neighbour.
  n.distance = static_cast<float>((points_[idx].cast<double>() - p.cast<double>()).norm());
  return n;
}

std::vector<float> PointIndex::Distances(const std::vector<Eigen::Vector3f>& queries, int threads) const {
  std::vector<float> out(queries.size(), std::numeric_limits<float>::infinity());
  if (!impl_) return out;
  ParallelFor(queries.size(), threads, 2048, [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) out[i] = Nearest(queries[i]).distance;
  });
  return out;
}

std::vector<int64_t> PointIndex::NearestIndices(const std::vector<Eigen::Vector3f>& queries, int threads) const {
  std::vector<int64_t> out(queries.size(), -1);
  if (!impl_) return out;
  ParallelFor(queries.size(), threads, 2048, [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) out[i] = Nearest(queries[i]).index;
  });
  return out;
}

}  // namespace geosem::eval
