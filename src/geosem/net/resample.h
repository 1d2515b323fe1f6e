// Resampling between image resolution and the network's working resolution (LibTorch-free; the
// same functions serve training and inference, so both see identical inputs).
#pragma once

#include <opencv2/core.hpp>

#include <vector>

#include "geosem/core/image.h"

namespace geosem::net {

// lambda = ln(1 m / z): the network's depth quantity (see model.h).
inline bool ValidDepth(float z) { return z > 0 && z < 1e30f && z == z; }

// RGB resized with area averaging (CV_8UC3).
cv::Mat ResizeRgb(const ImageRgb& rgb, int width, int height);
// Labels / GT depth resized by nearest neighbour (CV_8U / CV_32F; depth keeps 0 = invalid,
// NaN and inf become 0).
cv::Mat ResizeLabels(const LabelImage& labels, int width, int height);
cv::Mat ResizeDepthNearest(const DepthImage& depth, int width, int height);

// Raw depth -> (lambda, mask) at (width, height), validity-aware: mask*lambda and mask are
// area-averaged; a working pixel is valid when at least half of what it covers is valid, and its
// lambda is the mean over the valid part. NaN, inf and z <= 0 are invalid. CV_32F both.
void RawDepthToLambda(const DepthImage& depth, int width, int height, cv::Mat* lambda, cv::Mat* mask);
// The same resampling rule applied to (lambda, mask) maps (used by scale augmentation).
void ResizeLambda(const cv::Mat& lambda, const cv::Mat& mask, int width, int height, cv::Mat* lambda_out,
                  cv::Mat* mask_out);

// The hole prior: (lambda, mask) with the holes filled by the KITTI background interpolation in
// depth (core/depth_fill.h), i.e. each hole takes the farther of its row neighbours; an image
// with no valid pixel gives kCenter everywhere. Dense CV_32F.
cv::Mat FillLambda(const cv::Mat& lambda, const cv::Mat& mask, float center);
// The same for a full-resolution depth map: lambda_fill per pixel (dense).
std::vector<float> FillLambdaFromDepth(const DepthImage& depth, float center);

// Bilinear upsampling of one plane as torch's interpolate does it (align_corners = false: source
// coordinate (dst + 0.5) * src / dst - 0.5, clamped at 0 and at the last row / column),
// evaluated per output pixel inside a caller's loop, so that an upsampled plane needs no pass or
// buffer of its own (the predictor's uncertainty: a separate interpolate of b cost 2 ms per
// 640x480 frame). `src` (src_w x src_h, row-major) must outlive it.
class BilinearPlane {
 public:
  BilinearPlane(const float* src, int src_w, int src_h, int dst_w, int dst_h);
  float At(int x, int y) const {
    const float* r0 = src_ + size_t(y0_[y]) * src_w_;
    const float* r1 = src_ + size_t(y1_[y]) * src_w_;
    const float a = r0[x0_[x]] + lx_[x] * (r0[x1_[x]] - r0[x0_[x]]);
    const float b = r1[x0_[x]] + lx_[x] * (r1[x1_[x]] - r1[x0_[x]]);
    return a + ly_[y] * (b - a);
  }

 private:
  const float* src_;
  int src_w_;
  std::vector<int> x0_, x1_, y0_, y1_;
  std::vector<float> lx_, ly_;
};

}  // namespace geosem::net
