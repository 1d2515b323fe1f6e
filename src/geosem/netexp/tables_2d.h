// The paper's Tables 2 (depth) and 3 (semantics) and its Fig. 4, on geosem's own data, with the
// baselines trained under one budget (`geosem experiment table2|table3`; docs/baselines.md).
// LibTorch-free: it trains through net/train.h and predicts through net/predictor.h.
//
// Output folder (one for both tables: the multi-task models are shared):
//   OUT/experiment.json            the budget, data and seed; a folder of another budget is refused
//   OUT/models/<name>.pt           each trained model (+ .ckpt while training, .train.json)
//   OUT/models/<name>.state.json   "training" while it trains, "done" with seconds and steps after
//   OUT/eval/<name>.json           pixel statistics on the held-out scene (keyed by the model file)
//   OUT/table2.json / .md          depth: rel, RMS, delta < 1.25, density; two protocols
//   OUT/fig4_error_cdf.dat, fig4_rms_by_distance.dat, fig4.gp (+ the PNGs when gnuplot is found)
//   OUT/table3.json / .md          semantics: OA, mean accuracy, mIoU, per-class IoU, confusion of the best
// Resuming: a model whose OUT/models/<name>.pt exists is never retrained; one with a checkpoint
// continues from it (net/train.h resume); evaluation is redone only for a changed model file.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "geosem/core/image.h"
#include "geosem/eval/depth_metrics.h"
#include "geosem/eval/semantic_metrics.h"

namespace geosem::netexp {

// The training budget every model of the tables gets.
struct Budget {
  int epochs = 6;                       // passes over the training images
  int images = 0;                       // training images used, evenly spaced (0 = all)
  int work_width = 160, work_height = 120;  // working (training + inference) resolution
  int crop_width = 128, crop_height = 96;   // training crops at working scale
  double width = 0.25;                  // channel multiplier (every arch has one)
  int batch = 8;                        // crops per step

  void Check() const;  // throws geosem::Error naming the bad field
  // "epochs=6,images=600,size=160x120,crop=128x96,width=0.25,batch=8"; keys may be left out
  // (defaults above). Throws geosem::Error naming a bad key or value.
  static Budget Parse(const std::string& text);
  std::string ToString() const;
  nlohmann::json ToJson() const;
};

// One row of a table: a trained model or a raw stereo method.
struct MethodSpec {
  std::string name;    // file stem (models/<name>.pt) and JSON key
  std::string label;   // row label
  std::string input;   // "RGB", "RGB+D_SGBM", "RGBx2"
  std::string output;  // "S", "D", "D+S"
  std::string arch;    // empty: raw stereo (name "sgbm" or "elas")
  std::string depth_input = "none";
  bool residual = true;
};
std::vector<MethodSpec> Table2Methods();  // raw SGBM, raw ELAS, D3-Net, FuseNet-D, MT SGBM, MT ELAS, MT non-residual
std::vector<MethodSpec> Table3Methods();  // U-Net, FuseNet, MT SGBM, MT ELAS

// The depth protocol of Tables 2 / 3 and Fig. 4: eval::DepthEvaluator (the one depth metric)
// over GT-valid pixels of classes 1-8 in 0.5-10 m (DepthMetricsOptions::SurfaceProtocol), on the
// prediction's own pixels (`filled` = false) or with its holes filled by the KITTI background
// interpolation (true), with a 1 cm |error| histogram to 3 m for Fig. 4's curve.
eval::DepthMetricsOptions DepthProtocol(bool filled);

// Adds one frame to both protocols: `own` over the prediction's own pixels, `filled` over all
// GT-valid pixels with the prediction's holes filled (DepthProtocol).
void AddDepthFrame(const DepthImage& pred, const DepthImage& gt, const LabelImage& gt_labels, eval::DepthEvaluator* own,
                   eval::DepthEvaluator* filled, const std::string& where = "depth evaluation");

// Everything measured of one method on the held-out scene.
struct MethodResult {
  MethodSpec spec;
  bool has_depth = false, has_semantics = false;
  eval::DepthEvaluator own{DepthProtocol(false)}, filled{DepthProtocol(true)};
  eval::ConfusionMatrix confusion;
  int frames = 0;
  nlohmann::json train;  // seconds, steps, parameters (empty for raw stereo)
};

// The writers: JSON from the results, Markdown from the JSON.
nlohmann::json Table2Json(const std::vector<MethodResult>& rows, const nlohmann::json& setup);
std::string Table2Markdown(const nlohmann::json& table2);
nlohmann::json Table3Json(const std::vector<MethodResult>& rows, const nlohmann::json& setup);
std::string Table3Markdown(const nlohmann::json& table3);
// Fig. 4 as data: fig4_error_cdf.dat (threshold, one column per method), fig4_rms_by_distance.dat
// (bin centre, RMS per method), fig4.gp; runs gnuplot if found. Returns a one-line note.
std::string WriteFig4(const std::vector<MethodResult>& rows, const std::string& out_dir);

struct ExperimentOptions {
  std::string table;                 // table2 | table3
  std::vector<std::string> train;    // training sequences or roots
  std::vector<std::string> val;      // held-out sequences or roots (scene 0288, all environments)
  std::string out;                   // experiment folder
  Budget budget;
  std::vector<int> cams = {0, 2, 4, 6, 8};
  uint64_t seed = 1;
  std::string class_weights = "sqrt";
  double lr = 1e-3, lr_min = 2e-5;
  double checkpoint_minutes = 4;
  int threads = 0;
  bool progress = true;
  int64_t max_steps = 0;  // tests: stop each model after this many steps (as if killed), 0 = off

  void Check() const;
};

struct ExperimentSummary {
  std::vector<std::string> trained, skipped, resumed;  // model names
  bool complete = false;  // false: a model stopped at max_steps; no table written
  std::string json_path, md_path;
};

// Trains what is missing, evaluates, writes the table. Throws geosem::Error (one line) on bad
// options, a folder of another budget, or a model file that does not match its spec.
ExperimentSummary RunExperiment(const ExperimentOptions& options);

}  // namespace geosem::netexp
