// What lies beyond the borders, and the route's clearance check.
#include "geosem/synth/garden_generator.h"

namespace geosem::synth::garden_detail {

// ---- Background: far ground, a tree line and buildings ----
void GardenGenerator::BuildSurroundings() {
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

void GardenGenerator::CheckRouteClearance() const {
  for (const auto& p : L_.route) {
    for (const auto& f : g_.footprints) {
      GEOSEM_CHECK(f.Distance(p) >= 0.45, "garden ", g_.scene, ": the route passes within ", f.Distance(p),
                   " m of a ", f.what, " at (", p.x(), ", ", p.y(), ")");
    }
  }
}

}  // namespace geosem::synth::garden_detail
