#include "geosem/synth/style.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "geosem/core/error.h"

namespace geosem::synth {

namespace {
uint64_t Mix(uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
// Uniform in [-1, 1] from a lattice point.
float Lattice(uint64_t seed, int x, int y) {
  const uint64_t h = Mix(seed ^ Mix(uint64_t(uint32_t(x)) * 0x100000001b3ull + uint64_t(uint32_t(y))));
  return float(double(h >> 11) / double(1ull << 53)) * 2.f - 1.f;
}
// Smooth value noise at `scale` pixels.
float ValueNoise(uint64_t seed, float x, float y, float scale) {
  const float fx = x / scale, fy = y / scale;
  const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
  float tx = fx - x0, ty = fy - y0;
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  const float a = Lattice(seed, x0, y0), b = Lattice(seed, x0 + 1, y0), c = Lattice(seed, x0, y0 + 1),
              d = Lattice(seed, x0 + 1, y0 + 1);
  return (a * (1 - tx) + b * tx) * (1 - ty) + (c * (1 - tx) + d * tx) * ty;
}
}  // namespace

bool KnownStyle(const std::string& s) { return s == "default" || s == "real2017"; }

void ApplyStyle(const std::string& style, uint64_t seed, ImageRgb* rgb) {
  GEOSEM_CHECK(KnownStyle(style), "synth: --style must be default or real2017, got '", style, "'");
  if (style == "default") return;
  const int W = rgb->width(), H = rgb->height();
  const float cx = 0.5f * (W - 1), cy = 0.5f * (H - 1), rmax = std::sqrt(cx * cx + cy * cy);
  const float s = float(W) / 640.f;  // pattern scales with the image
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      Rgb8& p = (*rgb)(x, y);
      float r = p.r / 255.f, g = p.g / 255.f, b = p.b / 255.f;
      // Texture: low-frequency modulation and fine grain.
      const float tex = 1.f + 0.14f * ValueNoise(seed, float(x), float(y), 22.f * s) +
                        0.06f * ValueNoise(seed ^ 0x51u, float(x), float(y), 5.f * s);
      r *= tex, g *= tex, b *= tex;
      // Warm, yellow cast; weak blues.
      const float r2 = 1.06f * r + 0.05f * g, g2 = 0.03f * r + 0.97f * g + 0.02f * b, b2 = 0.06f * g + 0.78f * b;
      // Lower contrast, darker mid-tones.
      auto tone = [](float v) { return 0.05f + 0.88f * std::pow(std::clamp(v, 0.f, 1.f), 1.2f); };
      // Vignetting.
      const float dx = x - cx, dy = y - cy;
      const float rr = std::sqrt(dx * dx + dy * dy) / rmax;
      const float vig = 1.f - 0.45f * std::pow(rr, 2.2f);
      auto q = [&](float v) { return uint8_t(std::clamp(std::lround(255.f * tone(v) * vig), 0l, 255l)); };
      p = Rgb8{q(r2), q(g2), q(b2)};
    }
  }
}

}  // namespace geosem::synth
