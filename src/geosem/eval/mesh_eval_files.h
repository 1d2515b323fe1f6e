// `geosem eval mesh` as a function over files, shared by the command and by `geosem run`
// (which evaluates its mesh when the sequence's GT cloud exists): reads the mesh and the GT
// cloud, evaluates (Tables 4/5, the 3DRMS protocol; mesh_eval.h), writes the JSON report and
// optionally the heat maps, and lists them as annexes when they land inside a finished run folder.
// Errors name the flag of `geosem eval mesh` (--mesh, --gt, ...).
#pragma once

#include <string>
#include <vector>

#include "geosem/eval/mesh_eval.h"

namespace geosem::eval {

struct MeshEvalFiles {
  std::string mesh;          // reconstructed mesh PLY (required; needs faces)
  std::string gt;            // GT point cloud PLY, labels in scalar_s (required)
  std::string json;          // output JSON; default: the mesh path with .ply replaced by .eval.json
  std::string sequence;      // optional sequence folder: 3DRMS semantic accuracy on its labelled views
  std::vector<int> cams;     // cameras of the sequence to render (empty: all)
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

  void Check() const;  // throws geosem::Error naming the flag
};

// <mesh without .ply>.eval.json.
std::string DefaultEvalJsonPath(const std::string& mesh);

// Sample points the 3DRMS protocol may draw (--density x mesh area) before it is refused: 1e8
// points are 1.2 GB of samples alone, a minute of closest-point queries on 2 cores.
inline constexpr double kMaxProtocolSamples = 1e8;

struct MeshEvalFilesResult {
  std::string json_path;
  MeshEvalReport report;
};
MeshEvalFilesResult EvaluateMeshFiles(const MeshEvalFiles& args);

}  // namespace geosem::eval
