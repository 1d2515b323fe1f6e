// The paper's 3D (mapping) experiments on a held-out garden: Table 4 (geometry for filters x
// ranges, with depth baselines), Table 5 (3D semantics), Fig. 5 (completeness against accuracy
// over the clipping range), the filter / fusion sweep and the per-stage timings
// (docs/pipeline.md "Experiments"; `geosem experiment table4|table5|fig5|sweep|timings` is the
// command over them, netexp/ holds the network's 2D experiments).
//
// Data: options.sequence, or the scene rendered into OUT/data once (640x480, `frames` rig
// positions x 5 stereo pairs). Stereo and the network run once per frame (pipeline::Perception);
// every setting filters and fuses those same perceived frames (pipeline::FinishFrame,
// pipeline::SemanticMapper: the same maps as `geosem run`'s network path) and is scored against
// the GT cloud with eval/ (Table 4 distances, 3DRMS protocol, Table 5, and the fraction of
// submission vertices whose label is the nearest GT point's). Each finished setting is kept in
// OUT/runs/<name>.json, so a killed experiment resumes where it stopped; a setting whose options
// changed is recomputed. Each Run* writes OUT/<table>.json and OUT/<table>.md (fig5: .json,
// .dat, .png through gnuplot when installed) and returns the Markdown table.
#pragma once

#include <string>
#include <vector>

#include "geosem/pipeline/mapper.h"

namespace geosem::mapexp {

struct ExperimentOptions {
  std::string out;
  std::string sequence;
  int scene = 288;
  std::string env = "clear";
  int frames = 10;
  // The network's settings (--model, --device, --flip-average, --full-res-raw) and the fusion's
  // --min-weight: the pipeline's declared settings (pipeline::NetworkOptions / FusionOptions),
  // with the pipeline's defaults.
  pipeline::PerceptionOptions net;
  pipeline::SemanticMapperOptions fusion;
  std::vector<int> pairs = {0, 1, 2, 3, 4};
  double gradient = filter::DepthFilterOptions::kPaperGradient;
  int erosion_radius = filter::DepthFilterOptions::kDefaultErosionRadius;
  bool stereo_support = false;
  std::string net_work_size;  // WxH as given ("" = the model's); part of each setting's key
  int net_work_width = 0, net_work_height = 0;  // the same, parsed (0 = the model's)
  bool quiet = false;
  std::string model_id;  // the model file's size and CRC-32 (filled in by Experiment)
};

// Ablation sweep of the filter and fusion knobs with network depth and labels: every combination
// of the lists given.
struct SweepOptions {
  std::vector<double> gradients = {0.02, 0.03, 0.05};
  std::vector<int> radii = {0, 2, 4};
  std::vector<double> min_weights = {2};
  std::vector<double> ranges = {5};
  std::vector<int> supports = {0};
  std::vector<double> agrees = {0};
  std::string agree_source = "sgbm";
};

std::string RunTable4(const ExperimentOptions& options);
std::string RunTable5(const ExperimentOptions& options);
std::string RunFig5(const ExperimentOptions& options);
std::string RunSweep(const ExperimentOptions& options, const SweepOptions& sweep);
std::string RunTimings(const ExperimentOptions& options, int timing_frames);
// Issue 20's curve: network depth and labels fused with each uncertainty weighting (run_options.h
// names: none, uncertainty-depth, uncertainty-classes, uncertainty, stereo-distance) at every
// evidence threshold, beside raw ELAS + GT labels at the same thresholds and GT depth (the
// completeness scale). Writes OUT/uncertainty.json and .md.
struct UncertaintySweepOptions {
  std::vector<std::string> weightings = {"none", "uncertainty-depth", "uncertainty-classes", "uncertainty", "stereo-distance"};
  std::vector<double> min_weights = {0.25, 0.5, 0.75, 1, 2, 3, 4, 6};
  double sigma_ref = 0.03;
};
std::string RunUncertainty(const ExperimentOptions& options, const UncertaintySweepOptions& sweep);

}  // namespace geosem::mapexp
