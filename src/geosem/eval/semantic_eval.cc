#include "geosem/eval/semantic_eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/io/rdms.h"

namespace geosem::eval {

void SemanticFolderOptions::Check() const {
  for (int k : cams) GEOSEM_CHECK(k >= 0, "SemanticFolderOptions.cams: expected camera indices >= 0, got ", k);
  GEOSEM_CHECK(min_depth_m >= 0 && std::isfinite(min_depth_m), "SemanticFolderOptions.min_depth_m: expected >= 0, got ",
               min_depth_m);
  GEOSEM_CHECK(max_depth_m > min_depth_m, "SemanticFolderOptions.max_depth_m: expected > min_depth_m (", min_depth_m,
               "), got ", max_depth_m);
  for (uint8_t c : classes)
    GEOSEM_CHECK(c >= 1 && c <= ClassTable::kBackground, "SemanticFolderOptions.classes: expected ids 1..",
                 int(ClassTable::kBackground), ", got ", int(c));
}

namespace {

constexpr int kIds = ClassTable::kNumIds;

// Adds the counted pixels of one frame to `m`; updates the ignored counters of `r`.
void AddFrame(const LabelImage& gt, const LabelImage& pred, const DepthImage* depth, const SemanticFolderOptions& o,
              const bool* selected, ConfusionMatrix* m, SemanticFolderResult* r) {
  uint64_t hist[kIds * kIds] = {};
  uint64_t unknown = 0, other_class = 0, out_of_range = 0;
  const uint8_t* g = gt.data();
  const uint8_t* p = pred.data();
  for (size_t i = 0; i < gt.size(); ++i) {
    const uint8_t gi = ClassTable::ToChallengeId(g[i]);
    if (gi == ClassTable::kUnknown) {
      ++unknown;
      continue;
    }
    if (!selected[gi]) {
      ++other_class;
      continue;
    }
    if (depth) {
      const float z = depth->data()[i];
      if (!(std::isfinite(z) && z > 0 && z >= o.min_depth_m && z <= o.max_depth_m)) {
        ++out_of_range;
        continue;
      }
    }
    ++hist[gi * kIds + ClassTable::ToChallengeId(p[i])];
  }
  for (int a = 1; a < kIds; ++a)
    for (int b = 0; b < kIds; ++b)
      if (hist[a * kIds + b]) m->Add(static_cast<uint8_t>(a), static_cast<uint8_t>(b), hist[a * kIds + b]);
  r->pixels += gt.size();
  r->ignored_unknown += unknown;
  r->ignored_class += other_class;
  r->ignored_depth += out_of_range;
}

std::vector<uint8_t> SelectedIds(const SemanticFolderOptions& o) {
  if (!o.classes.empty()) return o.classes;
  return ClassTable::FusedIds();  // 1..9
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::vector<uint8_t> Ids(int first, int last) {
  std::vector<uint8_t> v;
  for (int c = first; c <= last; ++c) v.push_back(static_cast<uint8_t>(c));
  return v;
}

}  // namespace

SemanticFolderResult EvaluateSemanticsFolder(const std::string& pred_dir, const std::string& seq_dir,
                                             const SemanticFolderOptions& o) {
  o.Check();
  GEOSEM_CHECK(FileExists(pred_dir), pred_dir, ": prediction folder does not exist");
  const io::Sequence gt_seq = io::Sequence::Open(seq_dir);
  const io::Sequence pred_seq = io::Sequence::Open(pred_dir);

  std::vector<int> cams = o.cams;
  if (cams.empty()) {
    for (int k : pred_seq.cameras())
      for (int f : pred_seq.frames(k))
        if (pred_seq.Has(k, f, io::kPredLabelSuffix)) {
          cams.push_back(k);
          break;
        }
    GEOSEM_CHECK(!cams.empty(), pred_dir, ": no ", io::kPredLabelSuffix, " prediction in any vcam_k folder");
  }
  std::sort(cams.begin(), cams.end());
  cams.erase(std::unique(cams.begin(), cams.end()), cams.end());

  bool selected[kIds] = {};
  for (uint8_t c : SelectedIds(o)) selected[c] = true;

  struct Job {
    int cam, frame;
  };
  std::vector<Job> jobs;
  SemanticFolderResult r;
  for (int k : cams) {
    size_t gt_frames = 0;
    for (int f : gt_seq.frames(k)) {
      if (!gt_seq.Has(k, f, io::kLabelSuffix)) continue;
      ++gt_frames;
      if (!pred_seq.Has(k, f, io::kPredLabelSuffix)) {
        GEOSEM_CHECK(o.allow_missing, pred_seq.Path(k, f, io::kPredLabelSuffix),
                     ": missing prediction for GT frame ", gt_seq.Path(k, f, io::kLabelSuffix));
        ++r.frames_missing;
        continue;
      }
      jobs.push_back({k, f});
    }
    GEOSEM_CHECK(gt_frames > 0, seq_dir, ": no ", io::kLabelSuffix, " GT labels for vcam_", k);
  }
  GEOSEM_CHECK(!jobs.empty(), pred_dir, ": no ", io::kPredLabelSuffix, " prediction for a GT frame of ", seq_dir);

  Progress progress("eval semantics", jobs.size(), "frames", o.show_progress);
  for (int k : cams) {
    ConfusionMatrix cam_matrix;
    size_t cam_frames = 0;
    for (const Job& j : jobs) {
      if (j.cam != k) continue;
      const std::string gp = gt_seq.Path(j.cam, j.frame, io::kLabelSuffix);
      const std::string pp = pred_seq.Path(j.cam, j.frame, io::kPredLabelSuffix);
      const LabelImage gt = io::ReadLabelPng(gp);
      const LabelImage pred = io::ReadLabelPng(pp);
      GEOSEM_CHECK(pred.SameSize(gt), pp, ": prediction is ", pred.width(), "x", pred.height(), " but GT ", gp, " is ",
                   gt.width(), "x", gt.height());
      DepthImage depth;
      if (o.depth_range()) {
        const std::string dp = gt_seq.Path(j.cam, j.frame, io::kDepthSuffix);
        GEOSEM_CHECK(gt_seq.Has(j.cam, j.frame, io::kDepthSuffix), dp,
                     ": GT depth is needed for the depth range (--min-depth / --max-depth) but does not exist");
        depth = io::ReadDmap(dp, gt.width(), gt.height());
      }
      AddFrame(gt, pred, o.depth_range() ? &depth : nullptr, o, selected, &cam_matrix, &r);
      ++cam_frames;
      progress.Advance();
    }
    r.matrix.Merge(cam_matrix);
    r.frames += cam_frames;
    if (cam_frames == 0) continue;
    r.per_camera.emplace_back(k, cam_matrix);
    r.frames_per_camera.emplace_back(k, cam_frames);
  }
  progress.Finish();
  return r;
}

std::vector<uint8_t> ParseClassList(const std::string& list) {
  std::vector<uint8_t> out;
  const std::string expect = "expected comma-separated class ids 1.." + std::to_string(int(ClassTable::kBackground)) +
                             ", ranges (1-8) or class names";
  auto id_of = [&](const std::string& s) -> int {
    if (s.empty()) Fail("class list '", list, "': empty item; ", expect);
    if (std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      const int v = s.size() > 3 ? 1000 : std::stoi(s);
      GEOSEM_CHECK(v >= 1 && v <= ClassTable::kBackground, "class list '", list, "': id ", s, " is outside 1..",
                   int(ClassTable::kBackground));
      return v;
    }
    int v = 0;
    try {
      v = ClassTable::IdFromName(s);
    } catch (const Error& e) {
      Fail("class list '", list, "': ", e.what());
    }
    GEOSEM_CHECK(v != ClassTable::kUnknown, "class list '", list, "': Unknown (0) cannot be evaluated");
    return v;
  };
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const size_t dash = item.find('-');
    if (dash != std::string::npos && dash > 0) {
      const int a = id_of(item.substr(0, dash)), b = id_of(item.substr(dash + 1));
      GEOSEM_CHECK(a <= b, "class list '", list, "': range ", item, " is empty");
      for (int c = a; c <= b; ++c) out.push_back(static_cast<uint8_t>(c));
    } else {
      out.push_back(static_cast<uint8_t>(id_of(item)));
    }
  }
  GEOSEM_CHECK(!out.empty(), "class list '", list, "': ", expect);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

nlohmann::json SemanticFolderToJson(const SemanticFolderResult& r, const SemanticFolderOptions& o) {
  const SemanticScores s = r.matrix.Scores();
  nlohmann::json j;
  j["frames"] = r.frames;
  j["frames_missing"] = r.frames_missing;
  j["pixels"] = {{"all", r.pixels},
                 {"counted", r.matrix.total()},
                 {"ignored_unknown", r.ignored_unknown},
                 {"ignored_class", r.ignored_class},
                 {"ignored_depth", r.ignored_depth}};
  j["overall_accuracy"] = Num(s.overall_accuracy);
  j["mean_accuracy"] = Num(s.mean_accuracy);
  j["mean_iou_1_8"] = Num(MeanIouOver(s, Ids(1, 8)));
  j["mean_iou_1_9"] = Num(MeanIouOver(s, Ids(1, 9)));
  j["classes"] = SelectedIds(o);
  j["depth_range_m"] = o.depth_range() ? nlohmann::json{o.min_depth_m, Num(o.max_depth_m)} : nlohmann::json(nullptr);
  const nlohmann::json scores = ScoresToJson(s, &r.matrix);
  j["per_class"] = scores["per_class"];
  j["confusion"] = scores["confusion"];
  nlohmann::json per_cam = nlohmann::json::object();
  for (size_t i = 0; i < r.per_camera.size(); ++i) {
    const SemanticScores cs = r.per_camera[i].second.Scores();
    per_cam["vcam_" + std::to_string(r.per_camera[i].first)] = {
        {"frames", r.frames_per_camera[i].second},
        {"pixels", cs.total},
        {"overall_accuracy", Num(cs.overall_accuracy)},
        {"mean_accuracy", Num(cs.mean_accuracy)},
        {"mean_iou_1_8", Num(MeanIouOver(cs, Ids(1, 8)))},
        {"mean_iou_1_9", Num(MeanIouOver(cs, Ids(1, 9)))}};
  }
  j["per_camera"] = per_cam;
  return j;
}

std::string FormatSemanticFolder(const SemanticFolderResult& r) {
  const SemanticScores s = r.matrix.Scores();
  std::ostringstream os;
  char buf[256];
  std::snprintf(buf, sizeof(buf), "frames %zu (%zu missing skipped), pixels %llu, counted %llu\n", r.frames,
                r.frames_missing, static_cast<unsigned long long>(r.pixels),
                static_cast<unsigned long long>(r.matrix.total()));
  os << buf;
  std::snprintf(buf, sizeof(buf), "  ignored: GT Unknown %llu, GT class not selected %llu, GT depth out of range %llu\n",
                static_cast<unsigned long long>(r.ignored_unknown), static_cast<unsigned long long>(r.ignored_class),
                static_cast<unsigned long long>(r.ignored_depth));
  os << buf;
  std::snprintf(buf, sizeof(buf),
                "overall accuracy %.4f   mean accuracy %.4f   mIoU classes 1-8 %.4f   mIoU classes 1-9 %.4f\n",
                s.overall_accuracy, s.mean_accuracy, MeanIouOver(s, Ids(1, 8)), MeanIouOver(s, Ids(1, 9)));
  os << buf;
  os << "  id class          GT pixels   predicted    accuracy    IoU\n";
  for (const ClassScore& c : s.per_class) {
    std::snprintf(buf, sizeof(buf), "  %2d %-12s %11llu %11llu %11.4f %7.4f\n", int(c.id), ClassTable::Name(c.id),
                  static_cast<unsigned long long>(c.gt_count), static_cast<unsigned long long>(c.pred_count),
                  c.accuracy, c.iou);
    os << buf;
  }
  os << "confusion (rows GT 1-9, columns predicted 0-9):\n      ";
  for (int p = 0; p < r.matrix.num_ids(); ++p) {
    std::snprintf(buf, sizeof(buf), " %10d", p);
    os << buf;
  }
  os << "\n";
  for (int g = 1; g < r.matrix.num_ids(); ++g) {
    std::snprintf(buf, sizeof(buf), "  %2d  ", g);
    os << buf;
    for (int p = 0; p < r.matrix.num_ids(); ++p) {
      std::snprintf(buf, sizeof(buf), " %10llu", static_cast<unsigned long long>(r.matrix.at(g, p)));
      os << buf;
    }
    os << "\n";
  }
  return os.str();
}

}  // namespace geosem::eval
