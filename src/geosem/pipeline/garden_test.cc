// Fusing ground-truth depth and labels of a garden: the mesh must lie on the true surfaces
// (>= 98% of vertices within 5 cm; for the synthetic dataset, of the submission mesh's vertices)
// and carry the true labels (3D semantic OA >= 0.97 over the GT points within 5 cm of the mesh).
// Gardens: the analytic one (testing/analytic_scene.h, exact distances) and, when synth/ is
// built, (a) a short synthetic 3DRMS-layout dataset read back through io/ with its GT cloud
// model_10mm_<scene>.ply, whose mesh.ply and submission.ply must give the same Table 5 through
// eval/, and (b) a whole loop of the synthetic garden rendered in memory, where Table 5 over all
// GT points is measured too: it stays below 0.97 because about 30% of the GT cloud lies on
// surfaces no camera on the route sees (hedge backs and tops, grass behind hedges, tree canopies;
// docs/eval.md "Table 5 on a whole loop").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "geosem/core/class_table.h"
#include "geosem/core/testing.h"
#include "geosem/eval/mesh_eval.h"
#include "geosem/eval/mesh_scene.h"
#include "geosem/eval/point_index.h"
#include "geosem/integrate/integrator.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/mapper.h"
#include "geosem/pipeline/sequence_source.h"
#include "geosem/testing/analytic_scene.h"
#ifdef GEOSEM_HAVE_SYNTH
#include "geosem/synth/garden.h"
#include "geosem/synth/synth.h"
#endif

namespace geosem {
namespace {

// OA of the labels of GT points within `near` of the mesh, each taking the label of the nearest
// mesh vertex; GT points labelled 0 are ignored.
double SemanticOaNearMesh(const TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& gt_points,
                          const std::vector<uint8_t>& gt_labels, float near, size_t* evaluated) {
  eval::MeshScene scene(mesh);
  eval::PointIndex index(mesh.vertices);
  const std::vector<float> dist = scene.Distances(gt_points);
  const std::vector<int64_t> nn = index.NearestIndices(gt_points);
  size_t ok = 0, n = 0;
  for (size_t i = 0; i < gt_points.size(); ++i) {
    if (gt_labels[i] == 0 || !(dist[i] <= near)) continue;
    ++n;
    ok += mesh.vertex_labels[nn[i]] == gt_labels[i];
  }
  *evaluated = n;
  return n ? static_cast<double>(ok) / n : 0.0;
}

// Table 5 (and Table 4) of `mesh` through eval/, without the 3DRMS protocol.
eval::MeshEvalReport Evaluate(const PointCloud& gt, const TriangleMesh& mesh, const std::string& name,
                              bool drop_background = false, double max_gt_distance = INFINITY) {
  eval::EvalMeshOptions o;
  o.run_protocol = false;
  o.drop_background = drop_background;
  o.table5_max_gt_distance_m = max_gt_distance;
  o.mesh_name = name;
  return eval::EvaluateMesh(gt, mesh, o);
}

// Mean IoU over the garden classes 1..8 (a mesh.ply may predict Background, 9, which the GT
// cloud lacks: its IoU 0 enters the mean IoU of Table 5 but says nothing about the garden).
double MeanIouSurface(const eval::SemanticScores& s) {
  double sum = 0;
  int n = 0;
  for (const auto& c : s.per_class)
    if (c.id >= ClassTable::kGrass && c.id <= ClassTable::kTree && std::isfinite(c.iou)) sum += c.iou, ++n;
  return n ? sum / n : NAN;
}

TEST(Garden, AnalyticGardenGtDepthAndLabels) {
  const AnalyticScene scene = AnalyticScene::Garden(11);
  TsdfMapOptions mo;
  mo.voxel_size = 0.03;
  TsdfMap map(mo);
  IntegratorOptions io;
  io.max_range = 5.0;
  TsdfIntegrator integ(io);
  std::vector<Eigen::Vector3f> gt_points;
  std::vector<uint8_t> gt_labels;
  const PinholeCamera cam = PinholeCamera::FromHorizontalFov(70.0 * M_PI / 180, 320, 240);
  for (int i = 0; i < 24; ++i) {
    const double a = 2 * M_PI * i / 24;
    const Eigen::Vector3d eye(3.5 * std::cos(a), 3.5 * std::sin(a), 0.6);
    for (int k = 0; k < 2; ++k) {  // two cameras of the rig: forward and sideways
      const double yaw = a + 0.4 + k * 1.2;
      const Rigid3d pose = LookAt(eye, eye + Eigen::Vector3d(-std::sin(yaw), std::cos(yaw), -0.1));
      DepthImage depth;
      LabelImage labels;
      scene.Render(cam, pose, 20.0, &depth, &labels);
      integ.Integrate(&map, depth, cam, pose, {nullptr, &labels});
      // GT points: the visible surface points within range, every 4th pixel.
      const Rigid3d world_from_cam = pose.Inverse();
      for (int y = 0; y < cam.height; y += 4)
        for (int x = 0; x < cam.width; x += 4) {
          const float d = depth(x, y);
          if (!(d >= io.min_range && d <= io.max_range)) continue;
          gt_points.push_back((world_from_cam * cam.Unproject(x, y, d)).cast<float>());
          gt_labels.push_back(labels(x, y));
        }
    }
  }
  FilterLowWeightVoxels(&map, 2.0);
  const TriangleMesh mesh = ExtractMesh(map);
  ASSERT_GT(mesh.num_vertices(), 10000u);
  size_t within = 0;
  for (const auto& v : mesh.vertices) within += std::abs(scene.SignedDistance(v.cast<double>())) < 0.05;
  const double acc = static_cast<double>(within) / mesh.num_vertices();
  RecordProperty("vertices_within_5cm", std::to_string(acc));
  EXPECT_GE(acc, 0.98);
  size_t n = 0;
  const double oa = SemanticOaNearMesh(mesh, gt_points, gt_labels, 0.05f, &n);
  RecordProperty("semantic_oa", std::to_string(oa));
  EXPECT_GT(n, gt_points.size() / 2);
  EXPECT_GE(oa, 0.97);
}

#ifdef GEOSEM_HAVE_SYNTH
TEST(Garden, SyntheticDatasetGtDepthAndLabels) {
  const testing::TempDir tmp("garden_dataset");
  const std::filesystem::path root = tmp.path();
  synth::SynthOptions so;
  so.scene = 1;
  so.frames = 4;
  so.width = 320;
  so.height = 240;
  so.ao_samples = 0;
  so.sensor_noise = false;
  so.blur = 0;
  so.gt_spacing_m = 0.02;  // a coarser GT cloud keeps the test short
  so.show_progress = false;
  synth::WriteSyntheticDataset(root.string(), so);
  const io::Sequence seq = io::Sequence::Open((root / ("clear_" + so.SceneName())).string());
  // Through the pipeline, as `geosem fuse` / `geosem run --depth gt --labels gt --filter none` run it.
  pipeline::MapperOptions po;
  po.depth = pipeline::DepthSource::kGt;
  po.labels = pipeline::LabelSource::kGt;
  po.filter = filter::DepthFilterOptions::Preset("none");
  po.filter.remove_background = false;
  po.incremental = false;
  pipeline::Mapper mapper(po);
  pipeline::SequenceSourceOptions sso;
  sso.cams.clear();
  for (int cam : seq.cameras()) sso.cams.push_back(cam);  // all ten cameras
  sso.stereo = false;
  sso.rgb = false;
  pipeline::SequenceSource source(seq, sso);
  mapper.ProcessStream([&](pipeline::FrameInput* in) { return source.Next(in); },
                       [](pipeline::FrameReport& r) {
                         ASSERT_FALSE(r.gt_depth.empty());
                         ASSERT_FALSE(r.gt_labels.empty());
                       });
  const TriangleMesh mesh = mapper.Finish();
  ASSERT_GT(mesh.num_vertices(), 5000u);
  const PointCloud gt = io::ReadPlyPointCloud(io::GtModelPath(root.string(), so.SceneName()));
  ASSERT_EQ(gt.labels.size(), gt.size());
  // Accuracy of the submitted reconstruction (faces labelled 1..8): the GT cloud holds only the
  // garden's surfaces, not the Background ground and skyline around it.
  const TriangleMesh sub = MakeSubmissionMesh(mesh);
  ASSERT_GT(sub.num_vertices(), 5000u);
  eval::PointIndex gt_index(gt.points);
  const std::vector<float> d = gt_index.Distances(sub.vertices);
  size_t within = 0;
  for (float x : d) within += x < 0.05f;
  const double acc = static_cast<double>(within) / sub.num_vertices();
  RecordProperty("vertices_within_5cm", std::to_string(acc));
  EXPECT_GE(acc, 0.98);
  size_t n = 0;
  const double oa = SemanticOaNearMesh(mesh, gt.points, gt.labels, 0.05f, &n);
  RecordProperty("semantic_oa", std::to_string(oa));
  EXPECT_GT(n, 10000u);
  EXPECT_GE(oa, 0.97);

  // What `geosem fuse` writes, read back and evaluated like `geosem eval mesh`: mesh.ply (vertex
  // `label`) and submission.ply (3DRMS format: labels only as face colours) must give the same
  // Table 5. mesh.ply is evaluated with its Background faces dropped, as the submission drops
  // them; the labels still differ at class borders (submission vertices take the majority of
  // their faces' labels, faces the majority of the fused vertex labels).
  const std::string mesh_path = (root / "mesh.ply").string(), sub_path = (root / "submission.ply").string();
  WriteLabelledMeshPly(mesh_path, mesh);
  WriteSubmissionPly(sub_path, mesh);
  const TriangleMesh mesh_ply = io::ReadPlyMesh(mesh_path);
  const TriangleMesh sub_ply = io::ReadPlyMesh(sub_path);
  ASSERT_TRUE(sub_ply.face_labels.empty() && sub_ply.vertex_labels.empty());
  const eval::MeshEvalReport rm = Evaluate(gt, mesh_ply, mesh_path, true);
  const eval::MeshEvalReport rs = Evaluate(gt, sub_ply, sub_path);
  EXPECT_EQ(rm.mesh_labels_from, "vertex label");
  EXPECT_EQ(rs.mesh_labels_from, "face colour");
  ASSERT_TRUE(rm.table5 && rs.table5);
  EXPECT_EQ(rm.table5->full.total, rs.table5->full.total);
  const double d_oa = rs.table5->full.overall_accuracy - rm.table5->full.overall_accuracy;
  const double d_macc = rs.table5->full.mean_accuracy - rm.table5->full.mean_accuracy;
  const double d_miou = MeanIouSurface(rs.table5->full) - MeanIouSurface(rm.table5->full);
  EXPECT_LT(std::abs(d_oa), 0.005);
  EXPECT_LT(std::abs(d_macc), 0.01);
  EXPECT_LT(std::abs(d_miou), 0.01);
  std::printf(
      "Table 5, 4 rig positions: mesh.ply (--drop-background) OA %.4f macc %.4f mIoU(1-8) %.4f; "
      "submission.ply OA %.4f macc %.4f mIoU(1-8) %.4f (diff %+.4f %+.4f %+.4f)\n",
      rm.table5->full.overall_accuracy, rm.table5->full.mean_accuracy, MeanIouSurface(rm.table5->full),
      rs.table5->full.overall_accuracy, rs.table5->full.mean_accuracy, MeanIouSurface(rs.table5->full), d_oa,
      d_macc, d_miou);
  // The submission's vertices are the fused mesh's non-Background ones, at the same positions.
  EXPECT_EQ(rs.table4.full.rec_to_gt.count, rm.table4.full.rec_to_gt.count);
  EXPECT_NEAR(rs.table4.full.rec_to_gt.frac_below, rm.table4.full.rec_to_gt.frac_below, 1e-12);

  // Table 5 over the GT points within 5 cm of the submission mesh (eval --max-gt-distance 0.05)
  // and over all of them: after 4 rig positions most of the garden is unseen, so only the former
  // says how well labels are fused.
  const eval::MeshEvalReport near = Evaluate(gt, sub_ply, sub_path, false, 0.05);
  ASSERT_TRUE(near.table5);
  EXPECT_GE(near.table5->full.overall_accuracy, 0.97);
  EXPECT_EQ(near.table5->full.total + near.table5_gt_excluded, rs.table5->full.total);
  RecordProperty("table5_oa_all_gt", std::to_string(rs.table5->full.overall_accuracy));
  RecordProperty("table5_oa_near_mesh", std::to_string(near.table5->full.overall_accuracy));
  std::printf(
      "Table 5 OA of submission.ply, 4 rig positions: %.4f over GT points within 5 cm (%zu of %llu "
      "excluded), %.4f over all GT points\n",
      near.table5->full.overall_accuracy, near.table5_gt_excluded,
      static_cast<unsigned long long>(rs.table5->full.total), rs.table5->full.overall_accuracy);
}

// A whole loop of the garden route (one rig position per 1.5 m, the five left cameras), GT depth
// and GT labels, fused in memory; the GT cloud at 3 cm spacing (both keep the test short: one
// position per metre and a 2 cm cloud gave the same OA within 0.002). scripts/eval_fusion_loop.sh does
// the same from files at 640x480 with one position per 0.25 m (docs/results/fusion_loop.json).
TEST(Garden, SyntheticWholeLoopTable5) {
  const synth::Garden garden = synth::BuildGarden(1);
  synth::SynthOptions so;
  so.scene = 1;
  so.frame_step_m = 1.5;
  so.frames = static_cast<int>(std::ceil(garden.RouteLength() / so.frame_step_m));
  so.width = 320;
  so.height = 240;
  so.ao_samples = 0;
  so.sensor_noise = false;
  so.blur = 0;
  so.show_progress = false;
  so.write_gt_model = false;
  ASSERT_GE(so.frames, 10);
  TsdfMapOptions mo;
  mo.voxel_size = 0.03;
  TsdfMap map(mo);
  IntegratorOptions io_opts;
  io_opts.max_range = 5.0;
  TsdfIntegrator integ(io_opts);
  for (View& v : synth::RenderSyntheticViews(so, {0, 2, 4, 6, 8})) {
    ASSERT_FALSE(v.depth.empty());
    for (uint8_t& l : v.labels.vec()) l = ClassTable::ToChallengeId(l);
    integ.Integrate(&map, v.depth, v.camera, v.cam_from_world, {nullptr, &v.labels});
  }
  FilterLowWeightVoxels(&map, 2.0);
  const TriangleMesh sub = MakeSubmissionMesh(ExtractMesh(map));
  const PointCloud gt = synth::SampleGardenCloud(garden, 0.03);
  ASSERT_GT(gt.size(), 100000u);
  const eval::MeshEvalReport all = Evaluate(gt, sub, "whole-loop submission");
  const eval::MeshEvalReport near = Evaluate(gt, sub, "whole-loop submission", false, 0.05);
  ASSERT_TRUE(all.table5 && near.table5);
  const double within = all.table4.full.rec_to_gt.frac_below;  // submission vertices within 5 cm of the GT
  const double covered = 1.0 - static_cast<double>(near.table5_gt_excluded) / all.table5->full.total;
  EXPECT_GE(within, 0.98);
  EXPECT_GE(near.table5->full.overall_accuracy, 0.97);
  // Over all GT points (the paper's Table 5): measured 0.931 here (0.929 for the 96-position
  // loop at 640x480); the unseen ~35% of the GT cloud takes the label of a distant vertex.
  EXPECT_GE(all.table5->full.overall_accuracy, 0.90);
  EXPECT_GT(covered, 0.6);
  RecordProperty("vertices_within_5cm", std::to_string(within));
  RecordProperty("table5_oa_all_gt", std::to_string(all.table5->full.overall_accuracy));
  RecordProperty("table5_oa_near_mesh", std::to_string(near.table5->full.overall_accuracy));
  std::printf(
      "whole loop (%d rig positions): %.4f of submission vertices within 5 cm; Table 5 OA %.4f over "
      "all %llu GT points, %.4f over the %.1f%% within 5 cm of the mesh (mean acc %.4f, mIoU %.4f)\n",
      so.frames, within, all.table5->full.overall_accuracy,
      static_cast<unsigned long long>(all.table5->full.total), near.table5->full.overall_accuracy,
      100 * covered, near.table5->full.mean_accuracy, near.table5->full.mean_iou);
}
#endif

}  // namespace
}  // namespace geosem
