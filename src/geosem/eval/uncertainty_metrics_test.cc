// Sparsification curves against an exact sort-based reference on random maps (the binned curves
// agree to the bins' resolution), the oracle and the random ranking's known shapes, the stereo
// support split; reliability / ECE on hand-computed cases; the distance-to-stereo baseline
// against brute force; bad scores are one error naming the frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/eval/uncertainty_metrics.h"

namespace geosem::eval {
namespace {

DepthMetricsOptions AllPixels() {
  DepthMetricsOptions o;
  o.min_depth_m = 0.5;
  o.max_depth_m = 10;
  return o;  // no class mask
}

struct Scene {
  DepthImage pred, gt;
  ImageF score;
};

// GT in 1..9 m, prediction = GT + noise of a per-pixel scale s; the score is s times a factor
// with some randomness (an informative but imperfect uncertainty).
Scene Random(int w, int h, uint32_t seed, double noise_in_score) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> n(0, 1);
  Scene s{DepthImage(w, h), DepthImage(w, h), ImageF(w, h)};
  for (int i = 0; i < w * h; ++i) {
    const double g = 1 + 8 * u(rng);
    const double scale = 0.01 + 0.2 * u(rng) * u(rng);
    s.gt.data()[i] = float(g);
    s.pred.data()[i] = float(std::max(0.05, g + g * scale * n(rng)));
    s.score.data()[i] = float(scale * std::exp(noise_in_score * n(rng)));
  }
  return s;
}

// Exact reference: sort by key descending, drop the first round(f N), rel / RMS of the rest.
void ExactRemaining(const Scene& s, const std::vector<double>& key, double f, double* rel, double* rms) {
  std::vector<size_t> idx(key.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return key[a] > key[b]; });
  const size_t drop = static_cast<size_t>(std::llround(f * key.size()));
  double r = 0, q = 0;
  for (size_t k = drop; k < idx.size(); ++k) {
    const size_t i = idx[k];
    const double e = s.pred.data()[i] - s.gt.data()[i];
    r += std::abs(e) / s.gt.data()[i];
    q += e * e;
  }
  const double m = double(idx.size() - drop);
  *rel = r / m;
  *rms = std::sqrt(q / m);
}

TEST(Sparsification, MatchesAnExactSortOnRandomMaps) {
  const Scene s = Random(160, 120, 7, 0.5);
  SparsificationAccumulator acc(AllPixels());
  acc.Add(s.pred, s.score, s.gt, LabelImage(), "random");
  const SparsificationCurve c = acc.Curve(20);
  ASSERT_EQ(c.pixels, s.gt.size());
  std::vector<double> by_score, by_rel, by_sq;
  for (size_t i = 0; i < s.gt.size(); ++i) {
    const double e = s.pred.data()[i] - s.gt.data()[i];
    by_score.push_back(s.score.data()[i]);
    by_rel.push_back(std::abs(e) / s.gt.data()[i]);
    by_sq.push_back(e * e);
  }
  for (size_t k = 0; k < c.removed.size(); ++k) {
    double r, q, ro, qo, dummy;
    ExactRemaining(s, by_score, c.removed[k], &r, &q);
    ExactRemaining(s, by_rel, c.removed[k], &ro, &dummy);
    ExactRemaining(s, by_sq, c.removed[k], &dummy, &qo);
    // Bins 0.34 % apart in the key: the binned curve is within a fraction of a percent.
    EXPECT_NEAR(c.rel[k], r, 0.01 * r) << "f " << c.removed[k];
    EXPECT_NEAR(c.rms[k], q, 0.01 * q) << "f " << c.removed[k];
    EXPECT_NEAR(c.oracle_rel[k], ro, 0.01 * ro) << "f " << c.removed[k];
    EXPECT_NEAR(c.oracle_rms[k], qo, 0.01 * qo) << "f " << c.removed[k];
    // No ranking beats the oracle.
    EXPECT_GE(c.rel[k], c.oracle_rel[k] * (1 - 1e-3));
    EXPECT_GE(c.rms[k], c.oracle_rms[k] * (1 - 1e-3));
  }
  // Removing the uncertain pixels helps: the curve falls.
  EXPECT_LT(c.rel.back(), 0.7 * c.rel.front());
  EXPECT_GT(c.ause_rel, 0);
}

TEST(Sparsification, TheOracleRankingHasZeroAreaAndAConstantScoreIsFlat) {
  Scene s = Random(128, 96, 11, 0);
  Scene oracle = s, flat = s;
  for (size_t i = 0; i < s.gt.size(); ++i) {
    oracle.score.data()[i] = std::abs(s.pred.data()[i] - s.gt.data()[i]) / s.gt.data()[i];
    flat.score.data()[i] = 0.25f;
  }
  SparsificationAccumulator a(AllPixels()), b(AllPixels());
  a.Add(oracle.pred, oracle.score, oracle.gt, LabelImage(), "oracle");
  b.Add(flat.pred, flat.score, flat.gt, LabelImage(), "flat");
  const SparsificationCurve ca = a.Curve(), cb = b.Curve();
  EXPECT_NEAR(ca.ause_rel, 0, 1e-3 * ca.rel.front());
  for (size_t k = 0; k < cb.rel.size(); ++k) {
    // Ties are removed evenly: every fraction keeps the mean.
    EXPECT_NEAR(cb.rel[k], cb.rel.front(), 1e-9);
    EXPECT_NEAR(cb.rms[k], cb.rms.front(), 1e-9);
  }
  // The flat curve's area is the area under (full - oracle).
  double area = 0;
  for (size_t k = 1; k < cb.removed.size(); ++k)
    area += (cb.removed[k] - cb.removed[k - 1]) * 0.5 *
            ((cb.rel[k] - cb.oracle_rel[k]) + (cb.rel[k - 1] - cb.oracle_rel[k - 1]));
  EXPECT_NEAR(cb.ause_rel, area, 1e-12);
  EXPECT_GT(cb.ause_rel, 10 * ca.ause_rel + 1e-6);
}

TEST(Sparsification, HandComputedFourPixelsAndTheSupportSplit) {
  // Errors (m) 0.4, 0.3, 0.2, 0.1 at GT 2 m; scores rank them 2nd, 1st, 3rd, 4th.
  DepthImage gt(4, 1, 2.f), pred(4, 1), raw(4, 1, 0.f);
  ImageF score(4, 1);
  const float err[4] = {0.4f, 0.3f, 0.2f, 0.1f}, sc[4] = {0.5f, 0.9f, 0.2f, 0.1f};
  for (int i = 0; i < 4; ++i) pred.data()[i] = 2.f + err[i], score.data()[i] = sc[i];
  raw.data()[2] = 2.f, raw.data()[3] = 2.f;  // the two low-error pixels have stereo
  SparsificationAccumulator acc(AllPixels());
  acc.Add(pred, score, gt, LabelImage(), "four", &raw);
  const SparsificationCurve c = acc.Curve(4);  // removed 0, 0.25, 0.5, 0.75
  ASSERT_EQ(c.removed.size(), 4u);
  EXPECT_NEAR(c.rel[0], (0.4 + 0.3 + 0.2 + 0.1) / 2 / 4, 1e-6);
  EXPECT_NEAR(c.rel[1], (0.4 + 0.2 + 0.1) / 2 / 3, 1e-6);  // drops 0.3 (highest score)
  EXPECT_NEAR(c.oracle_rel[1], (0.3 + 0.2 + 0.1) / 2 / 3, 1e-6);
  EXPECT_NEAR(c.rms[2], std::sqrt((0.04 + 0.01) / 2), 1e-6);
  EXPECT_NEAR(c.oracle_rms[3], 0.1, 1e-6);
  EXPECT_EQ(c.supported, 2u);
  EXPECT_EQ(c.holes, 2u);
  EXPECT_NEAR(c.holes_mean_score, 0.7, 1e-6);
  EXPECT_NEAR(c.supported_mean_score, 0.15, 1e-6);
  EXPECT_NEAR(c.holes_mean_abs_err, 0.35, 1e-6);
}

TEST(Sparsification, RejectsBadScoresNamingTheFrame) {
  DepthImage gt(3, 2, 2.f), pred(3, 2, 2.1f);
  ImageF score(3, 2, 0.1f);
  SparsificationAccumulator acc(AllPixels());
  score(1, 1) = std::nanf("");
  try {
    acc.Add(pred, score, gt, LabelImage(), "garden/vcam_0_f00001_dsigma.bin");
    FAIL() << "NaN accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("garden/vcam_0_f00001_dsigma.bin"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("(1, 1)"), std::string::npos) << e.what();
  }
  score(1, 1) = -1;
  EXPECT_THROW(acc.Add(pred, score, gt, LabelImage(), "neg"), Error);
  EXPECT_THROW(acc.Add(pred, ImageF(2, 2, 0.1f), gt, LabelImage(), "size"), Error);
}

TEST(Reliability, ExpectedCalibrationErrorOnHandMadeCases) {
  // 10 pixels of class Grass at confidence 0.75: 8 right (accuracy 0.8) -> ECE 0.05; 10 pixels
  // at 0.35, 2 right -> gap 0.15. Pooled: ECE = (10*0.05 + 10*0.15) / 20 = 0.1, MCE 0.15.
  LabelImage gt(20, 1, ClassTable::kGrass), pred(20, 1, ClassTable::kGrass);
  ImageF conf(20, 1);
  for (int i = 0; i < 10; ++i) conf.data()[i] = 0.75f;
  for (int i = 10; i < 20; ++i) conf.data()[i] = 0.35f;
  pred.data()[0] = pred.data()[1] = ClassTable::kHedge;  // 8 of the first 10 right
  for (int i = 12; i < 20; ++i) pred.data()[i] = ClassTable::kTree;  // 2 of the second 10 right
  ReliabilityAccumulator acc(15);
  acc.Add(pred, conf, gt, "hand");
  const Reliability r = acc.Result();
  EXPECT_EQ(r.pixels, 20u);
  EXPECT_NEAR(r.ece, 0.1, 1e-6);
  EXPECT_NEAR(r.mce, 0.15, 1e-6);
  EXPECT_NEAR(r.accuracy, 0.5, 1e-12);
  // Unknown GT is not counted; a perfectly calibrated set has ECE 0.
  LabelImage gt2(10, 1, ClassTable::kUnknown), pred2(10, 1, ClassTable::kRose);
  ImageF conf2(10, 1, 1.0f);
  for (int i = 0; i < 5; ++i) gt2.data()[i] = ClassTable::kRose;
  ReliabilityAccumulator acc2(15);
  acc2.Add(pred2, conf2, gt2, "calibrated");
  EXPECT_EQ(acc2.Result().pixels, 5u);
  EXPECT_NEAR(acc2.Result().ece, 0, 1e-12);
  conf2(3, 0) = 1.5f;
  EXPECT_THROW(acc2.Add(pred2, conf2, gt2, "bad"), Error);
}

TEST(DistanceToValidDepth, MatchesBruteForce) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  DepthImage raw(37, 23, 0.f);
  for (size_t i = 0; i < raw.size(); ++i) raw.data()[i] = u(rng) < 0.03f ? 3.f : (u(rng) < 0.5f ? std::nanf("") : 0.f);
  const ImageF d = DistanceToValidDepth(raw);
  for (int y = 0; y < raw.height(); ++y)
    for (int x = 0; x < raw.width(); ++x) {
      double best = 1e9;
      for (int v = 0; v < raw.height(); ++v)
        for (int q = 0; q < raw.width(); ++q)
          if (raw(q, v) > 0) best = std::min(best, std::hypot(double(q - x), double(v - y)));
      EXPECT_NEAR(d(x, y), best, 1e-3 * best + 1e-4) << x << "," << y;
    }
  const ImageF none = DistanceToValidDepth(DepthImage(4, 3, 0.f));
  EXPECT_NEAR(none(1, 1), 5.0, 1e-6);
}

}  // namespace
}  // namespace geosem::eval
