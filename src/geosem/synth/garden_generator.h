// Internal to synth/: the garden generator, split by garden part (garden_layout.cc,
// garden_borders.cc, garden_features.cc, garden_surroundings.cc; garden.cc builds and exposes
// it). One GardenGenerator draws every random number of a scene from one stream, in the order
// Build() calls the parts, so a garden is the same whichever file a part lives in.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/synth/garden.h"
#include "geosem/synth/noise.h"

namespace geosem::synth::garden_detail {
using V2 = Eigen::Vector2d;
using V3 = Eigen::Vector3f;
constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// Mesh building helpers.

struct Displace {
  float amplitude = 0;  // metres, along the normal
  float frequency = 1;  // 1/m
  int octaves = 3;
  uint32_t seed = 0;
  float fine_amplitude = 0;  // a second, high-frequency layer (leafy bumps)
  float fine_frequency = 20;
  float Eval(const V3& p) const {
    float d = 0;
    if (amplitude != 0) d += amplitude * Fbm(p, frequency, octaves, seed);
    if (fine_amplitude != 0) d += fine_amplitude * Fbm(p, fine_frequency, 2, seed + 77u);
    return d;
  }
  bool active() const { return amplitude != 0 || fine_amplitude != 0; }
};

class MeshBuilder {
 public:
  explicit MeshBuilder(GardenMesh* mesh) : m_(mesh) {}
  int NewObject() {
    GEOSEM_CHECK(next_object_ < 65535, "garden: too many objects");
    return next_object_++;
  }
  int num_objects() const { return next_object_; }

  // A grid of (nu+1) x (nv+1) vertices; f(u, v, &p, &n) gives position and normal for u, v in
  // [0, 1]. If `disp` is active, vertices move along their normal and normals are recomputed.
  template <typename F>
  void Grid(int nu, int nv, uint8_t cls, Material mat, int obj, const Displace& disp, F f) {
    nu = std::max(1, nu);
    nv = std::max(1, nv);
    const int base = static_cast<int>(m_->vertices.size());
    for (int j = 0; j <= nv; ++j)
      for (int i = 0; i <= nu; ++i) {
        V3 p, n;
        f(static_cast<float>(i) / nu, static_cast<float>(j) / nv, &p, &n);
        if (disp.active()) p += n * disp.Eval(p);
        m_->vertices.push_back(p);
        m_->normals.push_back(n);
      }
    const size_t first_face = m_->faces.size();
    for (int j = 0; j < nv; ++j)
      for (int i = 0; i < nu; ++i) {
        const int a = base + j * (nu + 1) + i, b = a + 1, c = a + nu + 2, d = a + nu + 1;
        AddFace(a, b, c, cls, mat, obj);
        AddFace(a, c, d, cls, mat, obj);
      }
    if (disp.active()) RecomputeNormals(base, first_face);
  }

  int Vertex(const V3& p, const V3& n) {
    m_->vertices.push_back(p);
    m_->normals.push_back(n.normalized());
    return static_cast<int>(m_->vertices.size()) - 1;
  }
  void AddFace(int a, int b, int c, uint8_t cls, Material mat, int obj) {
    m_->faces.emplace_back(a, b, c);
    m_->face_class.push_back(cls);
    m_->face_material.push_back(static_cast<uint8_t>(mat));
    m_->face_object.push_back(static_cast<uint16_t>(obj));
  }
  // A flat triangle (normal from the winding).
  void FlatTri(const V3& a, const V3& b, const V3& c, uint8_t cls, Material mat, int obj) {
    V3 n = (b - a).cross(c - a);
    if (n.norm() < 1e-12f) return;
    n.normalize();
    const int ia = Vertex(a, n), ib = Vertex(b, n), ic = Vertex(c, n);
    AddFace(ia, ib, ic, cls, mat, obj);
  }
  void FlatQuad(const V3& a, const V3& b, const V3& c, const V3& d, uint8_t cls, Material mat, int obj) {
    FlatTri(a, b, c, cls, mat, obj);
    FlatTri(a, c, d, cls, mat, obj);
  }

  // Area-weighted vertex normals for the vertices from `first_vertex` on, using the faces from
  // `first_face` on.
  void RecomputeNormals(int first_vertex, size_t first_face) {
    const int nv = static_cast<int>(m_->vertices.size()) - first_vertex;
    std::vector<V3> acc(nv, V3::Zero());
    for (size_t f = first_face; f < m_->faces.size(); ++f) {
      const auto& t = m_->faces[f];
      const V3 n = (m_->vertices[t[1]] - m_->vertices[t[0]]).cross(m_->vertices[t[2]] - m_->vertices[t[0]]);
      for (int k = 0; k < 3; ++k)
        if (t[k] >= first_vertex) acc[t[k] - first_vertex] += n;
    }
    for (int i = 0; i < nv; ++i) {
      V3& out = m_->normals[first_vertex + i];
      const float len = acc[i].norm();
      if (len > 1e-12f) {
        V3 n = acc[i] / len;
        if (n.dot(out) < 0) n = -n;  // keep the outward side of the analytic normal
        out = n;
      }
    }
  }

 private:
  GardenMesh* m_;
  int next_object_ = 0;
};

// Rotation about z.
inline V3 RotZ(const V3& p, float yaw) {
  const float c = std::cos(yaw), s = std::sin(yaw);
  return {c * p.x() - s * p.y(), s * p.x() + c * p.y(), p.z()};
}

// A box with rounded edges (radius r <= min half extent) centred at `center`, rotated by `yaw`,
// tessellated at about `cell` metres, optionally displaced. skip_bottom leaves out the -z face.
inline void RoundedBox(MeshBuilder& mb, const V3& center, const V3& half, float r, float yaw, float cell, uint8_t cls,
                Material mat, int obj, const Displace& disp, bool skip_bottom = true) {
  r = std::min(r, std::min(half.x(), std::min(half.y(), half.z())));
  const V3 inner = half - V3::Constant(r);
  for (int axis = 0; axis < 3; ++axis)
    for (int sg = -1; sg <= 1; sg += 2) {
      if (skip_bottom && axis == 2 && sg < 0) continue;
      const int i = (axis + 1) % 3, j = (axis + 2) % 3;
      const int ni = static_cast<int>(std::ceil(2 * half[i] / cell)), nj = static_cast<int>(std::ceil(2 * half[j] / cell));
      mb.Grid(ni, nj, cls, mat, obj, disp, [&](float u, float v, V3* p, V3* n) {
        V3 s;
        s[axis] = sg * half[axis];
        // Swap the parameter order on negative faces so every face winds outward.
        if (sg > 0) {
          s[i] = (-1 + 2 * u) * half[i];
          s[j] = (-1 + 2 * v) * half[j];
        } else {
          s[i] = (-1 + 2 * v) * half[i];
          s[j] = (-1 + 2 * u) * half[j];
        }
        V3 c0;
        for (int k = 0; k < 3; ++k) c0[k] = std::clamp(s[k], -inner[k], inner[k]);
        V3 d = s - c0;
        V3 dir;
        if (r > 0 && d.norm() > 1e-9f) {
          dir = d.normalized();
        } else {
          dir = V3::Zero();
          dir[axis] = static_cast<float>(sg);
        }
        const V3 local = r > 0 ? V3(c0 + r * dir) : s;
        *p = center + RotZ(local, yaw);
        *n = RotZ(dir, yaw);
      });
    }
}

// A frustum (cylinder or cone) from p0 (radius r0) to p1 (radius r1). Caps optional.
inline void Frustum(MeshBuilder& mb, const V3& p0, const V3& p1, float r0, float r1, int segments, float cell, uint8_t cls,
             Material mat, int obj, const Displace& disp, bool cap0 = false, bool cap1 = true) {
  const V3 axis = p1 - p0;
  const float len = axis.norm();
  if (len < 1e-6f) return;
  const V3 w = axis / len;
  V3 u = std::abs(w.z()) < 0.9f ? w.cross(V3::UnitZ()).normalized() : w.cross(V3::UnitX()).normalized();
  const V3 v = w.cross(u);
  const int rings = std::max(1, static_cast<int>(std::ceil(len / cell)));
  const float slope = (r0 - r1) / len;
  mb.Grid(segments, rings, cls, mat, obj, disp, [&](float a, float t, V3* p, V3* n) {
    const float ang = a * 2 * static_cast<float>(kPi);
    const V3 radial = std::cos(ang) * u + std::sin(ang) * v;
    const float r = r0 + (r1 - r0) * t;
    *p = p0 + axis * t + radial * r;
    *n = (radial + slope * w).normalized();
  });
  auto cap = [&](const V3& c, float r, const V3& nrm) {
    if (r <= 1e-4f) return;
    const int ic = mb.Vertex(c, nrm);
    std::vector<int> ring;
    for (int s = 0; s <= segments; ++s) {
      const float ang = s * 2 * static_cast<float>(kPi) / segments;
      ring.push_back(mb.Vertex(c + (std::cos(ang) * u + std::sin(ang) * v) * r, nrm));
    }
    for (int s = 0; s < segments; ++s) mb.AddFace(ic, ring[s], ring[s + 1], cls, mat, obj);
  };
  if (cap0) cap(p0, r0, -w);
  if (cap1) cap(p1, r1, w);
}

// A tube of radius radius(t) along curve(t), t in [0, 1].
inline void Tube(MeshBuilder& mb, const std::function<V3(float)>& curve, const std::function<float(float)>& radius,
          int samples, int segments, uint8_t cls, Material mat, int obj, const Displace& disp) {
  mb.Grid(segments, samples, cls, mat, obj, disp, [&](float a, float t, V3* p, V3* n) {
    const float dt = 1e-3f;
    const V3 c = curve(t);
    V3 tan = (curve(std::min(1.0f, t + dt)) - curve(std::max(0.0f, t - dt)));
    tan.normalize();
    V3 u = tan.cross(V3::UnitZ());
    if (u.norm() < 1e-4f) u = tan.cross(V3::UnitX());
    u.normalize();
    const V3 v = tan.cross(u);
    const float ang = a * 2 * static_cast<float>(kPi);
    const V3 radial = std::cos(ang) * u + std::sin(ang) * v;
    *p = c + radial * radius(t);
    *n = radial;
  });
}

// ---------------------------------------------------------------------------------------------
// Layout: where paths, beds and objects go.

inline double SegmentDistance(const V2& p, const V2& a, const V2& b) {
  const V2 ab = b - a;
  const double l2 = ab.squaredNorm();
  double t = l2 > 0 ? (p - a).dot(ab) / l2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

struct PathSegment {
  V2 a, b;
  double width;
  Material material;
  int object;
};

struct Bed {
  bool ellipse = false;
  V2 center, half;  // rectangle half extents or ellipse radii (axis-aligned)
  Material material;
  int object;
  bool Contains(const V2& p) const {
    const V2 d = (p - center).cwiseAbs();
    if (!ellipse) return d.x() <= half.x() && d.y() <= half.y();
    return (d.x() / half.x()) * (d.x() / half.x()) + (d.y() / half.y()) * (d.y() / half.y()) <= 1;
  }
};

struct Region {
  uint8_t cls;
  Material material;
  int object;
  float height_offset;
};

class Layout {
 public:
  double size = 12;
  std::vector<V2> route;  // closed loop, uniform steps
  double route_width = 1.2;
  Material route_material = Material::kPavingSlab;
  int route_object = 0;
  int lawn_object = 0;
  std::vector<PathSegment> paths;
  std::vector<Bed> beds;
  std::vector<double> wave_kx, wave_ky, wave_phase, wave_amp;

  double RouteDistance(const V2& p) const {
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < route.size(); ++i) {
      const V2& a = route[i];
      const V2& b = route[(i + 1) % route.size()];
      // Cheap reject: the segments are short (a few cm).
      const double da = (p - a).squaredNorm();
      if (da > (best + 0.1) * (best + 0.1)) continue;
      best = std::min(best, SegmentDistance(p, a, b));
    }
    return best;
  }

  Region At(const V2& p) const {
    if (RouteDistance(p) <= route_width / 2) return {ClassTable::kPavement, route_material, route_object, 0.015f};
    for (const auto& s : paths)
      if (SegmentDistance(p, s.a, s.b) <= s.width / 2) return {ClassTable::kPavement, s.material, s.object, 0.015f};
    for (const auto& b : beds)
      if (b.Contains(p)) return {ClassTable::kGround, b.material, b.object, 0.03f};
    return {ClassTable::kGrass, Material::kGrass, lawn_object, 0.0f};
  }

  // Gentle undulation, tapered to 0 at the garden border so the far ground meets it.
  double BaseHeight(double x, double y) const {
    double h = 0;
    for (size_t i = 0; i < wave_kx.size(); ++i) h += wave_amp[i] * std::sin(wave_kx[i] * x + wave_ky[i] * y + wave_phase[i]);
    auto taper = [&](double t) { return Smoothstep(0.0f, 1.5f, static_cast<float>(t)); };
    return h * taper(x) * taper(size - x) * taper(y) * taper(size - y);
  }
};

// Resamples a closed polyline to `n` points equally spaced by arc length.
inline std::vector<V2> ResampleClosed(const std::vector<V2>& pts, double step) {
  std::vector<double> cum(pts.size() + 1, 0.0);
  for (size_t i = 0; i < pts.size(); ++i) cum[i + 1] = cum[i] + (pts[(i + 1) % pts.size()] - pts[i]).norm();
  const double total = cum.back();
  const int n = std::max(8, static_cast<int>(std::round(total / step)));
  std::vector<V2> out;
  out.reserve(n);
  size_t seg = 0;
  for (int k = 0; k < n; ++k) {
    const double s = total * k / n;
    while (seg + 1 < cum.size() - 1 && cum[seg + 1] < s) ++seg;
    const double t = (s - cum[seg]) / std::max(1e-12, cum[seg + 1] - cum[seg]);
    out.push_back(pts[seg] + t * (pts[(seg + 1) % pts.size()] - pts[seg]));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// The generator.

class GardenGenerator {
 public:
  explicit GardenGenerator(int scene) : rng_(Hash(0x6A4D5E11ull, static_cast<uint64_t>(scene))), mb_(&g_.mesh) {
    g_.scene = scene;
  }

  Garden Build() {
    PlanLayout();
    BuildGround();
    BuildBorders();
    BuildFeatures();
    BuildSurroundings();
    g_.num_objects = mb_.num_objects();
    g_.route = L_.route;
    g_.path_width_m = L_.route_width;
    CheckRouteClearance();
    return std::move(g_);
  }

 private:
  Rng rng_;
  Garden g_;
  MeshBuilder mb_;
  Layout L_;

  uint32_t Seed() { return static_cast<uint32_t>(rng_.Next()); }

  double Ground(double x, double y) const { return g_.GroundHeight(x, y); }

  // True if a disc (c, r) is inside the garden, clear of the route and of other footprints
  // (plus `gap`), and not on a path.
  bool Free(const V2& c, double r, double gap = 0.1, double route_gap = -1) const {
    const double m = L_.size;
    if (c.x() - r < 0.15 || c.y() - r < 0.15 || c.x() + r > m - 0.15 || c.y() + r > m - 0.15) return false;
    if (route_gap < 0) route_gap = 0.15;
    if (L_.RouteDistance(c) < L_.route_width / 2 + r + route_gap) return false;
    for (const auto& s : L_.paths)
      if (SegmentDistance(c, s.a, s.b) < s.width / 2 + r + 0.05) return false;
    for (const auto& f : g_.footprints)
      if (f.Distance(c) < r + gap) return false;
    return true;
  }
  bool InsideRoute(const V2& c) const {
    // Winding test against the loop.
    int wn = 0;
    const auto& R = L_.route;
    for (size_t i = 0; i < R.size(); ++i) {
      const V2& a = R[i];
      const V2& b = R[(i + 1) % R.size()];
      if ((a.y() <= c.y()) != (b.y() <= c.y())) {
        const double x = a.x() + (c.y() - a.y()) / (b.y() - a.y()) * (b.x() - a.x());
        if (x > c.x()) wn ^= 1;
      }
    }
    return wn != 0;
  }
  // Random free position; `inside` selects inside (1), outside (0) the route loop, or any (-1).
  bool Place(double r, int inside, V2* out, double gap = 0.1, int tries = 200) {
    for (int t = 0; t < tries; ++t) {
      const V2 c(rng_.Uniform(0.2, L_.size - 0.2), rng_.Uniform(0.2, L_.size - 0.2));
      if (inside >= 0 && InsideRoute(c) != (inside == 1)) continue;
      if (Free(c, r, gap)) {
        *out = c;
        return true;
      }
    }
    return false;
  }
  void AddFootprint(const V2& a, const V2& b, double r, const std::string& what) {
    Footprint f;
    f.a = a;
    f.b = b;
    f.radius = r;
    f.what = what;
    g_.footprints.push_back(f);
  }

  void PlanLayout();

  void PlanGround();

  V2 PlanRoute();

  void PlanSidePaths(const V2& centre);

  void PlanBorderBeds();

  void PlanInnerBeds();

  Material PickBedMaterial();
  bool BedClearOfPaths(const Bed& b) const;
  bool BedClearOfBeds(const Bed& b) const;

  void BuildGround();

  void BuildBorders();

  void Hedge(const V2& a, const V2& b, double width, double height);

  void Fence(const V2& a, const V2& b);

  void Shed(const V2& c, double w, double d);

  void BuildFeatures();

  void Tree(const V2& c, double canopy_radius);

  void Gazebo(const V2& c, double s);

  void Rose(const V2& c, double r);

  void Topiary(const V2& c, double r);

  void Bench(const V2& c);
  static V2 RotZ2(const V2& p, double yaw) {
    return V2(std::cos(yaw) * p.x() - std::sin(yaw) * p.y(), std::sin(yaw) * p.x() + std::cos(yaw) * p.y());
  }

  void Pot(const V2& c, double r);

  void Box(const V2& c, double s);

  void BuildSurroundings();

  void CheckRouteClearance() const;

  std::vector<int> side_kind_;
  std::vector<bool> side_bed_;
  std::vector<double> side_inset_;
  std::vector<int> side_bed_index_;
  std::vector<int> inner_beds_;
  std::vector<int> entrance_sides_;
  std::vector<V2> entrance_points_;
};

}  // namespace geosem::synth::garden_detail
