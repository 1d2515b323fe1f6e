// Pictures for the report that need no browser script: a top-down render of the labelled mesh
// and false-colour frame panels.
// Thread safety: reentrant.
#pragma once

#include <vector>

#include "geosem/core/geometry.h"
#include "geosem/core/image.h"

namespace geosem::report {

// Orthographic view from +z (world z up) of the mesh, coloured per vertex by `colors` (one per
// vertex; empty: class colours of vertex_labels), Lambert-shaded, on a white background.
// `width` pixels wide, height from the mesh's x/y aspect (at most 2 * width).
ImageRgb RenderTopDown(const TriangleMesh& mesh, const std::vector<Rgb8>& colors, int width);

// |pred - gt| per pixel coloured with the heat-map ramp (eval ErrorColor) over [0, max_m];
// black where either depth is invalid.
ImageRgb DepthErrorImage(const DepthImage& pred, const DepthImage& gt, float max_m);

// Nearest-neighbour downscale by an integer factor (>= 1).
ImageRgb Downscale(const ImageRgb& in, int factor);

}  // namespace geosem::report
