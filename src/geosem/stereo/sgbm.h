// SGBM: OpenCV's semi-global block matching (cv::StereoSGBM, Hirschmueller 2008) behind the
// StereoMatcher interface.
//
// Defaults are the reference configuration (block 5, P1 = 8*cn*25, P2 = 32*cn*25,
// uniqueness 10) with raw output as in the paper (no speckle filter). SgbmOptions::Reference()
// adds the reference's speckle filter (window 100, range 2); with colour input and MODE_SGBM it
// reproduces the published OpenCV numbers on Middlebury / ETH3D / KITTI exactly (docs/stereo.md).
#pragma once

#include <memory>
#include <string>

#include "geosem/core/image.h"

namespace geosem::stereo {

class StereoMatcher;

enum class SgbmMode {
  kSgbm,   // cv::StereoSGBM::MODE_SGBM: 5 directions, one pass (the reference)
  kHH,     // MODE_HH: full 8-direction dynamic programming (slow, memory hungry)
  k3Way,   // MODE_SGBM_3WAY: 5 directions, parallel over image strips
  kHH4,    // MODE_HH4: 4 directions, parallel
};
// "sgbm", "hh", "3way", "hh4" <-> SgbmMode; parsing throws geosem::Error listing the names.
SgbmMode SgbmModeFromName(const std::string& name);
const char* SgbmModeName(SgbmMode mode);

struct SgbmOptions {
  int block_size = 5;           // matched block size (odd, 1..11)
  int p1 = 0;                   // smoothness penalty for +-1 disparity changes; 0 = 8 * channels * block_size^2
  int p2 = 0;                   // penalty for larger changes; 0 = 32 * channels * block_size^2 (must be > p1)
  int uniqueness_ratio = 10;    // percent margin the best cost must win by (0 = off)
  int speckle_window = 0;       // speckle filter: max size of a speckle region in pixels; 0 = off (raw, as the paper)
  int speckle_range = 2;        // speckle filter: max disparity variation inside a region (pixels)
  int disp12_max_diff = 0;      // left-right check tolerance in pixels (OpenCV default 0: it then uses 1)
  int pre_filter_cap = 0;       // prefilter clip value (OpenCV default 0: it then uses 15)
  SgbmMode mode = SgbmMode::kSgbm;  // dynamic-programming variant
  bool use_color = true;        // ComputeRgb matches on all three channels (false: converts to gray first)
  // Also match the left border. OpenCV leaves the first min_disparity + num_disparities columns
  // without a disparity (the search range does not fit); with pad_left both images are padded on
  // the left by that many replicated edge columns, so column x gets a disparity wherever the
  // match stays inside the image (d <= x; larger ones, matched into the padding, are invalid).
  // docs/stereo.md, "The left border".
  bool pad_left = false;

  // The reference configuration: the defaults plus the speckle filter (window 100, range 2).
  static SgbmOptions Reference();

  void Check() const;  // throws geosem::Error naming the bad field
  std::string ToString() const;
};

// An SGBM matcher searching disparities [min_disparity, min_disparity + num_disparities').
// OpenCV needs a multiple of 16: num_disparities' = num_disparities rounded up to one (the
// reference does the same: Motorcycle's ndisp = 70 is searched as 80). Disparities are OpenCV's
// fixed-point values / 16; pixels OpenCV marks invalid (and the left border where the range does
// not fit) become kInvalidDisparity. Throws geosem::Error on invalid options.
std::unique_ptr<StereoMatcher> MakeSgbmMatcher(const SgbmOptions& options, int min_disparity, int num_disparities);

// num_disparities rounded up to OpenCV's multiple of 16.
int SgbmSearchedDisparities(int num_disparities);

}  // namespace geosem::stereo
