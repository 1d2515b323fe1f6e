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

// Depth statistics of one method under one protocol, pooled over pixels of all frames: GT-valid
// pixels of classes 1-8 with GT in [0.5, 10] m.
struct DepthStats {
  static constexpr double kErrBin = 0.01;  // |error| histogram bin (m)
  static constexpr int kErrBins = 300;     // 0 .. 3 m, then one overflow bin
  uint64_t evaluated = 0;  // GT-valid pixels in range
  uint64_t predicted = 0;  // of those, with a valid prediction
  double sum_rel = 0, sum_sq = 0;
  uint64_t delta1 = 0;     // max(d / gt, gt / d) < 1.25
  std::vector<uint64_t> err_hist = std::vector<uint64_t>(kErrBins + 1, 0);
  std::vector<uint64_t> bin_n = std::vector<uint64_t>(10, 0);  // per 1 m GT bin [k, k+1), k = 0..9
  std::vector<double> bin_sq = std::vector<double>(10, 0);

  void AddPixel(float pred, float gt);  // gt already known valid and in range; pred <= 0 / NaN = missing
  double Rel() const { return predicted ? sum_rel / predicted : NAN; }
  double Rms() const;
  double Delta1() const { return predicted ? double(delta1) / predicted : NAN; }
  double Density() const { return evaluated ? double(predicted) / evaluated : NAN; }
  // Fraction of evaluated pixels (missing = over) with |error| < t, t a multiple of kErrBin <= 3 m.
  double FractionUnder(double t) const;
  double BinRms(int k) const;  // NaN for an empty bin
  nlohmann::json ToJson() const;
  static DepthStats FromJson(const nlohmann::json& j);
};

// Adds one frame to both protocols: `own` over the prediction's own pixels, `filled` over all
// GT-valid pixels with the prediction's holes filled by the KITTI background interpolation
// (core/depth_fill.h). GT depth counts where its label is a class 1-8 and 0.5 <= z <= 10 m.
void AddDepthFrame(const DepthImage& pred, const DepthImage& gt, const LabelImage& gt_labels, DepthStats* own,
                   DepthStats* filled);

// Everything measured of one method on the held-out scene.
struct MethodResult {
  MethodSpec spec;
  bool has_depth = false, has_semantics = false;
  DepthStats own, filled;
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
