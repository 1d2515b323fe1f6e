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
#include "geosem/eval/mesh_eval.h"
#include "geosem/eval/mesh_eval_files.h"

namespace {

using namespace geosem;

struct EvalMeshArgs : eval::MeshEvalFiles {
  std::string cams_flag;  // --cams "0,2,4"
};

int RunEvalMesh(EvalMeshArgs& a) {
  a.cams = cli::ParseCamList(a.cams_flag, "");
  const eval::MeshEvalFilesResult r = eval::EvaluateMeshFiles(a);
  std::fputs(eval::FormatReport(r.report).c_str(), stdout);
  std::printf("\nwrote %s", r.json_path.c_str());
  if (!a.heatmaps.empty()) std::printf(", %s/gt_to_mesh.ply, %s/mesh_to_gt.ply", a.heatmaps.c_str(), a.heatmaps.c_str());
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
       app.add_option("--cams", a->cams_flag, "Cameras of --sequence to render, e.g. 0,2,4 (default: all)");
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
