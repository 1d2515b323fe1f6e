#include "geosem/eval/mesh_eval.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

#include "geosem/core/error.h"
#include "geosem/eval/test_util.h"
#include "geosem/io/ply.h"

namespace geosem::eval {
namespace {

using testing::GridPlane;

// Unit square mesh (z = 0, vertices every 10 cm) labelled Grass for x < 0.5 and Pavement
// otherwise; GT points 2 cm above it on a 5 cm grid labelled like their nearest vertex, plus one
// Unknown point.
struct Fixture {
  TriangleMesh mesh;
  PointCloud gt;
  Fixture() {
    mesh = GridPlane(0, 1, 0, 1, 0, 10);
    for (const auto& v : mesh.vertices) mesh.vertex_labels.push_back(v.x() < 0.5f ? 1 : 3);
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j) {
        gt.points.emplace_back(0.025f + 0.05f * i, 0.025f + 0.05f * j, 0.02f);
        gt.labels.push_back(gt.points.back().x() < 0.45f ? 1 : 3);  // = nearest vertex's label
      }
    gt.points.emplace_back(0.5f, 0.5f, 0.02f);
    gt.labels.push_back(0);
  }
};

TEST(EvaluateMesh, AnalyticPlaneReport) {
  Fixture f;
  // An unreferenced vertex far away must not count as a reconstruction error.
  f.mesh.vertices.emplace_back(100, 100, 100);
  f.mesh.vertex_labels.push_back(7);
  EvalMeshOptions o;
  o.rdms.density_per_m2 = 2500;
  const MeshEvalReport r = EvaluateMesh(f.gt, f.mesh, o);
  EXPECT_EQ(r.mesh_vertices, 122u);
  EXPECT_EQ(r.mesh_vertices_used, 121u);
  EXPECT_NEAR(r.mesh_area_m2, 1.0, 1e-9);
  EXPECT_NEAR(r.table4.full.gt_to_rec.mean, 0.02, 1e-6);
  EXPECT_NEAR(r.table4.full.gt_to_rec.quantile, 0.02, 1e-6);
  EXPECT_EQ(r.table4.full.rec_to_gt.count, 121u);
  EXPECT_EQ(r.table4.full.rec_to_gt.frac_below, 1.0);  // every vertex within 5 cm of a GT point
  EXPECT_LT(r.table4.full.rec_to_gt.max, 0.05);
  ASSERT_TRUE(r.table5.has_value());
  EXPECT_EQ(r.table5->full.total, 400u);  // the Unknown point is ignored
  EXPECT_EQ(r.table5->full.overall_accuracy, 1.0);
  ASSERT_TRUE(r.rdms.has_value());
  EXPECT_EQ(r.rdms->completeness, 1.0);
  EXPECT_FALSE(r.rdms_semantic.has_value());

  const nlohmann::json j = ReportToJson(r);
  EXPECT_EQ(j["mesh_vertices_used"], 121);
  EXPECT_NEAR(j["table4"]["full"]["gt_to_rec"]["mean"].get<double>(), 0.02, 1e-6);
  EXPECT_EQ(j["table5"]["full"]["overall_accuracy"].get<double>(), 1.0);
  EXPECT_EQ(j["table5"]["full"]["confusion"][1][1], 180);
  EXPECT_EQ(j["table5"]["full"]["confusion"][3][3], 220);
  EXPECT_TRUE(j["table5"]["full"]["per_class"][1]["accuracy"].is_null());  // Ground: no samples
  EXPECT_EQ(j["rdms"]["completeness"].get<double>(), 1.0);
  EXPECT_TRUE(j["rdms_semantic"].is_null());
  const std::string text = FormatReport(r);
  EXPECT_NE(text.find("Table 4"), std::string::npos);
  EXPECT_NE(text.find("Table 5"), std::string::npos);

  testing::TempDir dir("mesh_eval");
  WriteHeatmaps(dir / "heat", f.gt, r);
  const PointCloud h1 = io::ReadPlyPointCloud(dir / "heat/gt_to_mesh.ply");
  const PointCloud h2 = io::ReadPlyPointCloud(dir / "heat/mesh_to_gt.ply");
  EXPECT_EQ(h1.size(), f.gt.size());
  EXPECT_EQ(h2.size(), 121u);
  EXPECT_NEAR(h1.scalars[0], 0.02f, 1e-6);
  EXPECT_EQ(h1.colors[0], ErrorColor(h1.scalars[0]));
}

TEST(EvaluateMesh, MissingLabelsSkipTable5AndBadInputThrows) {
  Fixture f;
  PointCloud unlabelled = f.gt;
  unlabelled.labels.clear();
  EvalMeshOptions o;
  o.run_protocol = false;
  const MeshEvalReport r = EvaluateMesh(unlabelled, f.mesh, o);
  EXPECT_FALSE(r.table5.has_value());
  EXPECT_NE(r.table5_skipped.find("no labels"), std::string::npos);
  EXPECT_FALSE(r.rdms.has_value());
  EXPECT_TRUE(ReportToJson(r)["table5"].is_null());
  TriangleMesh bare = f.mesh;
  bare.vertex_labels.clear();
  EXPECT_FALSE(EvaluateMesh(f.gt, bare, o).table5.has_value());

  TriangleMesh no_faces = f.mesh;
  no_faces.faces.clear();
  o.mesh_name = "cloud.ply";
  try {
    EvaluateMesh(f.gt, no_faces, o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cloud.ply"), std::string::npos);
  }
  EXPECT_THROW(EvaluateMesh(PointCloud{}, f.mesh, o), Error);
  PointCloud bad = f.gt;
  bad.labels.pop_back();
  EXPECT_THROW(EvaluateMesh(bad, f.mesh, o), Error);
  o.metrics.threshold_m = -1;
  EXPECT_THROW(EvaluateMesh(f.gt, f.mesh, o), Error);
}

TEST(EvaluateMesh, DropBackgroundFaces) {
  Fixture f;
  // Add a Background-labelled square 5 m away (far scenery, not in the GT cloud).
  const TriangleMesh far = GridPlane(5, 6, 0, 1, 0, 2);
  const int off = static_cast<int>(f.mesh.vertices.size());
  for (const auto& v : far.vertices) {
    f.mesh.vertices.push_back(v);
    f.mesh.vertex_labels.push_back(ClassTable::kBackground);
  }
  const size_t garden_faces = f.mesh.faces.size();
  for (auto t : far.faces) f.mesh.faces.push_back(t + Eigen::Vector3i::Constant(off));
  EvalMeshOptions o;
  o.run_protocol = false;
  const MeshEvalReport all = EvaluateMesh(f.gt, f.mesh, o);
  EXPECT_NEAR(all.table4.full.rec_to_gt.frac_below, 121.0 / (121 + 9), 1e-12);
  o.drop_background = true;
  const MeshEvalReport garden = EvaluateMesh(f.gt, f.mesh, o);
  EXPECT_EQ(garden.mesh_faces, garden_faces);
  EXPECT_EQ(garden.mesh_faces_dropped, far.faces.size());
  EXPECT_EQ(garden.mesh_vertices_used, 121u);
  EXPECT_EQ(garden.table4.full.rec_to_gt.frac_below, 1.0);
  // Face labels take precedence over vertex labels.
  TriangleMesh labelled = f.mesh;
  labelled.face_labels.assign(labelled.faces.size(), ClassTable::kGrass);
  labelled.face_labels[0] = 11;  // a raw id above 9 counts as Background
  EXPECT_EQ(DropBackgroundFaces(labelled).faces.size(), labelled.faces.size() - 1);
  TriangleMesh unlabelled = f.mesh;
  unlabelled.vertex_labels.clear();
  EXPECT_THROW(DropBackgroundFaces(unlabelled), Error);
  TriangleMesh only_far = far;
  only_far.vertex_labels.assign(far.vertices.size(), ClassTable::kBackground);
  EXPECT_THROW(EvaluateMesh(f.gt, only_far, o), Error);
}

// Per-face labels, the same labels as face colours (the 3DRMS submission) and per-vertex colours
// give the same Table 5 as the label properties they encode.
TEST(EvaluateMesh, LabelsFromClassColours) {
  Fixture f;
  EvalMeshOptions o;
  o.run_protocol = false;
  const MeshEvalReport by_vertex = EvaluateMesh(f.gt, f.mesh, o);
  EXPECT_EQ(by_vertex.mesh_labels_from, "vertex label");

  TriangleMesh vcol = f.mesh;
  vcol.vertex_labels.clear();
  for (uint8_t l : f.mesh.vertex_labels) vcol.vertex_colors.push_back(ClassTable::Color(l));
  const MeshEvalReport by_vcol = EvaluateMesh(f.gt, vcol, o);
  EXPECT_EQ(by_vcol.mesh_labels_from, "vertex colour");
  ASSERT_TRUE(by_vcol.table5.has_value());
  for (int g = 0; g < 10; ++g)
    for (int p = 0; p < 10; ++p)
      EXPECT_EQ(by_vcol.table5->full_matrix.at(g, p), by_vertex.table5->full_matrix.at(g, p));

  // Face labels: a face takes the label of the majority of its vertices.
  TriangleMesh flab = f.mesh;
  flab.vertex_labels.clear();
  for (const auto& t : f.mesh.faces) {
    const uint8_t a = f.mesh.vertex_labels[t[0]], b = f.mesh.vertex_labels[t[1]],
                  c = f.mesh.vertex_labels[t[2]];
    flab.face_labels.push_back(a == b || a == c ? a : b);
  }
  TriangleMesh fcol = flab;
  fcol.face_labels.clear();
  for (uint8_t l : flab.face_labels) fcol.face_colors.push_back(ClassTable::Color(l));
  const MeshEvalReport by_flab = EvaluateMesh(f.gt, flab, o);
  const MeshEvalReport by_fcol = EvaluateMesh(f.gt, fcol, o);
  EXPECT_EQ(by_flab.mesh_labels_from, "face label");
  EXPECT_EQ(by_fcol.mesh_labels_from, "face colour");
  ASSERT_TRUE(by_fcol.table5.has_value());
  for (int g = 0; g < 10; ++g)
    for (int p = 0; p < 10; ++p)
      EXPECT_EQ(by_fcol.table5->full_matrix.at(g, p), by_flab.table5->full_matrix.at(g, p));
  // Round trip vertex -> face -> vertex labels: only the column of vertices on the class border
  // (x = 0.5) can change, and the GT points nearest to it are a small fraction.
  EXPECT_GT(by_fcol.table5->full.overall_accuracy, 0.9);
  EXPECT_EQ(ReportToJson(by_fcol)["mesh_labels_from"], "face colour");
  // --drop-background also works on colour labels.
  o.drop_background = true;
  EXPECT_EQ(EvaluateMesh(f.gt, fcol, o).mesh_faces, fcol.faces.size());
  o.drop_background = false;

  // Colours ignored: Table 5 is skipped with the reason.
  o.labels_from_colors = false;
  const MeshEvalReport ignored = EvaluateMesh(f.gt, fcol, o);
  EXPECT_FALSE(ignored.table5.has_value());
  EXPECT_NE(ignored.table5_skipped.find("colours ignored"), std::string::npos);
  EXPECT_EQ(ignored.mesh_labels_from, "none");

  // A colour that is no class colour fails, naming the mesh, the face and the colour.
  o.labels_from_colors = true;
  o.mesh_name = "OUT/submission.ply";
  fcol.face_colors[7] = Rgb8{250, 251, 252};
  try {
    EvaluateMesh(f.gt, fcol, o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("OUT/submission.ply: face 7 has colour (250,251,252)"), std::string::npos) << msg;
  }
}

// Table 5 by distance to the mesh, and restricted to GT points near the mesh.
TEST(EvaluateMesh, Table5ByDistanceAndMaxGtDistance) {
  Fixture f;
  // 30 GT points 0.3 m above the plane, labelled Tree (no vertex has that label): all wrong.
  for (int i = 0; i < 30; ++i) {
    f.gt.points.emplace_back(0.03f * i, 0.5f, 0.3f);
    f.gt.labels.push_back(ClassTable::kTree);
  }
  EvalMeshOptions o;
  o.run_protocol = false;
  const MeshEvalReport all = EvaluateMesh(f.gt, f.mesh, o);
  ASSERT_TRUE(all.table5.has_value());
  EXPECT_EQ(all.table5->full.total, 430u);
  EXPECT_NEAR(all.table5->full.overall_accuracy, 400.0 / 430, 1e-12);
  EXPECT_EQ(all.table5_gt_excluded, 0u);
  ASSERT_EQ(all.table5_by_distance.size(), 8u);
  uint64_t sum = 0;
  for (const auto& b : all.table5_by_distance) sum += b.scores.total;
  EXPECT_EQ(sum, 430u);
  // The 2 cm points fall in [1, 2) or [2, 5) cm (2 cm in float), the 0.3 m points in [20, 50) cm.
  EXPECT_EQ(all.table5_by_distance[0].scores.total, 0u);
  EXPECT_EQ(all.table5_by_distance[1].scores.total + all.table5_by_distance[2].scores.total, 400u);
  for (int b : {1, 2})
    if (all.table5_by_distance[b].scores.total)
      EXPECT_EQ(all.table5_by_distance[b].scores.overall_accuracy, 1.0);
  EXPECT_EQ(all.table5_by_distance[5].scores.total, 30u);
  EXPECT_EQ(all.table5_by_distance[5].scores.overall_accuracy, 0.0);
  EXPECT_TRUE(std::isinf(all.table5_by_distance.back().max_m));
  const nlohmann::json j = ReportToJson(all);
  EXPECT_EQ(j["table5_by_distance"][5]["total"], 30);
  EXPECT_EQ(j["table5"]["gt_excluded"], 0);

  o.table5_max_gt_distance_m = 0.05;
  const MeshEvalReport near = EvaluateMesh(f.gt, f.mesh, o);
  EXPECT_EQ(near.table5->full.total, 400u);
  EXPECT_EQ(near.table5->full.overall_accuracy, 1.0);
  EXPECT_EQ(near.table5_gt_excluded, 30u);
  EXPECT_EQ(near.table4.full.gt_to_rec.count, all.table4.full.gt_to_rec.count);  // Table 4 unchanged
  o.table5_max_gt_distance_m = 0;
  EXPECT_THROW(EvaluateMesh(f.gt, f.mesh, o), Error);
}

}  // namespace
}  // namespace geosem::eval
