// The run-folder contract: the names of the files geosem's commands write into a run folder and
// `geosem report` (report/run_results.h) reads back, declared once: writers and readers build
// their paths with these names and RunFile(), and write JSON with WriteJson().
//
//   OUT/mesh.ply              labelled mesh (class colours, vertex `label`)           run, fuse
//   OUT/submission.ply        3DRMS submission (ASCII, per-face colour, labels 1-8)   run, fuse
//   OUT/map.gstsdf            the map as fused, before the evidence filter            run, fuse
//   OUT/timings.json          per-stage / per-frame times                             run, fuse, infer
//   OUT/metrics.json          2D metrics of the fused inputs or the predictions      run, infer
//   OUT/run.json              the command, its settings and results                  run
//   OUT/submission.eval.json  3DRMS + Tables 4/5 of the submission (mesh.eval.json)  run, eval mesh
//   OUT/heat/{gt_to_mesh,mesh_to_gt}.ply   error heat maps                         run, eval mesh
//   OUT/frames/vcam_k/        sample frames (_dmap.bin, _fused_dmap.bin, ...)         run
//   OUT/eval_depth.json, OUT/eval_semantics.json   annexes of geosem eval depth|semantics
//   OUT/stereo_run.json       settings and times of geosem stereo
//   OUT/fig5.json             Fig. 5's curve (experiment fig5), read by the report
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "geosem/core/fs.h"

namespace geosem::io::run_layout {

inline constexpr const char* kMesh = "mesh.ply";
inline constexpr const char* kSubmission = "submission.ply";
inline constexpr const char* kMap = "map.gstsdf";  // "map" + map/map_io.h kMapFileExtension
inline constexpr const char* kTimings = "timings.json";
inline constexpr const char* kMetrics = "metrics.json";
inline constexpr const char* kRunJson = "run.json";
inline constexpr const char* kSubmissionEval = "submission.eval.json";
inline constexpr const char* kMeshEval = "mesh.eval.json";
inline constexpr const char* kHeatDir = "heat";
inline constexpr const char* kHeatGtToMesh = "gt_to_mesh.ply";
inline constexpr const char* kHeatMeshToGt = "mesh_to_gt.ply";
inline constexpr const char* kFramesDir = "frames";
inline constexpr const char* kEvalDepth = "eval_depth.json";
inline constexpr const char* kEvalSemantics = "eval_semantics.json";
inline constexpr const char* kStereoRun = "stereo_run.json";
inline constexpr const char* kFig5 = "fig5.json";

// DIR/name.
inline std::string RunFile(const std::string& dir, const char* name) { return dir + "/" + name; }

// The one JSON writer of run-folder files: indented by 2, a final newline, written atomically.
inline void WriteJson(const std::string& path, const nlohmann::json& j) {
  const std::string text = j.dump(2) + "\n";
  WriteFileAtomic(path, text.data(), text.size());
}

}  // namespace geosem::io::run_layout
