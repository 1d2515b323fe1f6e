// Semantic segmentation metrics over ClassTable ids: a confusion matrix and the scores the paper
// reports (Table 1 definitions, used for 2D images in Table 2 and for 3D labels in Table 5).
//
//   rows    = ground-truth id, columns = predicted id (both 0..num_ids-1)
//   Unknown (id 0) in the ground truth is ignored: such samples are never counted.
//   A prediction of Unknown on a labelled sample counts as a miss (column 0).
//
// Scores (docs/eval.md):
//   overall accuracy  OA    = sum_c TP_c / N                       (N = counted samples)
//   class accuracy    acc_c = TP_c / GT_c                          (undefined if GT_c = 0)
//   class IoU         iou_c = TP_c / (GT_c + P_c - TP_c)            (undefined if the union is 0)
//   mean accuracy = mean of the defined acc_c over c = 1..num_ids-1
//   mean IoU      = mean of the defined iou_c over c = 1..num_ids-1
// so a class absent from the ground truth but predicted somewhere has IoU 0 and lowers the mean
// IoU, while it is left out of the mean accuracy (as numpy's nanmean does).
//
// Thread safety: a ConfusionMatrix is a plain value; fill separate matrices per thread and Merge.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <vector>

#include "geosem/core/class_table.h"
#include "geosem/core/image.h"

namespace geosem::eval {

// How raw ids are treated.
struct SemanticOptions {
  // Map ids above ClassTable::kBackground to kBackground (ClassTable::ToChallengeId), as the
  // 3DRMS challenge does; when false an id >= num_ids throws geosem::Error. Default true.
  bool map_to_challenge_ids = true;
  // Number of ids (matrix size); ids 0..num_ids-1. Default ClassTable::kNumIds (10).
  int num_ids = ClassTable::kNumIds;

  void Check() const;  // throws geosem::Error unless 2 <= num_ids <= 256
};

struct ClassScore {
  uint8_t id = 0;
  uint64_t gt_count = 0;    // GT_c: samples whose GT is c
  uint64_t pred_count = 0;  // P_c: counted samples predicted as c
  uint64_t tp = 0;          // TP_c
  double accuracy = 0;      // TP_c / GT_c, NaN if GT_c = 0
  double iou = 0;           // TP_c / (GT_c + P_c - TP_c), NaN if the union is 0
};

struct SemanticScores {
  uint64_t total = 0;             // counted samples (GT not Unknown)
  double overall_accuracy = 0;    // NaN if total = 0
  double mean_accuracy = 0;       // NaN if no class has GT samples
  double mean_iou = 0;            // NaN if no class has a non-empty union
  std::vector<ClassScore> per_class;  // ids 1..num_ids-1, in order
};

class ConfusionMatrix {
 public:
  explicit ConfusionMatrix(const SemanticOptions& options = {});

  int num_ids() const { return options_.num_ids; }
  const SemanticOptions& options() const { return options_; }

  // Adds `count` samples of (gt, pred). GT Unknown is ignored. Throws geosem::Error for an id
  // >= num_ids when ids are not mapped to challenge ids.
  void Add(uint8_t gt, uint8_t pred, uint64_t count = 1);
  // Adds every pixel of two label images of the same size (throws naming `where` otherwise).
  void AddImages(const LabelImage& gt, const LabelImage& pred, const char* where = "labels");
  // Adds pairs gt[i], pred[i] (same length required).
  void AddLabels(const std::vector<uint8_t>& gt, const std::vector<uint8_t>& pred, const char* where = "labels");
  // Adds another matrix of the same size.
  void Merge(const ConfusionMatrix& other);

  uint64_t at(int gt, int pred) const { return counts_[static_cast<size_t>(gt) * options_.num_ids + pred]; }
  uint64_t total() const;
  SemanticScores Scores() const;

 private:
  uint8_t Map(uint8_t id) const;
  SemanticOptions options_;
  std::vector<uint64_t> counts_;  // num_ids x num_ids, row-major (gt, pred)
};

// Convenience: scores of one pair of label images.
SemanticScores ScoreLabelImages(const LabelImage& gt, const LabelImage& pred, const SemanticOptions& options = {});

// Mean of the defined (non-NaN) per-class IoU, resp. accuracy, over the classes `ids` only (same
// nanmean rule as SemanticScores::mean_iou / mean_accuracy, which are over ids 1..num_ids-1);
// NaN if none is defined. Ids that are not in `per_class` are skipped. E.g. ids 1..8 =
// ClassTable::SurfaceIds() (the 3DRMS solid classes), 1..9 = ClassTable::FusedIds().
double MeanIouOver(const SemanticScores& scores, const std::vector<uint8_t>& ids);
double MeanAccuracyOver(const SemanticScores& scores, const std::vector<uint8_t>& ids);

// {total, overall_accuracy, mean_accuracy, mean_iou, per_class: [{id, name, gt_count, pred_count,
// tp, accuracy, iou}]} and, given the matrix, confusion: num_ids x num_ids [gt][pred] counts.
// NaN is null. (The "Scores" object of docs/eval.md.)
nlohmann::json ScoresToJson(const SemanticScores& scores, const ConfusionMatrix* matrix = nullptr);

}  // namespace geosem::eval
