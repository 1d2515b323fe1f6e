#include "geosem/integrate/reference_integrator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "geosem/core/error.h"

namespace geosem {
namespace {

// Fractional distance of x to the nearest rounding boundary (k + 0.5).
double BoundaryGap(double x) {
  const double f = x + 0.5 - std::floor(x + 0.5);
  return std::min(f, 1.0 - f);
}

// Does the segment p0-p1 intersect the closed box [lo, hi]? (slab test)
bool SegmentHitsBox(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& lo,
                    const Eigen::Vector3d& hi) {
  double t0 = 0, t1 = 1;
  for (int a = 0; a < 3; ++a) {
    const double d = p1[a] - p0[a];
    if (std::abs(d) < 1e-15) {
      if (p0[a] < lo[a] || p0[a] > hi[a]) return false;
      continue;
    }
    double ta = (lo[a] - p0[a]) / d, tb = (hi[a] - p0[a]) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

}  // namespace

IntegrateStats ReferenceIntegrate(TsdfMap* map, const IntegratorOptions& o, const DepthImage& depth,
                                  const PinholeCamera& camera, const Rigid3d& cam_from_world, const SemanticFrame& sem,
                                  std::unordered_set<uint64_t>* ambiguous) {
  GEOSEM_CHECK(map != nullptr, "integrate: map is null");
  const double vs = map->voxel_size();
  o.Check(vs);
  CheckIntegrationInput(*map, depth, camera, cam_from_world, sem);
  const Rigid3d pose(cam_from_world.rotation.normalized(), cam_from_world.translation);
  const Rigid3d world_from_cam = pose.Inverse();
  const int W = depth.width(), H = depth.height(), C = map->num_classes();
  const double trunc = o.TruncationFor(vs);
  const double bs = vs * TsdfMap::kBlockSide;
  const bool bayes = map->semantic_fusion() == SemanticFusion::kBayesian;
  const double eps_px = 1e-3, eps_m = 1e-5 * vs;
  IntegrateStats stats;
  stats.pixels = static_cast<size_t>(W) * H;
  auto used = [&](double d) { return d >= o.min_range && d <= o.max_range; };

  // Class probabilities: validate and normalise.
  if (sem.scores) {
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        if (!used(depth(x, y))) continue;
        const float* s = sem.scores->pixel(x, y);
        double sum = 0;
        bool ok = true;
        for (int c = 0; c < C; ++c) {
          ok = ok && std::isfinite(s[c]) && s[c] >= 0;
          sum += s[c];
        }
        GEOSEM_CHECK(ok && std::abs(sum - 1.0) <= o.probability_tolerance, "integrate: class probabilities at pixel (",
                     x, ", ", y, ") sum to ", sum, "; expected non-negative values summing to 1");
      }
  }

  // Blocks touched: every block whose box meets a pixel's band segment.
  std::set<uint64_t> touched_keys;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double d = depth(x, y);
      if (!used(d)) {
        if (!std::isfinite(d)) ++stats.pixels_nonfinite;
        else ++stats.pixels_out_of_range;
        continue;
      }
      ++stats.pixels_used;
      if (x % o.alloc_stride != 0 || y % o.alloc_stride != 0) continue;
      const Eigen::Vector3d p0 = world_from_cam * camera.Unproject(x, y, std::max(d - trunc, 1e-3));
      const Eigen::Vector3d p1 = world_from_cam * camera.Unproject(x, y, d + trunc);
      // Block b spans [(8b - 0.5) vs, (8b + 7.5) vs) on each axis.
      Eigen::Vector3i lo, hi;
      for (int a = 0; a < 3; ++a) {
        const double qa = (p0[a] / vs + 0.5) / 8, qb = (p1[a] / vs + 0.5) / 8;
        lo[a] = static_cast<int>(std::floor(std::min(qa, qb)));
        hi[a] = static_cast<int>(std::floor(std::max(qa, qb)));
      }
      for (int bz = lo.z(); bz <= hi.z(); ++bz)
        for (int by = lo.y(); by <= hi.y(); ++by)
          for (int bx = lo.x(); bx <= hi.x(); ++bx) {
            const Eigen::Vector3d blo = (Eigen::Vector3d(bx, by, bz) * 8.0 - Eigen::Vector3d::Constant(0.5)) * vs;
            if (SegmentHitsBox(p0, p1, blo, blo + Eigen::Vector3d::Constant(bs))) touched_keys.insert(PackBlockKey(bx, by, bz));
          }
    }
  std::vector<int32_t> touched;
  for (uint64_t key : touched_keys) {
    const int32_t before = map->num_blocks();
    const int32_t s = map->AllocateBlock(key);
    if (s == before) ++stats.blocks_allocated;
    touched.push_back(s);
  }
  stats.blocks_touched = touched.size();

  const double maxw = std::floor(o.max_weight * TsdfMap::kWeightUnits + 0.5);
  for (int32_t slot : touched) {
    const Eigen::Vector3i b = map->block_index(slot);
    bool any = false;
    for (int vi = 0; vi < TsdfMap::kBlockVoxels; ++vi) {
      const Eigen::Vector3i g = b * 8 + Eigen::Vector3i(vi & 7, (vi >> 3) & 7, vi >> 6);
      const Eigen::Vector3d pc = pose * (g.cast<double>() * vs);
      if (!(pc.z() > 1e-4)) continue;
      const double uf = camera.fx * pc.x() / pc.z() + camera.cx, vf = camera.fy * pc.y() / pc.z() + camera.cy;
      const int u = static_cast<int>(std::floor(uf + 0.5)), v = static_cast<int>(std::floor(vf + 0.5));
      bool amb = BoundaryGap(uf) < eps_px || BoundaryGap(vf) < eps_px;
      if (u < 0 || u >= W || v < 0 || v >= H) {
        if (amb && ambiguous) ambiguous->insert(PackVoxelKey(g));
        continue;
      }
      const double d = depth(u, v);
      if (!used(d)) {
        if (amb && ambiguous) ambiguous->insert(PackVoxelKey(g));
        continue;
      }
      const double sdf = d - pc.z();
      amb = amb || std::abs(sdf + trunc) < eps_m || std::abs(sdf - trunc) < eps_m;
      if (sdf < -trunc) {
        if (amb && ambiguous) ambiguous->insert(PackVoxelKey(g));
        continue;
      }
      const double tsdf = std::min(sdf, trunc);
      uint16_t wt, wcls;
      PixelWeightUnits(o, d, sem.depth_weight ? (*sem.depth_weight)(u, v) : 1.0,
                       sem.class_weight ? (*sem.class_weight)(u, v) : 1.0, &wt, &wcls);
      const double w = wt;
      const double ws = sem.class_weight ? wcls : wt;  // the class evidence's weight
      const double W0 = map->weight(slot)[vi];
      const double T = tsdf * TsdfMap::kDistanceUnitsPerVoxel / vs;
      const double D = W0 == 0 ? T : (W0 * map->distance(slot)[vi] + w * T) / (W0 + w);
      map->distance(slot)[vi] = static_cast<int16_t>(std::floor(D + 0.5));
      map->weight(slot)[vi] = static_cast<uint16_t>(std::min(W0 + w, maxw));
      if (map->views(slot)[vi] < 255) ++map->views(slot)[vi];
      ++stats.voxels_updated;
      any = true;
      if (sdf < trunc && C > 0 && (sem.scores || sem.labels)) {
        std::vector<double> q(C, 0.0);
        bool have = true;
        if (sem.labels) {
          int ch = -1;
          for (int c = 0; c < C; ++c)
            if (map->class_ids()[c] == sem.labels->operator()(u, v)) ch = c;
          if (ch < 0) {
            have = false;
          } else if (bayes) {
            for (int c = 0; c < C; ++c) q[c] = c == ch ? o.label_confidence : (1 - o.label_confidence) / (C - 1);
          } else {
            q[ch] = 1.0;
          }
        } else {
          const float* s = sem.scores->pixel(u, v);
          double sum = 0;
          for (int c = 0; c < C; ++c) sum += s[c];
          for (int c = 0; c < C; ++c) q[c] = s[c] / sum;
        }
        if (have) {
          uint16_t* s = map->scores(slot) + static_cast<size_t>(vi) * C;
          const double Ws = map->sem_weight(slot)[vi];
          std::vector<double> nv(C);
          if (!bayes) {
            for (int c = 0; c < C; ++c) nv[c] = Ws == 0 ? q[c] * 65535.0 : (Ws * s[c] + ws * 65535.0 * q[c]) / (Ws + ws);
          } else {
            double m = -std::numeric_limits<double>::infinity();
            for (int c = 0; c < C; ++c) {
              const double prior = Ws == 0 ? 0.0 : (s[c] - 65535.0) / TsdfMap::kLogScoreUnits;
              const double obs = q[c] > o.min_probability ? std::log(q[c]) : std::log(o.min_probability);
              nv[c] = prior + ws / TsdfMap::kWeightUnits * obs;
              m = std::max(m, nv[c]);
            }
            for (int c = 0; c < C; ++c) nv[c] = std::max(0.0, 65535.0 + TsdfMap::kLogScoreUnits * (nv[c] - m));
          }
          // Rounding of stored values may differ from the float path by one unit (the tests
          // compare with a tolerance); it is not a decision boundary.
          for (int c = 0; c < C; ++c) s[c] = static_cast<uint16_t>(std::min(65535.0, std::floor(nv[c] + 0.5)));
          map->sem_weight(slot)[vi] = static_cast<uint16_t>(std::min(Ws + ws, maxw));
        }
      }
      if (amb && ambiguous) ambiguous->insert(PackVoxelKey(g));
    }
    if (any) map->SetDirty(slot);
  }
  return stats;
}

}  // namespace geosem
