#include "geosem/testing/analytic_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "geosem/core/class_table.h"

namespace geosem {

void AnalyticScene::AddPlane(const Eigen::Vector3d& n, double offset, uint8_t label) {
  const double len = n.norm();
  prims_.push_back({0, n / len, Eigen::Vector3d::Zero(), offset / len, label});
}
void AnalyticScene::AddSphere(const Eigen::Vector3d& c, double r, uint8_t label) {
  prims_.push_back({1, c, Eigen::Vector3d::Zero(), r, label});
}
void AnalyticScene::AddBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, uint8_t label) {
  prims_.push_back({2, lo, hi, 0, label});
}

namespace {
// Ray o + t d (|d| arbitrary), first hit t > 0 or +inf.
double Hit(int type, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, const Eigen::Vector3d& o,
           const Eigen::Vector3d& d) {
  const double inf = std::numeric_limits<double>::infinity();
  if (type == 0) {
    const double den = a.dot(d);
    if (std::abs(den) < 1e-12) return inf;
    const double t = (r - a.dot(o)) / den;
    return t > 0 ? t : inf;
  }
  if (type == 1) {
    const Eigen::Vector3d oc = o - a;
    const double A = d.squaredNorm(), B = oc.dot(d), Cc = oc.squaredNorm() - r * r;
    const double disc = B * B - A * Cc;
    if (disc < 0) return inf;
    const double s = std::sqrt(disc);
    const double t0 = (-B - s) / A, t1 = (-B + s) / A;
    if (t0 > 0) return t0;
    return t1 > 0 ? t1 : inf;
  }
  double t0 = -inf, t1 = inf;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (o[k] < a[k] || o[k] > b[k]) return inf;
      continue;
    }
    double ta = (a[k] - o[k]) / d[k], tb = (b[k] - o[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) return inf;
  if (t0 > 0) return t0;
  return t1 > 0 ? t1 : inf;
}
}  // namespace

void AnalyticScene::Render(const PinholeCamera& camera, const Rigid3d& cam_from_world, double max_depth,
                           DepthImage* depth, LabelImage* labels) const {
  *depth = DepthImage(camera.width, camera.height, 0.0f);
  if (labels) *labels = LabelImage(camera.width, camera.height, 0);
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Matrix3d R = world_from_cam.R();
  const Eigen::Vector3d o = world_from_cam.translation;
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d dir_c = camera.Unproject(x, y, 1.0);  // z = 1: t is the z-depth
      const Eigen::Vector3d d = R * dir_c;
      double best = std::numeric_limits<double>::infinity();
      uint8_t lab = 0;
      for (const Prim& p : prims_) {
        const double t = Hit(p.type, p.a, p.b, p.r, o, d);
        if (t < best) {
          best = t;
          lab = p.label;
        }
      }
      if (best <= max_depth) {
        (*depth)(x, y) = static_cast<float>(best);
        if (labels) (*labels)(x, y) = lab;
      }
    }
}

double AnalyticScene::SignedDistance(const Eigen::Vector3d& p, uint8_t* label) const {
  double best = std::numeric_limits<double>::infinity();
  uint8_t lab = 0;
  for (const Prim& q : prims_) {
    double d;
    if (q.type == 0) {
      d = q.a.dot(p) - q.r;
    } else if (q.type == 1) {
      d = (p - q.a).norm() - q.r;
    } else {
      const Eigen::Vector3d c = (q.a + q.b) / 2, h = (q.b - q.a) / 2;
      const Eigen::Vector3d e = (p - c).cwiseAbs() - h;
      d = e.cwiseMax(0.0).norm() + std::min(e.maxCoeff(), 0.0);
    }
    if (d < best) {
      best = d;
      lab = q.label;
    }
  }
  if (label) *label = lab;
  return best;
}

AnalyticScene AnalyticScene::Garden(unsigned seed) {
  AnalyticScene s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  s.AddPlane(Eigen::Vector3d::UnitZ(), 0.0, ClassTable::kGrass);
  // Pavement strip slightly raised so it wins the ray cast over the grass plane.
  s.AddBox(Eigen::Vector3d(-8, -0.6, -0.5), Eigen::Vector3d(8, 0.6, 0.01), ClassTable::kPavement);
  for (int i = 0; i < 6; ++i) {  // hedges
    const double x = -7 + 14 * U(rng), y = (i % 2 ? 1 : -1) * (2 + 5 * U(rng));
    const double len = 1 + 3 * U(rng);
    s.AddBox(Eigen::Vector3d(x, y, 0), Eigen::Vector3d(x + len, y + 0.6, 0.5 + 0.6 * U(rng)), ClassTable::kHedge);
  }
  for (int i = 0; i < 8; ++i) {  // topiary and roses
    const double x = -7 + 14 * U(rng), y = (i % 2 ? 1 : -1) * (1.2 + 6 * U(rng));
    const double r = 0.2 + 0.4 * U(rng);
    s.AddSphere(Eigen::Vector3d(x, y, r * 0.8), r, i % 3 == 0 ? ClassTable::kRose : ClassTable::kTopiary);
  }
  for (int i = 0; i < 3; ++i) {  // obstacles
    const double x = -6 + 12 * U(rng), y = (i % 2 ? 1 : -1) * (1.5 + 4 * U(rng));
    s.AddBox(Eigen::Vector3d(x, y, 0), Eigen::Vector3d(x + 0.5, y + 0.5, 0.8), ClassTable::kObstacle);
  }
  for (int i = 0; i < 4; ++i) {  // tree crowns on trunks
    const double x = -7 + 14 * U(rng), y = (i % 2 ? 1 : -1) * (3 + 4 * U(rng));
    s.AddBox(Eigen::Vector3d(x - 0.1, y - 0.1, 0), Eigen::Vector3d(x + 0.1, y + 0.1, 2.0), ClassTable::kTree);
    s.AddSphere(Eigen::Vector3d(x, y, 2.6), 1.0, ClassTable::kTree);
  }
  return s;
}

ClassScores SoftScoresFromLabels(const LabelImage& labels, const std::vector<uint8_t>& class_ids, float confidence) {
  const int C = static_cast<int>(class_ids.size());
  ClassScores out(labels.width(), labels.height(), C);
  int lut[256];
  std::fill(lut, lut + 256, -1);
  for (int c = 0; c < C; ++c) lut[class_ids[c]] = c;
  const float rest = C > 1 ? (1.0f - confidence) / (C - 1) : 0.0f;
  for (int y = 0; y < labels.height(); ++y)
    for (int x = 0; x < labels.width(); ++x) {
      float* p = out.pixel(x, y);
      const int c0 = lut[labels(x, y)];
      for (int c = 0; c < C; ++c) p[c] = c0 < 0 ? 1.0f / C : (c == c0 ? confidence : rest);
    }
  return out;
}

}  // namespace geosem
