// EvaluateMesh: everything `geosem eval mesh` reports for a reconstructed mesh against a GT point
// cloud, in one call: the paper's Table 4 (geometry) and Table 5 (3D semantics), the 3DRMS
// protocol (accuracy, completeness, and, given a sequence, the rendered semantic accuracy), the
// per-point distances for heat maps, and the stage timings. Definitions: docs/eval.md.
//
//   eval::MeshEvalReport r = eval::EvaluateMesh(gt_cloud, mesh, options);
//   std::cout << eval::FormatReport(r);
//   nlohmann::json j = eval::ReportToJson(r);
//
// Thread safety: reentrant; parallel inside (TBB).
#pragma once

#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "geosem/core/geometry.h"
#include "geosem/eval/class_colors.h"
#include "geosem/eval/mesh_metrics.h"
#include "geosem/eval/rdms_protocol.h"

namespace geosem::io {
class Sequence;
}

namespace geosem::eval {

struct EvalMeshOptions {
  MeshEvalOptions metrics;     // Table 4/5 settings (5 cm, 90 %, z < 1 m)
  RdmsOptions rdms;            // 3DRMS protocol settings (10000 /m^2, box, 1 cm grid)
  bool run_protocol = true;    // compute the 3DRMS protocol geometry. Default true.
  // Evaluate only the solid garden surfaces, as the 3DRMS submission (labels 1..8) does: drop
  // the faces labelled Background (face label, or else the label of at least two of its
  // vertices) before every metric. Requires labels. Default false.
  bool drop_background = false;
  // A mesh without vertex or face labels but with class colours (the 3DRMS submission format:
  // per-face colour; or per-vertex colours) takes its labels from the colours by exact match
  // with the class table (class_colors.h); a colour that is no class colour is an error naming
  // the element and the colour. False: colours are ignored (Table 5 is skipped). Default true.
  bool labels_from_colors = true;
  // Table 5 only over the GT points whose exact distance to the mesh is <= this (metres); the
  // others are counted in MeshEvalReport::table5_gt_excluded. Default infinity: every GT point,
  // as in the paper. Must be > 0.
  double table5_max_gt_distance_m = std::numeric_limits<double>::infinity();
  int threads = 0;             // TBB threads for every stage, 0 = all cores (overrides the
                               // threads fields of metrics and rdms). Default 0.
  bool show_progress = false;  // progress line on stderr for the view rendering. Default false.
  std::string mesh_name = "mesh";  // names the mesh in error messages (e.g. its path)
  std::string gt_name = "gt";      // names the GT cloud in error messages

  void Check() const;  // throws geosem::Error naming the bad field
};

// Table 5 restricted to the GT points whose distance to the mesh lies in [min_m, max_m): how
// the label transfer degrades with distance from the reconstructed surface.
struct Table5DistanceBin {
  double min_m = 0;
  double max_m = 0;  // infinity for the last bin
  SemanticScores scores;
};

struct MeshEvalReport {
  size_t gt_points = 0;
  size_t mesh_vertices = 0;
  size_t mesh_vertices_used = 0;  // vertices referenced by a face: the rec. -> GT source set
  size_t mesh_faces = 0;            // faces evaluated (after drop_background)
  size_t mesh_faces_dropped = 0;    // Background faces removed by drop_background
  double mesh_area_m2 = 0;

  GeometryTable table4;
  std::optional<SemanticTable> table5;  // absent when GT or mesh has no labels
  std::string table5_skipped;           // why Table 5 is absent ("" if present)
  std::string mesh_labels_from = "none";  // LabelSourceName of the mesh labels used
  size_t table5_gt_excluded = 0;  // labelled GT points beyond table5_max_gt_distance_m (not in Table 5)
  // Full-scene Table 5 by GT -> mesh distance over all GT points (bins 0, 1, 2, 5, 10, 20, 50,
  // 100 cm, infinity), whatever table5_max_gt_distance_m; empty when Table 5 is absent.
  std::vector<Table5DistanceBin> table5_by_distance;
  std::optional<RdmsGeometry> rdms;     // absent if run_protocol is false
  std::optional<RdmsSemantic> rdms_semantic;  // present when a sequence was given

  std::vector<Eigen::Vector3f> used_vertices;   // the referenced vertices, in index order
  MeshDistances distances;                      // per GT point / per used vertex (heat maps)
  std::map<std::string, double> timings_ms;     // per stage, wall clock
};

// Throws geosem::Error (naming mesh_name / gt_name) for an empty GT cloud, a mesh without faces
// or vertices (also after drop_background), bad face indices or label counts, drop_background on
// a mesh without labels, a mesh without labels whose colours are not all class colours (with
// labels_from_colors); with a sequence, for a mesh without labels or a sequence without
// labelled views.
MeshEvalReport EvaluateMesh(const PointCloud& gt, const TriangleMesh& mesh, const EvalMeshOptions& options,
                            const io::Sequence* sequence = nullptr, const ViewSelection& views = {});

// Faces that carry no surface: a repeated vertex index, zero or non-finite area, or the same
// three vertices as an earlier face (in any order). EvaluateMesh's sampling, closest-point and
// rendering steps gain nothing from them, and many coincident faces make the closest-point
// queries quadratic.
struct DegenerateFaces {
  size_t repeated_vertex = 0;  // two corners are the same vertex index
  size_t zero_area = 0;        // corners distinct but collinear / coincident (area < 1e-12 m^2) or non-finite
  size_t duplicate = 0;        // same vertex set as an earlier face
  size_t total() const { return repeated_vertex + zero_area + duplicate; }
};
// Removes those faces (and their face colours / labels) in place; returns what was removed.
DegenerateFaces RemoveDegenerateFaces(TriangleMesh* mesh);
// Surface area of a mesh's faces in m^2 (non-finite faces count 0).
double MeshArea(const TriangleMesh& mesh);

// The mesh without its Background faces (see EvalMeshOptions::drop_background); vertices and
// labels are kept as they are (unreferenced vertices are ignored by EvaluateMesh). Throws
// geosem::Error naming `where` if the mesh has no labels.
TriangleMesh DropBackgroundFaces(const TriangleMesh& mesh, const std::string& where = "mesh");

// The report as JSON (schema in docs/eval.md). NaN values become null.
nlohmann::json ReportToJson(const MeshEvalReport& report);

// The report as text tables, laid out like the paper's Tables 4 and 5.
std::string FormatReport(const MeshEvalReport& report);

// Writes <dir>/gt_to_mesh.ply (GT points coloured by their distance to the mesh: completeness
// errors) and <dir>/mesh_to_gt.ply (mesh vertices coloured by their distance to the GT: accuracy
// errors; the vertices referenced by a face), each with a float property `error` (metres), colour
// scale 0..max_m (ErrorColor).
void WriteHeatmaps(const std::string& dir, const PointCloud& gt, const MeshEvalReport& report, float max_m = 0.10f);

}  // namespace geosem::eval
