#include "geosem/stereo/rectify.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Geometry>
#include <cmath>

#include "geosem/core/error.h"
#include "geosem/core/timing.h"

namespace geosem::stereo {

void RectifyOptions::Check() const {
  GEOSEM_CHECK(rotation_tol_rad >= 0 && std::isfinite(rotation_tol_rad), "RectifyOptions.rotation_tol_rad: expected >= 0, got ", rotation_tol_rad);
  GEOSEM_CHECK(intrinsics_tol_px >= 0 && std::isfinite(intrinsics_tol_px), "RectifyOptions.intrinsics_tol_px: expected >= 0, got ", intrinsics_tol_px);
  GEOSEM_CHECK(offaxis_tol >= 0 && std::isfinite(offaxis_tol), "RectifyOptions.offaxis_tol: expected >= 0, got ", offaxis_tol);
  GEOSEM_CHECK((alpha >= 0 && alpha <= 1) || alpha == -1, "RectifyOptions.alpha: expected -1 or 0..1, got ", alpha);
}

Rigid3d RightFromLeft(const Rigid3d& left_cam_from_world, const Rigid3d& right_cam_from_world) {
  return right_cam_from_world * left_cam_from_world.Inverse();
}

bool IsRectifiedPair(const PinholeCamera& left, const PinholeCamera& right, const Rigid3d& right_from_left,
                     const RectifyOptions& o) {
  if (left.width != right.width || left.height != right.height) return false;
  if (std::abs(left.fx - right.fx) > o.intrinsics_tol_px || std::abs(left.fy - right.fy) > o.intrinsics_tol_px ||
      std::abs(left.cy - right.cy) > o.intrinsics_tol_px)
    return false;
  const double angle = Eigen::AngleAxisd(right_from_left.rotation).angle();
  if (std::abs(angle) > o.rotation_tol_rad) return false;
  const Eigen::Vector3d c = right_from_left.Inverse().translation;  // right centre in the left frame
  const double b = c.norm();
  if (!(b > 0) || c.x() <= 0) return false;
  return std::abs(c.y()) <= o.offaxis_tol * b && std::abs(c.z()) <= o.offaxis_tol * b;
}

Eigen::Vector2d StereoRectification::LeftToRectified(double u, double v, double* ray_z) const {
  if (already_rectified) {
    if (ray_z) *ray_z = 1.0;
    return {u, v};
  }
  const Eigen::Vector3d ray((u - left.cx) / left.fx, (v - left.cy) / left.fy, 1.0);
  const Eigen::Vector3d p = rect_from_left * ray;
  if (ray_z) *ray_z = p.z();
  return {rectified.fx * p.x() / p.z() + rectified.cx, rectified.fy * p.y() / p.z() + rectified.cy};
}

Eigen::Vector2d StereoRectification::RightToRectified(double u, double v) const {
  if (already_rectified) return {u, v};
  const Eigen::Vector3d ray((u - right.cx) / right.fx, (v - right.cy) / right.fy, 1.0);
  const Eigen::Vector3d p = rect_from_right * ray;
  return {rectified.fx * p.x() / p.z() + rectified.cx + doffs_px, rectified.fy * p.y() / p.z() + rectified.cy};
}

StereoRectification ComputeRectification(const PinholeCamera& left, const Rigid3d& left_cam_from_world,
                                         const PinholeCamera& right, const Rigid3d& right_cam_from_world,
                                         const RectifyOptions& options, const std::string& where) {
  options.Check();
  left.Check(where + " (left camera)");
  right.Check(where + " (right camera)");
  GEOSEM_CHECK(left.width == right.width && left.height == right.height, where, ": left image is ", left.width, "x",
               left.height, " but right image is ", right.width, "x", right.height);
  const Rigid3d right_from_left = RightFromLeft(left_cam_from_world, right_cam_from_world);
  const Eigen::Vector3d right_centre = right_from_left.Inverse().translation;
  const double baseline = right_centre.norm();
  GEOSEM_CHECK(baseline > 1e-9 && std::isfinite(baseline), where, ": zero baseline (the two cameras coincide)");

  StereoRectification r;
  r.left = left;
  r.right = right;
  r.baseline_m = baseline;
  if (!options.force && IsRectifiedPair(left, right, right_from_left, options)) {
    r.already_rectified = true;
    r.rectified = left;
    r.doffs_px = right.cx - left.cx;
    return r;
  }
  GEOSEM_CHECK(std::abs(right_centre.z()) < std::hypot(right_centre.x(), right_centre.y()), where,
               ": baseline is mostly along the optical axis (right camera centre in the left frame ",
               right_centre.transpose(), "): one camera is in front of the other, not beside it; stereo needs a sideways baseline");
  GEOSEM_CHECK(std::abs(right_centre.x()) > std::abs(right_centre.y()), where,
               ": baseline is mostly vertical (right camera centre in the left frame ", right_centre.transpose(),
               "); geosem rectifies horizontal pairs only");
  ScopedTimer timer("stereo/rectify_setup");
  r.already_rectified = false;
  cv::Mat K1, K2, R, T;
  cv::eigen2cv(left.K(), K1);
  cv::eigen2cv(right.K(), K2);
  const Eigen::Matrix3d Re = right_from_left.R();
  const Eigen::Vector3d Te = right_from_left.translation;
  cv::eigen2cv(Re, R);
  cv::eigen2cv(Te, T);
  const cv::Size size(left.width, left.height);
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K1, cv::noArray(), K2, cv::noArray(), size, R, T, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY,
                    options.alpha, size);
  GEOSEM_CHECK(std::abs(P2.at<double>(1, 3)) < 1e-9 * std::abs(P2.at<double>(0, 3)) + 1e-12, where,
               ": OpenCV chose a vertical rectification; geosem rectifies horizontal pairs only");
  GEOSEM_CHECK(P2.at<double>(0, 3) < 0, where,
               ": the right camera is to the left of the left camera (swap --left and --right or the cameras)");
  Eigen::Matrix3d R1e, R2e;
  cv::cv2eigen(R1, R1e);
  cv::cv2eigen(R2, R2e);
  r.rect_from_left = R1e;
  r.rect_from_right = R2e;
  r.rectified = PinholeCamera(P1.at<double>(0, 0), P1.at<double>(1, 1), P1.at<double>(0, 2), P1.at<double>(1, 2),
                              left.width, left.height);
  r.doffs_px = P2.at<double>(0, 2) - P1.at<double>(0, 2);
  r.baseline_m = -P2.at<double>(0, 3) / P2.at<double>(0, 0);

  auto make_maps = [&](const cv::Mat& K, const cv::Mat& Rr, const cv::Mat& P, ImageF* mx, ImageF* my) {
    *mx = ImageF(left.width, left.height);
    *my = ImageF(left.width, left.height);
    cv::Mat cx(left.height, left.width, CV_32FC1, mx->data());
    cv::Mat cy(left.height, left.width, CV_32FC1, my->data());
    cv::Mat ox, oy;
    cv::initUndistortRectifyMap(K, cv::noArray(), Rr, P, size, CV_32FC1, ox, oy);
    ox.copyTo(cx);
    oy.copyTo(cy);
  };
  make_maps(K1, R1, P1, &r.left_map_x, &r.left_map_y);
  make_maps(K2, R2, P2, &r.right_map_x, &r.right_map_y);
  return r;
}

namespace {
ImageRgb Remap(const ImageRgb& image, const ImageF& mx, const ImageF& my) {
  GEOSEM_CHECK(image.SameSize(mx), "rectify: image is ", image.width(), "x", image.height(), " but the rectification is for ",
               mx.width(), "x", mx.height());
  ImageRgb out(mx.width(), mx.height());
  cv::Mat src(image.height(), image.width(), CV_8UC3, const_cast<Rgb8*>(image.data()));
  cv::Mat dst(out.height(), out.width(), CV_8UC3, out.data());
  cv::Mat cx(mx.height(), mx.width(), CV_32FC1, const_cast<float*>(mx.data()));
  cv::Mat cy(my.height(), my.width(), CV_32FC1, const_cast<float*>(my.data()));
  cv::remap(src, dst, cx, cy, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return out;
}
}  // namespace

ImageRgb RectifyLeft(const StereoRectification& rect, const ImageRgb& image) {
  if (rect.already_rectified) return image;
  ScopedTimer timer("stereo/remap");
  return Remap(image, rect.left_map_x, rect.left_map_y);
}

ImageRgb RectifyRight(const StereoRectification& rect, const ImageRgb& image) {
  if (rect.already_rectified) return image;
  ScopedTimer timer("stereo/remap");
  return Remap(image, rect.right_map_x, rect.right_map_y);
}

}  // namespace geosem::stereo
