// The Mapper against independent references: a hand-written per-frame loop over the integrator
// (GT depth + labels must give the identical map and mesh), the sequential run (the overlapped
// stream must give the identical map), and bad inputs (one error naming the frame).
#include "geosem/pipeline/mapper.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/integrate/integrator.h"
#include "geosem/io/class_scores.h"
#include "geosem/io/ply.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"
#include "geosem/map/map_io.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/sequence_source.h"
#include "geosem/synth/synth.h"

namespace geosem::pipeline {
namespace {

namespace fs = std::filesystem;

// A short synthetic sequence (3 rig positions, 320x240), written once for all tests.
class MapperTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tmp_ = new testing::TempDir("mapper");
    synth::SynthOptions so;
    so.scene = 3;
    so.frames = 3;
    so.width = 320;
    so.height = 240;
    so.ao_samples = 0;
    so.sensor_noise = false;
    so.blur = 0;
    so.write_gt_model = false;
    so.show_progress = false;
    synth::WriteSyntheticDataset(tmp_->path(), so);
    seq_dir_ = tmp_->path() + "/" + so.SequenceName();
  }
  static void TearDownTestSuite() {
    delete tmp_;
    tmp_ = nullptr;
  }
  static testing::TempDir* tmp_;
  static std::string seq_dir_;
};
testing::TempDir* MapperTest::tmp_ = nullptr;
std::string MapperTest::seq_dir_;

std::string MapBytes(const TsdfMap& map, const std::string& dir, const std::string& name) {
  const std::string p = dir + "/" + name + kMapFileExtension;
  SaveMap(p, map);
  return ReadFileText(p);
}

// Expects fn() to throw geosem::Error whose message contains `part`.
template <typename Fn>
void ExpectErrorNaming(const Fn& fn, const std::string& part) {
  try {
    fn();
    ADD_FAILURE() << "no error (expected one naming '" << part << "')";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

// Runs the Mapper over a source, sequentially or overlapped.
void RunAll(Mapper* m, SequenceSource* src) {
  m->ProcessStream([&](FrameInput* in) { return src->Next(in); }, [](FrameReport&) {});
}

TEST_F(MapperTest, GtDepthAndLabelsReproduceAHandWrittenIntegratorLoop) {
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  // Reference: the loop geosem fuse ran before the Mapper existed.
  TsdfMapOptions mo;
  IntegratorOptions io_opts;
  TsdfMap ref_map(mo);
  TsdfIntegrator integ(io_opts);
  io::ViewParts parts;
  parts.rgb = false;
  size_t views = 0;
  for (int f : seq.frames())
    for (int c : {0, 2, 4, 6, 8}) {
      View v = seq.LoadView(c, f, parts);
      for (uint8_t& l : v.labels.vec()) l = ClassTable::ToChallengeId(l);
      integ.Integrate(&ref_map, v.depth, v.camera, v.cam_from_world, {nullptr, &v.labels});
      ++views;
    }
  FilterLowWeightVoxels(&ref_map, 2.0);
  const TriangleMesh ref_mesh = ExtractMesh(ref_map);

  MapperOptions o;
  o.min_weight = 2;  // 3 rig positions: the pipeline default (4) would leave little
  o.depth = DepthSource::kGt;
  o.labels = LabelSource::kGt;
  o.filter = filter::DepthFilterOptions::Preset("none");
  o.filter.remove_background = false;
  o.incremental = false;
  Mapper m(o);
  SequenceSourceOptions so;
  so.stereo = false;
  so.rgb = false;
  SequenceSource src(seq, so);
  ASSERT_EQ(src.size(), views);
  RunAll(&m, &src);
  const TriangleMesh mesh = m.Finish();
  EXPECT_EQ(m.summary().frames, views);
  EXPECT_TRUE(MapBytes(m.map(), tmp_->path(), "mapper") == MapBytes(ref_map, tmp_->path(), "ref"));
  ASSERT_GT(mesh.num_faces(), 1000u);
  EXPECT_EQ(mesh.vertices, ref_mesh.vertices);
  EXPECT_EQ(mesh.faces, ref_mesh.faces);
  EXPECT_EQ(mesh.vertex_labels, ref_mesh.vertex_labels);
}

TEST_F(MapperTest, IncrementalMeshEqualsOneShotExtraction) {
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  TriangleMesh meshes[2];
  for (int inc = 0; inc < 2; ++inc) {
    MapperOptions o;
    o.min_weight = 2;  // 3 rig positions: the pipeline default (4) would leave little
    o.depth = DepthSource::kGt;
    o.labels = LabelSource::kGt;
    o.incremental = inc == 1;
    Mapper m(o);
    SequenceSourceOptions so;
    so.stereo = false;
    SequenceSource src(seq, so);
    RunAll(&m, &src);
    meshes[inc] = m.Finish();
  }
  ASSERT_GT(meshes[0].num_faces(), 1000u);
  EXPECT_EQ(meshes[0].vertices, meshes[1].vertices);
  EXPECT_EQ(meshes[0].faces, meshes[1].faces);
}

TEST_F(MapperTest, OverlappedStreamGivesTheSequentialMap) {
  // SGBM depth (the stereo stage runs), GT labels, the gradient filter: every stage but the
  // network (tested with it in the torch build's pipeline garden test).
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  std::string bytes[2];
  size_t faces[2];
  for (int overlap = 0; overlap < 2; ++overlap) {
    MapperOptions o;
    o.min_weight = 2;  // 3 rig positions: the pipeline default (4) would leave little
    o.depth = DepthSource::kSgbm;
    o.labels = LabelSource::kGt;
    o.overlap = overlap == 1;
    Mapper m(o);
    SequenceSourceOptions so;
    SequenceSource src(seq, so);
    std::vector<int> order;
    m.ProcessStream([&](FrameInput* in) { return src.Next(in); },
                    [&](FrameReport& r) {
                      order.push_back(r.index);
                      EXPECT_GT(r.times.stereo_ms, 0.0);
                      EXPECT_FALSE(r.raw_depth.empty());
                      EXPECT_GT(r.filter.removed_gradient + r.filter.removed_background, 0u) << r.where;
                    });
    for (size_t i = 0; i < order.size(); ++i) EXPECT_EQ(order[i], static_cast<int>(i));
    faces[overlap] = m.Finish().num_faces();
    bytes[overlap] = MapBytes(m.map(), tmp_->path(), "overlap" + std::to_string(overlap));
  }
  EXPECT_GT(faces[0], 1000u);
  EXPECT_EQ(faces[0], faces[1]);
  EXPECT_TRUE(bytes[0] == bytes[1]);
}

TEST_F(MapperTest, GradientFilterRemovesPixelsTheUnfilteredRunFuses) {
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  size_t used[2];
  for (int f = 0; f < 2; ++f) {
    MapperOptions o;
    o.min_weight = 2;  // 3 rig positions: the pipeline default (4) would leave little
    o.depth = DepthSource::kGt;
    o.labels = LabelSource::kGt;
    o.filter = filter::DepthFilterOptions::Preset(f ? "gradient" : "none");
    Mapper m(o);
    SequenceSourceOptions so;
    so.stereo = false;
    SequenceSource src(seq, so);
    RunAll(&m, &src);
    m.Finish();
    used[f] = m.summary().pixels_used;
  }
  EXPECT_LT(used[1], used[0]);
  EXPECT_GT(used[1], used[0] / 2);  // discontinuities are a small part of an image
}

TEST_F(MapperTest, BadFramesNameTheFrameOrAreSkipped) {
  // A copy of the sequence with the right image of one pair removed.
  const std::string bad = tmp_->path() + "/bad_seq";
  fs::remove_all(bad);
  fs::copy(seq_dir_, bad, fs::copy_options::recursive);
  const io::Sequence seq0 = io::Sequence::Open(bad);
  const int f1 = seq0.frames()[1];
  fs::remove(seq0.Path(3, f1, io::kImageSuffix));
  const io::Sequence seq = io::Sequence::Open(bad);
  MapperOptions o;
  o.min_weight = 2;  // 3 rig positions: the pipeline default (4) would leave little
  o.depth = DepthSource::kSgbm;
  o.labels = LabelSource::kGt;
  {
    Mapper m(o);
    SequenceSource src(seq, SequenceSourceOptions{});
    ExpectErrorNaming([&] { RunAll(&m, &src); }, io::FrameStem(3, f1));
  }
  o.skip_bad_frames = true;
  Mapper m(o);
  SequenceSource src(seq, SequenceSourceOptions{});
  size_t skipped = 0, total = 0;
  m.ProcessStream([&](FrameInput* in) { return src.Next(in); },
                  [&](FrameReport& r) {
                    ++total;
                    if (r.skipped) {
                      ++skipped;
                      EXPECT_EQ(r.where, seq.name() + "/" + io::FrameStem(2, f1));
                      EXPECT_NE(r.error.find("missing"), std::string::npos) << r.error;
                    }
                  });
  EXPECT_EQ(skipped, 1u);
  EXPECT_EQ(total, src.size());
  EXPECT_EQ(m.summary().skipped, 1u);
  EXPECT_GT(m.Finish().num_faces(), 1000u);
}

TEST_F(MapperTest, ScoresFromFilesFuseLikeTheLabelsTheyEncode) {
  // One-hot _scores.bin files (io/class_scores.h, as geosem infer --scores writes them) of the GT
  // labels, read back by the source and fused as probabilities, give the map of the hard labels.
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  const std::string dir = tmp_->path() + "/scores";
  io::ViewParts parts;
  parts.rgb = parts.depth = false;
  size_t unknown = 0;
  for (int f : seq.frames())
    for (int c : {0, 2, 4, 6, 8}) {
      const View v = seq.LoadView(c, f, parts);
      for (uint8_t l : v.labels.vec()) unknown += l == 0;
      ClassScores sc(v.labels.width(), v.labels.height(), 9);
      for (int y = 0; y < sc.height; ++y)
        for (int x = 0; x < sc.width; ++x) {
          const uint8_t id = ClassTable::ToChallengeId(v.labels(x, y));
          if (id >= 1) sc.pixel(x, y)[id - 1] = 1.0f;
          else
            for (int k = 0; k < 9; ++k) sc.pixel(x, y)[k] = 1.0f / 9;  // Unknown: uniform
        }
      fs::create_directories(dir + "/vcam_" + std::to_string(c));
      io::WriteClassScores(io::FramePath(dir, c, f, io::kScoresSuffix), sc);
    }
  std::string bytes[2];
  for (int from_scores = 0; from_scores < 2; ++from_scores) {
    SemanticMapperOptions o;
    o.min_weight = 2;
    SemanticMapper m(o);
    SequenceSourceOptions so;
    so.stereo = false;
    so.rgb = false;
    so.gt_labels = !from_scores;
    if (from_scores) {
      so.labels_dir = dir;
      so.scores = true;
    }
    SequenceSource src(seq, so);
    PerceivedFrame f;
    filter::DepthFilterOptions none = filter::DepthFilterOptions::Preset("none");
    none.remove_background = false;
    while (src.NextPerceived(&f)) {
      FinishFrame(&f, none, nullptr, m.map().class_ids());
      m.Integrate(f);
    }
    EXPECT_GT(m.Finish().num_faces(), 1000u);
    bytes[from_scores] = MapBytes(m.map(), tmp_->path(), "scores" + std::to_string(from_scores));
  }
  // (Unknown pixels add no evidence as hard labels but uniform evidence as scores; the rendered
  // GT has none.)
  ASSERT_EQ(unknown, 0u);
  EXPECT_TRUE(bytes[0] == bytes[1]);
}

TEST_F(MapperTest, PairWithImagesOfDifferentSizesIsAnErrorNamingTheFile) {
  const std::string bad = tmp_->path() + "/bad_size_seq";
  fs::remove_all(bad);
  fs::copy(seq_dir_, bad, fs::copy_options::recursive);
  const io::Sequence seq = io::Sequence::Open(bad);
  const int f0 = seq.frames()[0];
  io::WritePngRgb(seq.Path(1, f0, io::kImageSuffix), ImageRgb(160, 120, Rgb8{1, 2, 3}));
  SequenceSource src(seq, SequenceSourceOptions{});
  FrameInput in;
  ExpectErrorNaming([&] { src.Next(&in); }, io::FrameStem(1, f0) + io::kImageSuffix);
}

TEST_F(MapperTest, ZeroBaselinePairIsAnErrorNamingTheFrame) {
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  SequenceSource src(seq, SequenceSourceOptions{});
  FrameInput in;
  ASSERT_TRUE(src.Next(&in));
  in.pair.right.cam_from_world = in.pair.left.cam_from_world;  // both eyes at one place
  in.where = "zero_baseline_frame";
  MapperOptions o;
  o.min_weight = 2;  // 3 rig positions: the pipeline default (4) would leave little
  o.depth = DepthSource::kSgbm;
  o.labels = LabelSource::kGt;
  Mapper m(o);
  ExpectErrorNaming([&] { m.Process(std::move(in)); }, "zero_baseline_frame");
}

TEST_F(MapperTest, OptionErrorsNameTheFlag) {
  MapperOptions o;
  o.min_weight = 2;  // 3 rig positions: the pipeline default (4) would leave little
  ExpectErrorNaming([&] { ParseDepthSource("lidar"); }, "--depth");
  ExpectErrorNaming([&] { ParseLabelSource("lidar"); }, "--labels");
  o.check_stereo = "lidar";
  ExpectErrorNaming([&] { Mapper m(o); }, "--check-stereo");
  SequenceSourceOptions so;
  so.cams = {0, 0};
  EXPECT_THROW(so.Check(), Error);
  so.cams = {1};
  EXPECT_THROW(so.Check(), Error);  // not a left camera
}

TEST_F(MapperTest, GivenDepthOfAnotherSizeIsAnError) {
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  SequenceSourceOptions so;
  so.stereo = false;
  SequenceSource src(seq, so);
  PerceivedFrame f;
  ASSERT_TRUE(src.NextPerceived(&f));
  f.depth = DepthImage(10, 10, 1.0f);
  f.where = "small_depth";
  ExpectErrorNaming([&] { FinishFrame(&f, filter::DepthFilterOptions::Preset("gradient"), nullptr, TsdfMapOptions().class_ids); },
                    "small_depth: depth map is 10x10");
  f.depth = DepthImage(f.camera.width, f.camera.height, 1.0f);
  f.scores = ClassScores(f.camera.width, f.camera.height, 3);
  ExpectErrorNaming([&] { FinishFrame(&f, filter::DepthFilterOptions::Preset("gradient"), nullptr, TsdfMapOptions().class_ids); },
                    "small_depth: class scores are");
}

// The two halves on their own make the Mapper's map: perceiving each pair (SGBM depth, GT
// labels, the gradient filter) and feeding the SemanticMapper gives the map the Mapper makes with
// its stages overlapped, bit for bit.
TEST_F(MapperTest, PerceptionThenSemanticMapperEqualsTheMapper) {
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  MapperOptions o;
  o.min_weight = 2;
  o.depth = DepthSource::kSgbm;
  o.labels = LabelSource::kGt;
  Mapper whole(o);
  {
    SequenceSource src(seq, SequenceSourceOptions{});
    RunAll(&whole, &src);
  }
  Perception perception(o.perception(), o.map.class_ids);
  SemanticMapper mapper(o.mapping());
  SequenceSource src(seq, SequenceSourceOptions{});
  FrameInput in;
  size_t frames = 0;
  while (src.Next(&in)) {
    const PerceivedFrame f = perception.Perceive(std::move(in.pair), in.where);
    EXPECT_FALSE(f.fused_depth.empty());
    EXPECT_FALSE(f.labels.empty());
    mapper.Integrate(f);
    ++frames;
  }
  ASSERT_GT(frames, 5u);
  EXPECT_GT(mapper.map().num_voxels_observed(), 10000u);
  EXPECT_TRUE(MapBytes(whole.map(), tmp_->path(), "whole") == MapBytes(mapper.map(), tmp_->path(), "halves"));
  EXPECT_EQ(whole.Finish().num_faces(), mapper.Finish().num_faces());
}

}  // namespace
}  // namespace geosem::pipeline

namespace geosem::pipeline {
namespace {

TEST(UncertaintyWeights, WeightsFollowSigmaConfidenceAndStereoDistance) {
  UncertaintyWeightOptions o;
  o.mode = UncertaintyWeighting::kBoth;
  o.sigma_ref = 0.03;
  DepthImage sigma(4, 1);
  sigma.data()[0] = 0.015f, sigma.data()[1] = 0.03f, sigma.data()[2] = 0.06f, sigma.data()[3] = 0.3f;
  ImageF conf(4, 1);
  conf.data()[0] = 0.2f, conf.data()[1] = 0.5f, conf.data()[2] = 0.9f, conf.data()[3] = 1.0f;
  ImageF wd, wc;
  UncertaintyWeights(o, 4, 1, &sigma, &conf, nullptr, "f", &wd, &wc);
  ASSERT_EQ(wd.size(), 4u);
  EXPECT_FLOAT_EQ(wd.data()[0], 1.f);
  EXPECT_FLOAT_EQ(wd.data()[1], 1.f);
  EXPECT_FLOAT_EQ(wd.data()[2], 0.25f);
  EXPECT_FLOAT_EQ(wd.data()[3], 0.01f);
  EXPECT_EQ(wc.vec(), conf.vec());
  // One part only: the other weight stays empty.
  o.mode = UncertaintyWeighting::kDepth;
  UncertaintyWeights(o, 4, 1, &sigma, nullptr, nullptr, "f", &wd, &wc);
  EXPECT_TRUE(wc.empty());
  o.mode = UncertaintyWeighting::kClasses;
  UncertaintyWeights(o, 4, 1, nullptr, &conf, nullptr, "f", &wd, &wc);
  EXPECT_TRUE(wd.empty());
  // The baseline: 1 / (1 + d / 8)^2 of the distance to the nearest stereo pixel.
  o.mode = UncertaintyWeighting::kStereoDistance;
  DepthImage raw(17, 1, 0.f);
  raw.data()[0] = 2.f;
  UncertaintyWeights(o, 17, 1, nullptr, nullptr, &raw, "f", &wd, &wc);
  EXPECT_FLOAT_EQ(wd.data()[0], 1.f);
  EXPECT_NEAR(wd.data()[8], 0.25, 1e-6);
  EXPECT_NEAR(wd.data()[16], 1.0 / 9, 1e-6);
}

TEST(UncertaintyWeights, MissingOrBadInputsNameTheFrame) {
  UncertaintyWeightOptions o;
  o.mode = UncertaintyWeighting::kBoth;
  ImageF wd, wc;
  DepthImage sigma(3, 2, 0.01f);
  ImageF conf(3, 2, 0.5f);
  ExpectErrorNaming([&] { UncertaintyWeights(o, 3, 2, nullptr, &conf, nullptr, "garden/vcam_0_f00003", &wd, &wc); },
                    "garden/vcam_0_f00003: --weighting uncertainty needs the network's depth uncertainty");
  ExpectErrorNaming([&] { UncertaintyWeights(o, 3, 2, &sigma, nullptr, nullptr, "g/f", &wd, &wc); },
                    "needs the network's class confidence");
  sigma(2, 1) = std::nanf("");
  ExpectErrorNaming([&] { UncertaintyWeights(o, 3, 2, &sigma, &conf, nullptr, "g/f", &wd, &wc); }, "pixel (2, 1)");
  sigma(2, 1) = -0.1f;
  ExpectErrorNaming([&] { UncertaintyWeights(o, 3, 2, &sigma, &conf, nullptr, "g/f", &wd, &wc); }, "must be finite and >= 0");
  sigma(2, 1) = 0.01f;
  conf(0, 0) = 1.2f;
  ExpectErrorNaming([&] { UncertaintyWeights(o, 3, 2, &sigma, &conf, nullptr, "g/f", &wd, &wc); }, "probability in [0, 1]");
  ExpectErrorNaming([&] { UncertaintyWeights(o, 4, 2, &sigma, &conf, nullptr, "g/f", &wd, &wc); }, "depth uncertainty is 3x2");
  o.sigma_ref = 0;
  ExpectErrorNaming([&] { o.Check(); }, "--sigma-ref");
}

TEST_F(MapperTest, UncertaintyWeightingScalesTheMapWeightsAndTheMeshConfidence) {
  const io::Sequence seq = io::Sequence::Open(seq_dir_);
  SemanticMapperOptions plain_o = FileFusionDefaults();
  plain_o.min_weight = 0;
  SemanticMapperOptions unc_o = plain_o;
  unc_o.uncertainty_weighting.mode = UncertaintyWeighting::kDepth;
  unc_o.uncertainty_weighting.sigma_ref = 0.03;
  SemanticMapper plain(plain_o), weighted(unc_o);
  SequenceSourceOptions so;
  so.stereo = false;
  so.rgb = false;
  SequenceSource src(seq, so);
  PerceivedFrame f;
  filter::DepthFilterOptions none = filter::DepthFilterOptions::Preset("none");
  none.remove_background = false;
  while (src.NextPerceived(&f)) {
    FinishFrame(&f, none, nullptr, plain.map().class_ids());
    plain.Integrate(f);
    // Twice the reference error everywhere: every observation weighs (1/2)^2 = 16 of 64 units.
    f.depth_sigma = DepthImage(f.camera.width, f.camera.height, 0.06f);
    weighted.Integrate(f);
  }
  const TsdfMap& a = plain.map();
  const TsdfMap& b = weighted.map();
  ASSERT_EQ(a.num_blocks(), b.num_blocks());
  size_t observed = 0;
  for (int32_t s = 0; s < a.num_blocks(); ++s) {
    const int32_t t = b.FindBlock(a.block_key(s));
    ASSERT_GE(t, 0);
    for (int vi = 0; vi < 512; ++vi) {
      if (a.weight(s)[vi] == 0) continue;
      ++observed;
      ASSERT_EQ(a.weight(s)[vi], 4 * b.weight(t)[vi]);
      ASSERT_EQ(a.distance(s)[vi], b.distance(t)[vi]);
    }
  }
  EXPECT_GT(observed, 10000u);
  const TriangleMesh ma = plain.Finish(), mb = weighted.Finish();
  ASSERT_EQ(ma.vertices, mb.vertices);
  ASSERT_EQ(ma.vertex_confidence.size(), ma.vertices.size());
  double sum = 0;
  for (size_t i = 0; i < ma.vertices.size(); ++i) {
    EXPECT_NEAR(mb.vertex_confidence[i], 0.25f * ma.vertex_confidence[i], 1e-4f);
    sum += ma.vertex_confidence[i];
  }
  EXPECT_GT(sum / ma.vertices.size(), 1.0) << "vertices rest on more than one observation on average";
  // The property survives a PLY round trip under its name.
  const std::string p = tmp_->path() + "/confidence.ply";
  WriteLabelledMeshPly(p, mb);
  EXPECT_NE(ReadFileText(p).find("property float confidence"), std::string::npos);
  EXPECT_EQ(io::ReadPlyMesh(p).vertex_confidence, mb.vertex_confidence);
}

}  // namespace
}  // namespace geosem::pipeline
