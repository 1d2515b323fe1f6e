#include "geosem/eval/mesh_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "geosem/core/error.h"
#include "geosem/io/ply.h"

namespace geosem::eval {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

double Quantile(std::vector<float> d, double q) {
  GEOSEM_CHECK(q > 0 && q <= 1, "Quantile: level must be in (0, 1], got ", q);
  if (d.empty()) return kNaN;
  size_t k = static_cast<size_t>(std::ceil(q * static_cast<double>(d.size()) - 1e-9));
  k = std::clamp<size_t>(k, 1, d.size());
  std::nth_element(d.begin(), d.begin() + (k - 1), d.end());
  return d[k - 1];
}

DistanceStats ComputeDistanceStats(const std::vector<float>& d, double threshold, double quantile_level) {
  DistanceStats s;
  s.count = d.size();
  s.threshold = threshold;
  s.quantile_level = quantile_level;
  if (d.empty()) {
    s.mean = s.rms = s.median = s.quantile = s.max = s.frac_below = kNaN;
    return s;
  }
  double sum = 0, sum2 = 0, mx = 0;
  size_t below = 0;
  for (float x : d) {
    sum += x;
    sum2 += static_cast<double>(x) * x;
    mx = std::max(mx, static_cast<double>(x));
    below += x < threshold;
  }
  s.mean = sum / d.size();
  s.rms = std::sqrt(sum2 / d.size());
  s.max = mx;
  s.frac_below = static_cast<double>(below) / d.size();
  s.median = Quantile(d, 0.5);
  s.quantile = Quantile(d, quantile_level);
  return s;
}

void MeshEvalOptions::Check() const {
  GEOSEM_CHECK(std::isfinite(threshold_m) && threshold_m > 0, "--threshold (MeshEvalOptions.threshold_m) must be > 0 metres, got ",
               threshold_m);
  GEOSEM_CHECK(quantile > 0 && quantile <= 1, "MeshEvalOptions.quantile: expected a value in (0, 1], got ", quantile);
  GEOSEM_CHECK(std::isfinite(crop_z_max_m), "--crop-z (MeshEvalOptions.crop_z_max_m) must be a finite height in metres, got ",
               crop_z_max_m);
  GEOSEM_CHECK(threads >= 0, "--threads (MeshEvalOptions.threads) must be >= 0 (0 = all cores), got ", threads);
  semantic.Check();
}

MeshDistances ComputeMeshDistances(const std::vector<Eigen::Vector3f>& gt_points, const PointIndex& gt_index,
                                   const std::vector<Eigen::Vector3f>& mesh_vertices, const MeshScene& scene,
                                   int threads) {
  MeshDistances m;
  m.gt_to_mesh = scene.Distances(gt_points, threads);
  m.mesh_to_gt = gt_index.Distances(mesh_vertices, threads);
  return m;
}

namespace {
std::vector<float> SelectBelowZ(const std::vector<Eigen::Vector3f>& pts, const std::vector<float>& d, double zmax) {
  std::vector<float> out;
  for (size_t i = 0; i < pts.size(); ++i)
    if (pts[i].z() < zmax) out.push_back(d[i]);
  return out;
}
}  // namespace

GeometryTable Table4FromDistances(const std::vector<Eigen::Vector3f>& gt_points,
                                  const std::vector<Eigen::Vector3f>& mesh_vertices, const MeshDistances& distances,
                                  const MeshEvalOptions& options) {
  options.Check();
  GEOSEM_CHECK(distances.gt_to_mesh.size() == gt_points.size(), "Table4FromDistances: ", distances.gt_to_mesh.size(),
               " GT distances for ", gt_points.size(), " GT points");
  GEOSEM_CHECK(distances.mesh_to_gt.size() == mesh_vertices.size(), "Table4FromDistances: ",
               distances.mesh_to_gt.size(), " vertex distances for ", mesh_vertices.size(), " vertices");
  GeometryTable t;
  const double th = options.threshold_m, q = options.quantile;
  t.full.gt_to_rec = ComputeDistanceStats(distances.gt_to_mesh, th, q);
  t.full.rec_to_gt = ComputeDistanceStats(distances.mesh_to_gt, th, q);
  t.cropped.gt_to_rec = ComputeDistanceStats(SelectBelowZ(gt_points, distances.gt_to_mesh, options.crop_z_max_m), th, q);
  t.cropped.rec_to_gt =
      ComputeDistanceStats(SelectBelowZ(mesh_vertices, distances.mesh_to_gt, options.crop_z_max_m), th, q);
  return t;
}

std::vector<uint8_t> MeshVertexLabels(const TriangleMesh& mesh) {
  if (!mesh.vertex_labels.empty()) return mesh.vertex_labels;
  if (mesh.face_labels.empty()) return {};
  GEOSEM_CHECK(mesh.face_labels.size() == mesh.faces.size(), "mesh: ", mesh.face_labels.size(),
               " face labels for ", mesh.faces.size(), " faces");
  // Votes per vertex as a sorted list of (vertex << 8 | label): runs of equal keys are counts.
  std::vector<uint64_t> keys;
  keys.reserve(mesh.faces.size() * 3);
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.faces[f][k];
      GEOSEM_CHECK(v >= 0 && static_cast<size_t>(v) < mesh.vertices.size(), "mesh: face ", f, " has vertex index ",
                   v, " (", mesh.vertices.size(), " vertices)");
      keys.push_back((static_cast<uint64_t>(v) << 8) | mesh.face_labels[f]);
    }
  std::sort(keys.begin(), keys.end());
  std::vector<uint8_t> out(mesh.vertices.size(), ClassTable::kUnknown);
  std::vector<uint32_t> best_count(mesh.vertices.size(), 0);
  for (size_t i = 0; i < keys.size();) {
    size_t j = i;
    while (j < keys.size() && keys[j] == keys[i]) ++j;
    const size_t v = keys[i] >> 8;
    const uint32_t n = static_cast<uint32_t>(j - i);
    if (n > best_count[v]) best_count[v] = n, out[v] = static_cast<uint8_t>(keys[i] & 0xFF);  // ascending label: ties keep smaller
    i = j;
  }
  return out;
}

std::vector<uint8_t> NearestVertexLabels(const std::vector<Eigen::Vector3f>& gt_points,
                                         const PointIndex& vertex_index,
                                         const std::vector<uint8_t>& vertex_labels, int threads) {
  GEOSEM_CHECK(vertex_labels.size() == vertex_index.size(), "mesh: ", vertex_labels.size(), " vertex labels for ",
               vertex_index.size(), " vertices");
  GEOSEM_CHECK(vertex_index.size() > 0, "mesh: no vertices to take labels from");
  const std::vector<int64_t> nn = vertex_index.NearestIndices(gt_points, threads);
  std::vector<uint8_t> pred(gt_points.size());
  for (size_t i = 0; i < gt_points.size(); ++i) pred[i] = vertex_labels[nn[i]];
  return pred;
}

SemanticTable Table5FromPredictions(const std::vector<Eigen::Vector3f>& gt_points,
                                    const std::vector<uint8_t>& gt_labels,
                                    const std::vector<uint8_t>& predicted, const MeshEvalOptions& options,
                                    const char* where, const std::vector<char>& keep) {
  options.Check();
  GEOSEM_CHECK(gt_labels.size() == gt_points.size(), where, ": ", gt_labels.size(), " labels for ",
               gt_points.size(), " points");
  GEOSEM_CHECK(predicted.size() == gt_points.size(), where, ": ", predicted.size(), " predictions for ",
               gt_points.size(), " points");
  GEOSEM_CHECK(keep.empty() || keep.size() == gt_points.size(), where, ": selection of ", keep.size(),
               " for ", gt_points.size(), " points");
  SemanticTable t{SemanticScores{}, SemanticScores{}, ConfusionMatrix(options.semantic),
                  ConfusionMatrix(options.semantic)};
  std::vector<uint8_t> ga, pa, gc, pc;
  ga.reserve(gt_points.size());
  pa.reserve(gt_points.size());
  for (size_t i = 0; i < gt_points.size(); ++i) {
    if (!keep.empty() && !keep[i]) continue;
    ga.push_back(gt_labels[i]);
    pa.push_back(predicted[i]);
    if (gt_points[i].z() < options.crop_z_max_m) gc.push_back(gt_labels[i]), pc.push_back(predicted[i]);
  }
  t.full_matrix.AddLabels(ga, pa, where);
  t.cropped_matrix.AddLabels(gc, pc, where);
  t.full = t.full_matrix.Scores();
  t.cropped = t.cropped_matrix.Scores();
  return t;
}

SemanticTable Table5(const std::vector<Eigen::Vector3f>& gt_points, const std::vector<uint8_t>& gt_labels,
                     const PointIndex& vertex_index, const std::vector<uint8_t>& vertex_labels,
                     const MeshEvalOptions& options, const char* where) {
  options.Check();
  GEOSEM_CHECK(gt_labels.size() == gt_points.size(), where, ": ", gt_labels.size(), " labels for ",
               gt_points.size(), " points");
  return Table5FromPredictions(gt_points, gt_labels,
                               NearestVertexLabels(gt_points, vertex_index, vertex_labels, options.threads),
                               options, where);
}

Rgb8 ErrorColor(float distance_m, float max_m) {
  if (!std::isfinite(distance_m)) return Rgb8{255, 0, 255};
  static const float stops[5][3] = {{0, 0, 255}, {0, 255, 255}, {0, 255, 0}, {255, 255, 0}, {255, 0, 0}};
  float t = max_m > 0 ? distance_m / max_m : 1.0f;
  t = std::clamp(t, 0.0f, 1.0f) * 4.0f;
  const int i = std::min(3, static_cast<int>(t));
  const float f = t - i;
  auto mix = [&](int c) { return static_cast<uint8_t>(std::lround(stops[i][c] * (1 - f) + stops[i + 1][c] * f)); };
  return Rgb8{mix(0), mix(1), mix(2)};
}

PointCloud MakeHeatmapCloud(const std::vector<Eigen::Vector3f>& points, const std::vector<float>& distances,
                            float max_m) {
  GEOSEM_CHECK(points.size() == distances.size(), "heat map: ", distances.size(), " distances for ", points.size(),
               " points");
  PointCloud c;
  c.points = points;
  c.scalars = distances;
  c.colors.resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) c.colors[i] = ErrorColor(distances[i], max_m);
  return c;
}

void WriteHeatmapPly(const std::string& path, const std::vector<Eigen::Vector3f>& points,
                     const std::vector<float>& distances, float max_m) {
  io::PlyWriteOptions o;
  o.scalar_property = "error";
  io::WritePlyPointCloud(path, MakeHeatmapCloud(points, distances, max_m), o);
}

}  // namespace geosem::eval
