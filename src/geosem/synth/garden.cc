#include "geosem/synth/garden.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/synth/noise.h"

namespace geosem::synth {
namespace {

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
void RoundedBox(MeshBuilder& mb, const V3& center, const V3& half, float r, float yaw, float cell, uint8_t cls,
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
void Frustum(MeshBuilder& mb, const V3& p0, const V3& p1, float r0, float r1, int segments, float cell, uint8_t cls,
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
void Tube(MeshBuilder& mb, const std::function<V3(float)>& curve, const std::function<float(float)>& radius,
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

double SegmentDistance(const V2& p, const V2& a, const V2& b) {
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
std::vector<V2> ResampleClosed(const std::vector<V2>& pts, double step) {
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

  // The layout, part by part, in this order (each draws from the scene's random stream).
  void PlanLayout() {
    L_.size = g_.size_m;
    PlanGround();
    const V2 centre = PlanRoute();
    PlanSidePaths(centre);
    PlanBorderBeds();
    PlanInnerBeds();
  }

  // Ground undulation and the lawn.
  void PlanGround() {
    // Ground undulation: 3 waves, wavelengths 3-9 m, total amplitude <= ~8 cm.
    for (int i = 0; i < 3; ++i) {
      const double lambda = rng_.Uniform(3.0, 9.0), dir = rng_.Uniform(0, 2 * kPi);
      L_.wave_kx.push_back(2 * kPi / lambda * std::cos(dir));
      L_.wave_ky.push_back(2 * kPi / lambda * std::sin(dir));
      L_.wave_phase.push_back(rng_.Uniform(0, 2 * kPi));
      L_.wave_amp.push_back(rng_.Uniform(0.01, 0.03));
    }
    L_.lawn_object = mb_.NewObject();
  }

  // The route: a superellipse loop around `centre` (returned) with a gentle wobble.
  V2 PlanRoute() {
    const double cx = 6 + rng_.Uniform(-0.4, 0.4), cy = 6 + rng_.Uniform(-0.4, 0.4);
    const double rx = rng_.Uniform(2.9, 3.6), ry = rng_.Uniform(2.9, 3.6);
    const double n = rng_.Uniform(2.0, 4.0);
    const int wk = rng_.Int(2, 4);
    const double wa = rng_.Uniform(0.0, 0.25), wp = rng_.Uniform(0, 2 * kPi);
    std::vector<V2> dense;
    for (int k = 0; k < 4000; ++k) {
      const double t = 2 * kPi * k / 4000;
      auto sp = [&](double c) { return (c < 0 ? -1 : 1) * std::pow(std::abs(c), 2.0 / n); };
      V2 p(cx + rx * sp(std::cos(t)), cy + ry * sp(std::sin(t)));
      const V2 radial = (p - V2(cx, cy)).normalized();
      p += radial * wa * std::sin(wk * t + wp);
      dense.push_back(p);
    }
    L_.route = ResampleClosed(dense, 0.02);
    L_.route_width = rng_.Uniform(1.0, 1.45);
    {
      const double m = rng_.Uniform();
      L_.route_material = m < 0.45 ? Material::kPavingSlab : (m < 0.75 ? Material::kPavingSett : Material::kGravel);
    }
    L_.route_object = mb_.NewObject();
    return V2(cx, cy);
  }

  // Side paths: an entrance from the loop to a border, and sometimes a path across.
  void PlanSidePaths(const V2& centre) {
    const double cx = centre.x(), cy = centre.y();
    const int entrances = rng_.Int(1, 2);
    for (int e = 0; e < entrances; ++e) {
      const int side = rng_.Int(0, 3);
      const double along = rng_.Uniform(4.0, 8.0);
      V2 border, inward;
      switch (side) {
        case 0: border = V2(along, 0); inward = V2(0, 1); break;
        case 1: border = V2(L_.size, along); inward = V2(-1, 0); break;
        case 2: border = V2(along, L_.size); inward = V2(0, -1); break;
        default: border = V2(0, along); inward = V2(1, 0); break;
      }
      // March inward until the loop.
      V2 end = border;
      for (double d = 0; d < 6; d += 0.05) {
        end = border + inward * d;
        if (L_.RouteDistance(end) < 0.05) break;
      }
      PathSegment ps{border - inward * 0.2, end, rng_.Uniform(0.8, 1.2),
                     rng_.Chance(0.5) ? Material::kGravel : L_.route_material, mb_.NewObject()};
      L_.paths.push_back(ps);
      entrance_sides_.push_back(side);
      entrance_points_.push_back(border);
    }
    if (rng_.Chance(0.5)) {
      const double ang = rng_.Uniform(0, kPi);
      const V2 d(std::cos(ang), std::sin(ang));
      PathSegment ps{V2(cx, cy) - 3.5 * d, V2(cx, cy) + 3.5 * d, rng_.Uniform(0.6, 0.9),
                     rng_.Chance(0.5) ? Material::kGravel : Material::kPavingSett, mb_.NewObject()};
      // Keep only the part inside the loop.
      V2 a = V2(cx, cy), b = V2(cx, cy);
      while (InsideRoute(a - 0.05 * d)) a -= 0.05 * d;
      while (InsideRoute(b + 0.05 * d)) b += 0.05 * d;
      ps.a = a;
      ps.b = b;
      L_.paths.push_back(ps);
    }
  }

  // Hedge or fence per side, and the beds in front of them.
  void PlanBorderBeds() {
    // Border beds (in front of hedges and fences) are decided with the borders; inner beds now.
    side_kind_.resize(4);
    int hedges = 0;
    for (int s = 0; s < 4; ++s) {
      side_kind_[s] = rng_.Chance(0.6) ? 0 : 1;  // 0 hedge, 1 fence
      hedges += side_kind_[s] == 0;
    }
    if (hedges < 2) {
      const int s0 = rng_.Int(0, 1);
      side_kind_[s0] = 0;
      side_kind_[s0 + 2] = 0;
    }
    for (int s = 0; s < 4; ++s) {
      side_bed_.push_back(rng_.Chance(side_kind_[s] == 1 ? 0.85 : 0.5));
      side_inset_.push_back(rng_.Uniform(0.25, 0.5));
    }
    for (int s = 0; s < 4; ++s) {
      if (!side_bed_[s]) continue;
      const double depth = rng_.Uniform(0.5, 0.8);
      const double start = side_inset_[s] + (side_kind_[s] == 0 ? 0.7 : 0.1);
      Bed b;
      b.material = PickBedMaterial();
      b.object = mb_.NewObject();
      const double a0 = rng_.Uniform(0.3, 2.0), a1 = L_.size - rng_.Uniform(0.3, 2.0);
      const double mid = 0.5 * (a0 + a1), half = 0.5 * (a1 - a0);
      switch (s) {
        case 0: b.center = V2(mid, start + depth / 2); b.half = V2(half, depth / 2); break;
        case 1: b.center = V2(L_.size - start - depth / 2, mid); b.half = V2(depth / 2, half); break;
        case 2: b.center = V2(mid, L_.size - start - depth / 2); b.half = V2(half, depth / 2); break;
        default: b.center = V2(start + depth / 2, mid); b.half = V2(depth / 2, half); break;
      }
      // Shrink the bed until it is clear of the route.
      for (int it = 0; it < 40 && !BedClearOfPaths(b); ++it) {
        if (s == 0 || s == 2) b.half.x() *= 0.9; else b.half.y() *= 0.9;
      }
      if (BedClearOfPaths(b) && b.half.minCoeff() > 0.2) {
        L_.beds.push_back(b);
        side_bed_index_.push_back(static_cast<int>(L_.beds.size()) - 1);
      } else {
        side_bed_index_.push_back(-1);
      }
    }
  }

  // Inner beds: a round or oval bed inside the loop, sometimes one outside.
  void PlanInnerBeds() {
    const int inner = rng_.Int(1, 2);
    for (int i = 0; i < inner; ++i) {
      Bed b;
      b.ellipse = true;
      b.material = PickBedMaterial();
      b.object = mb_.NewObject();
      b.half = V2(rng_.Uniform(0.6, 1.3), rng_.Uniform(0.5, 1.1));
      bool ok = false;
      for (int t = 0; t < 100 && !ok; ++t) {
        b.center = V2(rng_.Uniform(2, 10), rng_.Uniform(2, 10));
        ok = InsideRoute(b.center) && BedClearOfPaths(b) && BedClearOfBeds(b);
      }
      if (ok) {
        L_.beds.push_back(b);
        inner_beds_.push_back(static_cast<int>(L_.beds.size()) - 1);
      }
    }
  }

  Material PickBedMaterial() {
    const double r = rng_.Uniform();
    return r < 0.5 ? Material::kSoil : (r < 0.75 ? Material::kMulch : Material::kGravel);
  }
  bool BedClearOfPaths(const Bed& b) const {
    for (int k = 0; k < 64; ++k) {
      const double a = 2 * kPi * k / 64;
      V2 p;
      if (b.ellipse) {
        p = b.center + V2(b.half.x() * std::cos(a), b.half.y() * std::sin(a));
      } else {
        const double c = std::cos(a), s = std::sin(a);
        const double t = std::min(b.half.x() / std::max(1e-9, std::abs(c)), b.half.y() / std::max(1e-9, std::abs(s)));
        p = b.center + V2(c, s) * t;
      }
      if (L_.RouteDistance(p) < L_.route_width / 2 + 0.1) return false;
      for (const auto& s2 : L_.paths)
        if (SegmentDistance(p, s2.a, s2.b) < s2.width / 2 + 0.1) return false;
    }
    return L_.RouteDistance(b.center) > L_.route_width / 2 + 0.1;
  }
  bool BedClearOfBeds(const Bed& b) const {
    for (const auto& o : L_.beds)
      if ((o.center - b.center).norm() < o.half.maxCoeff() + b.half.maxCoeff() + 0.3) return false;
    return true;
  }

  // ---- ground ----
  void BuildGround() {
    const double cell = 0.04;
    const int n = static_cast<int>(std::round(L_.size / cell));
    g_.ground_n = n;
    g_.ground_cell_m = L_.size / n;
    g_.ground_heights.assign(static_cast<size_t>(n + 1) * (n + 1), 0.0f);
    std::vector<Region> regions(static_cast<size_t>(n + 1) * (n + 1));
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        const double x = i * g_.ground_cell_m, y = j * g_.ground_cell_m;
        const Region r = L_.At(V2(x, y));
        regions[j * (n + 1) + i] = r;
        const bool border = i == 0 || j == 0 || i == n || j == n;
        g_.ground_heights[j * (n + 1) + i] = border ? 0.0f : static_cast<float>(L_.BaseHeight(x, y) + r.height_offset);
      }
    const int base = static_cast<int>(g_.mesh.vertices.size());
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i)
        mb_.Vertex(V3(static_cast<float>(i * g_.ground_cell_m), static_cast<float>(j * g_.ground_cell_m),
                      g_.ground_heights[j * (n + 1) + i]),
                   V3::UnitZ());
    const size_t first_face = g_.mesh.faces.size();
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const int a = base + j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
        // Class of each triangle from its centroid (lower: a b c, upper: a c d).
        const double x0 = i * g_.ground_cell_m, y0 = j * g_.ground_cell_m, h = g_.ground_cell_m;
        const Region r1 = L_.At(V2(x0 + h * 2 / 3, y0 + h / 3));
        const Region r2 = L_.At(V2(x0 + h / 3, y0 + h * 2 / 3));
        mb_.AddFace(a, b, c, r1.cls, r1.material, r1.object);
        mb_.AddFace(a, c, d, r2.cls, r2.material, r2.object);
      }
    mb_.RecomputeNormals(base, first_face);
  }

  // ---- hedges, fences, shed along the borders ----
  void BuildBorders() {
    const double m = L_.size;
    // Shed in one corner (most gardens).
    if (rng_.Chance(0.7)) {
      for (int t = 0; t < 8; ++t) {
        const int corner = rng_.Int(0, 3);
        const double w = rng_.Uniform(1.6, 2.2), d = rng_.Uniform(1.3, 1.8);
        const double x = (corner & 1) ? m - 0.35 - w / 2 : 0.35 + w / 2;
        const double y = (corner & 2) ? m - 0.35 - d / 2 : 0.35 + d / 2;
        const V2 c(x, y);
        const double r = 0.5 * std::hypot(w, d);
        if (Free(c, r, 0.1, 0.35)) {
          Shed(c, w, d);
          AddFootprint(c, c, r, "shed");
          break;
        }
      }
    }
    for (int s = 0; s < 4; ++s) {
      const double inset = side_inset_[s];
      // Side endpoints (counter-clockwise), shortened at the corners.
      V2 a, b;
      switch (s) {
        case 0: a = V2(0.3, inset); b = V2(m - 0.3, inset); break;
        case 1: a = V2(m - inset, 0.3); b = V2(m - inset, m - 0.3); break;
        case 2: a = V2(m - 0.3, m - inset); b = V2(0.3, m - inset); break;
        default: a = V2(inset, m - 0.3); b = V2(inset, 0.3); break;
      }
      // Split around entrances and the shed.
      std::vector<std::pair<double, double>> gaps;
      for (size_t e = 0; e < entrance_sides_.size(); ++e) {
        if (entrance_sides_[e] != s) continue;
        const double t = (entrance_points_[e] - a).dot((b - a).normalized());
        gaps.push_back({t - 0.8, t + 0.8});
      }
      const double len = (b - a).norm();
      const V2 dir = (b - a) / len;
      if (side_kind_[s] == 0 && rng_.Chance(0.4)) {
        const double t = rng_.Uniform(2, len - 2);
        gaps.push_back({t - 0.5, t + 0.5});
      }
      std::sort(gaps.begin(), gaps.end());
      double t0 = 0;
      std::vector<std::pair<double, double>> pieces;
      for (const auto& gp : gaps) {
        if (gp.first > t0 + 0.4) pieces.push_back({t0, gp.first});
        t0 = std::max(t0, gp.second);
      }
      if (len > t0 + 0.4) pieces.push_back({t0, len});
      const double hedge_h = rng_.Uniform(0.9, 1.8), hedge_w = rng_.Uniform(0.5, 0.8);
      for (const auto& pc : pieces) {
        // Trim the piece where it meets a footprint (the shed).
        double p0 = pc.first, p1 = pc.second;
        const double half_w = side_kind_[s] == 0 ? hedge_w / 2 : 0.06;
        auto blocked = [&](double t) {
          const V2 q = a + dir * t + V2(-dir.y(), dir.x()) * half_w;  // inner edge
          for (const auto& f : g_.footprints)
            if (f.Distance(a + dir * t) < half_w + 0.05 || f.Distance(q) < 0.05) return true;
          return L_.RouteDistance(q) < L_.route_width / 2 + 0.5;
        };
        std::vector<std::pair<double, double>> clear;
        double start = -1;
        for (double t = p0; t <= p1 + 1e-9; t += 0.05) {
          const bool bl = blocked(t);
          if (!bl && start < 0) start = t;
          if ((bl || t + 0.05 > p1 + 1e-9) && start >= 0) {
            const double end = bl ? t - 0.05 : t;
            if (end - start > 0.4) clear.push_back({start, end});
            start = -1;
          }
        }
        for (const auto& cl : clear) {
          const V2 q0 = a + dir * cl.first, q1 = a + dir * cl.second;
          if (side_kind_[s] == 0) {
            Hedge(q0, q1, hedge_w, hedge_h);
            AddFootprint(q0, q1, hedge_w / 2 + 0.08, "hedge");
          } else {
            Fence(q0, q1);
            AddFootprint(q0, q1, 0.1, "fence");
          }
        }
      }
    }
  }

  void Hedge(const V2& a, const V2& b, double width, double height) {
    const int obj = mb_.NewObject();
    const V2 mid = 0.5 * (a + b);
    const double len = (b - a).norm();
    const float yaw = static_cast<float>(std::atan2(b.y() - a.y(), b.x() - a.x()));
    const float z = static_cast<float>(Ground(mid.x(), mid.y())) - 0.05f;
    Displace d;
    d.amplitude = 0.05f;
    d.frequency = 2.0f;
    d.seed = Seed();
    d.fine_amplitude = 0.018f;
    d.fine_frequency = 14.0f;
    const V3 half(static_cast<float>(len / 2), static_cast<float>(width / 2), static_cast<float>(height / 2));
    RoundedBox(mb_, V3(static_cast<float>(mid.x()), static_cast<float>(mid.y()), z + half.z()), half,
               static_cast<float>(std::min(width * 0.45, 0.2)), yaw, 0.05f, ClassTable::kHedge, Material::kLeafHedge, obj,
               d);
  }

  void Fence(const V2& a, const V2& b) {
    const int obj = mb_.NewObject();
    const double len = (b - a).norm();
    const V2 dir = (b - a) / len;
    const float yaw = static_cast<float>(std::atan2(dir.y(), dir.x()));
    const double h = rng_.Uniform(0.9, 1.5);
    const bool picket = rng_.Chance(0.5);
    const Material mat = rng_.Chance(0.5) ? Material::kWood : Material::kPaintedWood;
    const int posts = std::max(2, static_cast<int>(std::ceil(len / 1.8)) + 1);
    Displace none;
    for (int i = 0; i < posts; ++i) {
      const V2 p = a + dir * (len * i / (posts - 1));
      const float z = static_cast<float>(Ground(p.x(), p.y())) - 0.05f;
      RoundedBox(mb_, V3(p.x(), p.y(), z + h / 2 + 0.05), V3(0.045f, 0.045f, static_cast<float>(h / 2 + 0.05)), 0, yaw,
                 0.5f, ClassTable::kObstacle, mat, obj, none);
    }
    const float zg = static_cast<float>(Ground(0.5 * (a.x() + b.x()), 0.5 * (a.y() + b.y())));
    const V2 mid = 0.5 * (a + b);
    for (double rz : {0.25 * h, 0.8 * h})
      RoundedBox(mb_, V3(mid.x(), mid.y(), zg + rz), V3(static_cast<float>(len / 2), 0.02f, 0.04f), 0, yaw, 0.5f,
                 ClassTable::kObstacle, mat, obj, none, false);
    if (picket) {
      const int boards = static_cast<int>(len / 0.16);
      for (int i = 0; i < boards; ++i) {
        const V2 p = a + dir * (0.08 + 0.16 * i) + V2(-dir.y(), dir.x()) * 0.04;
        RoundedBox(mb_, V3(p.x(), p.y(), zg + 0.06 + h * 0.45), V3(0.05f, 0.012f, static_cast<float>(h * 0.45)), 0, yaw,
                   0.5f, ClassTable::kObstacle, mat, obj, none);
      }
    }
  }

  void Shed(const V2& c, double w, double d) {
    const int obj = mb_.NewObject();
    const float yaw = rng_.Chance(0.5) ? 0.0f : static_cast<float>(kPi / 2);
    if (yaw != 0) std::swap(w, d);
    const float z = static_cast<float>(Ground(c.x(), c.y())) - 0.03f;
    const float wall_h = static_cast<float>(rng_.Uniform(1.8, 2.2)), roof_h = static_cast<float>(rng_.Uniform(0.4, 0.8));
    const Material wall = rng_.Chance(0.5) ? Material::kWood : Material::kPaintedWood;
    Displace none;
    const V3 cen(c.x(), c.y(), z);
    RoundedBox(mb_, cen + V3(0, 0, wall_h / 2), V3(static_cast<float>(w / 2), static_cast<float>(d / 2), wall_h / 2), 0, yaw,
               0.25f, ClassTable::kObstacle, wall, obj, none);
    // Gable roof along local x, overhanging 0.15 m.
    const float hx = static_cast<float>(w / 2 + 0.15), hy = static_cast<float>(d / 2 + 0.15);
    auto P = [&](float x, float y, float zz) -> V3 { return cen + RotZ(V3(x, y, zz), yaw); };
    const V3 r0 = P(-hx, -hy, wall_h - 0.05f), r1 = P(hx, -hy, wall_h - 0.05f), r2 = P(hx, hy, wall_h - 0.05f),
             r3 = P(-hx, hy, wall_h - 0.05f), top0 = P(-hx, 0, wall_h + roof_h), top1 = P(hx, 0, wall_h + roof_h);
    mb_.FlatQuad(r0, r1, top1, top0, ClassTable::kObstacle, Material::kRoofTile, obj);
    mb_.FlatQuad(r2, r3, top0, top1, ClassTable::kObstacle, Material::kRoofTile, obj);
    mb_.FlatTri(P(static_cast<float>(w / 2), -static_cast<float>(d / 2), wall_h), P(static_cast<float>(w / 2), static_cast<float>(d / 2), wall_h),
                P(static_cast<float>(w / 2), 0, wall_h + roof_h - 0.05f), ClassTable::kObstacle, wall, obj);
    mb_.FlatTri(P(-static_cast<float>(w / 2), static_cast<float>(d / 2), wall_h), P(-static_cast<float>(w / 2), -static_cast<float>(d / 2), wall_h),
                P(-static_cast<float>(w / 2), 0, wall_h + roof_h - 0.05f), ClassTable::kObstacle, wall, obj);
    // A darker door on the side facing the garden centre.
    const V2 to_center = (V2(6, 6) - c);
    const V3 local_dir = RotZ(V3(static_cast<float>(to_center.x()), static_cast<float>(to_center.y()), 0), -yaw);
    const bool along_x = std::abs(local_dir.x() / w) > std::abs(local_dir.y() / d);
    const float sx = along_x ? (local_dir.x() > 0 ? 1.f : -1.f) : 0.f, sy = along_x ? 0.f : (local_dir.y() > 0 ? 1.f : -1.f);
    const V3 dc = P(sx * static_cast<float>(w / 2 + 0.01), sy * static_cast<float>(d / 2 + 0.01), 0.95f);
    const V3 half_door = along_x ? V3(0.01f, 0.4f, 0.95f) : V3(0.4f, 0.01f, 0.95f);
    RoundedBox(mb_, dc, half_door, 0, yaw, 0.5f, ClassTable::kObstacle, Material::kPaintedWood, mb_.NewObject(), none);
  }

  // ---- garden features ----
  void BuildFeatures() {
    // Trees: 1-3, in the corners outside the loop or in the middle.
    const int trees = rng_.Int(1, 3);
    for (int i = 0; i < trees; ++i) {
      V2 c;
      const int where = rng_.Chance(0.3) ? 1 : 0;
      const double cr = rng_.Uniform(1.1, 2.0);
      // The canopy may overhang the lawn but stays off the route.
      if (Place(std::max(0.45, cr * 0.75), where, &c, 0.3)) Tree(c, cr);
    }
    // Gazebo: sometimes, outside the loop.
    if (rng_.Chance(0.45)) {
      V2 c;
      const double s = rng_.Uniform(1.2, 1.6);
      if (Place(s * 0.75, 0, &c, 0.2)) Gazebo(c, s);
    }
    // Roses in the beds.
    for (size_t b = 0; b < L_.beds.size(); ++b) {
      const Bed& bed = L_.beds[b];
      const int n = rng_.Int(2, 6);
      for (int k = 0; k < n; ++k) {
        for (int t = 0; t < 30; ++t) {
          const V2 c = bed.center + V2(rng_.Uniform(-1, 1) * bed.half.x() * 0.8, rng_.Uniform(-1, 1) * bed.half.y() * 0.8);
          const double r = rng_.Uniform(0.2, 0.35);
          if (bed.Contains(c) && Free(c, r, 0.05)) {
            Rose(c, r);
            break;
          }
        }
      }
    }
    // Topiaries: 4-9, beside the path and in the lawn.
    const int topiaries = rng_.Int(4, 9);
    for (int i = 0; i < topiaries; ++i) {
      V2 c;
      const double r = rng_.Uniform(0.25, 0.55);
      if (Place(r, -1, &c, 0.15)) Topiary(c, r);
    }
    // Obstacles: benches, pots, boxes.
    const int benches = rng_.Int(0, 2);
    for (int i = 0; i < benches; ++i) {
      V2 c;
      if (Place(1.15, -1, &c, 0.15)) Bench(c);
    }
    const int pots = rng_.Int(1, 5);
    for (int i = 0; i < pots; ++i) {
      V2 c;
      const double r = rng_.Uniform(0.15, 0.3);
      if (Place(r, -1, &c, 0.1)) Pot(c, r);
    }
    const int boxes = rng_.Int(0, 3);
    for (int i = 0; i < boxes; ++i) {
      V2 c;
      const double s = rng_.Uniform(0.2, 0.4);
      if (Place(s * 1.45, -1, &c, 0.1)) Box(c, s);
    }
  }

  void Tree(const V2& c, double canopy_radius) {
    const int obj = mb_.NewObject();
    const float z = static_cast<float>(Ground(c.x(), c.y())) - 0.05f;
    const float trunk_h = static_cast<float>(rng_.Uniform(1.9, 3.0)), trunk_r = static_cast<float>(rng_.Uniform(0.08, 0.17));
    Displace bark;
    bark.fine_amplitude = 0.01f;
    bark.fine_frequency = 12.0f;
    bark.seed = Seed();
    const V3 base(c.x(), c.y(), z);
    const V3 lean(static_cast<float>(rng_.Uniform(-0.15, 0.15)), static_cast<float>(rng_.Uniform(-0.15, 0.15)), 0);
    const V3 top = base + V3(0, 0, trunk_h) + lean;
    Frustum(mb_, base, top, trunk_r, trunk_r * 0.75f, 16, 0.1f, ClassTable::kTree, Material::kBark, obj, bark);
    // Canopy: an irregular blob around and above the top of the trunk.
    const float cr = static_cast<float>(canopy_radius);
    const V3 half(cr * static_cast<float>(rng_.Uniform(0.85, 1.15)), cr * static_cast<float>(rng_.Uniform(0.85, 1.15)),
                  cr * static_cast<float>(rng_.Uniform(0.65, 0.95)));
    const V3 cc = top + V3(0, 0, half.z() * 1.0f);
    // Branches from the top of the trunk into the canopy.
    const int branches = rng_.Int(3, 6);
    for (int b = 0; b < branches; ++b) {
      const float ang = static_cast<float>(rng_.Uniform(0, 2 * kPi));
      const V3 dir(std::cos(ang), std::sin(ang), static_cast<float>(rng_.Uniform(0.4, 1.2)));
      const V3 start = base + (top - base) * static_cast<float>(rng_.Uniform(0.75, 0.98));
      const V3 end = start + dir.normalized() * cr * static_cast<float>(rng_.Uniform(0.6, 0.95));
      Frustum(mb_, start, end, trunk_r * 0.45f, trunk_r * 0.15f, 8, 0.15f, ClassTable::kTree, Material::kBark, obj, bark);
    }
    Displace leaves;
    leaves.amplitude = 0.28f * cr;
    leaves.frequency = 1.1f / cr;
    leaves.octaves = 3;
    leaves.seed = Seed();
    leaves.fine_amplitude = 0.05f;
    leaves.fine_frequency = 6.0f;
    RoundedBox(mb_, cc, half, half.minCoeff(), static_cast<float>(rng_.Uniform(0, kPi)), 0.08f, ClassTable::kTree,
               Material::kLeafTree, obj, leaves, false);
    AddFootprint(c, c, trunk_r + 0.3, "tree");
  }

  void Gazebo(const V2& c, double s) {
    const int obj = mb_.NewObject();
    const float z = static_cast<float>(Ground(c.x(), c.y())) - 0.03f;
    const float h = static_cast<float>(rng_.Uniform(2.0, 2.3));
    const float yaw = static_cast<float>(rng_.Uniform(0, kPi / 2));
    Displace none;
    const V3 cen(c.x(), c.y(), z);
    const float hs = static_cast<float>(s / 2);
    for (int i = 0; i < 4; ++i) {
      const V3 corner = cen + RotZ(V3((i & 1) ? hs : -hs, (i & 2) ? hs : -hs, 0), yaw);
      Frustum(mb_, corner, corner + V3(0, 0, h), 0.03f, 0.03f, 8, 0.5f, ClassTable::kObstacle, Material::kMetal, obj, none);
    }
    // Pyramid roof with a valance.
    const float ov = hs + 0.1f;
    const V3 apex = cen + V3(0, 0, h + 0.6f);
    V3 k[4];
    for (int i = 0; i < 4; ++i) {
      const float a = static_cast<float>(kPi / 4 + i * kPi / 2);
      k[i] = cen + RotZ(V3(ov * std::sqrt(2.f) * std::cos(a), ov * std::sqrt(2.f) * std::sin(a), h), yaw);
    }
    for (int i = 0; i < 4; ++i) {
      mb_.FlatTri(k[i], k[(i + 1) % 4], apex, ClassTable::kObstacle, Material::kCanvas, obj);
      const V3 drop(0, 0, -0.25f);
      mb_.FlatQuad(k[i] + drop, k[(i + 1) % 4] + drop, k[(i + 1) % 4], k[i], ClassTable::kObstacle, Material::kCanvas, obj);
    }
    for (int i = 0; i < 4; ++i) {
      const V3 a = cen + RotZ(V3((i & 1) ? hs : -hs, (i & 2) ? hs : -hs, 0), yaw);
      AddFootprint(V2(a.x(), a.y()), V2(a.x(), a.y()), 0.15, "gazebo post");
    }
  }

  void Rose(const V2& c, double r) {
    const int obj = mb_.NewObject();
    const float z = static_cast<float>(Ground(c.x(), c.y()));
    const float h = static_cast<float>(r * rng_.Uniform(1.5, 2.4));
    Displace d;
    d.amplitude = 0.25f * static_cast<float>(r);
    d.frequency = 3.0f;
    d.seed = Seed();
    d.fine_amplitude = 0.02f;
    d.fine_frequency = 16.0f;
    const V3 half(static_cast<float>(r), static_cast<float>(r), h / 2);
    const V3 cen(c.x(), c.y(), z + h / 2 + 0.02f);
    // Short woody stems under the bush.
    Displace none;
    for (int s = 0; s < 3; ++s) {
      const V3 b0(static_cast<float>(c.x() + rng_.Uniform(-0.05, 0.05)), static_cast<float>(c.y() + rng_.Uniform(-0.05, 0.05)), z - 0.02f);
      Frustum(mb_, b0, b0 + V3(0, 0, h * 0.4f), 0.012f, 0.01f, 6, 0.5f, ClassTable::kRose, Material::kBark, obj, none);
    }
    RoundedBox(mb_, cen + V3(0, 0, h * 0.1f), V3(half.x(), half.y(), half.z() * 0.8f), half.minCoeff(), 0, 0.04f,
               ClassTable::kRose, Material::kLeafRose, obj, d, false);
    // Red flowers on the upper half of the bush.
    const int flowers = rng_.Int(8, 22);
    for (int f = 0; f < flowers; ++f) {
      const double th = rng_.Uniform(0, 2 * kPi), ph = rng_.Uniform(0.15, 1.2);
      const V3 dir(static_cast<float>(std::cos(th) * std::cos(ph)), static_cast<float>(std::sin(th) * std::cos(ph)),
                   static_cast<float>(std::sin(ph)));
      const V3 p = cen + V3(0, 0, h * 0.1f) + V3(dir.x() * half.x(), dir.y() * half.y(), dir.z() * half.z() * 0.8f) * 1.05f;
      const float fr = static_cast<float>(rng_.Uniform(0.025, 0.045));
      RoundedBox(mb_, p, V3(fr, fr, fr * 0.7f), fr * 0.7f, 0, fr, ClassTable::kRose, Material::kRoseFlower, obj, Displace{},
                 false);
    }
    AddFootprint(c, c, r, "rose");
  }

  void Topiary(const V2& c, double r) {
    const int obj = mb_.NewObject();
    const float z = static_cast<float>(Ground(c.x(), c.y())) - 0.03f;
    const int shape = rng_.Int(0, 4);  // 0 sphere on stem, 1 cone, 2 box, 3 spiral, 4 two balls
    Displace leafy;
    leafy.amplitude = 0.02f;
    leafy.frequency = 5.0f;
    leafy.seed = Seed();
    leafy.fine_amplitude = 0.012f;
    leafy.fine_frequency = 22.0f;
    Displace none;
    const float fr = static_cast<float>(r);
    const V3 base(c.x(), c.y(), z);
    auto stem = [&](float h) {
      Frustum(mb_, base, base + V3(0, 0, h), 0.03f, 0.025f, 8, 0.2f, ClassTable::kTopiary, Material::kBark, obj, none);
    };
    switch (shape) {
      case 0: {
        const float stem_h = static_cast<float>(rng_.Uniform(0.2, 0.9));
        stem(stem_h + fr * 0.5f);
        RoundedBox(mb_, base + V3(0, 0, stem_h + fr), V3(fr, fr, fr), fr, 0, 0.04f, ClassTable::kTopiary,
                   Material::kLeafTopiary, obj, leafy, false);
        break;
      }
      case 1: {
        const float h = fr * static_cast<float>(rng_.Uniform(2.5, 4.0));
        Frustum(mb_, base, base + V3(0, 0, h), fr, 0.03f, 32, 0.04f, ClassTable::kTopiary, Material::kLeafTopiary, obj,
                leafy, true, true);
        break;
      }
      case 2: {
        const float h = fr * static_cast<float>(rng_.Uniform(1.0, 2.0));
        const float side = fr * 0.7f;
        RoundedBox(mb_, base + V3(0, 0, h / 2), V3(side, side, h / 2), 0.06f, static_cast<float>(rng_.Uniform(0, kPi)), 0.04f,
                   ClassTable::kTopiary, Material::kLeafTopiary, obj, leafy);
        break;
      }
      case 3: {
        const float h = fr * static_cast<float>(rng_.Uniform(3.0, 4.5));
        const float turns = static_cast<float>(rng_.Uniform(2.5, 4.0));
        const float phase = static_cast<float>(rng_.Uniform(0, 2 * kPi));
        stem(h);
        Tube(
            mb_,
            [&](float t) {
              const float ang = phase + t * turns * 2 * static_cast<float>(kPi);
              const float rr = fr * (1 - 0.75f * t) * 0.6f;
              return V3(base.x() + rr * std::cos(ang), base.y() + rr * std::sin(ang), base.z() + 0.1f + t * (h - 0.15f));
            },
            [&](float t) { return fr * (0.35f - 0.22f * t); }, static_cast<int>(turns * 40), 14, ClassTable::kTopiary,
            Material::kLeafTopiary, obj, leafy);
        break;
      }
      default: {
        stem(fr * 3.2f);
        RoundedBox(mb_, base + V3(0, 0, fr * 0.85f), V3(fr, fr, fr * 0.85f), fr * 0.85f, 0, 0.04f, ClassTable::kTopiary,
                   Material::kLeafTopiary, obj, leafy, false);
        RoundedBox(mb_, base + V3(0, 0, fr * 2.6f), V3(fr * 0.6f, fr * 0.6f, fr * 0.6f), fr * 0.6f, 0, 0.04f,
                   ClassTable::kTopiary, Material::kLeafTopiary, obj, leafy, false);
        break;
      }
    }
    AddFootprint(c, c, r, "topiary");
  }

  void Bench(const V2& c) {
    const int obj = mb_.NewObject();
    // Face the route: the bench's back is away from the nearest route point.
    V2 nearest = L_.route[0];
    for (const auto& p : L_.route)
      if ((p - c).squaredNorm() < (nearest - c).squaredNorm()) nearest = p;
    const V2 to = (nearest - c).normalized();
    const float yaw = static_cast<float>(std::atan2(to.y(), to.x()) - kPi / 2);
    const float z = static_cast<float>(Ground(c.x(), c.y()));
    const V3 cen(c.x(), c.y(), z);
    const Material wood = rng_.Chance(0.6) ? Material::kWood : Material::kPaintedWood;
    Displace none;
    const float L = static_cast<float>(rng_.Uniform(0.7, 0.8));  // half length
    for (int s = 0; s < 4; ++s)  // seat slats
      RoundedBox(mb_, cen + RotZ(V3(0, -0.18f + 0.12f * s, 0.45f), yaw), V3(L, 0.045f, 0.018f), 0, yaw, 0.5f,
                 ClassTable::kObstacle, wood, obj, none, false);
    for (int s = 0; s < 3; ++s)  // back slats
      RoundedBox(mb_, cen + RotZ(V3(0, -0.25f, 0.6f + 0.13f * s), yaw), V3(L, 0.018f, 0.045f), 0, yaw, 0.5f,
                 ClassTable::kObstacle, wood, obj, none, false);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j)
        RoundedBox(mb_, cen + RotZ(V3(i ? L - 0.08f : -L + 0.08f, j ? 0.17f : -0.22f, (j ? 0.46f : 0.9f) / 2), yaw),
                   V3(0.025f, 0.025f, (j ? 0.46f : 0.9f) / 2), 0, yaw, 0.5f, ClassTable::kObstacle, Material::kMetal, obj,
                   none);
    AddFootprint(c + RotZ2(V2(-L, 0), yaw), c + RotZ2(V2(L, 0), yaw), 0.3, "bench");
  }
  static V2 RotZ2(const V2& p, double yaw) {
    return V2(std::cos(yaw) * p.x() - std::sin(yaw) * p.y(), std::sin(yaw) * p.x() + std::cos(yaw) * p.y());
  }

  void Pot(const V2& c, double r) {
    const int obj = mb_.NewObject();
    const float z = static_cast<float>(Ground(c.x(), c.y())) - 0.02f;
    const float h = static_cast<float>(r * rng_.Uniform(1.2, 2.2));
    const Material mat = rng_.Chance(0.7) ? Material::kTerracotta : Material::kStone;
    Displace none;
    const V3 base(c.x(), c.y(), z);
    Frustum(mb_, base, base + V3(0, 0, h), static_cast<float>(r * 0.75), static_cast<float>(r), 24, 0.1f,
            ClassTable::kObstacle, mat, obj, none, false, false);
    // Rim and soil.
    Frustum(mb_, base + V3(0, 0, h - 0.04f), base + V3(0, 0, h + 0.01f), static_cast<float>(r * 1.05), static_cast<float>(r * 1.05),
            24, 0.1f, ClassTable::kObstacle, mat, obj, none, false, false);
    Frustum(mb_, base + V3(0, 0, h - 0.06f), base + V3(0, 0, h - 0.05f), static_cast<float>(r * 0.97), static_cast<float>(r * 0.97),
            24, 0.1f, ClassTable::kObstacle, Material::kSoil, obj, none, false, true);
    AddFootprint(c, c, r * 1.05, "pot");
  }

  void Box(const V2& c, double s) {
    const int obj = mb_.NewObject();
    const float z = static_cast<float>(Ground(c.x(), c.y())) - 0.02f;
    const Material mat = rng_.Chance(0.5) ? Material::kWood : Material::kStone;
    const float fs = static_cast<float>(s);
    const float hz = fs * static_cast<float>(rng_.Uniform(0.6, 1.0));
    RoundedBox(mb_, V3(c.x(), c.y(), z + hz), V3(fs, fs * static_cast<float>(rng_.Uniform(0.7, 1.0)), hz), 0.01f,
               static_cast<float>(rng_.Uniform(0, kPi)), 0.1f, ClassTable::kObstacle, mat, obj, Displace{});
    AddFootprint(c, c, s * 1.42, "box");
  }

  // ---- Background: far ground, a tree line and buildings ----
  void BuildSurroundings() {
    const uint8_t bg = ClassTable::kBackground;
    // Far ground: a 2 m grid over [-60, 72]^2 without the garden square, flat near the garden
    // and gently rolling further out.
    {
      const int obj = mb_.NewObject();
      const double lo = -60, step = 2;
      const int n = 66;
      auto h = [&](double x, double y) {
        const double r = std::hypot(x - 6, y - 6);
        return static_cast<float>(std::max(0.0, r - 20) * 0.03 * (1 + Fbm(V3(x, y, 0), 0.05f, 2, 991u)));
      };
      const int base = static_cast<int>(g_.mesh.vertices.size());
      for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) mb_.Vertex(V3(lo + i * step, lo + j * step, h(lo + i * step, lo + j * step)), V3::UnitZ());
      const size_t ff = g_.mesh.faces.size();
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          const double x = lo + i * step, y = lo + j * step;
          if (x >= 0 && x < L_.size && y >= 0 && y < L_.size) continue;
          const int a = base + j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
          mb_.AddFace(a, b, c, bg, Material::kFarGround, obj);
          mb_.AddFace(a, c, d, bg, Material::kFarGround, obj);
        }
      mb_.RecomputeNormals(base, ff);
      // Fill the garden-edge ring between the 2 m grid and the 4 cm garden grid: the garden grid
      // is 0 at its border and the far grid is 0 within 20 m, so the surfaces meet exactly.
    }
    // Tree line: an irregular wall of foliage around the garden.
    {
      const int obj = mb_.NewObject();
      const double r0 = rng_.Uniform(22, 32);
      const uint32_t seed = Seed();
      Displace d;
      d.amplitude = 1.2f;
      d.frequency = 0.25f;
      d.seed = Seed();
      d.fine_amplitude = 0.3f;
      d.fine_frequency = 1.5f;
      mb_.Grid(1440, 16, bg, Material::kFarTrees, obj, d, [&](float u, float v, V3* p, V3* n) {
        const float ang = u * 2 * static_cast<float>(kPi);
        const float ca = std::cos(ang), sa = std::sin(ang);
        const float r = static_cast<float>(r0 * (1 + 0.25 * Fbm(ca * 1.5f, sa * 1.5f, 0.3f, 2, seed)));
        // Crowns of 4-8 m (high-frequency bumps) on a slowly varying skyline.
        const float crowns = 0.5f + 0.5f * ValueNoise(ang * static_cast<float>(r0) / 5.0f, 0.5f, 0.5f, seed + 9u);
        const float top = 3.0f + 5.0f * (0.5f + 0.5f * Fbm(ca * 4, sa * 4, 1.7f, 3, seed + 5u)) + 3.0f * crowns * crowns;
        // v runs from the ground to the top and then bends inward a little (rounded crowns).
        const float z = -0.5f + v * (top + 0.5f);
        const float inward = v > 0.8f ? (v - 0.8f) * 5 * 2.0f : 0.0f;
        *p = V3(6 + (r - inward) * ca, 6 + (r - inward) * sa, z);
        *n = V3(-ca, -sa, v > 0.8f ? 1.0f : 0.0f).normalized();
      });
    }
    // Buildings in a few directions, in front of the tree line.
    const int buildings = rng_.Int(1, 4);
    for (int b = 0; b < buildings; ++b) {
      const int obj = mb_.NewObject();
      const double ang = rng_.Uniform(0, 2 * kPi), dist = rng_.Uniform(13, 17);
      const V2 c = V2(6, 6) + dist * V2(std::cos(ang), std::sin(ang));
      const float w = static_cast<float>(rng_.Uniform(5, 10)), d = static_cast<float>(rng_.Uniform(4, 7));
      const float h = static_cast<float>(rng_.Uniform(2.5, 5)), roof = static_cast<float>(rng_.Uniform(1, 2.5));
      const float yaw = static_cast<float>(ang + kPi / 2 + rng_.Uniform(-0.3, 0.3));
      const V3 cen(c.x(), c.y(), 0);
      RoundedBox(mb_, cen + V3(0, 0, h / 2), V3(w / 2, d / 2, h / 2), 0, yaw, 2.0f, bg, Material::kBuilding, obj, Displace{});
      auto P = [&](float x, float y, float z) -> V3 { return cen + RotZ(V3(x, y, z), yaw); };
      const float hx = w / 2 + 0.3f, hy = d / 2 + 0.3f;
      mb_.FlatQuad(P(-hx, -hy, h), P(hx, -hy, h), P(hx, 0, h + roof), P(-hx, 0, h + roof), bg, Material::kRoofTile, obj);
      mb_.FlatQuad(P(hx, hy, h), P(-hx, hy, h), P(-hx, 0, h + roof), P(hx, 0, h + roof), bg, Material::kRoofTile, obj);
      mb_.FlatTri(P(w / 2, -d / 2, h), P(w / 2, d / 2, h), P(w / 2, 0, h + roof), bg, Material::kBuilding, obj);
      mb_.FlatTri(P(-w / 2, d / 2, h), P(-w / 2, -d / 2, h), P(-w / 2, 0, h + roof), bg, Material::kBuilding, obj);
    }
  }

  void CheckRouteClearance() const {
    for (const auto& p : L_.route) {
      for (const auto& f : g_.footprints) {
        GEOSEM_CHECK(f.Distance(p) >= 0.45, "garden ", g_.scene, ": the route passes within ", f.Distance(p),
                     " m of a ", f.what, " at (", p.x(), ", ", p.y(), ")");
      }
    }
  }

  std::vector<int> side_kind_;
  std::vector<bool> side_bed_;
  std::vector<double> side_inset_;
  std::vector<int> side_bed_index_;
  std::vector<int> inner_beds_;
  std::vector<int> entrance_sides_;
  std::vector<V2> entrance_points_;
};

}  // namespace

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
