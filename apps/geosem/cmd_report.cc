// geosem report --run DIR [--run DIR2] --out OUT: a self-contained HTML report of one run (or two
// side by side) that opens from disk: 3D viewer, metric tables, plots, frame panels
// (docs/report.md).
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "run_context.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/timing.h"
#include "geosem/report/page.h"
#include "geosem/report/run_results.h"

namespace {

using namespace geosem;

struct ReportArgs {
  std::vector<std::string> runs;       // run folders (1 or 2; required)
  std::vector<std::string> names;      // labels per run (default: folder names)
  std::vector<std::string> sequences;  // input sequence per run (default: run.json `sequence`)
  std::vector<std::string> preds;      // prediction folder per run (`geosem infer` output)
  std::vector<std::string> fig5;       // fig5 JSON per run (default: <run>/fig5.json)
  std::string out;                     // output folder (required)
  std::string viewer_js;               // viewer bundle (default: found next to the binary)
  bool no_viewer = false;              // tables and PNGs only
  size_t max_faces = 300000;           // viewer mesh decimation threshold
  size_t max_gt_points = 200000;       // GT heat-map points in the viewer
  size_t lod_faces = 40000;            // level of detail drawn while the view moves (0: none)
  int frames = 3;                      // sample frames per run
  bool quiet = false;
  bool overwrite = false;              // replace a finished report in --out

  void Check() const {
    GEOSEM_CHECK(!runs.empty() && runs.size() <= 4, "--run is required (1 to 4 folders), got ", runs.size());
    GEOSEM_CHECK(!out.empty(), "--out is required");
    for (const auto* list : {&names, &sequences, &preds, &fig5})
      GEOSEM_CHECK(list->empty() || list->size() == runs.size(),
                   "--name / --sequence / --pred / --fig5 must be given once per --run (", runs.size(), " runs), got ",
                   list->size());
  }
};

// The viewer bundle: --viewer-js, else $GEOSEM_REPORT_VIEWER, else web/viewer.js beside the
// binary (the build tree), else the path the build configured.
std::string FindViewer(const ReportArgs& a, std::string* why_missing) {
  if (a.no_viewer) {
    *why_missing = "the report was generated with --no-viewer";
    return "";
  }
  if (!a.viewer_js.empty()) {
    GEOSEM_CHECK(FileExists(a.viewer_js), a.viewer_js, ": viewer bundle does not exist (--viewer-js)");
    return a.viewer_js;
  }
  if (const char* env = std::getenv("GEOSEM_REPORT_VIEWER"); env && *env) {
    GEOSEM_CHECK(FileExists(env), env, ": viewer bundle does not exist (GEOSEM_REPORT_VIEWER)");
    return env;
  }
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const std::string p = (exe.parent_path() / "web" / "viewer.js").string();
    if (FileExists(p)) return p;
  }
#ifdef GEOSEM_WEB_BUNDLE
  if (FileExists(GEOSEM_WEB_BUNDLE)) return GEOSEM_WEB_BUNDLE;
  *why_missing = std::string("the viewer bundle ") + GEOSEM_WEB_BUNDLE +
                 " is missing (build the geosem_web target)";
#elif defined(GEOSEM_WEB_OFF)
  *why_missing = "geosem was configured with -DGEOSEM_WEB=OFF (no npm): no viewer bundle";
#else
  *why_missing = "geosem was built without the web viewer (npm / node not found at build time)";
#endif
  return "";
}

int RunReport(const ReportArgs& a) {
  a.Check();
  {
    OutputGuard guard;
    for (const auto& r : a.runs) guard.InputFolder(r, "--run");
    for (const auto& r : a.sequences) guard.InputFolder(r, "--sequence");
    for (const auto& r : a.preds) guard.InputFolder(r, "--pred");
    for (const auto& r : a.fig5) guard.InputFile(r, "--fig5");
    guard.OutputFolder(a.out, "--out");
    guard.Check();
    // Every run shown is a finished geosem run whose files are the ones it wrote.
    for (const auto& r : a.runs) io::VerifyRunFolder(r, "--run");
    for (const auto& r : a.preds) io::VerifyRunFolder(r, "--pred");
    for (const auto& r : a.sequences) io::VerifyIfGeosemFolder(r, "--sequence");
  }
  Stopwatch total;
  std::vector<report::LoadedRun> runs;
  for (size_t k = 0; k < a.runs.size(); ++k) {
    report::RunInputs in;
    in.dir = a.runs[k];
    if (!a.names.empty()) in.name = a.names[k];
    if (!a.sequences.empty()) in.sequence = a.sequences[k];
    if (!a.preds.empty()) in.pred = a.preds[k];
    if (!a.fig5.empty()) in.fig5 = a.fig5[k];
    runs.push_back(report::LoadRun(in));
  }
  {
    // What each run read is an input of its report too, given or not: its sequence (run.json
    // `sequence`), its GT cloud and its model (run.json `gt`, `model`). --out on any of them is
    // refused before anything is written or removed.
    OutputGuard guard;
    for (const auto& r : a.runs) guard.InputFolder(r, "--run");
    for (const auto& r : runs) {
      if (!r.sequence.empty()) guard.InputFolder(r.sequence, "sequence of --run " + r.dir);
      if (r.run && r.run->is_object())
        for (const char* key : {"gt", "model"}) {
          const auto it = r.run->find(key);
          if (it != r.run->end() && it->is_string() && !it->get<std::string>().empty())
            guard.InputFile(it->get<std::string>(),
                            std::string(key == std::string("gt") ? "GT cloud" : "model") + " of --run " + r.dir);
        }
    }
    guard.OutputFolder(a.out, "--out");
    guard.Check();
  }
  report::ReportOptions o;
  o.out = a.out;
  o.viewer_js = FindViewer(a, &o.viewer_missing_reason);
  o.viewer.max_faces = a.max_faces;
  o.viewer.max_gt_points = a.max_gt_points;
  o.viewer.lod_faces = a.lod_faces;
  o.sample_frames = a.frames;
  o.quiet = a.quiet;
  if (!o.quiet && o.viewer_js.empty())
    std::fprintf(stderr, "geosem report: no interactive viewer (%s); tables and PNG images only\n",
                 o.viewer_missing_reason.c_str());
  io::RunFolder run_folder = cli::BeginRunFolder(a.out, a.overwrite);
  const report::ReportSummary s = report::WriteReport(runs, o);
  run_folder.Finish();
  std::printf("wrote %s (%zu files, %.1f MB) in %.1f s\n", s.index_html.c_str(), s.written.size(),
              s.bytes / 1e6, total.ElapsedMs() / 1000.0);
  for (const auto& r : runs)
    for (const auto& m : r.missing) std::printf("  %s: %s\n", r.name.c_str(), m.c_str());
  return 0;
}

geosem::cli::Registrar reg(
    {"report", "HTML report of a run folder (3D viewer, metrics, plots, frames); two --run: side by side",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<ReportArgs>();
       app.add_option("--run", a->runs, "Run folder (geosem run / fuse output); give twice to compare")->required();
       app.add_option("--out", a->out, "Output folder: index.html and its assets")->required();
       app.add_option("--name", a->names, "Label of each run in the page (default: folder name)");
       app.add_option("--sequence", a->sequences,
                      "Input sequence of each run (RGB / GT panels, depth curves; default: run.json `sequence`)");
       app.add_option("--pred", a->preds, "Prediction folder of each run (geosem infer output: metrics.json, frames)");
       app.add_option("--fig5", a->fig5, "Fig. 5 JSON of each run (geosem experiment fig5's fig5.json; default: <run>/fig5.json)");
       app.add_option("--viewer-js", a->viewer_js, "Viewer bundle (default: web/viewer.js beside the binary)");
       app.add_flag("--no-viewer", a->no_viewer, "No interactive viewer: tables and PNG images only");
       app.add_option("--max-faces", a->max_faces, "Decimate the viewer mesh above this many triangles")
           ->default_val(300000);
       app.add_option("--max-gt-points", a->max_gt_points, "GT heat-map points kept for the viewer")
           ->default_val(200000);
       app.add_option("--lod-faces", a->lod_faces,
                      "Triangles of the level of detail drawn while the view moves (made above twice this; 0: none)")
           ->default_val(40000);
       app.add_option("--frames", a->frames, "Sample frames shown per run")->default_val(3);
       app.add_flag("--quiet", a->quiet, "No progress lines");
       cli::AddOverwriteFlag(app, &a->overwrite);
       return [a] { return RunReport(*a); };
     }});

}  // namespace
