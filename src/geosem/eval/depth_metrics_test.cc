// Depth metrics against a brute-force reference on random maps, range limits, pooling over
// frames, and empty bins; KITTI background hole filling on hand-made rows, against a per-pixel
// reference on random maps, and the fill_holes protocol on a hand-computed example.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/eval/depth_metrics.h"

namespace geosem::eval {
namespace {

struct Frame {
  DepthImage pred, gt;
};

Frame RandomFrame(int w, int h, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  Frame f{DepthImage(w, h), DepthImage(w, h)};
  for (int i = 0; i < w * h; ++i) {
    const float r = u(rng);
    f.gt.data()[i] = r < 0.1f ? 0.0f : r < 0.12f ? std::numeric_limits<float>::infinity() : 0.2f + 14.0f * u(rng);
    const float q = u(rng);
    f.pred.data()[i] = q < 0.1f ? 0.0f : q < 0.12f ? std::nanf("") : std::max(0.01f, f.gt.data()[i] + 3.0f * (u(rng) - 0.5f) * (1 + q * 3));
    if (f.gt.data()[i] == std::numeric_limits<float>::infinity()) f.pred.data()[i] = 5.0f;
  }
  return f;
}

// Plain reference over a list of frames.
struct Ref {
  double n_eval = 0, n_pred = 0, rel = 0, sq = 0;
  std::vector<double> under, bin_sq, bin_n;
};
Ref Reference(const std::vector<Frame>& frames, const DepthMetricsOptions& o) {
  Ref r;
  r.under.assign(o.error_thresholds_m.size(), 0);
  r.bin_sq.assign(o.distance_bin_edges_m.size() - 1, 0);
  r.bin_n.assign(o.distance_bin_edges_m.size() - 1, 0);
  for (const Frame& f : frames)
    for (int y = 0; y < f.gt.height(); ++y)
      for (int x = 0; x < f.gt.width(); ++x) {
        const double g = f.gt(x, y), p = f.pred(x, y);
        if (!(g >= o.min_depth_m && g <= o.max_depth_m) || !(g > 0) || std::isinf(g)) continue;
        r.n_eval += 1;
        if (!(p > 0) || std::isinf(p) || std::isnan(p)) continue;
        r.n_pred += 1;
        r.rel += std::fabs(p - g) / g;
        r.sq += (p - g) * (p - g);
        for (size_t t = 0; t < o.error_thresholds_m.size(); ++t) r.under[t] += std::fabs(p - g) < o.error_thresholds_m[t];
        for (size_t b = 0; b + 1 < o.distance_bin_edges_m.size(); ++b)
          if (g >= o.distance_bin_edges_m[b] && g < o.distance_bin_edges_m[b + 1]) {
            r.bin_sq[b] += (p - g) * (p - g);
            r.bin_n[b] += 1;
          }
      }
  return r;
}

TEST(DepthMetrics, MatchesBruteForceOverSeveralFrames) {
  DepthMetricsOptions o;  // 0.5 - 10 m, default curves
  std::vector<Frame> frames;
  DepthEvaluator a(o), b(o), all(o);
  for (int i = 0; i < 4; ++i) {
    frames.push_back(RandomFrame(80 + i, 60, 11 + i));
    (i % 2 ? a : b).Add(frames.back().pred, frames.back().gt);
    all.Add(frames.back().pred, frames.back().gt);
  }
  a.Merge(b);
  const Ref ref = Reference(frames, o);
  for (const DepthMetrics& m : {a.Result(), all.Result()}) {
    EXPECT_EQ(m.frames, 4u);
    EXPECT_EQ(m.evaluated, size_t(ref.n_eval));
    EXPECT_EQ(m.predicted, size_t(ref.n_pred));
    EXPECT_NEAR(m.density, ref.n_pred / ref.n_eval, 1e-12);
    EXPECT_NEAR(m.abs_rel, ref.rel / ref.n_pred, 1e-9);
    EXPECT_NEAR(m.rms_m, std::sqrt(ref.sq / ref.n_pred), 1e-9);
    for (size_t t = 0; t < ref.under.size(); ++t) {
      EXPECT_NEAR(m.under_predicted[t], ref.under[t] / ref.n_pred, 1e-12);
      EXPECT_NEAR(m.under_all[t], ref.under[t] / ref.n_eval, 1e-12);
    }
    for (size_t bin = 0; bin < ref.bin_n.size(); ++bin) {
      EXPECT_EQ(m.bin_count[bin], size_t(ref.bin_n[bin]));
      EXPECT_NEAR(m.bin_rms_m[bin], std::sqrt(ref.bin_sq[bin] / ref.bin_n[bin]), 1e-9);
    }
  }
}

TEST(DepthMetrics, PerfectAndScaledPredictions) {
  Frame f = RandomFrame(50, 40, 3);
  const DepthMetrics perfect = EvaluateDepth(f.gt, f.gt);
  EXPECT_DOUBLE_EQ(perfect.abs_rel, 0.0);
  EXPECT_DOUBLE_EQ(perfect.rms_m, 0.0);
  EXPECT_DOUBLE_EQ(perfect.density, 1.0);
  // 10% too far everywhere: relative error exactly 0.1.
  DepthImage scaled = f.gt;
  for (float& z : scaled.vec()) z *= 1.1f;
  EXPECT_NEAR(EvaluateDepth(scaled, f.gt).abs_rel, 0.1, 1e-6);
}

TEST(DepthMetrics, RangeLimitsAndEmptyBins) {
  DepthImage gt(4, 1), pred(4, 1);
  gt.vec() = {0.3f, 1.5f, 2.5f, 12.0f};  // 0.3 and 12 m are outside 0.5 - 10 m
  pred.vec() = {9.0f, 1.0f, 0.0f, 1.0f};
  DepthMetricsOptions o;
  o.distance_bin_edges_m = {0.5, 2, 5, 10};
  const DepthMetrics m = EvaluateDepth(pred, gt, o);
  EXPECT_EQ(m.evaluated, 2u);
  EXPECT_EQ(m.predicted, 1u);
  EXPECT_NEAR(m.abs_rel, 0.5 / 1.5, 1e-6);
  EXPECT_NEAR(m.rms_m, 0.5, 1e-6);
  EXPECT_EQ(m.bin_count, (std::vector<size_t>{1, 0, 0}));
  EXPECT_TRUE(std::isnan(m.bin_rms_m[1]));
  EXPECT_TRUE(m.ToJson()["rms_by_distance"]["rms_m"][1].is_null());
  EXPECT_NE(m.ToTable().find("abs rel"), std::string::npos);
}

DepthImage FromRows(const std::vector<std::vector<float>>& rows) {
  DepthImage d(static_cast<int>(rows.front().size()), static_cast<int>(rows.size()));
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x) d(x, y) = rows[y][x];
  return d;
}
std::vector<float> Row(const DepthImage& d, int y) { return std::vector<float>(d.row(y), d.row(y) + d.width()); }

TEST(FillHolesBackground, InteriorRunsTakeTheFartherSideBorderRunsTheNearestValue) {
  const float nan = std::nanf(""), inf = std::numeric_limits<float>::infinity();
  const DepthImage in = FromRows({
      {0, 4, 0, 0, 2, -1, 6, 0},           // left border, interior (4 | 2), interior (2 | 6), right border
      {nan, 3, inf, 1, 0, 0, nan, -inf},   // NaN and +-inf are holes like 0 and negatives
      {1, 2, 3, 4, 5, 6, 7, 8},            // nothing to fill
      {0, 0, 0, 9, 0, 0, 0, 0},            // one valid pixel fills its whole row
  });
  const DepthImage out = FillHolesBackground(in);
  EXPECT_EQ(Row(out, 0), (std::vector<float>{4, 4, 4, 4, 2, 6, 6, 6}));
  EXPECT_EQ(Row(out, 1), (std::vector<float>{3, 3, 3, 1, 1, 1, 1, 1}));
  EXPECT_EQ(Row(out, 2), Row(in, 2));
  EXPECT_EQ(Row(out, 3), (std::vector<float>(8, 9.0f)));
}

TEST(FillHolesBackground, EmptyRowsTakeTheNearestFilledRowAndTheLargerDepthOnATie) {
  const DepthImage in = FromRows({
      {0, 0, 0},    // above the first valid row: row 1
      {1, 0, 2},    // -> 1 2 2
      {0, 0, 0},    // nearer row 1 (1) than row 5 (3)
      {0, 0, 0},    // tie between rows 1 and 5: the larger depth per pixel
      {0, 0, 0},    // nearer row 5
      {3, 0, 0.5f}, // -> 3 3 0.5
      {0, 0, 0},    // below the last valid row: row 5
  });
  const DepthImage out = FillHolesBackground(in);
  EXPECT_EQ(Row(out, 0), (std::vector<float>{1, 2, 2}));
  EXPECT_EQ(Row(out, 1), (std::vector<float>{1, 2, 2}));
  EXPECT_EQ(Row(out, 2), (std::vector<float>{1, 2, 2}));
  EXPECT_EQ(Row(out, 3), (std::vector<float>{3, 3, 2}));
  EXPECT_EQ(Row(out, 4), (std::vector<float>{3, 3, 0.5f}));
  EXPECT_EQ(Row(out, 5), (std::vector<float>{3, 3, 0.5f}));
  EXPECT_EQ(Row(out, 6), (std::vector<float>{3, 3, 0.5f}));
}

TEST(FillHolesBackground, EmptyImageStaysEmpty) {
  const DepthImage in = FromRows({{0, std::nanf(""), -2}, {-std::numeric_limits<float>::infinity(), 0, 0}});
  const DepthImage out = FillHolesBackground(in);
  EXPECT_EQ(out.vec(), (std::vector<float>(6, 0.0f)));
  EXPECT_TRUE(FillHolesBackground(DepthImage()).empty());
  EXPECT_TRUE(FillHolesBackground(DepthImage(0, 3)).empty());
}

TEST(FillHolesBackground, MatchesPerPixelReferenceOnRandomMaps) {
  // Reference: an invalid pixel of a row with valid pixels takes max(nearest valid to the left,
  // nearest valid to the right), or the one that exists.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const int w = 1 + trial * 3, h = 1 + (trial * 7) % 13;
    DepthImage in(w, h);
    const float hole = 0.2f + 0.04f * trial;  // up to ~100% holes
    for (float& z : in.vec()) {
      const float r = u(rng);
      z = r < hole * 0.8f ? 0.0f : r < hole ? std::nanf("") : 0.5f + 9 * u(rng);
    }
    const DepthImage out = FillHolesBackground(in);
    for (int y = 0; y < h; ++y) {
      bool any = false;
      for (int x = 0; x < w; ++x) any |= in(x, y) > 0;
      if (!any) continue;  // empty rows: the hand-made test above
      for (int x = 0; x < w; ++x) {
        const float z = in(x, y);
        if (z > 0) {
          EXPECT_EQ(out(x, y), z);
          continue;
        }
        float l = -1, r = -1;
        for (int i = x - 1; i >= 0 && l < 0; --i)
          if (in(i, y) > 0) l = in(i, y);
        for (int i = x + 1; i < w && r < 0; ++i)
          if (in(i, y) > 0) r = in(i, y);
        EXPECT_EQ(out(x, y), std::max(l, r)) << "trial " << trial << " (" << x << ", " << y << ")";
      }
    }
    bool any_valid = false;
    for (float z : in.vec()) any_valid |= z > 0;
    for (float z : out.vec()) EXPECT_TRUE(any_valid ? (std::isfinite(z) && z > 0) : z == 0.0f);
  }
}

TEST(DepthMetrics, FillHolesHandComputed) {
  // GT (0.5 - 10 m):     1 2 4 0 | 3 3 0 3      (0 = no GT)
  // prediction:          1 0 2 0 | 0 0 0 0
  // filled (KITTI):      1 2 2 2 | 1 2 2 2      (row 1 is copied from row 0)
  const DepthImage gt = FromRows({{1, 2, 4, 0}, {3, 3, 0, 3}});
  const DepthImage pred = FromRows({{1, 0, 2, 0}, {0, 0, 0, 0}});
  DepthMetricsOptions o;
  o.fill_holes = true;
  const DepthMetrics m = EvaluateDepth(pred, gt, o);
  EXPECT_EQ(m.evaluated, 6u);
  EXPECT_EQ(m.predicted, 6u);
  EXPECT_DOUBLE_EQ(m.density, 1.0);
  EXPECT_TRUE(m.fill_holes);
  EXPECT_EQ(m.predicted_raw, 2u);
  EXPECT_DOUBLE_EQ(m.density_raw, 2.0 / 6);
  // |errors| 0 0 2 | 2 1 1; relative 0 0 1/2 | 2/3 1/3 1/3.
  EXPECT_NEAR(m.abs_rel, (0.5 + 2.0 / 3 + 1.0 / 3 + 1.0 / 3) / 6, 1e-12);
  EXPECT_NEAR(m.rms_m, std::sqrt(10.0 / 6), 1e-12);
  EXPECT_NEAR(m.mae_m, 6.0 / 6, 1e-12);
  EXPECT_EQ(m.ToJson()["fill_holes"], true);
  EXPECT_EQ(m.ToJson()["predicted_raw"], 2);
  EXPECT_NE(m.ToTable().find("holes filled"), std::string::npos);
  // The sparse protocol on the same frame: only the two predicted pixels.
  const DepthMetrics sparse = EvaluateDepth(pred, gt);
  EXPECT_FALSE(sparse.fill_holes);
  EXPECT_EQ(sparse.predicted, 2u);
  EXPECT_EQ(sparse.predicted_raw, 2u);
  EXPECT_DOUBLE_EQ(sparse.density, 2.0 / 6);
  EXPECT_NEAR(sparse.abs_rel, 0.25, 1e-12);
  EXPECT_NEAR(sparse.rms_m, std::sqrt(2.0), 1e-12);
  EXPECT_EQ(sparse.ToJson()["fill_holes"], false);
  // An empty prediction stays empty: density 0, rel undefined.
  const DepthMetrics none = EvaluateDepth(DepthImage(4, 2), gt, o);
  EXPECT_EQ(none.predicted, 0u);
  EXPECT_DOUBLE_EQ(none.density, 0.0);
  EXPECT_TRUE(std::isnan(none.abs_rel));
}

TEST(DepthMetrics, FillHolesOnRandomFramesEvaluatesEveryGtPixel) {
  DepthMetricsOptions o;
  o.fill_holes = true;
  DepthEvaluator e(o), sparse;
  std::vector<Frame> filled;
  for (int i = 0; i < 3; ++i) {
    Frame f = RandomFrame(40 + i, 30, 100 + i);
    e.Add(f.pred, f.gt);
    sparse.Add(f.pred, f.gt);
    filled.push_back({FillHolesBackground(f.pred), f.gt});
  }
  const DepthMetrics m = e.Result(), s = sparse.Result();
  const Ref ref = Reference(filled, o);
  EXPECT_EQ(m.evaluated, s.evaluated);
  EXPECT_EQ(m.predicted, m.evaluated);
  EXPECT_DOUBLE_EQ(m.density, 1.0);
  EXPECT_EQ(m.predicted_raw, s.predicted);
  EXPECT_NEAR(m.density_raw, s.density, 1e-15);
  EXPECT_NEAR(m.abs_rel, ref.rel / ref.n_pred, 1e-9);
  EXPECT_NEAR(m.rms_m, std::sqrt(ref.sq / ref.n_pred), 1e-9);
  DepthEvaluator plain;
  EXPECT_THROW(e.Merge(plain), Error);  // protocols must not be mixed
}

// The class mask (the paper's protocol: classes 1-8) against a reference: the same pixels left
// out by zeroing the GT depth where the class is Unknown or Background (what the network's
// evaluation did before the mask), over random frames with labels of every kind, ids above 9
// included (they count as Background).
TEST(DepthMetrics, ClassMaskEqualsLeavingThoseGtPixelsOut) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ud(0.2f, 12.f), un(-0.5f, 0.5f);
  std::uniform_int_distribution<int> ul(0, 12);
  DepthEvaluator masked(DepthMetricsOptions::SurfaceProtocol()), zeroed{DepthMetricsOptions()};
  size_t kept = 0, total = 0;
  for (int f = 0; f < 4; ++f) {
    DepthImage gt(40, 30), pred(40, 30);
    LabelImage lab(40, 30);
    for (size_t i = 0; i < gt.size(); ++i) {
      gt.data()[i] = ud(rng);
      pred.data()[i] = i % 7 == 0 ? 0.f : gt.data()[i] + un(rng);
      lab.data()[i] = static_cast<uint8_t>(ul(rng));
    }
    DepthImage z = gt;
    for (size_t i = 0; i < z.size(); ++i) {
      const uint8_t id = ClassTable::ToChallengeId(lab.data()[i]);
      if (id == ClassTable::kUnknown || id == ClassTable::kBackground) z.data()[i] = 0;
      else ++kept;
      ++total;
    }
    masked.Add(pred, gt, "frame", &lab);
    zeroed.Add(pred, z, "frame");
  }
  const DepthMetrics a = masked.Result(), b = zeroed.Result();
  ASSERT_GT(kept, total / 3);
  ASSERT_LT(kept, total);
  EXPECT_EQ(a.evaluated, b.evaluated);
  EXPECT_EQ(a.predicted, b.predicted);
  EXPECT_EQ(a.abs_rel, b.abs_rel);
  EXPECT_EQ(a.rms_m, b.rms_m);
  EXPECT_EQ(a.under_all, b.under_all);
  EXPECT_EQ(a.bin_count, b.bin_count);
  // A mask needs the labels, of the GT's size.
  DepthImage gt(4, 4, 1.0f);
  EXPECT_THROW(masked.Add(gt, gt, "no labels"), Error);
  LabelImage small(2, 2, 1);
  EXPECT_THROW(masked.Add(gt, gt, "small labels", &small), Error);
  // Evaluators of different masks do not merge.
  EXPECT_THROW(masked.Merge(zeroed), Error);
}

TEST(DepthMetrics, RejectsBadInput) {
  DepthEvaluator e;
  EXPECT_THROW(e.Add(DepthImage(3, 3), DepthImage(3, 4)), Error);
  DepthMetricsOptions o;
  o.max_depth_m = 0.2;
  EXPECT_THROW(DepthEvaluator{o}, Error);
  o = DepthMetricsOptions();
  o.error_thresholds_m = {1, 0.5};
  EXPECT_THROW(DepthEvaluator{o}, Error);
  DepthMetricsOptions other;
  other.distance_bin_edges_m = {1, 2};
  DepthEvaluator x, y(other);
  EXPECT_THROW(x.Merge(y), Error);
}

}  // namespace
}  // namespace geosem::eval
