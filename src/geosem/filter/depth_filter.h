// Depth filters applied to a predicted depth map before fusion (the paper's Sec. 3.3): they set
// removed pixels to 0 (invalid), so the integrator never fuses them.
//
//  1. Background: pixels whose class is Background (ClassTable::kBackground, sky and everything
//     beyond the garden) are removed; the network's depth there is a guess, not a surface.
//  2. Gradient: pixels on depth discontinuities are removed. The gradient is measured relative
//     to depth, so one threshold works at every range:
//         g(x, y) = sqrt(gx^2 + gy^2) / d(x, y),
//         gx = (d(x+1, y) - d(x-1, y)) / 2   (central difference, in metres per pixel; one-sided
//                                            where a neighbour is invalid or off the image; 0
//                                            where both are),  gy likewise along y.
//     A pixel is removed when g > max_relative_gradient (the paper's 0.05). For a plane at depth
//     d seen at angle theta from its normal, g = tan(theta) / f (f the focal length in pixels):
//     with f = 457 px, 0.05 removes only surfaces seen within 2.5 degrees of grazing, and keeps
//     any surface seen more frontally, at every depth; the mixed pixels that interpolate across an
//     occlusion boundary (depth jumping by 10-50 % between neighbours) are removed.
//  2b. Stereo support (optional): pixels where the raw stereo depth the network refined is
//     invalid (its holes: occlusions, texture-less areas, beyond the disparity range) are removed;
//     there the network extrapolates, and its error is several times that on stereo pixels
//     (docs/pipeline.md). Needs the raw depth; without it nothing is removed by this step.
//  2c. Stereo agreement (optional): pixels where the raw stereo depth r is valid and differs from
//     the depth d by more than max_stereo_disagreement relative to it (|d - r| > t r) are removed:
//     two estimators that disagree mark a pixel at least one of them gets wrong. With an
//     independent stereo method (ELAS beside an SGBM-fed network) it is an outlier test; pixels
//     without raw depth are judged by 2b only. Needs the raw depth, like 2b.
//  3. Erosion: every valid pixel within erosion_radius pixels (Euclidean disc) of a pixel removed
//     by 1-2, or of an invalid input pixel, is removed as well: the boundaries of valid regions,
//     where stereo and the network are least reliable, shrink by the radius.
// Invalid input pixels (0, negative, NaN, inf) stay invalid (they are set to 0).
#pragma once

#include <cstddef>
#include <string>

#include "geosem/core/image.h"

namespace geosem::filter {

struct DepthFilterOptions {
  bool remove_background = true;       // needs labels; without them nothing is removed by this step
  double max_relative_gradient = 0.0;  // 0 = off; the paper's gradient filter: 0.05
  int erosion_radius = 0;              // pixels; 0 = off
  bool require_stereo_support = false; // remove pixels without raw stereo depth (step 2b)
  double max_stereo_disagreement = 0.0; // 0 = off; remove pixels whose depth differs from the raw
                                        // stereo depth by more than this, relative (step 2c)

  // The named presets of `geosem run --filter`: none | gradient | erosion (gradient + erosion
  // by `radius`). Background removal is on in all three.
  static constexpr double kPaperGradient = 0.05;  // the paper's relative-gradient threshold
  static constexpr int kDefaultErosionRadius = 2;   // the erosion preset's radius (pixels)
  static DepthFilterOptions Preset(const std::string& name, double gradient = kPaperGradient,
                                   int radius = kDefaultErosionRadius);

  void Check() const;  // throws geosem::Error naming the bad field
  std::string ToString() const;
  // True when FilterDepth would remove nothing but invalid pixels (`have_labels`: labels given).
  bool IsNoOp(bool have_labels) const {
    return !(remove_background && have_labels) && max_relative_gradient <= 0 && erosion_radius <= 0 &&
           !require_stereo_support && max_stereo_disagreement <= 0;
  }
};

struct FilterStats {
  size_t pixels = 0;
  size_t invalid_input = 0;       // invalid before filtering
  size_t removed_background = 0;  // valid pixels labelled Background
  size_t removed_gradient = 0;    // valid non-Background pixels above the gradient threshold
  size_t removed_unsupported = 0; // valid pixels left without raw stereo depth
  size_t removed_disagreeing = 0; // valid pixels whose raw stereo depth disagrees (step 2c)
  size_t removed_erosion = 0;     // valid pixels removed by the erosion only
  size_t kept = 0;                // valid after filtering
};

// Filters `depth` in place. `labels` (ClassTable ids, challenge ids or raw ids > 9 counted as
// Background) may be null or empty: then the Background step is skipped. Throws geosem::Error if
// the label image's size differs from the depth map's. Deterministic and single threaded
// (about 2 ms for 640x480).
// `raw` (may be null or empty: steps 2b and 2c skipped) is the raw stereo depth, same size.
FilterStats FilterDepth(DepthImage* depth, const LabelImage* labels, const DepthFilterOptions& options,
                        const DepthImage* raw = nullptr);

// The relative gradient g of every pixel (0 where d is invalid), as defined above; exposed for
// tests and plots.
Image<float> RelativeDepthGradient(const DepthImage& depth);

}  // namespace geosem::filter
