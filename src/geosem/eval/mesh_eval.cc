#include "geosem/eval/mesh_eval.h"

#include <array>
#include <set>

#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>
#include <sstream>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/timing.h"
#include "geosem/eval/point_index.h"
#include "geosem/io/run_layout.h"
#include "geosem/io/rdms.h"

namespace geosem::eval {

void EvalMeshOptions::Check() const {
  metrics.Check();
  rdms.Check();
  GEOSEM_CHECK(threads >= 0, "EvalMeshOptions.threads: expected >= 0 (0 = all cores), got ", threads);
  GEOSEM_CHECK(table5_max_gt_distance_m > 0,
               "EvalMeshOptions.table5_max_gt_distance_m: expected > 0 (metres), got ",
               table5_max_gt_distance_m);
}

TriangleMesh DropBackgroundFaces(const TriangleMesh& mesh, const std::string& where) {
  GEOSEM_CHECK(!mesh.face_labels.empty() || !mesh.vertex_labels.empty(), where,
               ": the mesh has no labels, so Background faces cannot be dropped");
  GEOSEM_CHECK(mesh.face_labels.empty() || mesh.face_labels.size() == mesh.faces.size(), where, ": ",
               mesh.face_labels.size(), " face labels for ", mesh.faces.size(), " faces");
  GEOSEM_CHECK(mesh.vertex_labels.empty() || mesh.vertex_labels.size() == mesh.vertices.size(), where, ": ",
               mesh.vertex_labels.size(), " vertex labels for ", mesh.vertices.size(), " vertices");
  TriangleMesh out = mesh;
  out.faces.clear();
  out.face_labels.clear();
  out.face_colors.clear();
  const int64_t nv = static_cast<int64_t>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    bool background;
    if (!mesh.face_labels.empty()) {
      background = ClassTable::ToChallengeId(mesh.face_labels[f]) == ClassTable::kBackground;
    } else {
      int n = 0;
      for (int k = 0; k < 3; ++k) {
        const int v = mesh.faces[f][k];
        GEOSEM_CHECK(v >= 0 && v < nv, where, ": face ", f, " has vertex index ", v, " (", nv, " vertices)");
        n += ClassTable::ToChallengeId(mesh.vertex_labels[v]) == ClassTable::kBackground;
      }
      background = n >= 2;
    }
    if (background) continue;
    out.faces.push_back(mesh.faces[f]);
    if (!mesh.face_labels.empty()) out.face_labels.push_back(mesh.face_labels[f]);
    if (!mesh.face_colors.empty()) out.face_colors.push_back(mesh.face_colors[f]);
  }
  return out;
}

MeshEvalReport EvaluateMesh(const PointCloud& gt, const TriangleMesh& mesh_in, const EvalMeshOptions& options_in,
                            const io::Sequence* sequence, const ViewSelection& views) {
  options_in.Check();
  // Labels from class colours (3DRMS submission format) before anything reads labels.
  TriangleMesh decoded;
  const TriangleMesh* labelled = &mesh_in;
  LabelSource label_source = MeshLabelSource(mesh_in);
  if (label_source == LabelSource::kFaceColors || label_source == LabelSource::kVertexColors) {
    if (options_in.labels_from_colors) {
      decoded = mesh_in;
      LabelsFromClassColors(&decoded, options_in.mesh_name);
      labelled = &decoded;
    } else {
      label_source = LabelSource::kNone;
    }
  }
  TriangleMesh dropped;
  if (options_in.drop_background) {
    dropped = DropBackgroundFaces(*labelled, options_in.mesh_name);
    GEOSEM_CHECK(!dropped.faces.empty(), options_in.mesh_name, ": every face is labelled Background (--drop-background)");
  }
  const TriangleMesh& mesh = options_in.drop_background ? dropped : *labelled;
  EvalMeshOptions options = options_in;
  options.metrics.threads = options.threads;
  options.rdms.threads = options.threads;
  options.Check();
  GEOSEM_CHECK(gt.size() > 0, options.gt_name, ": the GT cloud has no points");
  GEOSEM_CHECK(mesh.num_vertices() > 0, options.mesh_name, ": the mesh has no vertices");
  for (size_t i = 0; i < gt.size(); ++i)
    GEOSEM_CHECK(gt.points[i].allFinite(), options.gt_name, ": point ", i, " is not finite");
  GEOSEM_CHECK(gt.labels.empty() || gt.labels.size() == gt.size(), options.gt_name, ": ", gt.labels.size(),
               " labels for ", gt.size(), " points");

  MeshEvalReport r;
  r.mesh_labels_from = LabelSourceName(label_source);
  r.gt_points = gt.size();
  r.mesh_vertices = mesh.num_vertices();
  r.mesh_faces = mesh.num_faces();
  r.mesh_faces_dropped = mesh_in.num_faces() - mesh.num_faces();
  const int threads = options.threads;
  Stopwatch sw;
  const MeshScene scene(mesh, options.mesh_name);
  r.timings_ms["build_bvh"] = sw.ElapsedMs();
  r.mesh_area_m2 = scene.Area();
  sw.Restart();
  const PointIndex gt_index(gt.points);
  r.timings_ms["build_gt_kdtree"] = sw.ElapsedMs();
  sw.Restart();
  r.distances.gt_to_mesh = scene.Distances(gt.points, threads);
  r.timings_ms["gt_to_mesh"] = sw.ElapsedMs();
  sw.Restart();
  // Vertices that no face references (left over by an editor or a filter) are not part of the
  // reconstructed surface: they are left out of rec. -> GT and of the label transfer.
  std::vector<char> used(mesh.num_vertices(), 0);
  for (const auto& f : mesh.faces)
    for (int k = 0; k < 3; ++k) used[f[k]] = 1;
  std::vector<uint8_t> vertex_labels = MeshVertexLabels(mesh);
  std::vector<uint8_t> used_labels;
  for (size_t i = 0; i < used.size(); ++i)
    if (used[i]) {
      r.used_vertices.push_back(mesh.vertices[i]);
      if (!vertex_labels.empty()) used_labels.push_back(vertex_labels[i]);
    }
  r.mesh_vertices_used = r.used_vertices.size();
  r.distances.mesh_to_gt = gt_index.Distances(r.used_vertices, threads);
  r.timings_ms["mesh_to_gt"] = sw.ElapsedMs();
  r.table4 = Table4FromDistances(gt.points, r.used_vertices, r.distances, options.metrics);

  if (gt.labels.empty()) {
    r.table5_skipped = options.gt_name + ": the GT cloud has no labels (vertex property scalar_s, label or class)";
  } else if (vertex_labels.empty()) {
    r.table5_skipped =
        options.mesh_name + (options.labels_from_colors || MeshLabelSource(mesh_in) == LabelSource::kNone
                                 ? ": the mesh has no vertex or face labels and no class colours"
                                 : ": the mesh has no vertex or face labels (class colours ignored)");
  } else {
    sw.Restart();
    const PointIndex vertex_index(r.used_vertices);
    const std::vector<uint8_t> pred = NearestVertexLabels(gt.points, vertex_index, used_labels, threads);
    std::vector<char> keep;
    if (std::isfinite(options.table5_max_gt_distance_m)) {
      keep.resize(gt.size());
      for (size_t i = 0; i < gt.size(); ++i) {
        keep[i] = r.distances.gt_to_mesh[i] <= options.table5_max_gt_distance_m;
        r.table5_gt_excluded += !keep[i] && gt.labels[i] != ClassTable::kUnknown;
      }
    }
    r.table5 =
        Table5FromPredictions(gt.points, gt.labels, pred, options.metrics, options.gt_name.c_str(), keep);
    static const double kEdges[] = {
        0, 0.01, 0.02, 0.05, 0.10, 0.20, 0.50, 1.0, std::numeric_limits<double>::infinity()};
    constexpr int kBins = static_cast<int>(std::size(kEdges)) - 1;
    std::vector<ConfusionMatrix> bins(kBins, ConfusionMatrix(options.metrics.semantic));
    for (size_t i = 0; i < gt.size(); ++i) {
      const double d = r.distances.gt_to_mesh[i];
      int b = 0;
      while (b + 1 < kBins && d >= kEdges[b + 1]) ++b;
      bins[b].Add(gt.labels[i], pred[i]);
    }
    for (int b = 0; b < kBins; ++b)
      r.table5_by_distance.push_back({kEdges[b], kEdges[b + 1], bins[b].Scores()});
    r.timings_ms["table5"] = sw.ElapsedMs();
  }

  if (options.run_protocol) {
    sw.Restart();
    r.rdms = EvaluateRdmsGeometry(mesh, scene, gt.points, options.rdms);
    r.timings_ms["rdms_geometry"] = sw.ElapsedMs();
  }
  if (sequence) {
    GEOSEM_CHECK(scene.has_labels(), options.mesh_name,
                 ": the mesh has no vertex or face labels, so the 3DRMS semantic accuracy cannot be computed");
    sw.Restart();
    r.rdms_semantic = EvaluateRdmsSemantics(scene, *sequence, views, options.rdms, options.show_progress);
    r.timings_ms["rdms_semantic"] = sw.ElapsedMs();
  }
  return r;
}

namespace {

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json StatsJson(const DistanceStats& s) {
  return {{"count", s.count},         {"mean", Num(s.mean)},
          {"rms", Num(s.rms)},        {"median", Num(s.median)},
          {"quantile", Num(s.quantile)}, {"quantile_level", s.quantile_level},
          {"max", Num(s.max)},        {"threshold", s.threshold},
          {"frac_below", Num(s.frac_below)}};
}

nlohmann::json ScoresJson(const SemanticScores& s, const ConfusionMatrix* m) { return ScoresToJson(s, m); }

nlohmann::json PartJson(const GeometryPart& p) {
  return {{"gt_to_rec", StatsJson(p.gt_to_rec)}, {"rec_to_gt", StatsJson(p.rec_to_gt)}};
}

std::string F(double v, int prec = 3) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}
std::string Pct(double v) { return std::isfinite(v) ? F(100 * v, 1) + "%" : "-"; }

}  // namespace

nlohmann::json ReportToJson(const MeshEvalReport& r) {
  nlohmann::json j;
  j["gt_points"] = r.gt_points;
  j["mesh_vertices"] = r.mesh_vertices;
  j["mesh_vertices_used"] = r.mesh_vertices_used;
  j["mesh_faces"] = r.mesh_faces;
  j["mesh_faces_dropped"] = r.mesh_faces_dropped;
  j["mesh_area_m2"] = r.mesh_area_m2;
  j["table4"] = {{"full", PartJson(r.table4.full)}, {"cropped", PartJson(r.table4.cropped)}};
  j["mesh_labels_from"] = r.mesh_labels_from;
  if (r.table5) {
    j["table5"] = {{"full", ScoresJson(r.table5->full, &r.table5->full_matrix)},
                   {"cropped", ScoresJson(r.table5->cropped, &r.table5->cropped_matrix)},
                   {"gt_excluded", r.table5_gt_excluded}};
    nlohmann::json bins = nlohmann::json::array();
    for (const Table5DistanceBin& b : r.table5_by_distance) {
      nlohmann::json acc = nlohmann::json::object();
      for (const auto& c : b.scores.per_class)
        if (c.gt_count)
          acc[ClassTable::Name(c.id)] = {{"gt_count", c.gt_count}, {"accuracy", Num(c.accuracy)}};
      bins.push_back({{"min_m", b.min_m},
                      {"max_m", Num(b.max_m)},
                      {"total", b.scores.total},
                      {"overall_accuracy", Num(b.scores.overall_accuracy)},
                      {"class_accuracy", acc}});
    }
    j["table5_by_distance"] = bins;
  } else {
    j["table5"] = nullptr;
    j["table5_skipped"] = r.table5_skipped;
  }
  if (r.rdms) {
    const RdmsGeometry& g = *r.rdms;
    j["rdms"] = {{"accuracy_m", Num(g.accuracy_m)},
                 {"completeness", Num(g.completeness)},
                 {"mesh_samples", g.mesh_samples},
                 {"mesh_samples_in_box", g.mesh_samples_in_box},
                 {"rec_points", g.rec_points},
                 {"gt_points_in_box", g.gt_points_in_box},
                 {"gt_points", g.gt_points},
                 {"rec_to_gt", StatsJson(g.rec_to_gt)},
                 {"gt_to_mesh", StatsJson(g.gt_to_mesh)}};
  } else {
    j["rdms"] = nullptr;
  }
  if (r.rdms_semantic) {
    const RdmsSemantic& s = *r.rdms_semantic;
    j["rdms_semantic"] = {{"views", s.views},
                          {"pixels", s.pixels},
                          {"accuracy", Num(s.accuracy)},
                          {"coverage", Num(s.coverage)},
                          {"scores", ScoresJson(s.scores, nullptr)}};
  } else {
    j["rdms_semantic"] = nullptr;
  }
  j["timings_ms"] = r.timings_ms;
  return j;
}

std::string FormatReport(const MeshEvalReport& r) {
  std::ostringstream os;
  os << "GT points " << r.gt_points << ", mesh " << r.mesh_vertices << " vertices (" << r.mesh_vertices_used
     << " in faces) / " << r.mesh_faces << " faces / " << F(r.mesh_area_m2, 2) << " m^2";
  if (r.mesh_faces_dropped) os << " (" << r.mesh_faces_dropped << " Background faces dropped)";
  os << "\n\n";
  const DistanceStats& q = r.table4.full.gt_to_rec;
  os << "Table 4 (geometry, metres)       GT -> rec.            rec. -> GT\n";
  os << "                                 av. dist  dist " << F(100 * q.quantile_level, 0) << "%     av. dist  % < "
     << F(100 * r.table4.full.rec_to_gt.threshold, 0) << " cm\n";
  auto row = [&](const char* name, const GeometryPart& p) {
    char buf[256];
    std::snprintf(buf, sizeof buf, "  %-30s %8s  %8s     %8s  %8s\n", name, F(p.gt_to_rec.mean).c_str(),
                  F(p.gt_to_rec.quantile).c_str(), F(p.rec_to_gt.mean).c_str(), Pct(p.rec_to_gt.frac_below).c_str());
    os << buf;
  };
  row("full scene", r.table4.full);
  row("cropped (z < 1 m)", r.table4.cropped);
  os << "\n";
  if (r.table5) {
    os << "Table 5 (3D semantics, GT point <- nearest vertex label)\n";
    os << "                                 OA      av. acc.  av. IoU\n";
    auto srow = [&](const char* name, const SemanticScores& s) {
      char buf[256];
      std::snprintf(buf, sizeof buf, "  %-30s %-7s %-9s %-7s\n", name, F(s.overall_accuracy, 4).c_str(),
                    F(s.mean_accuracy, 4).c_str(), F(s.mean_iou, 4).c_str());
      os << buf;
    };
    srow("full scene", r.table5->full);
    srow("cropped (z < 1 m)", r.table5->cropped);
    os << "  mesh labels from: " << r.mesh_labels_from << "\n";
    if (r.table5_gt_excluded)
      os << "  " << r.table5_gt_excluded
         << " GT points farther than the --max-gt-distance from the mesh left out\n";
    os << "  OA by GT -> mesh distance: ";
    for (const Table5DistanceBin& b : r.table5_by_distance)
      if (b.scores.total)
        os << "[" << F(100 * b.min_m, 0) << ","
           << (std::isfinite(b.max_m) ? F(100 * b.max_m, 0) : std::string("inf")) << ") cm "
           << F(b.scores.overall_accuracy, 3) << " (" << b.scores.total << "); ";
    os << "\n";
    os << "  per class (full): ";
    for (const auto& c : r.table5->full.per_class)
      if (c.gt_count || c.pred_count) os << ClassTable::Name(c.id) << " acc " << F(c.accuracy, 3) << " IoU " << F(c.iou, 3) << "; ";
    os << "\n\n";
  } else {
    os << "Table 5 skipped: " << r.table5_skipped << "\n\n";
  }
  if (r.rdms) {
    const RdmsGeometry& g = *r.rdms;
    os << "3DRMS protocol (" << g.mesh_samples << " mesh samples, " << g.rec_points << " / " << g.gt_points
       << " rec / GT points after crop and 1 cm grid)\n";
    os << "  accuracy (" << F(100 * g.rec_to_gt.quantile_level, 0) << "% quantile) " << F(g.accuracy_m) << " m"
       << "   completeness (< " << F(100 * g.gt_to_mesh.threshold, 0) << " cm) " << Pct(g.completeness) << "\n";
  }
  if (r.rdms_semantic) {
    const RdmsSemantic& s = *r.rdms_semantic;
    os << "  semantic accuracy " << Pct(s.accuracy) << " over " << s.views << " views (" << s.pixels
       << " labelled pixels, mesh coverage " << Pct(s.coverage) << ")\n";
  }
  return os.str();
}

void WriteHeatmaps(const std::string& dir, const PointCloud& gt, const MeshEvalReport& report, float max_m) {
  EnsureDirectory(dir);
  WriteHeatmapPly(io::run_layout::RunFile(dir, io::run_layout::kHeatGtToMesh), gt.points, report.distances.gt_to_mesh, max_m);
  WriteHeatmapPly(io::run_layout::RunFile(dir, io::run_layout::kHeatMeshToGt), report.used_vertices, report.distances.mesh_to_gt, max_m);
}

namespace {
double FaceArea(const TriangleMesh& mesh, const Eigen::Vector3i& t) {
  const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
  return 0.5 * (mesh.vertices[t[1]].cast<double>() - a).cross(mesh.vertices[t[2]].cast<double>() - a).norm();
}
}  // namespace

DegenerateFaces RemoveDegenerateFaces(TriangleMesh* mesh) {
  DegenerateFaces d;
  const bool fc = mesh->face_colors.size() == mesh->faces.size();
  const bool fl = mesh->face_labels.size() == mesh->faces.size();
  std::set<std::array<int, 3>> seen;
  size_t out = 0;
  for (size_t f = 0; f < mesh->faces.size(); ++f) {
    const Eigen::Vector3i& t = mesh->faces[f];
    bool keep = true;
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++d.repeated_vertex;
      keep = false;
    } else {
      const double area = FaceArea(*mesh, t);
      if (!std::isfinite(area) || area < 1e-12) {
        ++d.zero_area;
        keep = false;
      } else {
        std::array<int, 3> k = {t[0], t[1], t[2]};
        std::sort(k.begin(), k.end());
        if (!seen.insert(k).second) {
          ++d.duplicate;
          keep = false;
        }
      }
    }
    if (!keep) continue;
    mesh->faces[out] = t;
    if (fc) mesh->face_colors[out] = mesh->face_colors[f];
    if (fl) mesh->face_labels[out] = mesh->face_labels[f];
    ++out;
  }
  mesh->faces.resize(out);
  if (fc) mesh->face_colors.resize(out);
  if (fl) mesh->face_labels.resize(out);
  return d;
}

double MeshArea(const TriangleMesh& mesh) {
  double area = 0;
  for (const auto& t : mesh.faces) {
    const double x = FaceArea(mesh, t);
    if (std::isfinite(x)) area += x;
  }
  return area;
}

}  // namespace geosem::eval
