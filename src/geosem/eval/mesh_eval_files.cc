#include "geosem/eval/mesh_eval_files.h"

#include <cmath>
#include <cstdio>
#include <optional>

#include <nlohmann/json.hpp>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/timing.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/io/run_folder.h"
#include "geosem/io/run_layout.h"

namespace geosem::eval {

void MeshEvalFiles::Check() const {
    GEOSEM_CHECK(!mesh.empty(), "--mesh is required");
    GEOSEM_CHECK(!gt.empty(), "--gt is required");
    GEOSEM_CHECK(FileExists(mesh), mesh, ": mesh file does not exist (--mesh)");
    GEOSEM_CHECK(FileExists(gt), gt, ": GT point cloud does not exist (--gt)");
    GEOSEM_CHECK(sequence.empty() || FileExists(sequence), sequence, ": sequence folder does not exist (--sequence)");
    GEOSEM_CHECK(heatmap_max > 0, "--heatmap-max must be > 0, got ", heatmap_max);
    GEOSEM_CHECK(threads >= 0, "--threads must be >= 0, got ", threads);
    GEOSEM_CHECK(max_gt_distance >= 0, "--max-gt-distance must be >= 0 metres (0 = all GT points), got ",
                 max_gt_distance);
    GEOSEM_CHECK(std::isfinite(density) && density > 0, "--density must be > 0 points per m^2, got ", density);
    GEOSEM_CHECK(std::isfinite(threshold) && threshold > 0, "--threshold must be > 0 metres, got ", threshold);
    GEOSEM_CHECK(frame_step >= 1, "--frame-step must be >= 1, got ", frame_step);
}

std::string DefaultEvalJsonPath(const std::string& mesh) {
  const std::string ext = ".ply";
  if (mesh.size() > ext.size() && mesh.compare(mesh.size() - ext.size(), ext.size(), ext) == 0)
    return mesh.substr(0, mesh.size() - ext.size()) + ".eval.json";
  return mesh + ".eval.json";
}

MeshEvalFilesResult EvaluateMeshFiles(const MeshEvalFiles& args) {
  args.Check();
  const std::string json_path = args.json.empty() ? DefaultEvalJsonPath(args.mesh) : args.json;
  {
    OutputGuard guard;
    guard.InputFile(args.mesh, "--mesh");
    guard.InputFile(args.gt, "--gt");
    if (!args.sequence.empty()) guard.InputFolder(args.sequence, "--sequence");
    guard.OutputFile(json_path, args.json.empty() ? "the report (default --json)" : "--json");
    if (!args.heatmaps.empty()) {
      guard.OutputFile(io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatGtToMesh), "--heatmaps");
      guard.OutputFile(io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatMeshToGt), "--heatmaps");
    }
    guard.Check();
    io::CheckAnnexable(json_path);
    if (!args.heatmaps.empty()) {
      io::CheckAnnexable(io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatGtToMesh));
      io::CheckAnnexable(io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatMeshToGt));
    }
  }
  EvalMeshOptions o;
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
  ViewSelection views;
  views.cams = args.cams;
  views.frame_step = args.frame_step;
  views.Check();
  o.Check();

  Stopwatch total;
  TriangleMesh mesh = io::ReadPlyMesh(args.mesh);
  GEOSEM_CHECK(!mesh.faces.empty(), args.mesh, ": the mesh has no faces (element face); eval mesh needs a triangle mesh");
  io::ValidateClassIds(mesh.vertex_labels, args.mesh, "vertex labels");
  io::ValidateClassIds(mesh.face_labels, args.mesh, "face labels");
  const DegenerateFaces degenerate = RemoveDegenerateFaces(&mesh);
  if (degenerate.total() > 0)
    std::fprintf(stderr, "geosem eval mesh: %s: skipped %zu degenerate faces (%zu with a repeated vertex, %zu of zero area, %zu duplicates)\n",
                 args.mesh.c_str(), degenerate.total(), degenerate.repeated_vertex, degenerate.zero_area,
                 degenerate.duplicate);
  GEOSEM_CHECK(!mesh.faces.empty(), args.mesh, ": every one of its ", degenerate.total(),
               " faces is degenerate (repeated vertex, zero area or duplicate): no surface to evaluate");
  if (!args.no_protocol) {
    const double area = MeshArea(mesh);
    const double samples = area * args.density;
    GEOSEM_CHECK(samples <= kMaxProtocolSamples, "--density ", args.density, " on ", args.mesh, " (", area, " m^2) asks for ", samples, " sample points, about ", samples * 12 / 1e9,
                 " GB; at most ", kMaxProtocolSamples, " are allowed: lower --density (the 3DRMS protocol uses 10000)");
  }
  const PointCloud gt = io::ReadPlyPointCloud(args.gt);
  GEOSEM_CHECK(!gt.points.empty(), args.gt, ": the GT cloud has no points");
  io::ValidateClassIds(gt.labels, args.gt, "point labels");
  std::optional<io::Sequence> seq;
  if (!args.sequence.empty()) seq = io::Sequence::Open(args.sequence);
  const double read_ms = total.ElapsedMs();

  MeshEvalReport report = EvaluateMesh(gt, mesh, o, seq ? &*seq : nullptr, views);
  report.timings_ms["read_inputs"] = read_ms;
  if (!report.table5_skipped.empty())
    std::fprintf(stderr, "geosem eval mesh: Table 5 skipped: %s\n", report.table5_skipped.c_str());
  if (!args.heatmaps.empty()) {
    Stopwatch sw;
    WriteHeatmaps(args.heatmaps, gt, report, static_cast<float>(args.heatmap_max));
    report.timings_ms["heatmaps"] = sw.ElapsedMs();
  }
  report.timings_ms["total"] = total.ElapsedMs();

  nlohmann::json j = ReportToJson(report);
  j["degenerate_faces_skipped"] = {{"repeated_vertex", degenerate.repeated_vertex},
                                   {"zero_area", degenerate.zero_area},
                                   {"duplicate", degenerate.duplicate}};
  j["mesh"] = args.mesh;
  j["gt"] = args.gt;
  j["sequence"] = args.sequence.empty() ? nlohmann::json(nullptr) : nlohmann::json(args.sequence);
  j["heatmaps"] = args.heatmaps.empty()
                      ? nlohmann::json(nullptr)
                      : nlohmann::json({{"gt_to_mesh", io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatGtToMesh)},
                                        {"mesh_to_gt", io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatMeshToGt)},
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
  io::run_layout::WriteJson(json_path, j);
  // A report written into a finished run folder (e.g. beside a fuse output's mesh) is listed there
  // as an annex, so the folder still verifies (io/run_folder.h).
  io::AnnexIfInsideRunFolder(json_path);
  if (!args.heatmaps.empty()) {
    io::AnnexIfInsideRunFolder(io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatGtToMesh));
    io::AnnexIfInsideRunFolder(io::run_layout::RunFile(args.heatmaps, io::run_layout::kHeatMeshToGt));
  }
  return {json_path, std::move(report)};
}

}  // namespace geosem::eval
