// Stereo depth on a synthetic garden (synth/): the rendered pair's GT depth is exact, so it checks
// the whole chain (cameras and poses as written by synth, rectification detection, matching,
// disparity -> depth) and the conversion on its own.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "geosem/eval/depth_metrics.h"
#include "geosem/stereo/depth.h"
#include "geosem/stereo/factory.h"
#include "geosem/synth/synth.h"

namespace geosem::stereo {
namespace {

const StereoFrame& Garden() {
  static const StereoFrame frame = [] {
    synth::SynthOptions o;
    o.scene = 1;
    o.env = "clear";
    o.frames = 1;
    o.show_progress = false;
    o.write_gt_model = false;
    o.ao_samples = 0;  // no ambient-occlusion rays: cheaper to render, same geometry
    const std::vector<View> views = synth::RenderSyntheticViews(o, {0, 1});
    StereoFrame f;
    for (const auto& v : views) (v.cam == 0 ? f.left : f.right) = v;
    return f;
  }();
  return frame;
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TEST(SynthGarden, PairIsDetectedAsRectified) {
  const auto& f = Garden();
  ASSERT_FALSE(f.left.rgb.empty());
  ASSERT_FALSE(f.right.rgb.empty());
  const auto r = ComputeRectification(f.left.camera, f.left.cam_from_world, f.right.camera, f.right.cam_from_world);
  EXPECT_TRUE(r.already_rectified);
  EXPECT_NEAR(r.baseline_m, 0.03, 1e-6);
}

// The exact disparity of the GT depth, converted back, is the GT depth: checks focal length,
// baseline and sign conventions against the renderer's independent geometry.
TEST(SynthGarden, GtDisparityConvertsBackToGtDepth) {
  const auto& f = Garden();
  const auto r = ComputeRectification(f.left.camera, f.left.cam_from_world, f.right.camera, f.right.cam_from_world);
  const DepthImage& gt = f.left.depth;
  ASSERT_FALSE(gt.empty());
  DisparityImage disp(gt.width(), gt.height(), kInvalidDisparity);
  for (size_t i = 0; i < gt.size(); ++i)
    if (gt.data()[i] > 0) disp.data()[i] = static_cast<float>(f.left.camera.fx * 0.03 / gt.data()[i]);
  const DepthImage back = RectifiedDisparityToLeftDepth(disp, r);
  for (size_t i = 0; i < gt.size(); ++i) {
    if (gt.data()[i] > 0) {
      ASSERT_NEAR(back.data()[i], gt.data()[i], 1e-5 * gt.data()[i]);
    } else {
      ASSERT_EQ(back.data()[i], 0.0f);
    }
  }
}

// SGBM through DepthFromStereo recovers near depth without bias; errors grow with distance (3 cm
// baseline), as the paper says.
TEST(SynthGarden, SgbmDepthMatchesGtNearTheRig) {
  const auto& f = Garden();
  MatcherConfig c;
  c.num_disparities = 64;
  const auto m = CreateMatcher("sgbm", c);
  const DepthImage depth = DepthFromStereo(f, *m);
  const DepthImage& gt = f.left.depth;
  std::vector<double> rel_near, signed_near;
  for (size_t i = 0; i < gt.size(); ++i) {
    const double g = gt.data()[i], p = depth.data()[i];
    if (g < 0.5 || g > 2.0 || !(p > 0)) continue;
    rel_near.push_back(std::abs(p - g) / g);
    signed_near.push_back((p - g) / g);
  }
  ASSERT_GT(rel_near.size(), 10000u);
  // OpenCV's SGBM reads these renders ~0.15 px short (measured: -0.10..-0.18 px at 0.5-8 m; the
  // rendered pair itself warps best at exactly d = f B / z), i.e. about +2% depth at 1-2 m.
  EXPECT_LT(Median(rel_near), 0.04);
  EXPECT_LT(std::abs(Median(signed_near)), 0.04);

  eval::DepthMetricsOptions near, far;
  near.min_depth_m = 0.5;
  near.max_depth_m = 3.0;
  far.min_depth_m = 3.0;
  far.max_depth_m = 10.0;
  const auto mn = eval::EvaluateDepth(depth, gt, near), mf = eval::EvaluateDepth(depth, gt, far);
  EXPECT_LT(mn.abs_rel, 0.06);
  ASSERT_GT(mf.predicted, 1000u);
  EXPECT_GT(mf.rms_m, 3 * mn.rms_m);
}

}  // namespace
}  // namespace geosem::stereo
