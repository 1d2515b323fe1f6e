// Depth-map metrics of the paper (Table 3 and Fig. 5): mean absolute relative error
// (1/N) sum |d - d_gt| / d_gt, RMS sqrt((1/N) sum (d - d_gt)^2), the fraction of pixels whose
// error is under a threshold (a curve over thresholds), and the RMS per GT-distance bin (a curve).
//
// Only pixels with valid GT (finite, > 0) inside [min_depth_m, max_depth_m] are evaluated. A
// prediction is valid when finite and > 0 (0 = invalid, geosem's convention). rel, RMS, the RMS
// curve and `under_predicted` are over evaluated pixels that have a prediction; `under_all` counts
// a missing prediction as over every threshold; density = predicted / evaluated. Pixels are
// pooled over all frames added (every pixel weighs the same, as the paper's N).
//
// Two protocols (DepthMetricsOptions::fill_holes):
//   sparse (default): pixels without a prediction are left out of rel / RMS; density says how many
//     there were. A method that predicts only its easy pixels looks better than a dense one.
//   KITTI background fill (fill_holes = true): the prediction is first filled by
//     FillHolesBackground (the KITTI devkit's "background interpolation"), so every evaluated
//     pixel has a prediction: density = 1 (unless a frame's prediction is empty) and rel / RMS are
//     over all GT-valid pixels in range. `predicted_raw` / `density_raw` keep the density of the
//     prediction before filling.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "geosem/core/depth_fill.h"
#include "geosem/core/image.h"

namespace geosem::eval {

struct DepthMetricsOptions {
  double min_depth_m = 0.5;   // GT depths below are not evaluated (paper: 0.5 m)
  double max_depth_m = 10.0;  // GT depths above are not evaluated (paper: 10 m)
  // Thresholds (metres) of the "fraction of pixels with |error| < t" curve, increasing.
  std::vector<double> error_thresholds_m = {0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0};
  // Edges (metres) of the GT-distance bins of the RMS curve, increasing; bin i is [e_i, e_i+1),
  // the last one closed: [e_n-1, e_n] (so every pixel up to max_depth_m = 10 has a bin).
  std::vector<double> distance_bin_edges_m = {0.5, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  // A fine |error| histogram for a curve at any multiple of its bin (DepthMetrics::FractionUnder;
  // Fig. 4): bins of this width (metres) from 0, then one overflow bin. 0 = none. Default none.
  double error_histogram_bin_m = 0;
  int error_histogram_bins = 0;
  // Fill the holes of each prediction with FillHolesBackground before evaluating (KITTI
  // protocol: every GT-valid pixel in range is evaluated). Default false (sparse protocol).
  bool fill_holes = false;
  // Class mask: empty = every pixel; else only pixels whose GT class (ClassTable::ToChallengeId
  // of the labels given to Add) is one of these ids.
  std::vector<uint8_t> classes;

  // The paper's protocol for the network's depth (Table 3, geosem infer / run / train, the
  // report's curves): GT-valid pixels of classes 1-8 (the surfaces, not Unknown or Background)
  // in 0.5-10 m.
  static DepthMetricsOptions SurfaceProtocol(bool fill_holes = false);

  void Check() const;  // throws geosem::Error naming the bad field
};

struct DepthMetrics {
  size_t frames = 0;
  size_t evaluated = 0;  // pixels with valid GT in range
  size_t predicted = 0;  // evaluated pixels with a valid prediction (after filling with fill_holes)
  double density = 0;    // predicted / evaluated
  bool fill_holes = false;   // the protocol: predictions were filled by FillHolesBackground
  size_t predicted_raw = 0;  // evaluated pixels with a valid prediction before filling (= predicted without fill_holes)
  double density_raw = 0;    // predicted_raw / evaluated
  double abs_rel = 0;    // mean |d - d_gt| / d_gt over predicted pixels
  double rms_m = 0;      // sqrt(mean (d - d_gt)^2) over predicted pixels
  double mae_m = 0;      // mean |d - d_gt| over predicted pixels
  std::vector<double> thresholds_m;
  std::vector<double> under_predicted;  // fraction of predicted pixels with |error| < threshold
  std::vector<double> under_all;        // fraction of evaluated pixels (missing = over) with |error| < threshold
  std::vector<double> bin_edges_m;
  std::vector<size_t> bin_count;  // predicted pixels per GT-distance bin
  std::vector<double> bin_rms_m;  // RMS per bin (NaN / JSON null for an empty bin)
  std::vector<double> bin_abs_rel;  // mean relative error per bin
  size_t delta_count = 0;  // predicted pixels with max(d / d_gt, d_gt / d) < 1.25
  double delta_1_25 = 0;   // delta_count / predicted (the delta < 1.25 accuracy)
  double error_hist_bin_m = 0;       // the fine |error| histogram (options.error_histogram_bin_m), over
  std::vector<size_t> error_hist;    // predicted pixels; the last bin is the overflow

  // Fraction of evaluated pixels (missing = over) with |error| < t, for t a multiple of the
  // histogram's bin up to its end (NaN without a histogram or evaluated pixels).
  double FractionUnder(double t) const;

  nlohmann::json ToJson() const;
  std::string ToTable() const;
};

// Accumulates pixels over frames. Not thread safe (one evaluator per thread, then Merge).
class DepthEvaluator {
 public:
  explicit DepthEvaluator(const DepthMetricsOptions& options = {});
  // Adds one frame; throws geosem::Error (prefixed with `where`) if the sizes differ, or if the
  // options have a class mask and `gt_labels` is missing or of another size. With
  // options.fill_holes the prediction is filled by FillHolesBackground first.
  void Add(const DepthImage& pred, const DepthImage& gt, const std::string& where = "depth evaluation",
           const LabelImage* gt_labels = nullptr);
  void Merge(const DepthEvaluator& other);
  DepthMetrics Result() const;

  // The accumulated state (counts and sums, not the options), for evaluations that resume
  // (netexp caches one per method): FromJson(ToJson()) continues exactly. FromJson throws
  // geosem::Error naming `where` for a state of other options' shape.
  nlohmann::json StateJson() const;
  static DepthEvaluator FromStateJson(const nlohmann::json& state, const DepthMetricsOptions& options,
                                      const std::string& where);

 private:
  DepthMetricsOptions options_;
  size_t frames_ = 0, evaluated_ = 0, predicted_ = 0, predicted_raw_ = 0, delta_ = 0;
  double sum_rel_ = 0, sum_sq_ = 0, sum_abs_ = 0;
  std::vector<size_t> under_;
  std::vector<size_t> bin_count_;
  std::vector<double> bin_sq_, bin_rel_;
  std::vector<size_t> hist_;
};

// FillHolesBackground (the KITTI background interpolation) lives in core/depth_fill.h.
using geosem::FillHolesBackground;

// One-frame convenience.
DepthMetrics EvaluateDepth(const DepthImage& pred, const DepthImage& gt, const DepthMetricsOptions& options = {});

}  // namespace geosem::eval
