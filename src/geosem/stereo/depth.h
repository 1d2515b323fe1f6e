// Disparity -> metric z-depth in the LEFT camera's own (unrectified) image, and the one-call
// DepthFromStereo: rectify if needed, match, convert.
//
// Depth maps follow geosem's convention: z-depth in metres, float32, 0 = invalid.
#pragma once

#include <string>

#include "geosem/core/image.h"
#include "geosem/core/frame.h"
#include "geosem/stereo/matcher.h"
#include "geosem/stereo/rectify.h"

namespace geosem::stereo {

struct StereoDepthOptions {
  double min_depth_m = 0.0;  // depths below become invalid (0); 0 = no lower clip
  double max_depth_m = 0.0;  // depths above become invalid (0); 0 = no upper clip
  RectifyOptions rectify;    // how the pair is rectified (and when it counts as already rectified)

  void Check() const;  // throws geosem::Error naming the bad field
};

// Depth from a disparity map of an already rectified pair: Z = fx * baseline / (d + doffs_px);
// invalid disparities and d + doffs <= 0 give 0, as do depths outside the clip range.
DepthImage DisparityToDepth(const DisparityImage& disparity, double fx, double baseline_m, double doffs_px = 0.0,
                            const StereoDepthOptions& options = {});

// Depth in the original left image from the disparity of the rectified pair: for each original
// left pixel, its rectified position (nearest rectified pixel) gives a disparity, the rectified
// depth Z_rect, and the original z = Z_rect / ray_z (the 3D point expressed back in the original
// left camera frame). Pixels that fall outside the rectified image or have no disparity get 0.
DepthImage RectifiedDisparityToLeftDepth(const DisparityImage& rectified_disparity, const StereoRectification& rect,
                                         const StereoDepthOptions& options = {});

// Everything DepthFromStereo computes, for callers that want the pieces.
struct StereoDepthResult {
  StereoRectification rectification;
  DisparityImage disparity;  // in the rectified left image (= the left image when already rectified)
  DepthImage depth;          // z-depth in the original left image, 0 = invalid
};

// Rectifies the frame's pair (ComputeRectification), matches it with `matcher` (ComputeRgb) and
// converts to depth in the left camera. Throws geosem::Error on images of different sizes, empty
// images, images whose size differs from their cameras, or an unusable pair geometry.
// Thread safe if the matcher is.
StereoDepthResult ComputeStereoDepth(const StereoFrame& frame, const StereoMatcher& matcher,
                                     const StereoDepthOptions& options = {}, const std::string& where = "stereo frame");
DepthImage DepthFromStereo(const StereoFrame& frame, const StereoMatcher& matcher,
                           const StereoDepthOptions& options = {}, const std::string& where = "stereo frame");

}  // namespace geosem::stereo
