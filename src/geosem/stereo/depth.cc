#include "geosem/stereo/depth.h"

#include <cmath>

#include "geosem/core/error.h"
#include "geosem/core/timing.h"

namespace geosem::stereo {

void StereoDepthOptions::Check() const {
  GEOSEM_CHECK(min_depth_m >= 0 && std::isfinite(min_depth_m), "--min-depth (StereoDepthOptions.min_depth_m) must be >= 0 metres, got ", min_depth_m);
  GEOSEM_CHECK(max_depth_m >= 0 && std::isfinite(max_depth_m), "--max-depth (StereoDepthOptions.max_depth_m) must be >= 0 metres (0 = no clip), got ", max_depth_m);
  GEOSEM_CHECK(max_depth_m == 0 || max_depth_m > min_depth_m, "--max-depth (StereoDepthOptions.max_depth_m) must be above --min-depth (",
               min_depth_m, "), got ", max_depth_m);
  rectify.Check();
}

namespace {
inline float Clip(double z, const StereoDepthOptions& o) {
  if (!(z > 0) || !std::isfinite(z)) return 0.0f;
  if (z < o.min_depth_m) return 0.0f;
  if (o.max_depth_m > 0 && z > o.max_depth_m) return 0.0f;
  return static_cast<float>(z);
}
}  // namespace

DepthImage DisparityToDepth(const DisparityImage& disparity, double fx, double baseline_m, double doffs_px,
                            const StereoDepthOptions& options) {
  options.Check();
  GEOSEM_CHECK(fx > 0 && std::isfinite(fx), "DisparityToDepth: focal length must be positive, got ", fx);
  GEOSEM_CHECK(baseline_m > 0 && std::isfinite(baseline_m), "DisparityToDepth: baseline must be positive, got ", baseline_m);
  DepthImage depth(disparity.width(), disparity.height(), 0.0f);
  const double fb = fx * baseline_m;
  for (size_t i = 0; i < disparity.size(); ++i) {
    const float d = disparity.data()[i];
    if (!IsValidDisparity(d)) continue;
    const double den = d + doffs_px;
    if (den > 0) depth.data()[i] = Clip(fb / den, options);
  }
  return depth;
}

DepthImage RectifiedDisparityToLeftDepth(const DisparityImage& rectified_disparity, const StereoRectification& rect,
                                         const StereoDepthOptions& options) {
  options.Check();
  GEOSEM_CHECK(rectified_disparity.SameSize(rect.rectified.width, rect.rectified.height),
               "RectifiedDisparityToLeftDepth: disparity is ", rectified_disparity.width(), "x", rectified_disparity.height(),
               " but the rectified images are ", rect.rectified.width, "x", rect.rectified.height);
  if (rect.already_rectified)
    return DisparityToDepth(rectified_disparity, rect.rectified.fx, rect.baseline_m, rect.doffs_px, options);
  const int w = rect.left.width, h = rect.left.height;
  const int rw = rectified_disparity.width(), rh = rectified_disparity.height();
  DepthImage depth(w, h, 0.0f);
  for (int v = 0; v < h; ++v) {
    float* out = depth.row(v);
    for (int u = 0; u < w; ++u) {
      double ray_z = 1.0;
      const Eigen::Vector2d p = rect.LeftToRectified(u, v, &ray_z);
      if (!(ray_z > 0)) continue;
      const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
      if (x < 0 || y < 0 || x >= rw || y >= rh) continue;
      const float d = rectified_disparity(x, y);
      if (!IsValidDisparity(d)) continue;
      const double z_rect = rect.RectifiedDepth(d);
      if (z_rect > 0) out[u] = Clip(z_rect / ray_z, options);
    }
  }
  return depth;
}

StereoDepthResult ComputeStereoDepth(const StereoFrame& frame, const StereoMatcher& matcher,
                                     const StereoDepthOptions& options, const std::string& where) {
  options.Check();
  const View& l = frame.left;
  const View& r = frame.right;
  GEOSEM_CHECK(!l.rgb.empty(), where, ": left image is empty");
  GEOSEM_CHECK(!r.rgb.empty(), where, ": right image is empty");
  GEOSEM_CHECK(l.rgb.SameSize(r.rgb), where, ": left image is ", l.rgb.width(), "x", l.rgb.height(), " but right image is ",
               r.rgb.width(), "x", r.rgb.height());
  GEOSEM_CHECK(l.rgb.SameSize(l.camera.width, l.camera.height), where, ": left image is ", l.rgb.width(), "x",
               l.rgb.height(), " but its camera is ", l.camera.width, "x", l.camera.height);
  GEOSEM_CHECK(r.rgb.SameSize(r.camera.width, r.camera.height), where, ": right image is ", r.rgb.width(), "x",
               r.rgb.height(), " but its camera is ", r.camera.width, "x", r.camera.height);
  GEOSEM_CHECK(l.rgb.width() >= 16 && l.rgb.height() >= 16, where, ": the image is only ", l.rgb.width(), "x",
               l.rgb.height(), " pixels: too small for stereo matching (at least 16x16; a damaged or wrong image?)");
  StereoDepthResult result;
  result.rectification =
      ComputeRectification(l.camera, l.cam_from_world, r.camera, r.cam_from_world, options.rectify, where);
  const ImageRgb left_rect = RectifyLeft(result.rectification, l.rgb);
  const ImageRgb right_rect = RectifyRight(result.rectification, r.rgb);
  result.disparity = matcher.ComputeRgb(left_rect, right_rect);
  ScopedTimer timer("stereo/disparity_to_depth");
  result.depth = RectifiedDisparityToLeftDepth(result.disparity, result.rectification, options);
  return result;
}

DepthImage DepthFromStereo(const StereoFrame& frame, const StereoMatcher& matcher, const StereoDepthOptions& options,
                           const std::string& where) {
  return ComputeStereoDepth(frame, matcher, options, where).depth;
}

}  // namespace geosem::stereo
