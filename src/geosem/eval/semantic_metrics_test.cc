#include "geosem/eval/semantic_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geosem/core/error.h"

namespace geosem::eval {
namespace {

TEST(ConfusionMatrix, HandComputedExample) {
  // GT / prediction pairs: 4x (1,1), 1x (1,2), 2x (2,2), 1x (2,1), 1x (3,0), 3x (0,*) ignored.
  ConfusionMatrix m;
  m.Add(1, 1, 4);
  m.Add(1, 2);
  m.Add(2, 2, 2);
  m.Add(2, 1);
  m.Add(3, 0);
  m.Add(0, 5, 3);
  EXPECT_EQ(m.total(), 9u);
  EXPECT_EQ(m.at(1, 2), 1u);
  EXPECT_EQ(m.at(0, 5), 0u);
  const SemanticScores s = m.Scores();
  EXPECT_DOUBLE_EQ(s.overall_accuracy, 6.0 / 9.0);
  // acc: class 1 4/5, class 2 2/3, class 3 0/1.
  EXPECT_DOUBLE_EQ(s.mean_accuracy, (4.0 / 5 + 2.0 / 3 + 0.0) / 3);
  // IoU: class 1 4/(5+5-4)=4/6, class 2 2/(3+3-2)=2/4, class 3 0/(1+0-0)=0.
  EXPECT_DOUBLE_EQ(s.mean_iou, (4.0 / 6 + 2.0 / 4 + 0.0) / 3);
  ASSERT_EQ(s.per_class.size(), 9u);
  EXPECT_EQ(s.per_class[0].id, 1);
  EXPECT_EQ(s.per_class[0].pred_count, 5u);
  EXPECT_TRUE(std::isnan(s.per_class[4].accuracy));  // class 5: no GT, never predicted on labelled samples
  EXPECT_TRUE(std::isnan(s.per_class[4].iou));
}

TEST(ConfusionMatrix, PredictedButAbsentClassLowersMeanIouOnly) {
  ConfusionMatrix m;
  m.Add(1, 1, 3);
  m.Add(1, 4, 1);
  const SemanticScores s = m.Scores();
  EXPECT_DOUBLE_EQ(s.mean_accuracy, 0.75);         // only class 1 has GT
  EXPECT_DOUBLE_EQ(s.mean_iou, (0.75 + 0.0) / 2);  // class 4 has IoU 0
}

TEST(ConfusionMatrix, MatchesBruteForceOnRandomImages) {
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> L(0, 11);
  LabelImage gt(37, 23), pred(37, 23);
  for (size_t i = 0; i < gt.size(); ++i) {
    gt.data()[i] = static_cast<uint8_t>(L(rng));
    pred.data()[i] = rng() % 4 ? gt.data()[i] : static_cast<uint8_t>(L(rng));
  }
  const SemanticScores s = ScoreLabelImages(gt, pred);
  // Brute force straight from the definitions, ids > 9 -> 9, GT 0 ignored.
  auto map = [](uint8_t v) { return v > 9 ? 9 : v; };
  double n = 0, correct = 0, acc_sum = 0, iou_sum = 0;
  int acc_n = 0, iou_n = 0;
  for (size_t i = 0; i < gt.size(); ++i)
    if (map(gt.data()[i])) n += 1, correct += map(gt.data()[i]) == map(pred.data()[i]);
  for (int c = 1; c <= 9; ++c) {
    double tp = 0, g = 0, p = 0;
    for (size_t i = 0; i < gt.size(); ++i) {
      const int a = map(gt.data()[i]), b = map(pred.data()[i]);
      if (!a) continue;
      tp += a == c && b == c;
      g += a == c;
      p += b == c;
    }
    if (g > 0) acc_sum += tp / g, ++acc_n;
    if (g + p - tp > 0) iou_sum += tp / (g + p - tp), ++iou_n;
  }
  EXPECT_EQ(s.total, static_cast<uint64_t>(n));
  EXPECT_NEAR(s.overall_accuracy, correct / n, 1e-12);
  EXPECT_NEAR(s.mean_accuracy, acc_sum / acc_n, 1e-12);
  EXPECT_NEAR(s.mean_iou, iou_sum / iou_n, 1e-12);
  // Identical images: everything is 1.
  const SemanticScores same = ScoreLabelImages(gt, gt);
  EXPECT_DOUBLE_EQ(same.overall_accuracy, 1.0);
  EXPECT_DOUBLE_EQ(same.mean_accuracy, 1.0);
  EXPECT_DOUBLE_EQ(same.mean_iou, 1.0);
}

TEST(ConfusionMatrix, IdMappingAndErrors) {
  ConfusionMatrix mapped;
  mapped.Add(11, 9);
  EXPECT_EQ(mapped.at(9, 9), 1u);
  SemanticOptions raw;
  raw.map_to_challenge_ids = false;
  ConfusionMatrix strict(raw);
  EXPECT_THROW(strict.Add(11, 9), Error);
  EXPECT_THROW(strict.Add(1, 10), Error);
  EXPECT_THROW(mapped.AddImages(LabelImage(3, 2), LabelImage(2, 3)), Error);
  EXPECT_THROW(mapped.AddLabels({1, 2}, {1}), Error);
  SemanticOptions bad;
  bad.num_ids = 1;
  EXPECT_THROW(ConfusionMatrix m(bad), Error);
  ConfusionMatrix a, b;
  a.Add(2, 3, 5);
  b.Add(2, 3, 2);
  a.Merge(b);
  EXPECT_EQ(a.at(2, 3), 7u);
  const SemanticScores empty = ConfusionMatrix().Scores();
  EXPECT_TRUE(std::isnan(empty.overall_accuracy));
}

TEST(ConfusionMatrix, MeansOverClassSubsetsAndJson) {
  // Class 1: 3 TP; GT 9 (Background) predicted as 1 twice; class 4 predicted once on GT 1.
  ConfusionMatrix m;
  m.Add(1, 1, 3);
  m.Add(1, 4);
  m.Add(9, 1, 2);
  const SemanticScores s = m.Scores();
  const double iou1 = 3.0 / (4 + 5 - 3);  // GT_1 = 4, P_1 = 5
  EXPECT_DOUBLE_EQ(MeanIouOver(s, ClassTable::SurfaceIds()), (iou1 + 0.0) / 2);    // 1 and 4; 9 left out
  EXPECT_DOUBLE_EQ(MeanIouOver(s, ClassTable::FusedIds()), (iou1 + 0.0 + 0.0) / 3);  // 1, 4 and 9 (IoU 0)
  EXPECT_DOUBLE_EQ(MeanIouOver(s, ClassTable::FusedIds()), s.mean_iou);
  EXPECT_DOUBLE_EQ(MeanAccuracyOver(s, ClassTable::SurfaceIds()), 0.75);
  EXPECT_DOUBLE_EQ(MeanAccuracyOver(s, ClassTable::FusedIds()), s.mean_accuracy);
  EXPECT_TRUE(std::isnan(MeanIouOver(s, {2, 3})));
  const nlohmann::json j = ScoresToJson(s, &m);
  EXPECT_EQ(j["total"], 6);
  EXPECT_EQ(j["per_class"][0]["name"], "Grass");
  EXPECT_TRUE(j["per_class"][1]["iou"].is_null());
  EXPECT_EQ(j["confusion"][9][1], 2);
  EXPECT_FALSE(ScoresToJson(s).contains("confusion"));
}

}  // namespace
}  // namespace geosem::eval
