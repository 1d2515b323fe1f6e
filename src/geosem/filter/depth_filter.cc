#include "geosem/filter/depth_filter.h"

#include <cmath>
#include <sstream>
#include <vector>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"

namespace geosem::filter {

namespace {

inline bool Valid(float d) { return d > 0 && std::isfinite(d); }

// Derivative along one axis from the two neighbours a (before) and b (after) of c.
inline float Derivative(float a, float c, float b, bool va, bool vb) {
  if (va && vb) return 0.5f * (b - a);
  if (vb) return b - c;
  if (va) return c - a;
  return 0.0f;
}

}  // namespace

DepthFilterOptions DepthFilterOptions::Preset(const std::string& name, double gradient, int radius) {
  DepthFilterOptions o;
  if (name == "none") return o;
  if (name == "gradient") {
    o.max_relative_gradient = gradient;
    return o;
  }
  if (name == "erosion") {
    o.max_relative_gradient = gradient;
    o.erosion_radius = radius;
    return o;
  }
  Fail("--filter expects none, gradient or erosion, got '", name, "'");
}

void DepthFilterOptions::Check() const {
  GEOSEM_CHECK(std::isfinite(max_relative_gradient) && max_relative_gradient >= 0,
               "--gradient must be >= 0 (0 = off), got ", max_relative_gradient);
  GEOSEM_CHECK(erosion_radius >= 0 && erosion_radius <= 50, "--erosion-radius must be in 0..50 pixels, got ",
               erosion_radius);
  GEOSEM_CHECK(std::isfinite(max_stereo_disagreement) && max_stereo_disagreement >= 0 && max_stereo_disagreement < 1,
               "--stereo-agreement must be in [0, 1) (relative; 0 = off), got ", max_stereo_disagreement);
}

std::string DepthFilterOptions::ToString() const {
  std::ostringstream os;
  os << "remove_background=" << (remove_background ? 1 : 0) << " max_relative_gradient=" << max_relative_gradient
     << " erosion_radius=" << erosion_radius << " require_stereo_support=" << (require_stereo_support ? 1 : 0);
  if (max_stereo_disagreement > 0) os << " max_stereo_disagreement=" << max_stereo_disagreement;
  return os.str();
}

Image<float> RelativeDepthGradient(const DepthImage& depth) {
  const int W = depth.width(), H = depth.height();
  Image<float> g(W, H, 0.0f);
  for (int y = 0; y < H; ++y) {
    const float* r = depth.row(y);
    const float* up = y > 0 ? depth.row(y - 1) : nullptr;
    const float* dn = y + 1 < H ? depth.row(y + 1) : nullptr;
    float* out = g.row(y);
    for (int x = 0; x < W; ++x) {
      const float c = r[x];
      if (!Valid(c)) continue;
      const float l = x > 0 ? r[x - 1] : 0.f, rr = x + 1 < W ? r[x + 1] : 0.f;
      const float u = up ? up[x] : 0.f, d = dn ? dn[x] : 0.f;
      const float gx = Derivative(l, c, rr, Valid(l), Valid(rr));
      const float gy = Derivative(u, c, d, Valid(u), Valid(d));
      out[x] = std::sqrt(gx * gx + gy * gy) / c;
    }
  }
  return g;
}

FilterStats FilterDepth(DepthImage* depth, const LabelImage* labels, const DepthFilterOptions& options,
                        const DepthImage* raw) {
  options.Check();
  GEOSEM_CHECK(depth != nullptr, "FilterDepth: null depth");
  const int W = depth->width(), H = depth->height();
  const bool use_labels = options.remove_background && labels != nullptr && !labels->empty();
  if (use_labels)
    GEOSEM_CHECK(labels->SameSize(*depth), "depth filter: label image is ", labels->width(), "x", labels->height(),
                 ", depth map is ", W, "x", H);
  FilterStats st;
  st.pixels = depth->size();
  // 0 = keep, 1 = invalid input, 2 = background, 3 = gradient, 4 = no stereo support or
  // disagreeing stereo (all seeds of the erosion).
  std::vector<uint8_t> removed(depth->size(), 0);
  float* d = depth->data();
  for (size_t i = 0; i < depth->size(); ++i)
    if (!Valid(d[i])) {
      removed[i] = 1;
      ++st.invalid_input;
    }
  if (use_labels) {
    const uint8_t* l = labels->data();
    for (size_t i = 0; i < depth->size(); ++i)
      if (!removed[i] && ClassTable::ToChallengeId(l[i]) == ClassTable::kBackground) {
        removed[i] = 2;
        ++st.removed_background;
      }
  }
  if (options.max_relative_gradient > 0) {
    // The gradient is taken on the input depth (Background pixels included: a tree against the
    // sky is a discontinuity whatever the sky's depth).
    const Image<float> g = RelativeDepthGradient(*depth);
    const float t = static_cast<float>(options.max_relative_gradient);
    for (size_t i = 0; i < depth->size(); ++i)
      if (!removed[i] && g.data()[i] > t) {
        removed[i] = 3;
        ++st.removed_gradient;
      }
  }
  const bool agreement = options.max_stereo_disagreement > 0;
  if ((options.require_stereo_support || agreement) && raw != nullptr && !raw->empty()) {
    GEOSEM_CHECK(raw->SameSize(*depth), "depth filter: raw depth is ", raw->width(), "x", raw->height(),
                 ", depth map is ", W, "x", H);
    const float* r = raw->data();
    const float t = static_cast<float>(options.max_stereo_disagreement);
    for (size_t i = 0; i < depth->size(); ++i) {
      if (removed[i]) continue;
      if (!Valid(r[i])) {
        if (options.require_stereo_support) {
          removed[i] = 4;
          ++st.removed_unsupported;
        }
      } else if (agreement && std::fabs(d[i] - r[i]) > t * r[i]) {
        removed[i] = 4;
        ++st.removed_disagreeing;
      }
    }
  }
  std::vector<uint8_t> eroded;
  if (options.erosion_radius > 0) {
    const int R = options.erosion_radius;
    // Disc offsets; a pixel is removed if any seed lies within the disc around it.
    std::vector<std::pair<int, int>> disc;
    for (int dy = -R; dy <= R; ++dy)
      for (int dx = -R; dx <= R; ++dx)
        if (dx * dx + dy * dy <= R * R && (dx || dy)) disc.emplace_back(dx, dy);
    eroded.assign(depth->size(), 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const size_t i = static_cast<size_t>(y) * W + x;
        if (removed[i]) continue;
        for (const auto& [dx, dy] : disc) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= W || yy >= H) continue;
          if (removed[static_cast<size_t>(yy) * W + xx]) {
            eroded[i] = 1;
            break;
          }
        }
      }
  }
  for (size_t i = 0; i < depth->size(); ++i) {
    if (removed[i] || (!eroded.empty() && eroded[i])) {
      if (!removed[i]) ++st.removed_erosion;
      d[i] = 0.0f;
    } else {
      ++st.kept;
    }
  }
  return st;
}

}  // namespace geosem::filter
