// Rectification and disparity -> depth on analytic scenes with exact ground truth: a textured
// slanted plane rendered by ray casting into a left camera and a slightly rotated right camera
// with different intrinsics.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

#include "geosem/stereo/depth.h"
#include "geosem/stereo/factory.h"
#include "geosem/stereo/rectify.h"

namespace geosem::stereo {
namespace {

// The scene: the plane n . X = c in world coordinates (world = left camera frame at rest).
struct Plane {
  Eigen::Vector3d n = Eigen::Vector3d(-0.25, 0.1, 1.0).normalized();
  double c = 3.0;  // distance along n
  // Ray from `origin` along `dir` (world): hit distance t, or -1.
  double Hit(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const {
    const double den = n.dot(dir);
    if (std::abs(den) < 1e-12) return -1;
    return (c - n.dot(origin)) / den;
  }
};

// Smooth value noise (lattice hash, smoothstep interpolation) summed over octaves: a texture on
// world (x, y) that SGBM can match.
double Lattice(int i, int j, int seed) {
  uint32_t h = static_cast<uint32_t>(i) * 73856093u ^ static_cast<uint32_t>(j) * 19349663u ^ static_cast<uint32_t>(seed) * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return (h & 0xffff) / 65535.0;
}
double Noise(double x, double y, int seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int i = static_cast<int>(fx), j = static_cast<int>(fy);
  auto s = [](double t) { return t * t * (3 - 2 * t); };
  const double tx = s(x - fx), ty = s(y - fy);
  const double a = Lattice(i, j, seed), b = Lattice(i + 1, j, seed), c = Lattice(i, j + 1, seed), d = Lattice(i + 1, j + 1, seed);
  return (a * (1 - tx) + b * tx) * (1 - ty) + (c * (1 - tx) + d * tx) * ty;
}
Rgb8 Texture(const Eigen::Vector3d& p) {
  auto channel = [&](int seed) {
    double v = 0.5 * Noise(p.x() * 25, p.y() * 25, seed) + 0.3 * Noise(p.x() * 60, p.y() * 60, seed + 7) +
               0.2 * Noise(p.x() * 8, p.y() * 8, seed + 13);
    return static_cast<uint8_t>(std::clamp(v * 255.0, 0.0, 255.0));
  };
  return Rgb8{channel(1), channel(2), channel(3)};
}

// Renders the plane into a camera; also returns its z-depth.
ImageRgb Render(const PinholeCamera& cam, const Rigid3d& cam_from_world, const Plane& plane, DepthImage* depth = nullptr) {
  ImageRgb img(cam.width, cam.height);
  if (depth) *depth = DepthImage(cam.width, cam.height, 0.0f);
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d origin = world_from_cam.translation;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      // 2x2 supersampling against aliasing.
      int r = 0, g = 0, b = 0;
      for (int s = 0; s < 4; ++s) {
        const double du = (s % 2) * 0.5 - 0.25, dv = (s / 2) * 0.5 - 0.25;
        const Eigen::Vector3d dir = world_from_cam.rotation * cam.Unproject(u + du, v + dv, 1.0);
        const double t = plane.Hit(origin, dir);
        const Rgb8 c = t > 0 ? Texture(origin + t * dir) : Rgb8{};
        r += c.r, g += c.g, b += c.b;
      }
      img(u, v) = Rgb8{uint8_t(r / 4), uint8_t(g / 4), uint8_t(b / 4)};
      if (depth) {
        const Eigen::Vector3d dir = world_from_cam.rotation * cam.Unproject(u, v, 1.0);
        const double t = plane.Hit(origin, dir);
        if (t > 0) (*depth)(u, v) = static_cast<float>(t);  // z-depth: dir has camera z = 1
      }
    }
  return img;
}

Rigid3d Rotation(double rx_deg, double ry_deg, double rz_deg) {
  const double k = M_PI / 180;
  const Eigen::Quaterniond q = Eigen::AngleAxisd(rz_deg * k, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(ry_deg * k, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(rx_deg * k, Eigen::Vector3d::UnitX());
  return Rigid3d(q, Eigen::Vector3d::Zero());
}

// A non-rectified rig: left camera = world; right camera to the right, rotated by about a
// degree, 15 cm away, with 2% longer focal length and a shifted principal point.
const Eigen::Vector3d kRightCentre(0.15, 0.004, -0.003);
struct Rig {
  PinholeCamera left{300, 300, 159.5, 119.5, 320, 240};
  PinholeCamera right{306, 306, 163.0, 117.0, 320, 240};
  Rigid3d left_cam_from_world;
  Rigid3d right_cam_from_world;
  Rig() {
    // right_from_left: rotate, then the right centre sits at kRightCentre in the left frame.
    const Rigid3d rot = Rotation(0.6, -1.0, 0.8);
    right_cam_from_world = Rigid3d(rot.rotation, -(rot.rotation * kRightCentre));
  }
};

TEST(Rectify, DetectsAlreadyRectifiedPairs) {
  const PinholeCamera cam(300, 300, 159.5, 119.5, 320, 240);
  const Rigid3d left;  // identity
  const Rigid3d right(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.03, 0, 0));  // centre at +3 cm x
  EXPECT_TRUE(IsRectifiedPair(cam, cam, RightFromLeft(left, right)));
  const auto r = ComputeRectification(cam, left, cam, right);
  EXPECT_TRUE(r.already_rectified);
  EXPECT_NEAR(r.baseline_m, 0.03, 1e-12);
  // Same rig moved and turned in the world: still rectified (only the relative pose matters).
  const Rigid3d move(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())), Eigen::Vector3d(1, -2, 0.5));
  EXPECT_TRUE(IsRectifiedPair(cam, cam, RightFromLeft(left * move, right * move)));
  // A slight rotation, a vertical offset, a different focal length, or the right camera on the left: not rectified.
  EXPECT_FALSE(IsRectifiedPair(cam, cam, RightFromLeft(left, Rotation(0, 0.01, 0) * right)));
  EXPECT_FALSE(IsRectifiedPair(cam, cam, RightFromLeft(left, Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.03, 0.001, 0)))));
  PinholeCamera other = cam;
  other.fx = 301;
  EXPECT_FALSE(IsRectifiedPair(cam, other, RightFromLeft(left, right)));
  EXPECT_FALSE(IsRectifiedPair(cam, cam, RightFromLeft(left, Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.03, 0, 0)))));
}

TEST(Rectify, EpipolarLinesBecomeRows) {
  const Rig rig;
  const auto r = ComputeRectification(rig.left, rig.left_cam_from_world, rig.right, rig.right_cam_from_world);
  ASSERT_FALSE(r.already_rectified);
  EXPECT_NEAR(r.baseline_m, kRightCentre.norm(), 1e-9);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(-0.8, 0.8), uz(1.0, 8.0);
  int checked = 0;
  for (int i = 0; i < 500; ++i) {
    const double z = uz(rng);
    const Eigen::Vector3d p_world(ux(rng) * z * 0.5, ux(rng) * z * 0.4, z);
    const Eigen::Vector3d pl = rig.left_cam_from_world * p_world, pr = rig.right_cam_from_world * p_world;
    const Eigen::Vector2d ul = rig.left.Project(pl), ur = rig.right.Project(pr);
    if (!rig.left.InImage(ul.x(), ul.y()) || !rig.right.InImage(ur.x(), ur.y())) continue;
    double ray_z = 0;
    const Eigen::Vector2d rl = r.LeftToRectified(ul.x(), ul.y(), &ray_z), rr = r.RightToRectified(ur.x(), ur.y());
    EXPECT_NEAR(rl.y(), rr.y(), 1e-6);  // same row
    // The disparity gives back the depth: rectified Z, and the original z = Z_rect / ray_z.
    const double d = rl.x() - rr.x();
    const double z_rect = r.RectifiedDepth(d);
    EXPECT_NEAR(z_rect / ray_z, pl.z(), 1e-6 * pl.z());
    ++checked;
  }
  EXPECT_GT(checked, 200);
}

TEST(Rectify, RemapTablesInvertLeftToRectified) {
  const Rig rig;
  const auto r = ComputeRectification(rig.left, rig.left_cam_from_world, rig.right, rig.right_cam_from_world);
  for (int y = 10; y < 240; y += 37)
    for (int x = 10; x < 320; x += 41) {
      const Eigen::Vector2d back = r.LeftToRectified(r.left_map_x(x, y), r.left_map_y(x, y));
      EXPECT_NEAR(back.x(), x, 1e-3);
      EXPECT_NEAR(back.y(), y, 1e-3);
    }
  // alpha = 1 keeps every original left pixel inside the rectified image.
  for (double u : {0.0, 319.0})
    for (double v : {0.0, 239.0}) {
      const Eigen::Vector2d p = r.LeftToRectified(u, v);
      EXPECT_GE(p.x(), -0.5);
      EXPECT_LE(p.x(), 319.5);
      EXPECT_GE(p.y(), -0.5);
      EXPECT_LE(p.y(), 239.5);
    }
}

// The whole chain on rendered images: rectify, SGBM, disparity -> depth in the original left
// image, against the plane's exact depth.
TEST(DepthFromStereo, RecoversPlaneDepthThroughRectification) {
  const Rig rig;
  const Plane plane;
  StereoFrame frame;
  DepthImage gt;
  frame.left.rgb = Render(rig.left, rig.left_cam_from_world, plane, &gt);
  frame.left.camera = rig.left;
  frame.left.cam_from_world = rig.left_cam_from_world;
  frame.right.rgb = Render(rig.right, rig.right_cam_from_world, plane);
  frame.right.camera = rig.right;
  frame.right.cam_from_world = rig.right_cam_from_world;

  MatcherConfig config;
  config.num_disparities = 48;
  config.sgbm = SgbmOptions::Reference();
  const auto matcher = CreateMatcher("sgbm", config);
  const StereoDepthResult res = ComputeStereoDepth(frame, *matcher);
  ASSERT_FALSE(res.rectification.already_rectified);
  size_t valid = 0, good = 0, total = 0;
  std::vector<double> rel, signed_rel;
  for (int v = 0; v < gt.height(); ++v)
    for (int u = 56; u < gt.width(); ++u) {  // the left border has no match (disparity range)
      if (!(gt(u, v) > 0)) continue;
      ++total;
      const float z = res.depth(u, v);
      if (!(z > 0)) continue;
      ++valid;
      const double e = std::abs(z - gt(u, v)) / gt(u, v);
      rel.push_back(e);
      signed_rel.push_back((z - gt(u, v)) / gt(u, v));
      if (e < 0.05) ++good;
    }
  ASSERT_GT(valid, total * 0.8);
  std::nth_element(signed_rel.begin(), signed_rel.begin() + signed_rel.size() / 2, signed_rel.end());
  EXPECT_LT(std::abs(signed_rel[signed_rel.size() / 2]), 0.003);  // no bias: the geometry is right
  std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
  EXPECT_LT(rel[rel.size() / 2], 0.015);  // median relative error (SGBM's sub-pixel noise on a slanted plane)
  EXPECT_GT(double(good) / valid, 0.9);

  // Without rectification (pretending the pair is rectified) the same matcher does much worse.
  StereoFrame fake = frame;
  fake.right.camera = rig.left;
  fake.right.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-kRightCentre.norm(), 0, 0));
  const DepthImage naive = DepthFromStereo(fake, *matcher);
  size_t naive_good = 0;
  for (int v = 0; v < gt.height(); ++v)
    for (int u = 56; u < gt.width(); ++u)
      if (gt(u, v) > 0 && naive(u, v) > 0 && std::abs(naive(u, v) - gt(u, v)) < 0.05 * gt(u, v)) ++naive_good;
  EXPECT_LT(naive_good, good / 2);
}

// Disparity -> depth against an analytic plane, exact disparities (no matcher involved).
TEST(DisparityToDepth, AnalyticPlaneRectifiedAndThroughRectification) {
  const Plane plane;
  // Rectified pair with doffs (Middlebury-style): Z = f B / (d + doffs).
  const PinholeCamera cam(300, 300, 159.5, 119.5, 320, 240);
  const double baseline = 0.12, doffs = 4.5;
  DisparityImage disp(320, 240, kInvalidDisparity);
  DepthImage gt(320, 240, 0.0f);
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) {
      const double z = plane.Hit(Eigen::Vector3d::Zero(), cam.Unproject(u, v, 1.0));
      gt(u, v) = static_cast<float>(z);
      if (u % 7 != 3) disp(u, v) = static_cast<float>(cam.fx * baseline / z - doffs);  // every 7th column missing
    }
  const DepthImage depth = DisparityToDepth(disp, cam.fx, baseline, doffs);
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) {
      if (u % 7 == 3) {
        EXPECT_EQ(depth(u, v), 0.0f);
      } else {
        EXPECT_NEAR(depth(u, v), gt(u, v), 1e-5 * gt(u, v));
      }
    }
  // Clipping.
  StereoDepthOptions clip;
  clip.max_depth_m = 3.0;
  const DepthImage clipped = DisparityToDepth(disp, cam.fx, baseline, doffs, clip);
  for (size_t i = 0; i < clipped.size(); ++i) EXPECT_LE(clipped.data()[i], 3.0f);

  // Through a rectification: the exact rectified disparity of the plane, mapped back.
  const Rig rig;
  const auto r = ComputeRectification(rig.left, rig.left_cam_from_world, rig.right, rig.right_cam_from_world);
  DisparityImage rdisp(320, 240, kInvalidDisparity);
  const Eigen::Matrix3d left_from_rect = r.rect_from_left.transpose();
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const Eigen::Vector3d ray_rect((x - r.rectified.cx) / r.rectified.fx, (y - r.rectified.cy) / r.rectified.fy, 1.0);
      const double t = plane.Hit(Eigen::Vector3d::Zero(), left_from_rect * ray_rect);  // Z_rect (ray_rect.z = 1)
      if (t > 0) rdisp(x, y) = static_cast<float>(r.rectified.fx * r.baseline_m / t - r.doffs_px);
    }
  DepthImage gt_left;
  Render(rig.left, rig.left_cam_from_world, plane, &gt_left);
  const DepthImage back = RectifiedDisparityToLeftDepth(rdisp, r);
  size_t n = 0;
  double max_rel = 0;
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) {
      if (!(back(u, v) > 0)) continue;
      ++n;
      max_rel = std::max(max_rel, std::abs(back(u, v) - gt_left(u, v)) / double(gt_left(u, v)));
    }
  EXPECT_EQ(n, 320u * 240u);  // alpha = 1: every left pixel has a rectified position
  EXPECT_LT(max_rel, 0.005);  // nearest-pixel sampling of a slanted plane
}

TEST(Rectify, RejectsUnusableGeometry) {
  const PinholeCamera cam(300, 300, 159.5, 119.5, 320, 240);
  const Rigid3d id;
  EXPECT_THROW(ComputeRectification(cam, id, cam, id), Error);  // zero baseline
  const Rigid3d vertical(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, -0.1, 0));
  auto message = [&](const Rigid3d& right) {
    try {
      ComputeRectification(cam, id, cam, right);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(vertical).find("baseline is mostly vertical"), std::string::npos);
  // One camera in front of the other: named as such, not as a vertical baseline.
  const Rigid3d forward(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -0.1));
  EXPECT_NE(message(forward).find("mostly along the optical axis"), std::string::npos) << message(forward);
  const Rigid3d swapped = Rotation(0, 0.5, 0) * Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1, 0, 0));
  EXPECT_THROW(ComputeRectification(cam, id, cam, swapped), Error);  // right camera on the left
  PinholeCamera small = cam;
  small.width = 300;
  EXPECT_THROW(ComputeRectification(cam, id, small, Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.1, 0, 0))), Error);
  StereoFrame frame;
  frame.left.camera = frame.right.camera = cam;
  frame.right.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.1, 0, 0));
  frame.left.rgb = ImageRgb(320, 240);
  const auto matcher = CreateMatcher("sgbm");
  EXPECT_THROW(DepthFromStereo(frame, *matcher), Error);  // empty right image
  frame.right.rgb = ImageRgb(320, 200);
  EXPECT_THROW(DepthFromStereo(frame, *matcher), Error);  // different sizes
}

}  // namespace
}  // namespace geosem::stereo
