#include "geosem/report/run_results.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <regex>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/eval/depth_metrics.h"
#include "geosem/io/png.h"
#include "geosem/io/run_layout.h"
#include "geosem/io/rdms.h"

namespace geosem::report {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::optional<json> ReadJsonIf(const std::string& path) {
  if (!FileExists(path) || fs::is_directory(path)) return std::nullopt;
  try {
    return json::parse(ReadFileText(path));
  } catch (const json::exception& e) {
    GEOSEM_CHECK(false, path, ": not valid JSON (", e.what(), ")");
  }
  return std::nullopt;
}

bool HasVcam(const std::string& dir) {
  if (dir.empty() || !fs::is_directory(dir)) return false;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && e.path().filename().string().rfind("vcam_", 0) == 0) return true;
  return false;
}

const json* At(const std::optional<json>& j, std::initializer_list<const char*> path) {
  if (!j) return nullptr;
  const json* p = &*j;
  for (const char* k : path) {
    if (!p->is_object() || !p->contains(k)) return nullptr;
    p = &(*p)[k];
  }
  return p;
}

std::optional<double> Num(const std::optional<json>& j, std::initializer_list<const char*> path) {
  const json* p = At(j, path);
  if (!p || !p->is_number()) return std::nullopt;
  return p->get<double>();
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace

LoadedRun LoadRun(const RunInputs& in) {
  using namespace io::run_layout;
  GEOSEM_CHECK(!in.dir.empty(), "report: --run needs a folder");
  GEOSEM_CHECK(fs::is_directory(in.dir), in.dir, ": run folder does not exist (--run)");
  LoadedRun r;
  r.dir = in.dir;
  r.name = in.name.empty() ? fs::path(in.dir).lexically_normal().filename().string() : in.name;
  if (r.name.empty() || r.name == ".") r.name = fs::absolute(in.dir).lexically_normal().parent_path().filename().string();
  const std::string d = in.dir + "/";

  if (FileExists(d + kMesh)) r.mesh_path = d + kMesh;
  else if (FileExists(d + kSubmission)) r.mesh_path = d + kSubmission;
  else r.missing.push_back("no mesh (mesh.ply or submission.ply): no 3D view");

  r.timings = ReadJsonIf(d + kTimings);
  if (!r.timings) r.missing.push_back("no timings.json: no per-stage timings");
  r.run = ReadJsonIf(d + kRunJson);
  r.eval = ReadJsonIf(d + kSubmissionEval);
  if (!r.eval) r.eval = ReadJsonIf(d + kMeshEval);
  if (!r.eval)
    r.missing.push_back("no submission.eval.json (geosem eval mesh): no 3D geometry, 3DRMS or 3D semantics metrics");
  const std::string heat = RunFile(in.dir, kHeatDir) + "/";
  if (FileExists(heat + kHeatMeshToGt)) r.heat_mesh_to_gt = heat + kHeatMeshToGt;
  if (FileExists(heat + kHeatGtToMesh)) r.heat_gt_to_mesh = heat + kHeatGtToMesh;
  if (r.heat_mesh_to_gt.empty() && r.heat_gt_to_mesh.empty())
    r.missing.push_back("no heat/ folder (eval mesh --heatmaps): no error heat maps");

  r.metrics = ReadJsonIf(d + kMetrics);
  if (!in.pred.empty()) {
    GEOSEM_CHECK(fs::is_directory(in.pred), in.pred, ": prediction folder does not exist (--pred)");
    if (!r.metrics) r.metrics = ReadJsonIf(RunFile(in.pred, kMetrics));
    r.pred_timings = ReadJsonIf(RunFile(in.pred, kTimings));
  }
  if (!r.metrics) r.missing.push_back("no metrics.json (geosem infer / run): no 2D semantics and depth metrics");

  if (HasVcam(d + kFramesDir)) r.frames_dir = d + kFramesDir;
  else if (HasVcam(in.pred)) r.frames_dir = in.pred;
  else if (HasVcam(in.dir)) r.frames_dir = in.dir;
  else r.missing.push_back("no prediction frames (frames/vcam_k/): no image panels");

  std::string seq = in.sequence;
  if (seq.empty()) {
    const json* s = At(r.run, {"sequence"});
    if (!s || !s->is_string()) s = At(r.metrics, {"sequence"});
    if (s && s->is_string()) seq = s->get<std::string>();
  }
  if (!seq.empty() && !fs::is_directory(seq)) {
    r.missing.push_back("sequence " + seq + " not found: no RGB / GT panels");
    seq.clear();
  } else if (seq.empty()) {
    r.missing.push_back("no sequence (run.json `sequence` or --sequence): no RGB / GT panels, no computed depth curves");
  }
  if (!in.sequence.empty()) GEOSEM_CHECK(!seq.empty(), in.sequence, ": sequence folder does not exist (--sequence)");
  r.sequence = seq;

  const std::string fig5 = in.fig5.empty() ? d + kFig5 : in.fig5;
  if (!in.fig5.empty()) GEOSEM_CHECK(FileExists(in.fig5), in.fig5, ": fig5 JSON does not exist (--fig5)");
  r.fig5 = ReadJsonIf(fig5);
  if (!r.fig5) r.missing.push_back("no fig5.json: no completeness-versus-accuracy plot");
  return r;
}

std::vector<MetricSection> CollectMetrics(const LoadedRun& r) {
  std::vector<MetricSection> out;
  {
    MetricSection s{"sem2d", "2D semantics (network, per pixel)", {}, ""};
    if (At(r.metrics, {"semantics"})) {
      s.rows.push_back({"overall accuracy", Num(r.metrics, {"semantics", "overall_accuracy"})});
      s.rows.push_back({"mean accuracy", Num(r.metrics, {"semantics", "mean_accuracy"})});
      s.rows.push_back({"mIoU classes 1-8", Num(r.metrics, {"semantics", "miou_1_8"})});
      if (const json* iou = At(r.metrics, {"semantics", "iou"}))
        for (const ClassInfo& c : ClassTable::All())
          if (iou->contains(c.name) && (*iou)[c.name].is_number())
            s.rows.push_back({std::string("IoU ") + c.name, (*iou)[c.name].get<double>()});
    } else {
      s.missing = "metrics.json with `semantics` is missing";
    }
    out.push_back(s);
  }
  {
    MetricSection s{"depth", "Depth (per pixel, against GT)", {}, ""};
    if (r.metrics) {
      for (const auto& [key, val] : r.metrics->items()) {
        if (key.rfind("depth_", 0) != 0 || !val.is_object() || !val.contains("abs_rel")) continue;
        const std::string m = key.substr(6);
        s.rows.push_back({m + ": abs rel", Num(r.metrics, {key.c_str(), "abs_rel"}), "%.4f", false});
        s.rows.push_back({m + ": MAE (m)", Num(r.metrics, {key.c_str(), "mae_m"}), "%.4f", false});
        s.rows.push_back({m + ": RMS (m)", Num(r.metrics, {key.c_str(), "rms_m"}), "%.4f", false});
        s.rows.push_back({m + ": density", Num(r.metrics, {key.c_str(), "density"}), "%.3f", true});
      }
    }
    if (r.metrics && r.metrics->is_object()) {  // geosem run / infer: what each depth row means
      for (const auto& [key, val] : r.metrics->items()) {
        if (!val.is_string()) continue;
        if (key == "depth_protocol") s.notes.push_back("protocol: " + val.get<std::string>());
        else if (key == "depth_source" || key == "labels_source") s.notes.push_back(key + ": " + val.get<std::string>());
        else if (key.rfind("depth_", 0) == 0 && key.size() > 11 && key.compare(key.size() - 5, 5, "_note") == 0)
          s.notes.push_back(key.substr(6, key.size() - 11) + ": " + val.get<std::string>());
      }
    }
    if (s.rows.empty()) s.missing = "metrics.json with depth_* entries is missing";
    out.push_back(s);
  }
  {
    MetricSection s{"geom3d", "3D geometry (Table 4)", {}, ""};
    for (const char* scope : {"full", "cropped"}) {
      if (!At(r.eval, {"table4", scope})) continue;
      const std::string p = std::string(scope) + ": ";
      s.rows.push_back({p + "rec->GT mean (m)", Num(r.eval, {"table4", scope, "rec_to_gt", "mean"}), "%.4f", false});
      s.rows.push_back({p + "rec->GT median (m)", Num(r.eval, {"table4", scope, "rec_to_gt", "median"}), "%.4f", false});
      s.rows.push_back({p + "rec->GT RMS (m)", Num(r.eval, {"table4", scope, "rec_to_gt", "rms"}), "%.4f", false});
      s.rows.push_back({p + "rec->GT % < threshold", Num(r.eval, {"table4", scope, "rec_to_gt", "frac_below"}), "%.4f"});
      s.rows.push_back({p + "GT->rec mean (m)", Num(r.eval, {"table4", scope, "gt_to_rec", "mean"}), "%.4f", false});
      s.rows.push_back({p + "GT->rec median (m)", Num(r.eval, {"table4", scope, "gt_to_rec", "median"}), "%.4f", false});
      s.rows.push_back({p + "GT->rec % < threshold", Num(r.eval, {"table4", scope, "gt_to_rec", "frac_below"}), "%.4f"});
    }
    if (s.rows.empty()) s.missing = "submission.eval.json (geosem eval mesh) is missing";
    out.push_back(s);
  }
  {
    MetricSection s{"rdms", "3DRMS protocol", {}, ""};
    if (At(r.eval, {"rdms"}) && !At(r.eval, {"rdms"})->is_null()) {
      s.rows.push_back({"accuracy (m, 90% quantile rec->GT)", Num(r.eval, {"rdms", "accuracy_m"}), "%.4f", false});
      s.rows.push_back({"completeness (GT within threshold)", Num(r.eval, {"rdms", "completeness"}), "%.4f", true});
      if (auto t = Num(r.eval, {"rdms", "gt_to_mesh", "threshold"})) s.rows.push_back({"threshold (m)", t, "%.3f"});
      if (const json* sem = At(r.eval, {"rdms_semantic"}); sem && sem->is_object())
        for (const auto& [k, v] : sem->items())
          if (v.is_number()) s.rows.push_back({"semantic " + k, v.get<double>()});
    } else {
      s.missing = At(r.eval, {"rdms"}) ? "eval ran with --no-protocol" : "submission.eval.json is missing";
    }
    out.push_back(s);
  }
  {
    MetricSection s{"sem3d", "3D semantics (Table 5)", {}, ""};
    for (const char* scope : {"full", "cropped"}) {
      if (!At(r.eval, {"table5", scope})) continue;
      const std::string p = std::string(scope) + ": ";
      s.rows.push_back({p + "overall accuracy", Num(r.eval, {"table5", scope, "overall_accuracy"})});
      s.rows.push_back({p + "mean accuracy", Num(r.eval, {"table5", scope, "mean_accuracy"})});
      s.rows.push_back({p + "mean IoU", Num(r.eval, {"table5", scope, "mean_iou"})});
    }
    if (const json* pc = At(r.eval, {"table5", "full", "per_class"}); pc && pc->is_array())
      for (const json& c : *pc)
        if (c.contains("name") && c.contains("iou") && c["iou"].is_number())
          s.rows.push_back({"full: IoU " + c["name"].get<std::string>(), c["iou"].get<double>()});
    if (s.rows.empty()) s.missing = r.eval ? "Table 5 was skipped (mesh without labels)" : "submission.eval.json is missing";
    out.push_back(s);
  }
  {
    MetricSection s{"timings", "Per-stage timings (ms)", {}, ""};
    const std::optional<json>& t = r.timings;
    if (t && t->is_object()) {
      // Stages in pipeline order, then frame_ms / frame_interval_ms: median (the run's own
      // `median` object when it has the key), mean, p90, total.
      std::vector<std::string> keys = StageLists(*t);
      for (const char* k : {"frame_ms", "frame_interval_ms"})
        if (t->contains(k) && (*t)[k].is_array()) keys.push_back(k);
      for (const std::string& k : keys) {
        std::vector<double> x;
        for (const json& e : (*t)[k])
          if (e.is_number()) x.push_back(e.get<double>());
        if (x.empty()) continue;
        const std::string stage = k.substr(0, k.size() - 3);
        std::optional<double> med = Num(t, {"median", k.c_str()});
        if (!med) med = Median(x);
        double sum = 0;
        for (double e : x) sum += e;
        std::vector<double> sorted = x;
        std::sort(sorted.begin(), sorted.end());
        s.rows.push_back({stage + ": median", med, "%.1f", false});
        s.rows.push_back({stage + ": mean", sum / x.size(), "%.1f", false});
        s.rows.push_back({stage + ": p90", sorted[static_cast<size_t>(0.9 * (sorted.size() - 1))], "%.1f", false});
        s.rows.push_back({stage + ": total", sum, "%.1f", false});
      }
      // Throughput: per_pair_ms = stream wall time / pairs (with overlap: less than frame_ms).
      if (auto pp = Num(t, {"per_pair_ms"}); pp && *pp > 0) {
        s.rows.push_back({"per pair (stream wall time / pairs)", pp, "%.1f", false});
        s.rows.push_back({"throughput (pairs/s)", 1000.0 / *pp, "%.3f", true});
      }
      if (auto v = Num(t, {"stream_ms"})) s.rows.push_back({"stream wall time", v, "%.1f", false});
      if (auto v = Num(t, {"pairs"})) s.rows.push_back({"pairs", v, "%.0f", true});
      // Any other scalar *_ms (final_mesh_ms, evidence_filter_ms, ...), and lists not above.
      for (const auto& [k, v] : t->items()) {
        if (k.size() < 3 || k.compare(k.size() - 3, 3, "_ms") != 0 || k == "per_pair_ms" || k == "stream_ms") continue;
        if (v.is_number()) s.rows.push_back({k.substr(0, k.size() - 3), v.get<double>(), "%.1f", false});
      }
      if (const json* ov = At(t, {"overlap"}); ov && ov->is_boolean())
        s.notes.push_back(std::string("stages of consecutive pairs ") + (ov->get<bool>() ? "overlap" : "run one after another") +
                          " (timings.json `overlap`)");
      if (const json* d = At(t, {"frame_ms_definition"}); d && d->is_string())
        s.notes.push_back("frame: " + d->get<std::string>());
    }
    auto add_lists = [&](const std::optional<json>& tj, const std::string& prefix) {
      if (!tj || !tj->is_object()) return;
      for (const auto& [k, v] : tj->items()) {
        if (k.size() < 3 || k.compare(k.size() - 3, 3, "_ms") != 0) continue;
        if (v.is_number()) {
          s.rows.push_back({prefix + k, v.get<double>(), "%.1f", false});
        } else if (v.is_array() && !v.empty() && v[0].is_number()) {
          std::vector<double> x;
          double sum = 0;
          for (const json& e : v)
            if (e.is_number()) x.push_back(e.get<double>()), sum += e.get<double>();
          s.rows.push_back({prefix + k + " median", Median(x), "%.1f", false});
          s.rows.push_back({prefix + k + " total", sum, "%.1f", false});
        }
      }
    };
    add_lists(r.pred_timings, "infer: ");
    if (const json* te = At(r.eval, {"timings_ms"}); te && te->is_object())
      for (const auto& [k, v] : te->items())
        if (v.is_number()) s.rows.push_back({"eval: " + k, v.get<double>(), "%.1f", false});
    if (s.rows.empty()) s.missing = "timings.json is missing";
    out.push_back(s);
  }
  return out;
}

std::vector<std::string> StageLists(const json& t) {
  std::vector<std::string> out;
  if (!t.is_object()) return out;
  auto is_list = [&](const std::string& k) { return t.contains(k) && t[k].is_array() && !t[k].empty() && t[k][0].is_number(); };
  const std::vector<std::string> order = {"load_ms", "stereo_ms", "net_ms", "filter_ms", "integrate_ms", "mesh_ms"};
  for (const auto& k : order)
    if (is_list(k)) out.push_back(k);
  for (const auto& [k, v] : t.items()) {
    (void)v;
    if (k.size() < 3 || k.compare(k.size() - 3, 3, "_ms") != 0 || k == "frame_ms" || k == "frame_interval_ms") continue;
    if (is_list(k) && std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
  }
  return out;
}

json Fig5Curves(const json& f) {
  if (!f.is_object()) return json::object();
  const json* c = &f;
  if (f.contains("curves") && f["curves"].is_object()) c = &f["curves"];
  else if (f.contains("filters") && f["filters"].is_object()) c = &f["filters"];
  json out = json::object();
  for (const auto& [k, v] : c->items())
    if (v.is_array() && !v.empty() && v[0].is_object()) out[k] = v;
  return out;
}

std::vector<std::pair<int, int>> SampleFrames(const std::string& frames_dir, int max) {
  std::vector<std::pair<int, int>> all;
  if (frames_dir.empty() || max <= 0) return all;
  const std::regex re(R"(vcam_(\d+)_f(\d+)_(dmap\.bin|sem\.png))");
  for (const auto& cam : fs::directory_iterator(frames_dir)) {
    if (!cam.is_directory()) continue;
    for (const auto& f : fs::directory_iterator(cam.path())) {
      std::smatch m;
      const std::string n = f.path().filename().string();
      if (std::regex_match(n, m, re)) all.emplace_back(std::stoi(m[1]), std::stoi(m[2]));
    }
  }
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  if (static_cast<int>(all.size()) <= max) return all;
  std::vector<std::pair<int, int>> out;
  for (int i = 0; i < max; ++i) out.push_back(all[static_cast<size_t>(i) * all.size() / max]);
  return out;
}

json DepthCurves(const LoadedRun& r, int max_frames) {
  if (const json* c = At(r.metrics, {"depth_curves"}); c && c->is_object() && !c->empty()) return *c;
  if (r.frames_dir.empty() || r.sequence.empty()) return nullptr;
  const io::Sequence seq = io::Sequence::Open(r.sequence);
  const std::vector<double> thresholds = [] {
    std::vector<double> t;
    for (int i = 0; i <= 40; ++i) t.push_back(0.005 * std::pow(10.0, i * 2.0 / 40));  // 5 mm .. 0.5 m, log
    return t;
  }();
  // The paper's protocol (classes 1-8, 0.5-10 m) through the one depth evaluator, with the
  // report's finer thresholds and bins.
  eval::DepthMetricsOptions opts = eval::DepthMetricsOptions::SurfaceProtocol();
  opts.error_thresholds_m = thresholds;
  opts.distance_bin_edges_m = {0.5, 1, 2, 3, 4, 5, 6, 8, 10};
  std::map<std::string, eval::DepthEvaluator> acc;
  const std::vector<std::pair<std::string, std::string>> methods = {{"refined", "_dmap.bin"}, {"raw", "_raw_dmap.bin"}, {"fused", "_fused_dmap.bin"}};
  for (const auto& [cam, frame] : SampleFrames(r.frames_dir, max_frames)) {
    if (!seq.Has(cam, frame, io::kDepthSuffix) || !seq.Has(cam, frame, io::kLabelSuffix) ||
        !seq.Has(cam, frame, io::kImageSuffix))
      continue;
    int w = 0, h = 0;
    io::ReadPngSize(seq.Path(cam, frame, io::kImageSuffix), &w, &h);
    const DepthImage gt = io::ReadDmap(seq.Path(cam, frame, io::kDepthSuffix), w, h);
    const LabelImage lab = io::ReadLabelPng(seq.Path(cam, frame, io::kLabelSuffix));
    for (const auto& [name, suffix] : methods) {
      const std::string p = io::FramePath(r.frames_dir, cam, frame, suffix.c_str());
      if (!FileExists(p)) continue;
      const DepthImage pred = io::ReadDmap(p, w, h, io::DepthRole::kPrediction);
      acc.try_emplace(name, opts).first->second.Add(pred, gt, p, &lab);
    }
  }
  if (acc.empty()) return nullptr;
  json out = json::object();
  for (const auto& [name, ev] : acc) {
    const eval::DepthMetrics m = ev.Result();
    json rms = json::array();
    for (double v : m.bin_rms_m) rms.push_back(std::isfinite(v) ? json(v) : json(nullptr));
    out[name] = {{"cdf_thresholds_m", thresholds}, {"cdf", m.under_all}, {"bin_edges_m", m.bin_edges_m},
                 {"rms_per_bin", rms}, {"pixels", m.evaluated},
                 {"source", "computed by geosem report from the sample frames"}};
  }
  return out;
}

}  // namespace geosem::report
