#include "geosem/synth/garden.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/synth/noise.h"
#include "geosem/synth/garden_generator.h"

namespace geosem::synth {
using namespace garden_detail;

double Footprint::Distance(const Eigen::Vector2d& p) const { return SegmentDistance(p, a, b) - radius; }

double Garden::GroundHeight(double x, double y) const {
  if (ground_n <= 0 || x < 0 || y < 0 || x > size_m || y > size_m) return 0.0;
  const double gx = x / ground_cell_m, gy = y / ground_cell_m;
  const int i = std::min(ground_n - 1, static_cast<int>(gx)), j = std::min(ground_n - 1, static_cast<int>(gy));
  const double fx = gx - i, fy = gy - j;
  const int n1 = ground_n + 1;
  const double h00 = ground_heights[j * n1 + i], h10 = ground_heights[j * n1 + i + 1];
  const double h01 = ground_heights[(j + 1) * n1 + i], h11 = ground_heights[(j + 1) * n1 + i + 1];
  // Same split as the mesh: triangles (00, 10, 11) and (00, 11, 01).
  if (fx >= fy) return h00 + fx * (h10 - h00) + fy * (h11 - h10);
  return h00 + fy * (h01 - h00) + fx * (h11 - h01);
}

double Garden::ClearanceAt(const Eigen::Vector2d& xy) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& f : footprints) best = std::min(best, f.Distance(xy));
  return best;
}

double Garden::RouteLength() const {
  double len = 0;
  for (size_t i = 0; i < route.size(); ++i) len += (route[(i + 1) % route.size()] - route[i]).norm();
  return len;
}

void Garden::RouteAt(double s, Eigen::Vector2d* point, Eigen::Vector2d* tangent) const {
  GEOSEM_CHECK(route.size() >= 3, "garden: route is empty");
  const double len = RouteLength();
  const double step = len / route.size();
  s = std::fmod(s, len);
  if (s < 0) s += len;
  const double fi = s / step;
  const size_t i = static_cast<size_t>(fi) % route.size();
  const double t = fi - std::floor(fi);
  const size_t n = route.size();
  const V2& a = route[i];
  const V2& b = route[(i + 1) % n];
  *point = a + t * (b - a);
  // Tangent from a wide central difference (smooth along the curve).
  const int w = 5;
  const V2 ta = route[(i + 1 + w) % n] - route[(i + n - w) % n];
  const V2 tb = route[(i + 2 + w) % n] - route[(i + 1 + n - w) % n];
  *tangent = ((1 - t) * ta + t * tb).normalized();
}

Garden BuildGarden(int scene) {
  GEOSEM_CHECK(scene >= 0 && scene <= 9999, "synth: scene must be in 0..9999, got ", scene);
  return GardenGenerator(scene).Build();
}

PointCloud SampleGardenCloud(const Garden& garden, double spacing_m) {
  GEOSEM_CHECK(spacing_m > 0 && std::isfinite(spacing_m), "synth: GT cloud spacing must be positive, got ", spacing_m);
  const GardenMesh& m = garden.mesh;
  PointCloud cloud;
  const double density = 1.0 / (spacing_m * spacing_m);
  // Count first so the vectors are allocated once.
  std::vector<uint32_t> counts(m.num_faces(), 0);
  size_t total = 0;
  for (size_t f = 0; f < m.num_faces(); ++f) {
    if (m.face_class[f] == ClassTable::kBackground || m.face_class[f] == ClassTable::kUnknown) continue;
    const auto& t = m.faces[f];
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>(), b = m.vertices[t[1]].cast<double>(),
                          c = m.vertices[t[2]].cast<double>();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const double expected = area * density;
    // Integer part plus a deterministic Bernoulli draw for the fraction: unbiased on average.
    uint32_t n = static_cast<uint32_t>(expected);
    if (HashToUnit(Hash(0x5A11ull, garden.scene, f)) < expected - n) ++n;
    counts[f] = n;
    total += n;
  }
  cloud.points.reserve(total);
  cloud.labels.reserve(total);
  for (size_t f = 0; f < m.num_faces(); ++f) {
    const uint32_t n = counts[f];
    if (n == 0) continue;
    const auto& t = m.faces[f];
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>(), b = m.vertices[t[1]].cast<double>(),
                          c = m.vertices[t[2]].cast<double>();
    // A rank-1 lattice (R2 sequence) with a per-face offset, folded into the triangle: well
    // spread (stratified) samples, uniform over the area.
    const double g = 1.32471795724474602596;
    const double a1 = 1.0 / g, a2 = 1.0 / (g * g);
    const double o1 = HashToUnit(Hash(0x5A12ull, garden.scene, f)), o2 = HashToUnit(Hash(0x5A13ull, garden.scene, f));
    for (uint32_t k = 0; k < n; ++k) {
      double u = std::fmod(o1 + a1 * (k + 0.5), 1.0), v = std::fmod(o2 + a2 * (k + 0.5), 1.0);
      if (u + v > 1) {
        u = 1 - u;
        v = 1 - v;
      }
      const Eigen::Vector3d p = a + u * (b - a) + v * (c - a);
      cloud.points.push_back(p.cast<float>());
      cloud.labels.push_back(m.face_class[f]);
    }
  }
  return cloud;
}

}  // namespace geosem::synth
