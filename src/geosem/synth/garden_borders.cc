// The ground (lawn, paths, beds) and the garden's borders: hedges, fences, sheds.
#include "geosem/synth/garden_generator.h"

namespace geosem::synth::garden_detail {

// ---- ground ----
void GardenGenerator::BuildGround() {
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
void GardenGenerator::BuildBorders() {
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

void GardenGenerator::Hedge(const V2& a, const V2& b, double width, double height) {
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

void GardenGenerator::Fence(const V2& a, const V2& b) {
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

void GardenGenerator::Shed(const V2& c, double w, double d) {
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

}  // namespace geosem::synth::garden_detail
