// EvaluateSemanticsFolder: 2D semantic segmentation scores (the paper's Table 2) of a folder of
// predicted label images against a 3DRMS sequence's GT labels; what `geosem eval semantics` runs.
//
//   prediction: <pred>/vcam_k/vcam_k_fNNNNN_sem.png   palette PNG of class ids (io::WriteLabelPng),
//                                                      or an 8-bit gray PNG whose values are ids
//   GT labels:  <seq>/vcam_k/vcam_k_fNNNNN_gtr.png    (io::ReadLabelPng)
//   GT depth:   <seq>/vcam_k/vcam_k_fNNNNN_dmap.bin   only read with a depth range
//
// Every frame of each selected camera that has a GT `_gtr.png` is evaluated; its `_sem.png` must
// exist (else geosem::Error naming the missing file, unless allow_missing). GT and predicted ids
// above 9 are mapped to 9 (ClassTable::ToChallengeId). A pixel is counted when its GT is not
// Unknown (0), its GT class is selected (options.classes) and, with a depth range, its GT depth is
// valid (finite, > 0) and inside [min_depth_m, max_depth_m]. Counted pixels of all frames and
// cameras are pooled into one ConfusionMatrix (every pixel weighs the same); the scores are those
// of semantic_metrics.h (docs/eval.md), plus mean IoUs over classes 1..8 and 1..9.
//
// Thread safety: reentrant; single-threaded (PNG decoding dominates).
#pragma once

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "geosem/eval/semantic_metrics.h"

namespace geosem::eval {

struct SemanticFolderOptions {
  // Cameras evaluated; empty = every camera of the prediction folder that has a _sem.png.
  // Default empty.
  std::vector<int> cams;
  // GT depth range (metres, inclusive). The restriction is on when min_depth_m > 0 or
  // max_depth_m is finite; then pixels without valid GT depth are not counted either. Default
  // 0 / +inf = off (no _dmap.bin is read).
  double min_depth_m = 0;
  double max_depth_m = std::numeric_limits<double>::infinity();
  // GT classes counted (challenge ids 1..9); pixels whose GT is another class are ignored like
  // Unknown. Predictions are not restricted: a counted pixel predicted as an unselected class is
  // a miss. Default empty = all classes 1..9.
  std::vector<uint8_t> classes;
  // Skip GT frames that have no prediction instead of failing. Default false.
  bool allow_missing = false;
  // Progress line on stderr. Default false.
  bool show_progress = false;

  bool depth_range() const { return min_depth_m > 0 || max_depth_m < std::numeric_limits<double>::infinity(); }
  void Check() const;  // throws geosem::Error naming the bad field
};

struct SemanticFolderResult {
  ConfusionMatrix matrix;                                  // all cameras pooled
  std::vector<std::pair<int, ConfusionMatrix>> per_camera; // (k, matrix), in camera order
  std::vector<std::pair<int, size_t>> frames_per_camera;   // (k, frames evaluated)
  size_t frames = 0;            // (camera, frame) pairs evaluated
  size_t frames_missing = 0;    // GT frames without a prediction, skipped (allow_missing)
  uint64_t pixels = 0;          // all pixels of the evaluated frames
  uint64_t ignored_unknown = 0; // GT Unknown
  uint64_t ignored_class = 0;   // GT class not selected (options.classes)
  uint64_t ignored_depth = 0;   // GT depth invalid or outside the range (depth range only)
  // pixels = matrix.total() + ignored_unknown + ignored_class + ignored_depth
};

// Evaluates <pred_dir> against the sequence <seq_dir> (see the top of this file). Throws
// geosem::Error naming the file or option: missing prediction, a selected camera without GT
// labels, size mismatch, unreadable PNG, missing _dmap.bin with a depth range, no frame at all.
SemanticFolderResult EvaluateSemanticsFolder(const std::string& pred_dir, const std::string& seq_dir,
                                             const SemanticFolderOptions& options = {});

// Parses a class list: comma-separated ids, ranges and class names, e.g. "1-8", "1,3,5-7",
// "grass,hedge". Ids must be 1..9 (Unknown cannot be selected); result sorted, no duplicates.
// Throws geosem::Error quoting the list.
std::vector<uint8_t> ParseClassList(const std::string& list);

// JSON of a result (docs/eval.md, "geosem eval semantics"): overall_accuracy, mean_accuracy,
// mean_iou_1_8 (classes 1..8, the 3DRMS solid classes), mean_iou_1_9 (classes 1..9, with
// Background), classes, per_class, confusion, pixel counts, per_camera.
nlohmann::json SemanticFolderToJson(const SemanticFolderResult& result, const SemanticFolderOptions& options);
// A human-readable report: the scores, a per-class table and the confusion matrix.
std::string FormatSemanticFolder(const SemanticFolderResult& result);

}  // namespace geosem::eval
