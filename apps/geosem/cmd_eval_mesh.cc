// geosem eval mesh --mesh M --gt model.ply: the paper's Table 4 (geometry) and Table 5 (3D
// semantics) and the 3DRMS protocol for a reconstructed mesh; prints the tables and writes JSON
// (docs/eval.md).
#include <cstdio>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/timing.h"
#include "geosem/eval/mesh_eval.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"

namespace {

using namespace geosem;

struct EvalMeshArgs {
  std::string mesh;          // reconstructed mesh PLY (required; needs faces)
  std::string gt;            // GT point cloud PLY, labels in scalar_s (required)
  std::string json;          // output JSON; default: the mesh path with .ply replaced by .eval.json
  std::string sequence;      // optional sequence folder: 3DRMS semantic accuracy on its labelled views
  std::string cams;          // cameras of the sequence to render, "0,2,4" (default: all)
  int frame_step = 1;        // every n-th frame of each camera
  std::string heatmaps;      // optional folder for gt_to_mesh.ply and mesh_to_gt.ply
  double heatmap_max = 0.10; // heat-map colour scale top (metres): 0 blue ... heatmap_max red
  double threshold = 0.05;   // "% < 5 cm" and completeness threshold (metres)
  double crop_z = 1.0;       // cropped scene: z < crop_z (metres)
  double density = 10000;    // 3DRMS mesh sampling density (points / m^2)
  uint64_t seed = 1;         // sampling seed
  bool no_protocol = false;  // skip the 3DRMS protocol geometry
  bool drop_background = false;  // evaluate without the mesh's Background faces
  bool ignore_colors = false;    // do not read class colours as labels (mesh without a label property)
  double max_gt_distance = 0;    // Table 5 only over GT points within this of the mesh (metres; 0 = all)
  int threads = 0;           // 0 = all cores
  bool quiet = false;        // no progress line

  void Check() const {
    GEOSEM_CHECK(!mesh.empty(), "--mesh is required");
    GEOSEM_CHECK(!gt.empty(), "--gt is required");
    GEOSEM_CHECK(FileExists(mesh), mesh, ": mesh file does not exist (--mesh)");
    GEOSEM_CHECK(FileExists(gt), gt, ": GT point cloud does not exist (--gt)");
    GEOSEM_CHECK(sequence.empty() || FileExists(sequence), sequence, ": sequence folder does not exist (--sequence)");
    GEOSEM_CHECK(heatmap_max > 0, "--heatmap-max must be > 0, got ", heatmap_max);
    GEOSEM_CHECK(threads >= 0, "--threads must be >= 0, got ", threads);
    GEOSEM_CHECK(max_gt_distance >= 0, "--max-gt-distance must be >= 0 metres (0 = all GT points), got ",
                 max_gt_distance);
  }
};

std::vector<int> ParseCams(const std::string& s) { return cli::ParseCamList(s, ""); }

std::string DefaultJsonPath(const std::string& mesh) {
  const std::string ext = ".ply";
  if (mesh.size() > ext.size() && mesh.compare(mesh.size() - ext.size(), ext.size(), ext) == 0)
    return mesh.substr(0, mesh.size() - ext.size()) + ".eval.json";
  return mesh + ".eval.json";
}

int RunEvalMesh(const EvalMeshArgs& args) {
  args.Check();
  eval::EvalMeshOptions o;
  o.metrics.threshold_m = args.threshold;
  o.metrics.crop_z_max_m = args.crop_z;
  o.rdms.completeness_threshold_m = args.threshold;
  o.rdms.density_per_m2 = args.density;
  o.rdms.seed = args.seed;
  o.run_protocol = !args.no_protocol;
  o.drop_background = args.drop_background;
  o.labels_from_colors = !args.ignore_colors;
  if (args.max_gt_distance > 0) o.table5_max_gt_distance_m = args.max_gt_distance;
  o.threads = args.threads;
  o.show_progress = !args.quiet;
  o.mesh_name = args.mesh;
  o.gt_name = args.gt;
  eval::ViewSelection views;
  views.cams = ParseCams(args.cams);
  views.frame_step = args.frame_step;
  views.Check();
  o.Check();

  Stopwatch total;
  const TriangleMesh mesh = io::ReadPlyMesh(args.mesh);
  GEOSEM_CHECK(!mesh.faces.empty(), args.mesh, ": the mesh has no faces (element face); eval mesh needs a triangle mesh");
  const PointCloud gt = io::ReadPlyPointCloud(args.gt);
  std::optional<io::Sequence> seq;
  if (!args.sequence.empty()) seq = io::Sequence::Open(args.sequence);
  const double read_ms = total.ElapsedMs();

  eval::MeshEvalReport report = eval::EvaluateMesh(gt, mesh, o, seq ? &*seq : nullptr, views);
  report.timings_ms["read_inputs"] = read_ms;
  if (!report.table5_skipped.empty())
    std::fprintf(stderr, "geosem eval mesh: Table 5 skipped: %s\n", report.table5_skipped.c_str());
  if (!args.heatmaps.empty()) {
    Stopwatch sw;
    eval::WriteHeatmaps(args.heatmaps, gt, report, static_cast<float>(args.heatmap_max));
    report.timings_ms["heatmaps"] = sw.ElapsedMs();
  }
  report.timings_ms["total"] = total.ElapsedMs();

  nlohmann::json j = eval::ReportToJson(report);
  j["mesh"] = args.mesh;
  j["gt"] = args.gt;
  j["sequence"] = args.sequence.empty() ? nlohmann::json(nullptr) : nlohmann::json(args.sequence);
  j["heatmaps"] = args.heatmaps.empty()
                      ? nlohmann::json(nullptr)
                      : nlohmann::json({{"gt_to_mesh", args.heatmaps + "/gt_to_mesh.ply"},
                                        {"mesh_to_gt", args.heatmaps + "/mesh_to_gt.ply"},
                                        {"scale_max_m", args.heatmap_max}});
  j["options"] = {{"threshold_m", args.threshold},
                  {"quantile", o.metrics.quantile},
                  {"crop_z_max_m", args.crop_z},
                  {"density_per_m2", args.density},
                  {"seed", args.seed},
                  {"grid_m", o.rdms.grid_m},
                  {"box_min", {o.rdms.box.min.x(), o.rdms.box.min.y(), o.rdms.box.min.z()}},
                  {"box_max", {o.rdms.box.max.x(), o.rdms.box.max.y(), o.rdms.box.max.z()}},
                  {"miss_label", o.rdms.render.miss_label},
                  {"drop_background", args.drop_background},
                  {"labels_from_colors", !args.ignore_colors},
                  {"max_gt_distance_m", args.max_gt_distance > 0 ? nlohmann::json(args.max_gt_distance)
                                                                 : nlohmann::json(nullptr)}};
  const std::string json_path = args.json.empty() ? DefaultJsonPath(args.mesh) : args.json;
  const std::string text = j.dump(2) + "\n";
  WriteFileAtomic(json_path, text.data(), text.size());

  std::fputs(eval::FormatReport(report).c_str(), stdout);
  std::printf("\nwrote %s", json_path.c_str());
  if (!args.heatmaps.empty()) std::printf(", %s/gt_to_mesh.ply, %s/mesh_to_gt.ply", args.heatmaps.c_str(), args.heatmaps.c_str());
  std::printf("\n");
  std::fflush(stdout);
  return 0;
}

geosem::cli::Registrar reg(
    {"eval mesh", "Evaluate a reconstructed mesh against a GT point cloud (paper Tables 4-5, 3DRMS protocol)",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<EvalMeshArgs>();
       app.add_option("--mesh", a->mesh,
                      "Reconstructed mesh (PLY with faces; labels: vertex/face `label`, else class colours)")
           ->required();
       app.add_option("--gt", a->gt, "GT point cloud (PLY, labels in scalar_s), e.g. model_10mm_0001.ply")->required();
       app.add_option("--json", a->json, "Output JSON (default: <mesh without .ply>.eval.json)");
       app.add_option("--sequence", a->sequence,
                      "Sequence folder: also render the mesh labels into its labelled views (3DRMS semantic accuracy)");
       app.add_option("--cams", a->cams, "Cameras of --sequence to render, e.g. 0,2,4 (default: all)");
       app.add_option("--frame-step", a->frame_step, "Use every n-th frame of --sequence")->default_val(1);
       app.add_option("--heatmaps", a->heatmaps, "Folder for error heat-map clouds gt_to_mesh.ply and mesh_to_gt.ply");
       app.add_option("--heatmap-max", a->heatmap_max, "Heat-map colour scale top in metres (red)")->default_val(0.10);
       app.add_option("--threshold", a->threshold, "Accuracy / completeness threshold in metres")->default_val(0.05);
       app.add_option("--crop-z", a->crop_z, "Cropped scene keeps z < this (metres)")->default_val(1.0);
       app.add_option("--density", a->density, "3DRMS mesh sampling density (points per m^2)")->default_val(10000);
       app.add_option("--seed", a->seed, "Mesh sampling seed")->default_val(1);
       app.add_flag("--no-protocol", a->no_protocol, "Skip the 3DRMS protocol geometry");
       app.add_flag("--drop-background", a->drop_background,
                    "Drop the mesh's Background faces first (evaluate the garden surfaces 1-8, like a submission)");
       app.add_flag(
           "--ignore-colors", a->ignore_colors,
           "Do not read class colours as labels when the mesh has no label property (Table 5 skipped)");
       app.add_option(
              "--max-gt-distance", a->max_gt_distance,
              "Table 5 only over GT points within this distance of the mesh, metres (0 = all, the paper)")
           ->default_val(0);
       app.add_option("--threads", a->threads, "Threads (0 = all cores)")->default_val(0);
       app.add_flag("--quiet", a->quiet, "No progress line");
       return [a] { return RunEvalMesh(*a); };
     }});

}  // namespace
