#include "geosem/eval/semantic_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "geosem/core/error.h"

namespace geosem::eval {

void SemanticOptions::Check() const {
  GEOSEM_CHECK(num_ids >= 2 && num_ids <= 256, "SemanticOptions.num_ids: expected 2..256, got ", num_ids);
}

ConfusionMatrix::ConfusionMatrix(const SemanticOptions& options) : options_(options) {
  options_.Check();
  counts_.assign(static_cast<size_t>(options_.num_ids) * options_.num_ids, 0);
}

uint8_t ConfusionMatrix::Map(uint8_t id) const {
  if (options_.map_to_challenge_ids) id = ClassTable::ToChallengeId(id);
  if (id >= options_.num_ids)
    Fail("class id ", int(id), " is outside 0..", options_.num_ids - 1,
         " (enable map_to_challenge_ids to map ids above ", int(ClassTable::kBackground), ")");
  return id;
}

void ConfusionMatrix::Add(uint8_t gt, uint8_t pred, uint64_t count) {
  const uint8_t g = Map(gt);
  if (g == ClassTable::kUnknown) return;
  const uint8_t p = Map(pred);
  counts_[static_cast<size_t>(g) * options_.num_ids + p] += count;
}

void ConfusionMatrix::AddImages(const LabelImage& gt, const LabelImage& pred, const char* where) {
  GEOSEM_CHECK(gt.SameSize(pred), where, ": ground truth is ", gt.width(), "x", gt.height(), " but prediction is ",
               pred.width(), "x", pred.height());
  // Histogram the raw pairs first (256x256), then map: keeps the per-pixel loop branch-free.
  std::vector<uint64_t> hist(256 * 256, 0);
  const uint8_t* g = gt.data();
  const uint8_t* p = pred.data();
  for (size_t i = 0; i < gt.size(); ++i) ++hist[static_cast<size_t>(g[i]) * 256 + p[i]];
  for (int a = 0; a < 256; ++a)
    for (int b = 0; b < 256; ++b)
      if (hist[a * 256 + b]) Add(static_cast<uint8_t>(a), static_cast<uint8_t>(b), hist[a * 256 + b]);
}

void ConfusionMatrix::AddLabels(const std::vector<uint8_t>& gt, const std::vector<uint8_t>& pred, const char* where) {
  GEOSEM_CHECK(gt.size() == pred.size(), where, ": ", gt.size(), " ground-truth labels but ", pred.size(),
               " predictions");
  std::vector<uint64_t> hist(256 * 256, 0);
  for (size_t i = 0; i < gt.size(); ++i) ++hist[static_cast<size_t>(gt[i]) * 256 + pred[i]];
  for (int a = 0; a < 256; ++a)
    for (int b = 0; b < 256; ++b)
      if (hist[a * 256 + b]) Add(static_cast<uint8_t>(a), static_cast<uint8_t>(b), hist[a * 256 + b]);
}

void ConfusionMatrix::Merge(const ConfusionMatrix& other) {
  GEOSEM_CHECK(other.num_ids() == num_ids(), "ConfusionMatrix::Merge: sizes differ (", num_ids(), " vs ",
               other.num_ids(), ")");
  for (size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
}

uint64_t ConfusionMatrix::total() const {
  uint64_t t = 0;
  for (uint64_t c : counts_) t += c;
  return t;
}

SemanticScores ConfusionMatrix::Scores() const {
  const int n = options_.num_ids;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  SemanticScores s;
  s.total = total();
  uint64_t tp_sum = 0;
  double acc_sum = 0, iou_sum = 0;
  int acc_n = 0, iou_n = 0;
  for (int c = 1; c < n; ++c) {
    ClassScore cs;
    cs.id = static_cast<uint8_t>(c);
    cs.tp = at(c, c);
    for (int j = 0; j < n; ++j) cs.gt_count += at(c, j);
    for (int i = 1; i < n; ++i) cs.pred_count += at(i, c);
    tp_sum += cs.tp;
    cs.accuracy = cs.gt_count ? static_cast<double>(cs.tp) / cs.gt_count : nan;
    const uint64_t uni = cs.gt_count + cs.pred_count - cs.tp;
    cs.iou = uni ? static_cast<double>(cs.tp) / uni : nan;
    if (cs.gt_count) acc_sum += cs.accuracy, ++acc_n;
    if (uni) iou_sum += cs.iou, ++iou_n;
    s.per_class.push_back(cs);
  }
  s.overall_accuracy = s.total ? static_cast<double>(tp_sum) / s.total : nan;
  s.mean_accuracy = acc_n ? acc_sum / acc_n : nan;
  s.mean_iou = iou_n ? iou_sum / iou_n : nan;
  return s;
}

SemanticScores ScoreLabelImages(const LabelImage& gt, const LabelImage& pred, const SemanticOptions& options) {
  ConfusionMatrix m(options);
  m.AddImages(gt, pred);
  return m.Scores();
}

namespace {
double MeanOver(const SemanticScores& s, const std::vector<uint8_t>& ids, bool iou) {
  double sum = 0;
  int n = 0;
  for (const ClassScore& c : s.per_class) {
    if (std::find(ids.begin(), ids.end(), c.id) == ids.end()) continue;
    const double v = iou ? c.iou : c.accuracy;
    if (std::isnan(v)) continue;
    sum += v;
    ++n;
  }
  return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
}  // namespace

double MeanIouOver(const SemanticScores& scores, const std::vector<uint8_t>& ids) { return MeanOver(scores, ids, true); }
double MeanAccuracyOver(const SemanticScores& scores, const std::vector<uint8_t>& ids) {
  return MeanOver(scores, ids, false);
}

nlohmann::json ScoresToJson(const SemanticScores& s, const ConfusionMatrix* m) {
  nlohmann::json per = nlohmann::json::array();
  for (const auto& c : s.per_class)
    per.push_back({{"id", c.id},
                   {"name", ClassTable::Name(c.id)},
                   {"gt_count", c.gt_count},
                   {"pred_count", c.pred_count},
                   {"tp", c.tp},
                   {"accuracy", Num(c.accuracy)},
                   {"iou", Num(c.iou)}});
  nlohmann::json j = {{"total", s.total},
                      {"overall_accuracy", Num(s.overall_accuracy)},
                      {"mean_accuracy", Num(s.mean_accuracy)},
                      {"mean_iou", Num(s.mean_iou)},
                      {"per_class", per}};
  if (m) {
    nlohmann::json rows = nlohmann::json::array();
    for (int g = 0; g < m->num_ids(); ++g) {
      nlohmann::json row = nlohmann::json::array();
      for (int p = 0; p < m->num_ids(); ++p) row.push_back(m->at(g, p));
      rows.push_back(row);
    }
    j["confusion"] = rows;
  }
  return j;
}

}  // namespace geosem::eval
