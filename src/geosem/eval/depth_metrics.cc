#include "geosem/eval/depth_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"

namespace geosem::eval {

void DepthMetricsOptions::Check() const {
  GEOSEM_CHECK(min_depth_m >= 0 && std::isfinite(min_depth_m), "--min-depth (DepthMetricsOptions.min_depth_m) must be >= 0 metres, got ", min_depth_m);
  GEOSEM_CHECK(max_depth_m > min_depth_m && !std::isnan(max_depth_m), "--max-depth (DepthMetricsOptions.max_depth_m) must be above --min-depth (", min_depth_m, " m), got ", max_depth_m);
  for (size_t i = 0; i < error_thresholds_m.size(); ++i) {
    GEOSEM_CHECK(error_thresholds_m[i] > 0 && std::isfinite(error_thresholds_m[i]),
                 "DepthMetricsOptions.error_thresholds_m: expected positive values, got ", error_thresholds_m[i]);
    GEOSEM_CHECK(i == 0 || error_thresholds_m[i] > error_thresholds_m[i - 1], "DepthMetricsOptions.error_thresholds_m: expected increasing values");
  }
  GEOSEM_CHECK(std::isfinite(error_histogram_bin_m) && error_histogram_bin_m >= 0 && error_histogram_bins >= 0 &&
                   (error_histogram_bin_m > 0) == (error_histogram_bins > 0),
               "DepthMetricsOptions.error_histogram_bin_m / error_histogram_bins: both > 0 or both 0, got ",
               error_histogram_bin_m, " / ", error_histogram_bins);
  GEOSEM_CHECK(distance_bin_edges_m.size() != 1, "DepthMetricsOptions.distance_bin_edges_m: expected none or at least 2 edges");
  for (size_t i = 0; i < distance_bin_edges_m.size(); ++i) {
    GEOSEM_CHECK(distance_bin_edges_m[i] >= 0 && std::isfinite(distance_bin_edges_m[i]),
                 "DepthMetricsOptions.distance_bin_edges_m: expected non-negative values, got ", distance_bin_edges_m[i]);
    GEOSEM_CHECK(i == 0 || distance_bin_edges_m[i] > distance_bin_edges_m[i - 1], "DepthMetricsOptions.distance_bin_edges_m: expected increasing values");
  }
}

DepthEvaluator::DepthEvaluator(const DepthMetricsOptions& options) : options_(options) {
  options_.Check();
  under_.assign(options_.error_thresholds_m.size(), 0);
  const size_t nb = options_.distance_bin_edges_m.empty() ? 0 : options_.distance_bin_edges_m.size() - 1;
  bin_count_.assign(nb, 0);
  bin_sq_.assign(nb, 0);
  bin_rel_.assign(nb, 0);
  if (options_.error_histogram_bins > 0) hist_.assign(static_cast<size_t>(options_.error_histogram_bins) + 1, 0);
}

namespace {
inline bool ValidDepth(float d) { return std::isfinite(d) && d > 0; }
}  // namespace


DepthMetricsOptions DepthMetricsOptions::SurfaceProtocol(bool fill) {
  DepthMetricsOptions o;
  o.fill_holes = fill;
  o.classes = ClassTable::SurfaceIds();
  return o;
}

void DepthEvaluator::Add(const DepthImage& pred_in, const DepthImage& gt, const std::string& where,
                         const LabelImage* gt_labels) {
  GEOSEM_CHECK(pred_in.SameSize(gt), where, ": prediction is ", pred_in.width(), "x", pred_in.height(),
               " but ground truth is ", gt.width(), "x", gt.height());
  bool keep[256];
  const bool masked = !options_.classes.empty();
  if (masked) {
    GEOSEM_CHECK(gt_labels != nullptr && gt_labels->SameSize(gt), where,
                 ": the depth evaluation's class mask needs GT labels of the GT depth's size");
    std::fill(keep, keep + 256, false);
    for (int v = 0; v < 256; ++v)
      keep[v] = std::find(options_.classes.begin(), options_.classes.end(),
                          ClassTable::ToChallengeId(static_cast<uint8_t>(v))) != options_.classes.end();
  }
  ++frames_;
  DepthImage filled;
  if (options_.fill_holes) filled = FillHolesBackground(pred_in);
  const DepthImage& pred = options_.fill_holes ? filled : pred_in;
  const auto& thr = options_.error_thresholds_m;
  const auto& edges = options_.distance_bin_edges_m;
  for (size_t i = 0; i < gt.size(); ++i) {
    const double g = gt.data()[i];
    if (!std::isfinite(g) || !(g > 0) || g < options_.min_depth_m || g > options_.max_depth_m) continue;
    if (masked && !keep[gt_labels->data()[i]]) continue;
    ++evaluated_;
    if (ValidDepth(pred_in.data()[i])) ++predicted_raw_;
    const double p = pred.data()[i];
    if (!std::isfinite(p) || !(p > 0)) continue;
    ++predicted_;
    const double e = p - g, ae = std::abs(e);
    sum_rel_ += ae / g;
    sum_sq_ += e * e;
    sum_abs_ += ae;
    if (std::max(p / g, g / p) < 1.25) ++delta_;
    for (size_t t = 0; t < thr.size(); ++t)
      if (ae < thr[t]) ++under_[t];
    if (!hist_.empty())
      ++hist_[std::min(hist_.size() - 1, static_cast<size_t>(ae / options_.error_histogram_bin_m))];
    if (!edges.empty() && g >= edges.front() && g <= edges.back()) {
      const size_t b = std::min<size_t>(std::upper_bound(edges.begin(), edges.end(), g) - edges.begin() - 1,
                                        bin_count_.size() - 1);
      ++bin_count_[b];
      bin_sq_[b] += e * e;
      bin_rel_[b] += ae / g;
    }
  }
}

void DepthEvaluator::Merge(const DepthEvaluator& o) {
  GEOSEM_CHECK(o.options_.error_thresholds_m == options_.error_thresholds_m &&
                   o.options_.distance_bin_edges_m == options_.distance_bin_edges_m &&
                   o.options_.fill_holes == options_.fill_holes && o.options_.classes == options_.classes &&
                   o.hist_.size() == hist_.size(),
               "DepthEvaluator::Merge: evaluators have different options");
  frames_ += o.frames_;
  evaluated_ += o.evaluated_;
  predicted_ += o.predicted_;
  predicted_raw_ += o.predicted_raw_;
  sum_rel_ += o.sum_rel_;
  sum_sq_ += o.sum_sq_;
  sum_abs_ += o.sum_abs_;
  delta_ += o.delta_;
  for (size_t i = 0; i < hist_.size(); ++i) hist_[i] += o.hist_[i];
  for (size_t i = 0; i < under_.size(); ++i) under_[i] += o.under_[i];
  for (size_t i = 0; i < bin_count_.size(); ++i) {
    bin_count_[i] += o.bin_count_[i];
    bin_sq_[i] += o.bin_sq_[i];
    bin_rel_[i] += o.bin_rel_[i];
  }
}

DepthMetrics DepthEvaluator::Result() const {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  DepthMetrics m;
  m.frames = frames_;
  m.evaluated = evaluated_;
  m.predicted = predicted_;
  const double ne = evaluated_ ? double(evaluated_) : kNaN;
  const double np = predicted_ ? double(predicted_) : kNaN;
  m.density = predicted_ / ne;
  m.fill_holes = options_.fill_holes;
  m.predicted_raw = predicted_raw_;
  m.density_raw = predicted_raw_ / ne;
  m.abs_rel = sum_rel_ / np;
  m.rms_m = std::sqrt(sum_sq_ / np);
  m.mae_m = sum_abs_ / np;
  m.thresholds_m = options_.error_thresholds_m;
  for (size_t u : under_) {
    m.under_predicted.push_back(u / np);
    m.under_all.push_back(u / ne);
  }
  m.bin_edges_m = options_.distance_bin_edges_m;
  m.bin_count = bin_count_;
  for (size_t b = 0; b < bin_count_.size(); ++b) {
    const double n = bin_count_[b] ? double(bin_count_[b]) : kNaN;
    m.bin_rms_m.push_back(std::sqrt(bin_sq_[b] / n));
    m.bin_abs_rel.push_back(bin_rel_[b] / n);
  }
  m.delta_count = delta_;
  m.delta_1_25 = delta_ / np;
  m.error_hist_bin_m = options_.error_histogram_bin_m;
  m.error_hist = hist_;
  return m;
}

double DepthMetrics::FractionUnder(double t) const {
  if (error_hist.empty() || evaluated == 0) return std::numeric_limits<double>::quiet_NaN();
  const size_t m = std::min(error_hist.size() - 1, static_cast<size_t>(std::lround(t / error_hist_bin_m)));
  size_t n = 0;
  for (size_t i = 0; i < m; ++i) n += error_hist[i];
  return double(n) / evaluated;
}

nlohmann::json DepthEvaluator::StateJson() const {
  return {{"frames", frames_},   {"evaluated", evaluated_}, {"predicted", predicted_}, {"predicted_raw", predicted_raw_},
          {"delta", delta_},     {"sum_rel", sum_rel_},     {"sum_sq", sum_sq_},       {"sum_abs", sum_abs_},
          {"under", under_},     {"bin_count", bin_count_}, {"bin_sq", bin_sq_},       {"bin_rel", bin_rel_},
          {"hist", hist_}};
}

DepthEvaluator DepthEvaluator::FromStateJson(const nlohmann::json& j, const DepthMetricsOptions& options,
                                             const std::string& where) {
  DepthEvaluator e(options);
  try {
    e.frames_ = j.at("frames").get<size_t>();
    e.evaluated_ = j.at("evaluated").get<size_t>();
    e.predicted_ = j.at("predicted").get<size_t>();
    e.predicted_raw_ = j.at("predicted_raw").get<size_t>();
    e.delta_ = j.at("delta").get<size_t>();
    e.sum_rel_ = j.at("sum_rel").get<double>();
    e.sum_sq_ = j.at("sum_sq").get<double>();
    e.sum_abs_ = j.at("sum_abs").get<double>();
    const auto under = j.at("under").get<std::vector<size_t>>();
    const auto count = j.at("bin_count").get<std::vector<size_t>>();
    const auto sq = j.at("bin_sq").get<std::vector<double>>();
    const auto rel = j.at("bin_rel").get<std::vector<double>>();
    const auto hist = j.at("hist").get<std::vector<size_t>>();
    GEOSEM_CHECK(under.size() == e.under_.size() && count.size() == e.bin_count_.size() && sq.size() == count.size() &&
                     rel.size() == count.size() && hist.size() == e.hist_.size(),
                 where, ": depth evaluation state of another shape (thresholds, bins or histogram differ)");
    e.under_ = under;
    e.bin_count_ = count;
    e.bin_sq_ = sq;
    e.bin_rel_ = rel;
    e.hist_ = hist;
  } catch (const nlohmann::json::exception& ex) {
    Fail(where, ": damaged depth evaluation state (", ex.what(), ")");
  }
  return e;
}

DepthMetrics EvaluateDepth(const DepthImage& pred, const DepthImage& gt, const DepthMetricsOptions& options) {
  DepthEvaluator e(options);
  e.Add(pred, gt);
  return e.Result();
}

namespace {
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
nlohmann::json Nums(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(Num(x));
  return a;
}
}  // namespace

nlohmann::json DepthMetrics::ToJson() const {
  nlohmann::json j;
  j["frames"] = frames;
  j["evaluated"] = evaluated;
  j["predicted"] = predicted;
  j["density"] = Num(density);
  j["fill_holes"] = fill_holes;
  j["predicted_raw"] = predicted_raw;
  j["density_raw"] = Num(density_raw);
  j["abs_rel"] = Num(abs_rel);
  j["rms_m"] = Num(rms_m);
  j["mae_m"] = Num(mae_m);
  j["error_curve"] = {{"thresholds_m", thresholds_m}, {"under_predicted", Nums(under_predicted)}, {"under_all", Nums(under_all)}};
  j["rms_by_distance"] = {{"bin_edges_m", bin_edges_m}, {"count", bin_count}, {"rms_m", Nums(bin_rms_m)}, {"abs_rel", Nums(bin_abs_rel)}};
  return j;
}

std::string DepthMetrics::ToTable() const {
  std::ostringstream os;
  char buf[256];
  std::snprintf(buf, sizeof(buf), "frames %zu, evaluated pixels %zu, predicted %zu (density %.4f)\n", frames, evaluated,
                predicted, density);
  os << buf;
  if (fill_holes) {
    std::snprintf(buf, sizeof(buf), "holes filled (KITTI background interpolation): density before filling %.4f\n",
                  density_raw);
    os << buf;
  }
  std::snprintf(buf, sizeof(buf), "abs rel %.4f   rms %.4f m   mae %.4f m\n", abs_rel, rms_m, mae_m);
  os << buf;
  os << "|error| <  threshold: predicted / all (missing = over)\n";
  for (size_t t = 0; t < thresholds_m.size(); ++t) {
    std::snprintf(buf, sizeof(buf), "  %6.2f m   %6.2f%%  %6.2f%%\n", thresholds_m[t], 100 * under_predicted[t], 100 * under_all[t]);
    os << buf;
  }
  os << "RMS by GT distance:\n";
  for (size_t b = 0; b < bin_count.size(); ++b) {
    std::snprintf(buf, sizeof(buf), "  [%5.2f, %5.2f) m  n=%-9zu rms %8.4f m  rel %7.4f\n", bin_edges_m[b],
                  bin_edges_m[b + 1], bin_count[b], bin_rms_m[b], bin_abs_rel[b]);
    os << buf;
  }
  return os.str();
}

}  // namespace geosem::eval
