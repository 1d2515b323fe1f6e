// The features inside the garden: trees, gazebos, roses, topiary, benches, pots, boxes.
#include "geosem/synth/garden_generator.h"

namespace geosem::synth::garden_detail {

// ---- garden features ----
void GardenGenerator::BuildFeatures() {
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

void GardenGenerator::Tree(const V2& c, double canopy_radius) {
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

void GardenGenerator::Gazebo(const V2& c, double s) {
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

void GardenGenerator::Rose(const V2& c, double r) {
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

void GardenGenerator::Topiary(const V2& c, double r) {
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

void GardenGenerator::Bench(const V2& c) {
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

void GardenGenerator::Pot(const V2& c, double r) {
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

void GardenGenerator::Box(const V2& c, double s) {
  const int obj = mb_.NewObject();
  const float z = static_cast<float>(Ground(c.x(), c.y())) - 0.02f;
  const Material mat = rng_.Chance(0.5) ? Material::kWood : Material::kStone;
  const float fs = static_cast<float>(s);
  const float hz = fs * static_cast<float>(rng_.Uniform(0.6, 1.0));
  RoundedBox(mb_, V3(c.x(), c.y(), z + hz), V3(fs, fs * static_cast<float>(rng_.Uniform(0.7, 1.0)), hz), 0.01f,
             static_cast<float>(rng_.Uniform(0, kPi)), 0.1f, ClassTable::kObstacle, mat, obj, Displace{});
  AddFootprint(c, c, s * 1.42, "box");
}

}  // namespace geosem::synth::garden_detail
