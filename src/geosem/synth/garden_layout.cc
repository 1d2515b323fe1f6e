// The layout, part by part: ground size, the route loop, side paths, border and inner beds
// (each draws from the scene's random stream, in the order PlanLayout calls them).
#include "geosem/synth/garden_generator.h"

namespace geosem::synth::garden_detail {

// The layout, part by part, in this order (each draws from the scene's random stream).
void GardenGenerator::PlanLayout() {
  L_.size = g_.size_m;
  PlanGround();
  const V2 centre = PlanRoute();
  PlanSidePaths(centre);
  PlanBorderBeds();
  PlanInnerBeds();
}

// Ground undulation and the lawn.
void GardenGenerator::PlanGround() {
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
V2 GardenGenerator::PlanRoute() {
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
void GardenGenerator::PlanSidePaths(const V2& centre) {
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
void GardenGenerator::PlanBorderBeds() {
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
void GardenGenerator::PlanInnerBeds() {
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

Material GardenGenerator::PickBedMaterial() {
  const double r = rng_.Uniform();
  return r < 0.5 ? Material::kSoil : (r < 0.75 ? Material::kMulch : Material::kGravel);
}

bool GardenGenerator::BedClearOfPaths(const Bed& b) const {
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

bool GardenGenerator::BedClearOfBeds(const Bed& b) const {
  for (const auto& o : L_.beds)
    if ((o.center - b.center).norm() < o.half.maxCoeff() + b.half.maxCoeff() + 0.3) return false;
  return true;
}

}  // namespace geosem::synth::garden_detail
