// Hole filling of depth maps (shared by eval/'s KITTI protocol and net/'s hole prior).
#pragma once

#include "geosem/core/image.h"

namespace geosem {

// The KITTI depth devkit's "background interpolation" (io_depth.h, interpolateBackground): fills
// every invalid pixel (not finite, or <= 0) of `pred`; valid pixels are kept bit-exactly.
//   1. Each row on its own, left to right: a run of invalid pixels with a valid pixel on both
//      sides takes the larger (farther, "background") of those two depths; a run that touches the
//      left or the right image border takes the depth of the valid pixel nearest to it in that row
//      (the first, resp. the last valid pixel of the row).
//   2. After step 1 a row is either fully valid or has no valid pixel at all. A row with no valid
//      pixel is copied from the nearest fully valid row (by row distance); when a row above and a
//      row below are equally near, each pixel takes the larger of their two depths. Rows above
//      the first valid row take that row, rows below the last valid row take that row (as the
//      KITTI devkit's column extrapolation does; the devkit leaves empty rows *between* valid rows
//      invalid, geosem fills them by this nearest-row rule).
//   An image without any valid pixel comes back all 0 (invalid). The result has no NaN or inf.
// O(width * height).
DepthImage FillHolesBackground(const DepthImage& pred);

}  // namespace geosem
