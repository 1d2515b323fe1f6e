#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/eval/mesh_metrics.h"
#include "geosem/eval/uncertainty_metrics.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/report/images.h"
#include "geosem/report/page.h"
#include "geosem/report/run_results.h"
#include "geosem/report/viewer_data.h"

namespace geosem::report {
namespace {

using nlohmann::json;

// An n x n grid of unit-ish squares (2 n^2 triangles) on z = 0, labels by column band.
TriangleMesh Grid(int n, float size = 4.f) {
  TriangleMesh m;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) {
      m.vertices.emplace_back(size * x / n, size * y / n, 0.1f * std::sin(x * 0.3f));
      m.vertex_labels.push_back(static_cast<uint8_t>(1 + (x * 8) / (n + 1)));
    }
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const int a = y * (n + 1) + x, b = a + 1, c = a + n + 1, d = c + 1;
      m.faces.emplace_back(a, b, d);
      m.faces.emplace_back(a, d, c);
      m.face_labels.push_back(m.vertex_labels[a]);
      m.face_labels.push_back(m.vertex_labels[a]);
    }
  return m;
}

TEST(Base64, RoundTripsEveryLength) {
  for (size_t n = 0; n < 40; ++n) {
    std::vector<uint8_t> d(n);
    for (size_t i = 0; i < n; ++i) d[i] = static_cast<uint8_t>(i * 37 + 11);
    const std::string s = Base64Encode(d.data(), d.size());
    EXPECT_EQ(s.size() % 4, 0u);
    EXPECT_EQ(Base64Decode(s), d) << n;
  }
  EXPECT_EQ(Base64Encode(reinterpret_cast<const uint8_t*>("Man"), 3), "TWFu");
  EXPECT_THROW(Base64Decode("TWF"), Error);
  EXPECT_THROW(Base64Decode("T!Fu"), Error);
}

TEST(Decimate, SmallMeshUnchanged) {
  const TriangleMesh m = Grid(10);
  const TriangleMesh d = DecimateMesh(m, 1000);
  EXPECT_EQ(d.faces, m.faces);
  EXPECT_EQ(d.vertices.size(), m.vertices.size());
}

TEST(Decimate, ReachesTargetKeepsAttributes) {
  const TriangleMesh m = Grid(150);  // 45000 faces
  const TriangleMesh d = DecimateMesh(m, 5000);
  EXPECT_LE(d.faces.size(), 5000u);
  EXPECT_GT(d.faces.size(), 1500u);  // not collapsed to nothing
  ASSERT_EQ(d.vertex_labels.size(), d.vertices.size());
  ASSERT_EQ(d.face_labels.size(), d.faces.size());
  for (const auto& f : d.faces) {
    EXPECT_NE(f[0], f[1]);
    EXPECT_NE(f[1], f[2]);
    EXPECT_NE(f[0], f[2]);
    for (int k = 0; k < 3; ++k) ASSERT_LT(static_cast<size_t>(f[k]), d.vertices.size());
  }
}

TEST(ViewerMesh, DecimationKeepsTheFullCountAndHeatMapsMap) {
  const TriangleMesh m = Grid(150);
  PointCloud m2g;  // rec -> GT error: x / 40 m at each vertex
  m2g.points = m.vertices;
  for (const auto& p : m.vertices) m2g.scalars.push_back(p.x() / 40.f);
  PointCloud g2m;
  for (int i = 0; i < 5000; ++i) {
    g2m.points.emplace_back(0.001f * i, 1.f, 0.f);
    g2m.scalars.push_back(0.02f);
  }
  ViewerDataOptions o;
  o.max_faces = 5000;
  o.max_gt_points = 1000;
  const ViewerMesh v = MakeViewerMesh(m, &m2g, &g2m, o);
  EXPECT_EQ(v.full_faces, m.faces.size());
  EXPECT_EQ(v.full_vertices, m.vertices.size());
  EXPECT_LE(v.mesh.faces.size(), 5000u);
  EXPECT_EQ(v.full_gt_points, 5000u);
  EXPECT_EQ(v.gt_points.size(), 1000u);
  ASSERT_EQ(v.vertex_error.size(), v.mesh.vertices.size());
  for (size_t i = 0; i < v.mesh.vertices.size(); ++i)
    EXPECT_NEAR(v.vertex_error[i], v.mesh.vertices[i].x() / 40.f, 0.01f);  // nearest original vertex

  // Pack / unpack round trip.
  BlobLayout l;
  const std::vector<uint8_t> blob = PackViewerBlob(v, &l);
  EXPECT_EQ(blob.size(), l.bytes);
  EXPECT_EQ(l.positions % 4, 0);
  EXPECT_EQ(l.indices % 4, 0);
  const ViewerMesh u = UnpackViewerBlob(blob, l, v.mesh.vertices.size(), v.mesh.faces.size(), v.gt_points.size(), v.scale_max_m);
  EXPECT_EQ(u.mesh.faces, v.mesh.faces);
  EXPECT_EQ(u.mesh.vertex_labels, v.mesh.vertex_labels);
  const float q = 4.f / 65535.f;  // quantisation step of the 4 m box
  for (size_t i = 0; i < v.mesh.vertices.size(); ++i) EXPECT_LT((u.mesh.vertices[i] - v.mesh.vertices[i]).norm(), 2 * q);
  for (size_t i = 0; i < v.vertex_error.size(); ++i)
    EXPECT_NEAR(u.vertex_error[i], std::min(v.vertex_error[i], v.scale_max_m), v.scale_max_m / 254.f);

  // The data script carries counts and a blob of the right size.
  const std::string js = ViewerDataScript(0, v, {{"name", "t"}});
  const std::string key = ".blob = \"";
  const size_t at = js.find(key);
  ASSERT_NE(at, std::string::npos);
  const size_t end = js.find('"', at + key.size());
  ASSERT_NE(end, std::string::npos);
  EXPECT_EQ(Base64Decode(js.substr(at + key.size(), end - at - key.size())).size(), l.bytes);
  EXPECT_NE(js.find("\"full_faces\":45000"), std::string::npos);
}

TEST(ViewerMesh, LevelOfDetailForMovingViews) {
  const TriangleMesh m = Grid(120);  // 28 800 triangles
  PointCloud m2g;
  m2g.points = m.vertices;
  for (const auto& p : m.vertices) m2g.scalars.push_back(p.x() / 40.f);
  ViewerDataOptions o;
  o.lod_faces = 3000;
  const ViewerMesh v = MakeViewerMesh(m, &m2g, nullptr, o);
  EXPECT_EQ(v.mesh.faces.size(), m.faces.size());  // the shown mesh is the full one
  EXPECT_EQ(v.full_faces, m.faces.size());
  ASSERT_GT(v.lod.faces.size(), 1000u);
  EXPECT_LE(v.lod.faces.size(), 3000u);
  ASSERT_EQ(v.lod.vertex_labels.size(), v.lod.vertices.size());
  ASSERT_EQ(v.lod_vertex_error.size(), v.lod.vertices.size());
  for (size_t i = 0; i < v.lod.vertices.size(); ++i) EXPECT_NEAR(v.lod_vertex_error[i], v.lod.vertices[i].x() / 40.f, 0.01f);
  BlobLayout l;
  const std::vector<uint8_t> blob = PackViewerBlob(v, &l);
  EXPECT_GE(l.lod_positions, 0);
  EXPECT_EQ(l.lod_indices % 4, 0);
  const ViewerMesh u = UnpackViewerBlob(blob, l, v.mesh.vertices.size(), v.mesh.faces.size(), 0, v.scale_max_m,
                                        v.lod.vertices.size(), v.lod.faces.size());
  EXPECT_EQ(u.mesh.faces, v.mesh.faces);
  EXPECT_EQ(u.lod.faces, v.lod.faces);
  EXPECT_EQ(u.lod.face_labels.size(), v.lod.faces.size());
  EXPECT_EQ(u.lod_vertex_error.size(), v.lod.vertices.size());
  const std::string js = ViewerDataScript(0, v, {});
  EXPECT_NE(js.find("\"lod_faces\":" + std::to_string(v.lod.faces.size())), std::string::npos);
  EXPECT_NE(js.find("\"full_faces\":28800"), std::string::npos);

  // Small meshes (at most 2 x lod_faces) and lod_faces = 0 get none.
  o.lod_faces = 20000;
  EXPECT_TRUE(MakeViewerMesh(m, nullptr, nullptr, o).lod.faces.empty());
  o.lod_faces = 0;
  const ViewerMesh n = MakeViewerMesh(m, nullptr, nullptr, o);
  EXPECT_TRUE(n.lod.faces.empty());
  EXPECT_EQ(PackViewerBlob(n, &l).size(), l.bytes);
  EXPECT_EQ(l.lod_positions, -1);
}

TEST(ViewerMesh, HeatMapsReadBackAsStandardPly) {
  testing::TempDir dir("report_ply");
  const TriangleMesh m = Grid(20);
  PointCloud m2g;
  m2g.points = m.vertices;
  for (const auto& p : m.vertices) m2g.scalars.push_back(p.x() / 40.f);
  PointCloud g2m = m2g;
  const ViewerMesh v = MakeViewerMesh(m, &m2g, &g2m, {});
  ASSERT_TRUE(WriteHeatMeshPly(dir / "mesh.ply", v));
  ASSERT_TRUE(WriteGtHeatCloudPly(dir / "gt.ply", v));
  // A plain PLY header that MeshLab / CloudCompare read: standard element and property names.
  const std::string head = ReadFileText(dir / "mesh.ply").substr(0, 400);
  EXPECT_EQ(head.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  for (const char* p : {"element vertex 441", "property float x", "property uchar red", "property uchar green",
                        "property uchar blue", "element face 800", "property list uchar int vertex_indices"})
    EXPECT_NE(head.find(p), std::string::npos) << p;
  const TriangleMesh back = io::ReadPlyMesh(dir / "mesh.ply");
  EXPECT_EQ(back.faces, v.mesh.faces);
  ASSERT_EQ(back.vertex_colors.size(), v.mesh.vertices.size());
  for (size_t i = 0; i < back.vertex_colors.size(); ++i)
    EXPECT_EQ(back.vertex_colors[i], eval::ErrorColor(v.vertex_error[i], v.scale_max_m));
  EXPECT_EQ(back.vertex_labels, v.mesh.vertex_labels);
  const PointCloud gt = io::ReadPlyPointCloud(dir / "gt.ply");
  ASSERT_EQ(gt.size(), v.gt_points.size());
  ASSERT_EQ(gt.scalars.size(), gt.size());
  for (size_t i = 0; i < gt.size(); ++i) EXPECT_FLOAT_EQ(gt.scalars[i], v.gt_error[i]);
  EXPECT_NE(ReadFileText(dir / "gt.ply").substr(0, 300).find("property float error"), std::string::npos);
}

TEST(ViewerMesh, LabelsFromFaceLabelsOrColours) {
  TriangleMesh m = Grid(4);
  m.vertex_labels.clear();
  const ViewerMesh v = MakeViewerMesh(m, nullptr, nullptr, {});
  ASSERT_EQ(v.mesh.vertex_labels.size(), m.vertices.size());
  EXPECT_EQ(v.mesh.vertex_labels[0], m.face_labels[0]);
  TriangleMesh c = Grid(4);
  c.vertex_labels.clear();
  c.face_labels.clear();
  c.face_colors.assign(c.faces.size(), ClassTable::Color(ClassTable::kHedge));
  const ViewerMesh w = MakeViewerMesh(c, nullptr, nullptr, {});
  EXPECT_EQ(w.mesh.vertex_labels[0], ClassTable::kHedge);
}

TEST(Images, TopDownDrawsTheMesh) {
  const TriangleMesh m = Grid(10);
  const ImageRgb img = RenderTopDown(m, {}, 100);
  EXPECT_EQ(img.width(), 100);
  size_t coloured = 0;
  for (const Rgb8& p : img.vec()) coloured += p != Rgb8{255, 255, 255};
  EXPECT_GT(coloured, img.size() / 2);
}

TEST(Page, WritesTablesAndSaysWhatIsMissing) {
  testing::TempDir dir("report_page");
  const std::string run = dir / "run";
  std::filesystem::create_directories(run);
  io::WritePlyMesh(run + "/mesh.ply", Grid(30));
  const std::string timings = R"({"integrate_ms":[1,2,3],"mesh_ms":4.5,"frame_ms":[10,11,12]})";
  WriteFileAtomic(run + "/timings.json", timings.data(), timings.size());
  const std::string eval = R"({"rdms":{"accuracy_m":0.035,"completeness":0.15},
    "table4":{"full":{"rec_to_gt":{"mean":0.02},"gt_to_rec":{"mean":1.7}}},
    "table5":{"full":{"overall_accuracy":0.5,"confusion":[[0,0],[0,5]]}}})";
  WriteFileAtomic(run + "/submission.eval.json", eval.data(), eval.size());
  const std::string fig5 = R"({"sky filter":[{"range_m":5,"accuracy":0.03,"completeness":0.4},{"range_m":10,"accuracy":0.05,"completeness":0.6}]})";
  WriteFileAtomic(run + "/fig5.json", fig5.data(), fig5.size());
  const LoadedRun r = LoadRun({run});
  EXPECT_FALSE(r.mesh_path.empty());
  EXPECT_TRUE(r.fig5.has_value());
  EXPECT_TRUE(r.frames_dir.empty());
  ReportOptions o;
  o.out = dir / "out";
  o.quiet = true;
  const ReportSummary s = WriteReport({r, r}, o);
  ASSERT_EQ(s.faces_full.size(), 2u);
  EXPECT_EQ(s.faces_full[0], 1800u);
  const std::string html = ReadFileText(s.index_html);
  for (const char* w : {"accuracy", "completeness", "Interactive viewer unavailable", "metrics.json", "tri-count-0\">1800<",
                        "Per-frame timings", "Completeness vs accuracy", "<svg", "run &minus; run"})
    EXPECT_NE(html.find(w), std::string::npos) << w;
  EXPECT_TRUE(FileExists(dir / "out/img/run0_top_classes.png"));
  EXPECT_FALSE(FileExists(dir / "out/viewer.js"));

  // With a viewer bundle the data file and the script tags appear.
  WriteFileAtomic(dir / "viewer.js", "//", 2);
  o.viewer_js = dir / "viewer.js";
  o.out = dir / "out2";
  WriteReport({r}, o);
  EXPECT_TRUE(FileExists(dir / "out2/viewer.js"));
  EXPECT_TRUE(FileExists(dir / "out2/data/run0.js"));
  EXPECT_NE(ReadFileText(dir / "out2/index.html").find("<script src=\"data/run0.js\">"), std::string::npos);
}

// A folder as `geosem infer --uncertainty --uncertainty-baselines` writes it: metrics.json's
// "uncertainty" (real curves of a synthetic frame whose error the learned score ranks exactly and
// the baseline not at all) becomes the calibration section, with each curve's AUSE as computed;
// a run without it gets no such section.
TEST(Page, CalibrationPlotsFromInferUncertainty) {
  testing::TempDir dir("report_calibration");
  const int W = 64, H = 48;
  DepthImage gt(W, H), pred(W, H);
  ImageF learned(W, H), flat(W, H, 0.5f);
  LabelImage labels(W, H, ClassTable::kGrass);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      gt(x, y) = 2.f + 0.02f * x;
      const float err = 0.001f * float((x * 7 + y * 13) % 97);
      pred(x, y) = gt(x, y) + err;
      learned(x, y) = err / gt(x, y);  // ranks the relative errors exactly: AUSE rel 0 (to the binning)
    }
  eval::SparsificationAccumulator a, b;
  a.Add(pred, learned, gt, labels, "learned");
  b.Add(pred, flat, gt, labels, "flat");
  const eval::SparsificationCurve ca = a.Curve(), cb = b.Curve();
  ASSERT_LT(ca.ause_rel, 1e-4);
  ASSERT_GT(cb.ause_rel, 10 * ca.ause_rel);
  eval::ReliabilityAccumulator rel;
  LabelImage guess(W, H, ClassTable::kGrass);
  ImageF conf(W, H, 0.9f);
  for (int x = 0; x < W / 10; ++x)
    for (int y = 0; y < H; ++y) guess(x, y) = ClassTable::kHedge;  // 10 % wrong at confidence 0.9
  rel.Add(guess, conf, labels, "reliability");
  nlohmann::json m;
  m["uncertainty"]["depth"]["learned"] = ca.Json();
  m["uncertainty"]["depth"]["flip"] = cb.Json();
  m["uncertainty"]["semantics"] = rel.Result().Json();
  const std::string run = dir / "infer";
  std::filesystem::create_directories(run);
  const std::string text = m.dump();
  WriteFileAtomic(run + "/metrics.json", text.data(), text.size());
  ReportOptions o;
  o.out = dir / "out";
  o.quiet = true;
  const LoadedRun lr = LoadRun({run});
  ASSERT_TRUE(lr.metrics.has_value());
  const std::string html = ReadFileText(WriteReport({lr}, o).index_html);
  for (const char* w : {"id=\"calibration\"", "Sparsification: abs rel of the rest", "Sparsification: RMS of the rest",
                        "Class confidence reliability", "perfect calibration", ">oracle<", ">learned<", ">flip<"})
    EXPECT_NE(html.find(w), std::string::npos) << w;
  char ause[64];
  std::snprintf(ause, sizeof ause, "flip: AUSE rel %.5f", cb.ause_rel);
  EXPECT_NE(html.find(ause), std::string::npos) << ause;
  std::snprintf(ause, sizeof ause, "ECE %.4f", rel.Result().ece);
  EXPECT_NE(html.find(ause), std::string::npos) << ause;

  const std::string plain = dir / "plain";
  std::filesystem::create_directories(plain);
  WriteFileAtomic(plain + "/metrics.json", "{}", 2);
  o.out = dir / "out_plain";
  EXPECT_EQ(ReadFileText(WriteReport({LoadRun({plain})}, o).index_html).find("id=\"calibration\""), std::string::npos);
}

// A folder as `geosem run` writes it (timings.json with stage lists, `median`, per_pair_ms;
// metrics.json with depth_fused; frames/ with the four per-frame files), an experiment's
// fig5.json, and no viewer bundle (a -DGEOSEM_WEB=OFF build): tables, plots and PNGs only.
TEST(Page, GeosemRunFolderWithoutViewer) {
  testing::TempDir dir("report_run_folder");
  const std::string run = dir / "run";
  std::filesystem::create_directories(run + "/frames/vcam_0");
  io::WritePlyMesh(run + "/mesh.ply", Grid(20));
  const std::string timings = R"({"frame_ms":[300,500,700],"stereo_ms":[20,30,40],"net_ms":[200,150,160],
    "filter_ms":[3,4,5],"integrate_ms":[10,11,12],"mesh_ms":[5,6,7],"load_ms":[9,9,9],
    "frame_interval_ms":[250,260,270],"median":{"stereo_ms":31.5,"net_ms":160},"per_pair_ms":250,
    "stream_ms":750,"pairs":3,"final_mesh_ms":64.4,"evidence_filter_ms":20.4,"overlap":true,
    "frame_ms_definition":"wall time of one stereo pair"})";
  WriteFileAtomic(run + "/timings.json", timings.data(), timings.size());
  const std::string metrics = R"({"depth_fused":{"abs_rel":0.05,"mae_m":0.1,"rms_m":0.2,"density":0.4},
    "depth_fused_note":"after the filters","depth_refined":{"abs_rel":0.07,"mae_m":0.12,"rms_m":0.25,"density":1}})";
  WriteFileAtomic(run + "/metrics.json", metrics.data(), metrics.size());
  DepthImage d(16, 12, 2.f);
  LabelImage lab(16, 12, 1);
  const std::string stem = run + "/frames/vcam_0/vcam_0_f00001";
  io::WriteDmap(stem + "_dmap.bin", d);
  io::WriteDmap(stem + "_fused_dmap.bin", d);
  io::WriteDmap(stem + "_raw_dmap.bin", d);
  io::WriteLabelPng(stem + "_sem.png", lab);
  const std::string fig5 = R"({"curves":{"none":[{"range_m":2,"accuracy_pct_5cm":100,"completeness_pct_5cm":5.3,
    "rdms_accuracy_m":0.01},{"range_m":5,"accuracy_pct_5cm":88.5,"completeness_pct_5cm":19.6,"rdms_accuracy_m":0.041}],
    "gradient":[{"range_m":2,"accuracy_pct_5cm":99.9,"completeness_pct_5cm":5.2,"rdms_accuracy_m":0.01}]},
    "frames":10,"sequence":"/data/clear_0288"})";
  WriteFileAtomic(dir / "fig5.json", fig5.data(), fig5.size());
  const std::string runjson = R"({"command":"geosem run --sequence S --out R","frames":40,"mesh_faces":800,"complete":true})";
  WriteFileAtomic(run + "/run.json", runjson.data(), runjson.size());
  EXPECT_EQ(Fig5Curves(json::parse(fig5)).size(), 2u);
  EXPECT_EQ(StageLists(json::parse(timings)),
            (std::vector<std::string>{"load_ms", "stereo_ms", "net_ms", "filter_ms", "integrate_ms", "mesh_ms"}));

  RunInputs in;
  in.dir = run;
  in.fig5 = dir / "fig5.json";
  const LoadedRun r = LoadRun(in);
  EXPECT_FALSE(r.frames_dir.empty());
  ReportOptions o;
  o.out = dir / "out";
  o.quiet = true;
  o.viewer_missing_reason = "geosem was configured with -DGEOSEM_WEB=OFF";
  const ReportSummary s = WriteReport({r}, o);
  const std::string html = ReadFileText(s.index_html);
  for (const char* w :
       {"Interactive viewer unavailable: geosem was configured with -DGEOSEM_WEB=OFF", "PNG images only",
        "img/run0_top_classes.png", "stereo: median</td><td>31.5<", "net: median</td><td>160.0<",
        "integrate: median</td><td>11.0<", "frame: median</td><td>500.0<", "throughput (pairs/s)</td><td>4.000<",
        "per pair (stream wall time / pairs)</td><td>250.0<", "final_mesh</td><td>64.4<", "fused: RMS (m)",
        "Per-frame stage times (stacked)", "fused depth (after filters)", "img/run0_vcam_0_f00001_fused_depth.png",
        "predicted labels", "raw depth", "Accuracy vs completeness", "3DRMS accuracy vs completeness",
        "/data/clear_0288", "stages of consecutive pairs overlap", "geosem run --sequence S --out R",
        "mesh_faces 800", "complete yes", "fused: after the filters"})
    EXPECT_NE(html.find(w), std::string::npos) << w;
  for (const char* w : {"<script src=", "<canvas", "class-toggle", "colour-mode"})
    EXPECT_EQ(html.find(w), std::string::npos) << w;
  EXPECT_FALSE(FileExists(dir / "out/data/run0.js"));
  EXPECT_FALSE(FileExists(dir / "out/viewer.js"));
  EXPECT_TRUE(FileExists(dir / "out/img/run0_top_classes.png"));
  EXPECT_TRUE(FileExists(dir / "out/img/run0_vcam_0_f00001_fused_depth.png"));
  for (const auto& f : s.written) EXPECT_TRUE(f.rfind(".js") != f.size() - 3) << f;
}

TEST(Page, MissingRunFolderIsAnError) {
  EXPECT_THROW(LoadRun({"/nonexistent/run"}), Error);
  testing::TempDir dir("report_badjson");
  WriteFileAtomic(dir / "timings.json", "{not json", 9);
  EXPECT_THROW(LoadRun({dir.path()}), Error);
}

}  // namespace
}  // namespace geosem::report
