// What `geosem report` reads from a run folder (`geosem run` / `geosem fuse` output, optionally
// with `geosem eval mesh` and `geosem infer` outputs beside it), tolerating every part's absence,
// and the metric tables it shows. The file names are io/run_layout.h's, shared with the writers.
//
//   LoadedRun r = LoadRun({.dir = "R"});          // r.missing lists what was not there
//   std::vector<MetricSection> t = CollectMetrics(r);
//
// Files read when present: mesh.ply (else submission.ply), timings.json, run.json (`sequence`),
// submission.eval.json (else mesh.eval.json), heat/{gt_to_mesh,mesh_to_gt}.ply, metrics.json,
// fig5.json, frames/vcam_k/ (else the prediction folder, else vcam_k/ in the run folder).
// Thread safety: reentrant.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace geosem::report {

struct RunInputs {
  std::string dir;       // run folder (required)
  std::string name;      // label in the page (default: the folder name)
  std::string sequence;  // input sequence (default: run.json `sequence`, else metrics.json `sequence`)
  std::string pred;      // prediction folder (`geosem infer` output): metrics.json, timings, vcam_k/ frames
  std::string fig5;      // fig5 JSON (default: <dir>/fig5.json)
};

struct LoadedRun {
  std::string dir, name;
  std::optional<nlohmann::json> timings, run, eval, metrics, pred_timings, fig5;
  std::string mesh_path;                     // empty: no mesh
  std::string heat_mesh_to_gt, heat_gt_to_mesh;  // empty: absent
  std::string frames_dir;                    // folder with vcam_k/ prediction frames; empty: none
  std::string sequence;                      // empty: none (or not found)
  std::vector<std::string> missing;          // one human sentence per absent part
};

// Reads the JSON files (a malformed one is an Error naming it); absent files go to `missing`.
LoadedRun LoadRun(const RunInputs& in);

struct MetricRow {
  std::string name;
  std::optional<double> value;  // absent: "-"
  std::string format = "%.4f";  // printf format of the value
  bool higher_is_better = true;
};
struct MetricSection {
  std::string id;     // html anchor: "sem2d", "depth", "geom3d", "rdms", "sem3d", "timings"
  std::string title;
  std::vector<MetricRow> rows;
  std::string missing;  // non-empty: why the section has no rows
  std::vector<std::string> notes;  // shown under the table (definitions, sources)
};
std::vector<MetricSection> CollectMetrics(const LoadedRun& r);

// The per-frame stage lists of a timings.json, in pipeline order (load_ms, stereo_ms, net_ms,
// filter_ms, integrate_ms, mesh_ms, then any other `*_ms` list except frame_ms and
// frame_interval_ms, which are not stages): the layers of the stacked per-frame plot.
std::vector<std::string> StageLists(const nlohmann::json& timings);

// The curves of a Fig. 5 JSON: `geosem experiment fig5`'s {curves: {filter: [{range_m,
// accuracy_pct_5cm, completeness_pct_5cm, rdms_accuracy_m}]}, frames, sequence}, or the older
// {filters: {...}} / {filter: [...]} with {range_m, accuracy, completeness}. Empty when none.
nlohmann::json Fig5Curves(const nlohmann::json& fig5);

// Fig. 4 curves per depth method: {method: {cdf_thresholds_m, cdf, bin_edges_m, rms_per_bin,
// pixels}} from metrics.json `depth_curves`, else computed from the prediction frames (refined
// `_dmap.bin`, raw `_raw_dmap.bin`, fused `_fused_dmap.bin` of `geosem run`) against the sequence's GT depth (classes 1-8, 0.5-10 m),
// using at most `max_frames` frames. Null when neither source exists.
nlohmann::json DepthCurves(const LoadedRun& r, int max_frames = 20);

// The (cam, frame) pairs of the prediction folder, sorted, at most `max` spread evenly.
std::vector<std::pair<int, int>> SampleFrames(const std::string& frames_dir, int max);

}  // namespace geosem::report
