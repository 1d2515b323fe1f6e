// Helpers shared by the eval tests (not part of the library): independent slow references and
// small random scenes.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/Dense>
#include <algorithm>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "geosem/core/geometry.h"
#include "geosem/core/testing.h"

namespace geosem::eval::testing {

// Reference closest point on a triangle, written differently from the library's region analysis:
// project onto the plane, solve the 2x2 normal equations for barycentric coordinates, accept the
// projection if inside, otherwise clamp onto each of the three edges and keep the nearest.
inline Eigen::Vector3d RefClosestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                            const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d e0 = b - a, e1 = c - a;
  Eigen::Matrix2d G;
  G << e0.dot(e0), e0.dot(e1), e0.dot(e1), e1.dot(e1);
  const Eigen::Vector2d rhs(e0.dot(p - a), e1.dot(p - a));
  if (std::abs(G.determinant()) > 1e-18 * G(0, 0) * G(1, 1)) {
    const Eigen::Vector2d st = G.ldlt().solve(rhs);
    if (st[0] >= 0 && st[1] >= 0 && st[0] + st[1] <= 1) return a + st[0] * e0 + st[1] * e1;
  }
  auto seg = [&](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
    const Eigen::Vector3d d = v - u;
    const double l2 = d.squaredNorm();
    const double t = l2 > 0 ? std::min(1.0, std::max(0.0, (p - u).dot(d) / l2)) : 0.0;
    return Eigen::Vector3d(u + t * d);
  };
  Eigen::Vector3d best = seg(a, b);
  for (const Eigen::Vector3d& q : {seg(b, c), seg(c, a)})
    if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
  return best;
}

// Brute-force distance of p to a triangle set.
inline double BruteDistanceToMesh(const Eigen::Vector3f& p, const TriangleMesh& m) {
  double best = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d pd = p.cast<double>();
  for (const auto& f : m.faces) {
    const Eigen::Vector3d q =
        RefClosestOnTriangle(pd, m.vertices[f[0]].cast<double>(), m.vertices[f[1]].cast<double>(),
                             m.vertices[f[2]].cast<double>());
    best = std::min(best, (q - pd).norm());
  }
  return best;
}

// Brute-force nearest neighbour: (index, distance).
inline std::pair<size_t, double> BruteNearest(const Eigen::Vector3f& p,
                                              const std::vector<Eigen::Vector3f>& pts) {
  size_t bi = 0;
  double bd = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < pts.size(); ++i) {
    const double d = (pts[i].cast<double>() - p.cast<double>()).norm();
    if (d < bd) bd = d, bi = i;
  }
  return {bi, bd};
}

// A "soup" of random small triangles in [lo, hi]^3.
inline TriangleMesh RandomTriangleSoup(size_t n, std::mt19937& rng, float lo = 0.f, float hi = 2.f,
                                       float size = 0.3f) {
  std::uniform_real_distribution<float> U(lo, hi), S(-size, size);
  TriangleMesh m;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f c(U(rng), U(rng), U(rng));
    for (int k = 0; k < 3; ++k) m.vertices.push_back(c + Eigen::Vector3f(S(rng), S(rng), S(rng)));
    m.faces.emplace_back(3 * i, 3 * i + 1, 3 * i + 2);
  }
  return m;
}

inline std::vector<Eigen::Vector3f> RandomPoints(size_t n, std::mt19937& rng, float lo = -0.5f,
                                                 float hi = 2.5f) {
  std::uniform_real_distribution<float> U(lo, hi);
  std::vector<Eigen::Vector3f> v(n);
  for (auto& p : v) p = Eigen::Vector3f(U(rng), U(rng), U(rng));
  return v;
}

// A regular grid mesh of the rectangle [x0,x1]x[y0,y1] at height z, n x n quads, two triangles each.
inline TriangleMesh GridPlane(float x0, float x1, float y0, float y1, float z, int n) {
  TriangleMesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) m.vertices.emplace_back(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * j / n, z);
  auto id = [&](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.faces.emplace_back(id(i, j), id(i + 1, j), id(i + 1, j + 1));
      m.faces.emplace_back(id(i, j), id(i + 1, j + 1), id(i, j + 1));
    }
  return m;
}

// Temporary folders: core/testing.h.
using ::geosem::testing::TempDir;

}  // namespace geosem::eval::testing
