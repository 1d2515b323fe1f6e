// `geosem report`: one self-contained folder (index.html + assets) that opens from disk with no
// server and no network: the 3D viewer (bundled three.js, when built with npm), metric tables,
// SVG plots and image panels of one run, or of several side by side (docs/report.md).
//
//   std::vector<LoadedRun> runs = {LoadRun({.dir = "R"})};
//   ReportSummary s = WriteReport(runs, {.out = "OUT", .viewer_js = "build/web/viewer.js"});
//
// OUT/index.html     the page (tables and plots inline; works without JavaScript)
// OUT/viewer.js      the bundled viewer (copied; absent without a bundle)
// OUT/data/runK.js   run K's mesh + heat maps, base64 binary (see viewer_data.h)
// OUT/data/runK_*.ply  the same data as standard PLY (MeshLab / CloudCompare)
// OUT/img/*.png      top-down render and frame panels
// Thread safety: not reentrant on the same OUT.
#pragma once

#include <string>
#include <vector>

#include "geosem/report/run_results.h"
#include "geosem/report/viewer_data.h"

namespace geosem::report {

struct ReportOptions {
  std::string out;               // output folder (created)
  std::string viewer_js;         // bundled viewer script; empty: no interactive viewer (PNG fallback)
  std::string viewer_missing_reason = "the viewer bundle was not built (npm not found at build time)";
  ViewerDataOptions viewer;      // decimation and heat-map scale
  int sample_frames = 3;         // frame panels per run
  int top_down_width = 900;      // top-down render width (pixels)
  float depth_error_max_m = 0.5f;  // depth-error panel colour scale top (metres)
  bool quiet = false;            // no progress lines
  void Check() const;
};

struct ReportSummary {
  std::string index_html;
  std::vector<std::string> written;  // every file, relative to out
  uint64_t bytes = 0;                // total size of the written files
  std::vector<size_t> faces_full, faces_shown;  // per run (0 without mesh)
};

ReportSummary WriteReport(const std::vector<LoadedRun>& runs, const ReportOptions& options);

// Escapes & < > " ' for HTML text and attributes.
std::string HtmlEscape(const std::string& s);

}  // namespace geosem::report
