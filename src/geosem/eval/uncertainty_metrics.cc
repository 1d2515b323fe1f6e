#include "geosem/eval/uncertainty_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"

namespace geosem::eval {

namespace {
constexpr double kLogMin = -7.0, kLogMax = 5.0;  // log10 range of the score bins
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
}  // namespace

int SparsificationAccumulator::BinOf(double v) {
  if (!(v > 0)) return 0;  // 0 (and the smallest scores) share bin 0
  const double t = (std::log10(v) - kLogMin) / (kLogMax - kLogMin);
  return 1 + std::clamp(static_cast<int>(t * (kBins - 1)), 0, kBins - 1);
}

void SparsificationAccumulator::Bins::Merge(const Bins& o) {
  for (size_t i = 0; i < n.size(); ++i) n[i] += o.n[i], rel[i] += o.rel[i], sq[i] += o.sq[i];
}

SparsificationAccumulator::SparsificationAccumulator(const DepthMetricsOptions& protocol) : protocol_(protocol) {
  protocol_.Check();
}

void SparsificationAccumulator::Add(const DepthImage& pred, const ImageF& score, const DepthImage& gt,
                                    const LabelImage& gt_labels, const std::string& where, const DepthImage* raw) {
  GEOSEM_CHECK(pred.SameSize(gt), where, ": prediction is ", pred.width(), "x", pred.height(), " but ground truth is ",
               gt.width(), "x", gt.height());
  GEOSEM_CHECK(score.SameSize(gt), where, ": uncertainty is ", score.width(), "x", score.height(), " but ground truth is ",
               gt.width(), "x", gt.height());
  GEOSEM_CHECK(raw == nullptr || raw->SameSize(gt), where, ": raw depth is ", raw ? raw->width() : 0, "x",
               raw ? raw->height() : 0, " but ground truth is ", gt.width(), "x", gt.height());
  const bool masked = !protocol_.classes.empty();
  bool keep[256];
  if (masked) {
    GEOSEM_CHECK(gt_labels.SameSize(gt), where, ": the depth protocol's class mask needs GT labels of the GT depth's size");
    for (int v = 0; v < 256; ++v)
      keep[v] = std::find(protocol_.classes.begin(), protocol_.classes.end(),
                          ClassTable::ToChallengeId(static_cast<uint8_t>(v))) != protocol_.classes.end();
  }
  for (size_t i = 0; i < gt.size(); ++i) {
    const double u = score.data()[i];
    GEOSEM_CHECK(std::isfinite(u) && u >= 0, where, ": uncertainty at pixel (", i % gt.width(), ", ", i / gt.width(),
                 ") is ", u, " (must be finite and >= 0)");
    const double g = gt.data()[i];
    if (!std::isfinite(g) || !(g > 0) || g < protocol_.min_depth_m || g > protocol_.max_depth_m) continue;
    if (masked && !keep[gt_labels.data()[i]]) continue;
    const double p = pred.data()[i];
    if (!std::isfinite(p) || !(p > 0)) continue;
    const double e = p - g, r = std::abs(e) / g, s = e * e;
    by_score_.Add(BinOf(u), r, s);
    by_rel_.Add(BinOf(r), r, s);
    by_sq_.Add(BinOf(s), r, s);
    if (raw) {
      const float z = raw->data()[i];
      if (std::isfinite(z) && z > 0) sup_n_ += 1, sup_score_ += u, sup_err_ += std::abs(e);
      else hole_n_ += 1, hole_score_ += u, hole_err_ += std::abs(e);
    }
  }
}

void SparsificationAccumulator::Merge(const SparsificationAccumulator& o) {
  by_score_.Merge(o.by_score_);
  by_rel_.Merge(o.by_rel_);
  by_sq_.Merge(o.by_sq_);
  sup_n_ += o.sup_n_, hole_n_ += o.hole_n_, sup_score_ += o.sup_score_, hole_score_ += o.hole_score_;
  sup_err_ += o.sup_err_, hole_err_ += o.hole_err_;
}

namespace {
// rel and RMS of what is left when the top `remove` pixels of the ranking (highest bins first;
// a bin cut in part gives its share of its sums) are taken away.
void Remaining(const std::vector<double>& n, const std::vector<double>& rel, const std::vector<double>& sq,
               double total, double remove, double* out_rel, double* out_rms) {
  double left = remove, kr = 0, ks = 0, kn = 0;
  double tr = 0, ts = 0;
  for (size_t i = 0; i < n.size(); ++i) tr += rel[i], ts += sq[i];
  for (size_t i = n.size(); i-- > 0 && left > 0;) {
    if (n[i] == 0) continue;
    const double take = std::min(left, n[i]);
    const double f = take / n[i];
    kr += rel[i] * f, ks += sq[i] * f, kn += take;
    left -= take;
  }
  const double m = total - kn;
  *out_rel = m > 0 ? (tr - kr) / m : std::numeric_limits<double>::quiet_NaN();
  *out_rms = m > 0 ? std::sqrt(std::max(0.0, ts - ks) / m) : std::numeric_limits<double>::quiet_NaN();
}
double Trapezoid(const std::vector<double>& x, const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 1; i < x.size(); ++i) s += (x[i] - x[i - 1]) * 0.5 * ((a[i] - b[i]) + (a[i - 1] - b[i - 1]));
  return s;
}
}  // namespace

SparsificationCurve SparsificationAccumulator::Curve(int steps) const {
  GEOSEM_CHECK(steps >= 2, "sparsification needs >= 2 steps, got ", steps);
  SparsificationCurve c;
  double total = 0;
  for (double v : by_score_.n) total += v;
  c.pixels = static_cast<size_t>(total);
  for (int k = 0; k < steps; ++k) {
    const double f = double(k) / steps;  // 0 .. 1 - 1/steps
    c.removed.push_back(f);
    double r, q;
    Remaining(by_score_.n, by_score_.rel, by_score_.sq, total, f * total, &r, &q);
    c.rel.push_back(r), c.rms.push_back(q);
    Remaining(by_rel_.n, by_rel_.rel, by_rel_.sq, total, f * total, &r, &q);
    c.oracle_rel.push_back(r);
    Remaining(by_sq_.n, by_sq_.rel, by_sq_.sq, total, f * total, &r, &q);
    c.oracle_rms.push_back(q);
  }
  if (total > 0) {
    c.ause_rel = Trapezoid(c.removed, c.rel, c.oracle_rel);
    c.ause_rms = Trapezoid(c.removed, c.rms, c.oracle_rms);
  } else {
    c.ause_rel = c.ause_rms = std::numeric_limits<double>::quiet_NaN();
  }
  c.supported = static_cast<size_t>(sup_n_);
  c.holes = static_cast<size_t>(hole_n_);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  c.supported_mean_score = sup_n_ > 0 ? sup_score_ / sup_n_ : nan;
  c.holes_mean_score = hole_n_ > 0 ? hole_score_ / hole_n_ : nan;
  c.supported_mean_abs_err = sup_n_ > 0 ? sup_err_ / sup_n_ : nan;
  c.holes_mean_abs_err = hole_n_ > 0 ? hole_err_ / hole_n_ : nan;
  return c;
}

nlohmann::json SparsificationCurve::Json() const {
  nlohmann::json j;
  j["pixels"] = pixels;
  j["removed"] = removed;
  auto arr = [](const std::vector<double>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (double x : v) a.push_back(Num(x));
    return a;
  };
  j["rel"] = arr(rel);
  j["rms_m"] = arr(rms);
  j["oracle_rel"] = arr(oracle_rel);
  j["oracle_rms_m"] = arr(oracle_rms);
  j["ause_rel"] = Num(ause_rel);
  j["ause_rms_m"] = Num(ause_rms);
  if (supported + holes > 0) {
    j["stereo_supported"] = {{"pixels", supported},
                             {"mean_score", Num(supported_mean_score)},
                             {"mean_abs_err_m", Num(supported_mean_abs_err)}};
    j["stereo_holes"] = {
        {"pixels", holes}, {"mean_score", Num(holes_mean_score)}, {"mean_abs_err_m", Num(holes_mean_abs_err)}};
  }
  return j;
}

ReliabilityAccumulator::ReliabilityAccumulator(int bins) : bins_(bins), n_(bins, 0), conf_(bins, 0), correct_(bins, 0) {
  GEOSEM_CHECK(bins >= 1 && bins <= 1000, "reliability bins must be 1..1000, got ", bins);
}

void ReliabilityAccumulator::Add(const LabelImage& pred, const ImageF& confidence, const LabelImage& gt,
                                 const std::string& where) {
  GEOSEM_CHECK(pred.SameSize(gt), where, ": predicted labels are ", pred.width(), "x", pred.height(), " but GT is ",
               gt.width(), "x", gt.height());
  GEOSEM_CHECK(confidence.SameSize(gt), where, ": confidence is ", confidence.width(), "x", confidence.height(),
               " but GT is ", gt.width(), "x", gt.height());
  for (size_t i = 0; i < gt.size(); ++i) {
    const float c = confidence.data()[i];
    GEOSEM_CHECK(std::isfinite(c) && c >= 0 && c <= 1, where, ": confidence at pixel (", i % gt.width(), ", ",
                 i / gt.width(), ") is ", c, " (must be in [0, 1])");
    const uint8_t g = ClassTable::ToChallengeId(gt.data()[i]);
    if (g == ClassTable::kUnknown) continue;
    const int b = std::min(bins_ - 1, static_cast<int>(c * bins_));
    n_[b] += 1;
    conf_[b] += c;
    correct_[b] += ClassTable::ToChallengeId(pred.data()[i]) == g ? 1 : 0;
  }
}

void ReliabilityAccumulator::Merge(const ReliabilityAccumulator& o) {
  GEOSEM_CHECK(o.bins_ == bins_, "merging reliability of ", o.bins_, " bins into ", bins_);
  for (int b = 0; b < bins_; ++b) n_[b] += o.n_[b], conf_[b] += o.conf_[b], correct_[b] += o.correct_[b];
}

Reliability ReliabilityAccumulator::Result() const {
  Reliability r;
  double N = 0, C = 0, A = 0;
  for (int b = 0; b < bins_; ++b) N += n_[b], C += conf_[b], A += correct_[b];
  r.pixels = static_cast<uint64_t>(N);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.accuracy = N > 0 ? A / N : nan;
  r.mean_confidence = N > 0 ? C / N : nan;
  r.ece = N > 0 ? 0 : nan;
  r.mce = N > 0 ? 0 : nan;
  for (int b = 0; b < bins_; ++b) {
    ReliabilityBin rb;
    rb.lo = double(b) / bins_;
    rb.hi = double(b + 1) / bins_;
    rb.count = static_cast<uint64_t>(n_[b]);
    rb.mean_confidence = n_[b] > 0 ? conf_[b] / n_[b] : nan;
    rb.accuracy = n_[b] > 0 ? correct_[b] / n_[b] : nan;
    if (n_[b] > 0) {
      const double gap = std::abs(rb.accuracy - rb.mean_confidence);
      r.ece += n_[b] / N * gap;
      r.mce = std::max(r.mce, gap);
    }
    r.bins.push_back(rb);
  }
  return r;
}

nlohmann::json Reliability::Json() const {
  nlohmann::json j;
  j["pixels"] = pixels;
  j["ece"] = Num(ece);
  j["mce"] = Num(mce);
  j["accuracy"] = Num(accuracy);
  j["mean_confidence"] = Num(mean_confidence);
  nlohmann::json b = nlohmann::json::array();
  for (const auto& x : bins)
    b.push_back({{"lo", x.lo}, {"hi", x.hi}, {"count", x.count}, {"mean_confidence", Num(x.mean_confidence)},
                 {"accuracy", Num(x.accuracy)}});
  j["bins"] = b;
  return j;
}

ImageF DistanceToValidDepth(const DepthImage& raw) {
  const int W = raw.width(), H = raw.height();
  ImageF out(W, H, 0.f);
  if (raw.empty()) return out;
  cv::Mat holes(H, W, CV_8U);
  bool any = false;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float z = raw(x, y);
      const bool valid = std::isfinite(z) && z > 0;
      holes.at<uint8_t>(y, x) = valid ? 0 : 255;
      any = any || valid;
    }
  if (!any) {
    const float diag = std::sqrt(float(W) * W + float(H) * H);
    for (size_t i = 0; i < out.size(); ++i) out.data()[i] = diag;
    return out;
  }
  cv::Mat dist;
  cv::distanceTransform(holes, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) out(x, y) = dist.at<float>(y, x);
  return out;
}

}  // namespace geosem::eval
