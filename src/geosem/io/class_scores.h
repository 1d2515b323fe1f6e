// Per-pixel class scores on disk, quantised to 8 bits: vcam_k_fNNNNN_scores.bin, written by
// `geosem infer --scores` and read by the fusion stage.
//
// Layout (little-endian):
//   bytes 0-3   magic "GSCS"
//   uint32      version (1)
//   uint32      width, height, num_classes
//   uint32      first class id (channel c holds class id first_id + c; 1 for geosem's network)
//   W*H*C bytes q = round(255 * p), pixel-major (the C scores of pixel (x, y) at (y*W + x)*C)
// Reading restores p = q / sum(q) per pixel (so probabilities sum to 1 again; a pixel whose
// quantised scores are all 0 gets 1/C each). A file of the wrong size, magic or version is an
// error naming the file.
#pragma once

#include <string>

#include "geosem/core/image.h"

namespace geosem::io {

inline constexpr const char* kScoresSuffix = "_scores.bin";

void WriteClassScores(const std::string& path, const ClassScores& scores, int first_class_id = 1);
// `first_class_id` (if not null) receives the file's first class id.
ClassScores ReadClassScores(const std::string& path, int* first_class_id = nullptr);

}  // namespace geosem::io
