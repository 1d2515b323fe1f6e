// How good a per-pixel uncertainty is (docs/eval.md, "Uncertainty"):
//
//   Depth: sparsification curves (Ilg et al., ECCV 2018). The evaluated pixels (the depth
//   protocol's: GT-valid, classes 1-8, 0.5-10 m) are ranked by the predicted uncertainty, the
//   most uncertain fraction f is removed, and rel and RMS of the rest are reported for f = 0 ..
//   0.98. The oracle ranks by the true error (|e| / d_gt for rel, e^2 for RMS), the best any
//   ranking can do. AUSE, the area between a curve and its oracle over f (trapezoids, the same
//   units as the metric), is 0 for a perfect ranking; a random ranking gives a flat curve.
//   Pixels are pooled over frames (every pixel weighs the same). Any non-negative score works as
//   the uncertainty (larger = less sure), so the baselines (distance to the nearest stereo pixel,
//   the disagreement of a mirrored pass) are judged the same way; ties are broken evenly.
//
//   Semantics: reliability (Guo et al., ICML 2017): the GT-labelled pixels binned by the
//   confidence of their predicted class (15 equal bins of [0, 1]); expected calibration error
//   ECE = sum_b n_b / N |accuracy_b - mean confidence_b|, and the maximum gap (MCE).
//
// Both are exact up to the ranking's resolution: scores are histogrammed in 8192 log-spaced
// bins (0.3 % apart, 1e-7 .. 1e5; 0 has its own bin), so memory does not grow with the pixels.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "geosem/core/image.h"
#include "geosem/eval/depth_metrics.h"

namespace geosem::eval {

struct SparsificationCurve {
  size_t pixels = 0;               // evaluated pixels with a prediction
  std::vector<double> removed;     // fraction removed: 0, 0.02, ..., 0.98
  std::vector<double> rel, rms;    // of the rest, ranked by the uncertainty
  std::vector<double> oracle_rel, oracle_rms;
  double ause_rel = 0, ause_rms = 0;
  // Split by stereo support (when the raw depth was given to Add): pixels where the stereo
  // input had a depth vs its holes, with the mean uncertainty score and the mean true |error| (m).
  size_t supported = 0, holes = 0;
  double supported_mean_score = 0, holes_mean_score = 0;
  double supported_mean_abs_err = 0, holes_mean_abs_err = 0;
  nlohmann::json Json() const;
};

class SparsificationAccumulator {
 public:
  explicit SparsificationAccumulator(const DepthMetricsOptions& protocol = DepthMetricsOptions::SurfaceProtocol());
  // pred: depth (m, 0 / non-finite = none); score: the uncertainty of each pixel (finite, >= 0;
  // else geosem::Error naming `where`); gt depth and labels (labels may be empty when the
  // protocol has no class mask); raw: the stereo input (optional) for the support split.
  void Add(const DepthImage& pred, const ImageF& score, const DepthImage& gt, const LabelImage& gt_labels,
           const std::string& where, const DepthImage* raw = nullptr);
  void Merge(const SparsificationAccumulator& o);
  SparsificationCurve Curve(int steps = 50) const;

  static constexpr int kBins = 8192;

 private:
  struct Bins {
    std::vector<double> n, rel, sq;
    Bins() : n(kBins + 1, 0), rel(kBins + 1, 0), sq(kBins + 1, 0) {}
    void Add(int b, double r, double s) { n[b] += 1, rel[b] += r, sq[b] += s; }
    void Merge(const Bins& o);
  };
  static int BinOf(double v);
  DepthMetricsOptions protocol_;
  Bins by_score_, by_rel_, by_sq_;
  double sup_n_ = 0, hole_n_ = 0, sup_score_ = 0, hole_score_ = 0, sup_err_ = 0, hole_err_ = 0;
};

struct ReliabilityBin {
  double lo = 0, hi = 0;
  uint64_t count = 0;
  double mean_confidence = 0, accuracy = 0;  // NaN (JSON null) for an empty bin
};
struct Reliability {
  uint64_t pixels = 0;
  double ece = 0, mce = 0;
  double accuracy = 0, mean_confidence = 0;
  std::vector<ReliabilityBin> bins;
  nlohmann::json Json() const;
};

class ReliabilityAccumulator {
 public:
  explicit ReliabilityAccumulator(int bins = 15);
  // pred: predicted class ids; confidence in [0, 1] (else geosem::Error naming `where`); gt:
  // ClassTable ids (mapped to the challenge's; Unknown is not counted).
  void Add(const LabelImage& pred, const ImageF& confidence, const LabelImage& gt, const std::string& where);
  void Merge(const ReliabilityAccumulator& o);
  Reliability Result() const;

 private:
  int bins_;
  std::vector<double> n_, conf_, correct_;
};

// Baseline uncertainty: the distance in pixels from each pixel to the nearest pixel with a valid
// raw depth (0 where the raw depth is valid; the image diagonal everywhere if none is).
ImageF DistanceToValidDepth(const DepthImage& raw);

}  // namespace geosem::eval
