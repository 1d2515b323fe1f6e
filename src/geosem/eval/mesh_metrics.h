// 3D reconstruction metrics of the paper (Table 4: geometry, Table 5: semantics) and error
// heat-map clouds (Fig. 6). Definitions: docs/eval.md.
//
// Table 4, for a GT point cloud G and a reconstructed mesh M (vertices V):
//   GT -> reconstruction: for each g in G, d(g) = distance from g to the surface of M (exact
//       point-to-triangle); reported: mean, and the completeness distance = the 90 % quantile
//       (the smallest sample value d such that at least 90 % of the points have d(g) <= d).
//   reconstruction -> GT: for each vertex v in V, d(v) = distance to the nearest GT point
//       (KD-tree); reported: mean, and accuracy = fraction of vertices with d(v) < 5 cm.
//   "cropped" = the same with the source set of each direction restricted to z < 1 m (GT points
//       with z < 1 m against the whole mesh; vertices with z < 1 m against the whole GT cloud),
//       so the crop does not create false errors at the cut.
// Table 5: each GT point takes the label of its nearest mesh vertex; OA, mean accuracy, mean IoU
//   (semantic_metrics.h), GT Unknown ignored, full scene and z < 1 m.
//
// Thread safety: functions are reentrant; they parallelise internally with TBB.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "geosem/core/geometry.h"
#include "geosem/eval/mesh_scene.h"
#include "geosem/eval/point_index.h"
#include "geosem/eval/semantic_metrics.h"

namespace geosem::eval {

// Summary of a set of distances (metres). All fields are NaN for an empty set.
struct DistanceStats {
  size_t count = 0;
  double mean = 0;
  double rms = 0;
  double median = 0;     // Quantile(d, 0.5)
  double quantile = 0;   // Quantile(d, quantile_level), e.g. the 90 % completeness distance
  double quantile_level = 0.9;
  double max = 0;
  double threshold = 0.05;     // metres
  double frac_below = 0;       // fraction of samples with d < threshold
};

// The smallest sample value d such that at least a fraction q of the samples are <= d, i.e. the
// k-th smallest with k = max(1, ceil(q * n)). NaN for an empty sample. q in (0, 1].
double Quantile(std::vector<float> d, double q);

// Mean (double accumulation in index order: deterministic), RMS, median, quantile, max and the
// fraction below `threshold`.
DistanceStats ComputeDistanceStats(const std::vector<float>& d, double threshold, double quantile_level);

struct MeshEvalOptions {
  double threshold_m = 0.05;    // accuracy threshold of "% < 5 cm" (strict <). Default 0.05.
  double quantile = 0.9;        // completeness quantile ("dist. 90 %"). Default 0.9.
  double crop_z_max_m = 1.0;    // the cropped scene keeps points with z < crop_z_max_m. Default 1.
  SemanticOptions semantic;     // id mapping for Table 5 (ids > 9 -> 9 by default)
  int threads = 0;              // TBB threads, 0 = all cores. Results do not depend on it.

  void Check() const;  // throws geosem::Error naming the bad field
};

// Per-point distances, kept so that heat maps and crops reuse them.
struct MeshDistances {
  std::vector<float> gt_to_mesh;    // one per GT point: exact distance to the mesh surface
  std::vector<float> mesh_to_gt;    // one per mesh vertex: distance to the nearest GT point
};

// Computes both directions. `scene` must be built from the mesh whose vertices are given.
MeshDistances ComputeMeshDistances(const std::vector<Eigen::Vector3f>& gt_points, const PointIndex& gt_index,
                                   const std::vector<Eigen::Vector3f>& mesh_vertices, const MeshScene& scene,
                                   int threads = 0);

struct GeometryPart {
  DistanceStats gt_to_rec;  // completeness side: mean, quantile (dist 90 %)
  DistanceStats rec_to_gt;  // accuracy side: mean, frac_below (% < 5 cm)
};
struct GeometryTable {
  GeometryPart full;
  GeometryPart cropped;  // source points with z < crop_z_max_m
};

// Table 4 from per-point distances (sizes must match the point sets).
GeometryTable Table4FromDistances(const std::vector<Eigen::Vector3f>& gt_points,
                                  const std::vector<Eigen::Vector3f>& mesh_vertices, const MeshDistances& distances,
                                  const MeshEvalOptions& options);

// Vertex labels of a mesh: vertex_labels when present; else each vertex takes the most frequent
// label of its incident faces (ties: the smaller id; isolated vertices Unknown); else empty.
std::vector<uint8_t> MeshVertexLabels(const TriangleMesh& mesh);

struct SemanticTable {
  SemanticScores full;
  SemanticScores cropped;  // GT points with z < crop_z_max_m
  ConfusionMatrix full_matrix;
  ConfusionMatrix cropped_matrix;
};

// Table 5: GT point i takes vertex_labels[nearest vertex of gt_points[i]]. GT labels are
// gt_labels (same length as gt_points; throws naming `where` otherwise). `vertex_index` indexes
// the mesh vertices that vertex_labels belong to.
SemanticTable Table5(const std::vector<Eigen::Vector3f>& gt_points, const std::vector<uint8_t>& gt_labels,
                     const PointIndex& vertex_index, const std::vector<uint8_t>& vertex_labels,
                     const MeshEvalOptions& options, const char* where = "gt");

// The two halves of Table5: the label each GT point takes (vertex_labels of its nearest vertex),
// and the scores of given per-point predictions. `keep` (empty = all) selects the GT points that
// are scored (same length as gt_points); Table5 = Table5FromPredictions(NearestVertexLabels(...)).
std::vector<uint8_t> NearestVertexLabels(const std::vector<Eigen::Vector3f>& gt_points,
                                         const PointIndex& vertex_index,
                                         const std::vector<uint8_t>& vertex_labels, int threads = 0);
SemanticTable Table5FromPredictions(const std::vector<Eigen::Vector3f>& gt_points,
                                    const std::vector<uint8_t>& gt_labels,
                                    const std::vector<uint8_t>& predicted, const MeshEvalOptions& options,
                                    const char* where = "gt", const std::vector<char>& keep = {});

// Heat-map colour of a distance: a fixed 5-stop ramp over [0, max_m] (0 blue, 0.25 cyan,
// 0.5 green, 0.75 yellow, 1 red, linear in between; >= max_m red; NaN/inf magenta).
Rgb8 ErrorColor(float distance_m, float max_m = 0.10f);

// A cloud of `points` coloured by `distances` (ErrorColor) with the distance as scalar.
PointCloud MakeHeatmapCloud(const std::vector<Eigen::Vector3f>& points, const std::vector<float>& distances,
                            float max_m = 0.10f);

// Writes a heat-map cloud as binary PLY with colours and a float vertex property `error`
// (metres), atomically.
void WriteHeatmapPly(const std::string& path, const std::vector<Eigen::Vector3f>& points,
                     const std::vector<float>& distances, float max_m = 0.10f);

}  // namespace geosem::eval
