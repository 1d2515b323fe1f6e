// geosem eval depth --pred DIR --sequence DIR [--cams 0,2,4,6,8] [--json OUT.json] [--fill-holes]:
// the paper's depth metrics (abs rel, RMS, fraction under error thresholds, RMS per GT-distance
// bin, density) of predicted _dmap.bin files against the sequence's GT _dmap.bin (docs/stereo.md).
// --fill-holes fills each prediction by the KITTI devkit's background interpolation first
// (eval::FillHolesBackground), so every GT pixel in range is evaluated; the JSON's "protocol"
// says which protocol ran ("sparse" or "kitti_background_fill").
// When the prediction folder has uncertainty maps beside the depth (geosem infer --uncertainty:
// _dsigma.bin; --uncertainty-baselines: _dsigma_stereo.bin, _dsigma_flip.bin), each also gets its
// sparsification curve and AUSE (eval/uncertainty_metrics.h), printed and in the JSON's
// "uncertainty".
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "geosem/io/run_layout.h"
#include "geosem/core/output_guard.h"
#include "geosem/io/run_folder.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/eval/depth_metrics.h"
#include "geosem/eval/uncertainty_metrics.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"

namespace {

using namespace geosem;

struct EvalDepthArgs {
  std::string pred;      // prediction folder: <pred>/vcam_k/vcam_k_fNNNNN_dmap.bin
  std::string sequence;  // GT sequence folder (images give the size; _dmap.bin is the GT)
  std::string cams;      // cameras to evaluate, "0,2" (default: every camera with predictions)
  double min_depth = 0.5;   // GT range evaluated (metres)
  double max_depth = 10.0;
  std::string json;      // output JSON; default <pred>/eval_depth.json
  bool allow_missing = false;  // skip GT frames without a prediction instead of failing
  bool fill_holes = false;     // KITTI background interpolation of each prediction before evaluating
  bool quiet = false;

  void Check() const {
    GEOSEM_CHECK(!pred.empty(), "--pred is required");
    GEOSEM_CHECK(!sequence.empty(), "--sequence is required");
    GEOSEM_CHECK(FileExists(pred), pred, ": prediction folder does not exist (--pred)");
  }
};

std::vector<int> ParseCams(const std::string& s) { return cli::ParseCamList(s, ""); }

int RunEvalDepth(const EvalDepthArgs& a) {
  a.Check();
  cli::GuardPredictionEval(a.pred, a.sequence, a.json);
  const io::Sequence gt_seq = io::Sequence::Open(a.sequence);
  const io::Sequence pred_seq = io::Sequence::Open(a.pred);
  std::vector<int> cams = a.cams.empty() ? pred_seq.cameras() : ParseCams(a.cams);
  struct Job {
    int cam, frame;
  };
  std::vector<Job> jobs;
  for (int k : cams) {
    size_t found = 0;
    for (int f : gt_seq.frames(k)) {
      if (!gt_seq.Has(k, f, io::kDepthSuffix)) continue;
      if (!pred_seq.Has(k, f, io::kDepthSuffix)) {
        GEOSEM_CHECK(a.allow_missing, pred_seq.Path(k, f, io::kDepthSuffix), ": missing prediction for a GT frame (--allow-missing skips it)");
        continue;
      }
      jobs.push_back({k, f});
      ++found;
    }
    GEOSEM_CHECK(found > 0 || a.cams.empty(), a.pred, ": no prediction with GT for vcam_", k, " (--cams)");
  }
  GEOSEM_CHECK(!jobs.empty(), a.pred, ": no predicted _dmap.bin with a GT _dmap.bin in ", a.sequence);

  eval::DepthMetricsOptions o;
  o.min_depth_m = a.min_depth;
  o.max_depth_m = a.max_depth;
  o.fill_holes = a.fill_holes;
  // Bins span the evaluated range in 1 m steps.
  o.distance_bin_edges_m.clear();
  o.distance_bin_edges_m.push_back(a.min_depth);
  for (double e = std::floor(a.min_depth) + 1; e < a.max_depth; e += 1) o.distance_bin_edges_m.push_back(e);
  o.distance_bin_edges_m.push_back(a.max_depth);
  o.Check();
  eval::DepthEvaluator total(o);
  nlohmann::json per_cam = nlohmann::json::object();
  // The uncertainty maps present (judged by the first frame; then every frame must have them).
  struct Unc {
    const char* suffix;
    const char* name;
  };
  std::vector<Unc> uncs;
  for (const Unc& u : {Unc{io::kDepthSigmaSuffix, "learned"}, Unc{io::kDepthSigmaStereoSuffix, "stereo_distance"},
                       Unc{io::kDepthSigmaFlipSuffix, "flip"}})
    if (pred_seq.Has(jobs.front().cam, jobs.front().frame, u.suffix)) uncs.push_back(u);
  std::vector<eval::SparsificationAccumulator> sparse(uncs.size(), eval::SparsificationAccumulator(o));
  Progress progress("eval depth", jobs.size(), "frames", !a.quiet);
  for (int k : cams) {
    eval::DepthEvaluator cam_eval(o);
    for (const Job& j : jobs) {
      if (j.cam != k) continue;
      int w = 0, h = 0;
      io::ReadPngSize(gt_seq.Path(j.cam, j.frame, io::kImageSuffix), &w, &h);
      const std::string pp = pred_seq.Path(j.cam, j.frame, io::kDepthSuffix);
      const DepthImage gt = io::ReadDmap(gt_seq.Path(j.cam, j.frame, io::kDepthSuffix), w, h);
      const DepthImage pred = io::ReadDmap(pp, w, h, io::DepthRole::kPrediction);
      cam_eval.Add(pred, gt, pp);
      for (size_t u = 0; u < uncs.size(); ++u) {
        const std::string up = pred_seq.Path(j.cam, j.frame, uncs[u].suffix);
        GEOSEM_CHECK(FileExists(up), up, ": missing (the first frame has ", uncs[u].suffix, " files, this one not)");
        const ImageF score = io::ReadUncertaintyMap(up, w, h, io::UncertaintyKind::kDepthSigma);
        sparse[u].Add(pred, score, gt, LabelImage(), up);
      }
      progress.Advance();
    }
    total.Merge(cam_eval);
    const auto r = cam_eval.Result();
    if (r.frames > 0) {
      const nlohmann::json rj = r.ToJson();
      per_cam["vcam_" + std::to_string(k)] = {{"frames", r.frames},   {"abs_rel", rj["abs_rel"]},
                                              {"rms_m", rj["rms_m"]},  {"density", rj["density"]},
                                              {"density_raw", rj["density_raw"]}};
    }
  }
  progress.Finish();
  const eval::DepthMetrics m = total.Result();
  nlohmann::json j = m.ToJson();
  j["pred"] = a.pred;
  j["sequence"] = a.sequence;
  j["range_m"] = {a.min_depth, a.max_depth};
  // "sparse": pixels without a prediction are not in rel/RMS (density tells how many);
  // "kitti_background_fill": predictions filled first (FillHolesBackground), density 1.
  j["protocol"] = a.fill_holes ? "kitti_background_fill" : "sparse";
  j["per_camera"] = per_cam;
  std::string unc_lines;
  for (size_t u = 0; u < uncs.size(); ++u) {
    const eval::SparsificationCurve c = sparse[u].Curve();
    j["uncertainty"][uncs[u].name] = c.Json();
    char line[256];
    std::snprintf(line, sizeof line,
                  "uncertainty %-15s AUSE rel %.5f, RMS %.4f m; 20 %% most uncertain removed: rel %.4f -> %.4f (oracle %.4f), RMS %.3f -> %.3f m (oracle %.3f)\n",
                  uncs[u].name, c.ause_rel, c.ause_rms, c.rel[0], c.rel[10], c.oracle_rel[10], c.rms[0], c.rms[10],
                  c.oracle_rms[10]);
    unc_lines += line;
  }
  const std::string json = a.json.empty() ? io::run_layout::RunFile(a.pred, io::run_layout::kEvalDepth) : a.json;
  if (a.json.empty())
    io::WriteRunFolderAnnex(a.pred, io::run_layout::kEvalDepth, j.dump(2) + "\n");
  else {
    WriteFileAtomic(json, [&](std::ostream& os) { os << j.dump(2) << "\n"; });
    io::AnnexIfInsideRunFolder(json);
  }
  if (!a.quiet)
    std::printf("%s vs %s (GT %.2f-%.2f m, protocol %s)\n%s-> %s\n", a.pred.c_str(), a.sequence.c_str(), a.min_depth,
                a.max_depth, a.fill_holes ? "kitti_background_fill" : "sparse", (m.ToTable() + unc_lines).c_str(),
                json.c_str());
  return 0;
}

geosem::cli::Registrar reg({"eval depth", "Depth metrics (rel, RMS, curves) of predicted _dmap.bin files against GT",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<EvalDepthArgs>();
                              app.add_option("--pred", a->pred, "Prediction folder (vcam_k/vcam_k_fNNNNN_dmap.bin)")->required();
                              app.add_option("--sequence", a->sequence, "GT sequence folder")->required();
                              app.add_option("--cams", a->cams, "Cameras to evaluate, e.g. 0,2,4 (default: all predicted)");
                              app.add_option("--min-depth", a->min_depth, "GT depths below are ignored (m)")->default_val(0.5);
                              app.add_option("--max-depth", a->max_depth, "GT depths above are ignored (m)")->default_val(10.0);
                              app.add_option("--json", a->json, "Output JSON (default: <pred>/eval_depth.json)");
                              app.add_flag("--allow-missing", a->allow_missing, "Skip GT frames that have no prediction");
                              app.add_flag("--fill-holes", a->fill_holes,
                                           "Fill prediction holes by KITTI background interpolation first (density 1)");
                              app.add_flag("--quiet", a->quiet, "No progress line and no table");
                              return [a] { return RunEvalDepth(*a); };
                            }});

}  // namespace
