#include "geosem/integrate/integrator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/integrate/reference_integrator.h"
#include "geosem/map/map_io.h"
#include "geosem/testing/analytic_scene.h"

namespace geosem {
namespace {

struct Frame {
  PinholeCamera camera;
  Rigid3d cam_from_world;
  DepthImage depth;
  LabelImage labels;
  ClassScores scores;
};

// A scene of a sphere resting on a plane, seen from cameras on a circle around it.
AnalyticScene SpherePlane() {
  AnalyticScene s;
  s.AddPlane(Eigen::Vector3d::UnitZ(), 0.0, ClassTable::kGrass);
  s.AddSphere(Eigen::Vector3d(0, 0, 0.5), 0.5, ClassTable::kTopiary);
  s.AddBox(Eigen::Vector3d(0.7, -0.3, 0), Eigen::Vector3d(1.1, 0.3, 0.4), ClassTable::kObstacle);
  return s;
}

Frame RenderFrame(const AnalyticScene& scene, int w, int h, double angle, double radius, double height,
                  const std::vector<uint8_t>& class_ids, std::mt19937* rng, bool noisy) {
  Frame f;
  f.camera = PinholeCamera::FromHorizontalFov(70.0 * M_PI / 180, w, h);
  const Eigen::Vector3d eye(radius * std::cos(angle), radius * std::sin(angle), height);
  f.cam_from_world = LookAt(eye, Eigen::Vector3d(0, 0, 0.3));
  scene.Render(f.camera, f.cam_from_world, 20.0, &f.depth, &f.labels);
  std::uniform_real_distribution<float> U(0, 1);
  if (noisy) {
    for (float& d : f.depth.vec()) {
      const float r = U(*rng);
      if (r < 0.01f)
        d = std::numeric_limits<float>::quiet_NaN();
      else if (r < 0.015f)
        d = std::numeric_limits<float>::infinity();
      else if (r < 0.03f)
        d = 0;
      else if (d > 0)
        d += 0.01f * (U(*rng) - 0.5f);
    }
  }
  // Random class probabilities (normalised within float precision).
  f.scores = ClassScores(w, h, static_cast<int>(class_ids.size()));
  for (size_t p = 0; p < static_cast<size_t>(w) * h; ++p) {
    float* s = f.scores.data.data() + p * f.scores.num_classes;
    float sum = 0;
    for (int c = 0; c < f.scores.num_classes; ++c) sum += (s[c] = U(*rng) * U(*rng));
    for (int c = 0; c < f.scores.num_classes; ++c) s[c] /= sum;
  }
  return f;
}

// Compares two maps voxel by voxel, skipping voxels flagged ambiguous by the reference.
void ExpectMapsMatch(const TsdfMap& fast, const TsdfMap& ref, const std::unordered_set<uint64_t>& ambiguous,
                     int dist_tol, int score_tol) {
  ASSERT_EQ(fast.num_blocks(), ref.num_blocks()) << "allocated block sets differ";
  const int C = fast.num_classes();
  size_t compared = 0, observed = 0;
  for (int32_t s = 0; s < ref.num_blocks(); ++s) {
    const int32_t t = fast.FindBlock(ref.block_key(s));
    ASSERT_GE(t, 0) << "block missing in the fast map";
    const Eigen::Vector3i b = ref.block_index(s);
    for (int vi = 0; vi < 512; ++vi) {
      const Eigen::Vector3i g = b * 8 + Eigen::Vector3i(vi & 7, (vi >> 3) & 7, vi >> 6);
      if (ambiguous.count(PackVoxelKey(g))) continue;
      ++compared;
      observed += ref.weight(s)[vi] > 0;
      ASSERT_EQ(fast.weight(t)[vi], ref.weight(s)[vi]) << "voxel " << g.transpose();
      ASSERT_NEAR(fast.distance(t)[vi], ref.distance(s)[vi], dist_tol) << "voxel " << g.transpose();
      ASSERT_EQ(fast.sem_weight(t)[vi], ref.sem_weight(s)[vi]) << "voxel " << g.transpose();
      ASSERT_EQ(fast.views(t)[vi], ref.views(s)[vi]) << "voxel " << g.transpose();
      for (int c = 0; c < C; ++c)
        ASSERT_NEAR(fast.scores(t)[vi * C + c], ref.scores(s)[vi * C + c], score_tol)
            << "voxel " << g.transpose() << " class " << c;
    }
  }
  EXPECT_GT(observed, 1000u);
  EXPECT_GT(compared, 0.97 * ref.num_voxels_allocated()) << "too many ambiguous voxels";
}

struct RefCase {
  SemanticFusion fusion;
  int semantics;  // 0 none, 1 labels, 2 scores
  DepthWeighting weighting;
  double voxel;
  int pixel_weights = 0;  // 0 none, 1 depth weights, 2 depth and class weights
};

// Random per-pixel weights in [0, 1] (some exactly 0 and 1).
ImageF RandomWeights(int w, int h, std::mt19937* rng) {
  std::uniform_real_distribution<float> U(0, 1);
  ImageF im(w, h);
  for (float& v : im.vec()) {
    const float r = U(*rng);
    v = r < 0.05f ? 0.f : r < 0.1f ? 1.f : U(*rng);
  }
  return im;
}

class FastVsReference : public ::testing::TestWithParam<RefCase> {};

TEST_P(FastVsReference, RandomFramesMatch) {
  const RefCase rc = GetParam();
  TsdfMapOptions mo;
  mo.voxel_size = rc.voxel;
  mo.semantic_fusion = rc.fusion;
  TsdfMap fast(mo), ref(mo);
  IntegratorOptions io;
  io.min_range = 0.3;
  io.max_range = 4.0;
  io.weighting = rc.weighting;
  io.max_weight = 3.0;  // the cap is reached within the test
  io.alloc_stride = rc.voxel > 0.08 ? 1 : 2;
  TsdfIntegrator integ(io);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> U(0, 1);
  std::unordered_set<uint64_t> ambiguous;
  const AnalyticScene scene = SpherePlane();
  for (int i = 0; i < 5; ++i) {
    const Frame f = RenderFrame(scene, 80, 60, 6.28 * U(rng), 1.5 + 1.5 * U(rng), 0.4 + 1.2 * U(rng),
                                mo.class_ids, &rng, true);
    SemanticFrame sem;
    if (rc.semantics == 1) sem.labels = &f.labels;
    if (rc.semantics == 2) sem.scores = &f.scores;
    const ImageF wd = RandomWeights(80, 60, &rng), wc = RandomWeights(80, 60, &rng);
    if (rc.pixel_weights >= 1) sem.depth_weight = &wd;
    if (rc.pixel_weights >= 2) sem.class_weight = &wc;
    const IntegrateStats a = integ.Integrate(&fast, f.depth, f.camera, f.cam_from_world, sem);
    const IntegrateStats b =
        ReferenceIntegrate(&ref, io, f.depth, f.camera, f.cam_from_world, sem, &ambiguous);
    EXPECT_EQ(a.pixels_used, b.pixels_used);
    EXPECT_EQ(a.pixels_nonfinite, b.pixels_nonfinite);
    EXPECT_EQ(a.blocks_touched, b.blocks_touched);
    EXPECT_GT(a.pixels_nonfinite, 0u);
  }
  ExpectMapsMatch(fast, ref, ambiguous, 2, rc.fusion == SemanticFusion::kBayesian ? 8 : 2);
}

INSTANTIATE_TEST_SUITE_P(
    Cases, FastVsReference,
    ::testing::Values(RefCase{SemanticFusion::kAverage, 2, DepthWeighting::kConstant, 0.05},
                      RefCase{SemanticFusion::kAverage, 1, DepthWeighting::kInverseSquare, 0.04},
                      RefCase{SemanticFusion::kAverage, 0, DepthWeighting::kConstant, 0.1},
                      RefCase{SemanticFusion::kBayesian, 2, DepthWeighting::kConstant, 0.05},
                      RefCase{SemanticFusion::kBayesian, 1, DepthWeighting::kInverseSquare, 0.05},
                      RefCase{SemanticFusion::kAverage, 2, DepthWeighting::kConstant, 0.05, 1},
                      RefCase{SemanticFusion::kAverage, 1, DepthWeighting::kInverseSquare, 0.05, 2},
                      RefCase{SemanticFusion::kBayesian, 2, DepthWeighting::kInverseSquare, 0.05, 2},
                      RefCase{SemanticFusion::kAverage, 0, DepthWeighting::kConstant, 0.1, 1}));

// Per-pixel weights scale what a voxel accumulates: half weight everywhere stores half the
// units, a zero class weight leaves the class evidence at its one-unit floor, and the TSDF of a
// voxel seen once is the same whatever its weight.
TEST(Integrator, PixelWeightsScaleTheAccumulatedWeight) {
  TsdfMapOptions mo;
  mo.voxel_size = 0.05;
  const AnalyticScene scene = SpherePlane();
  std::mt19937 rng(5);
  const Frame f = RenderFrame(scene, 80, 60, 0.3, 2.0, 1.0, mo.class_ids, &rng, false);
  IntegratorOptions io;
  io.max_weight = 1000;
  const ImageF half(80, 60, 0.5f), zero(80, 60, 0.f);
  TsdfMap plain(mo), weighted(mo);
  TsdfIntegrator integ(io);
  for (int i = 0; i < 3; ++i) {
    SemanticFrame a, b;
    a.scores = b.scores = &f.scores;
    b.depth_weight = &half;
    b.class_weight = &zero;
    integ.Integrate(&plain, f.depth, f.camera, f.cam_from_world, a);
    integ.Integrate(&weighted, f.depth, f.camera, f.cam_from_world, b);
  }
  ASSERT_EQ(plain.num_blocks(), weighted.num_blocks());
  size_t seen = 0;
  for (int32_t s = 0; s < plain.num_blocks(); ++s) {
    const int32_t t = weighted.FindBlock(plain.block_key(s));
    ASSERT_GE(t, 0);
    for (int vi = 0; vi < 512; ++vi) {
      if (plain.weight(s)[vi] == 0) continue;
      ++seen;
      EXPECT_EQ(plain.weight(s)[vi], 2 * weighted.weight(t)[vi]);
      EXPECT_EQ(plain.distance(s)[vi], weighted.distance(t)[vi]);
      if (plain.sem_weight(s)[vi] > 0) {
        EXPECT_EQ(weighted.sem_weight(t)[vi], 3) << "one unit per observation";
      }
      // Views count the frames that updated the voxel, whatever their weight: one per
      // observation of constant weight, and the same under half weights.
      EXPECT_EQ(plain.views(s)[vi] * TsdfMap::kWeightUnits, plain.weight(s)[vi]);
      EXPECT_EQ(weighted.views(t)[vi], plain.views(s)[vi]);
    }
  }
  EXPECT_GT(seen, 1000u);
  // Weights outside [0, 1] or of another size are refused.
  ImageF bad(80, 60, 0.5f);
  bad(3, 4) = 1.5f;
  SemanticFrame c;
  c.depth_weight = &bad;
  EXPECT_THROW(integ.Integrate(&plain, f.depth, f.camera, f.cam_from_world, c), Error);
  const ImageF small(40, 30, 0.5f);
  c.depth_weight = &small;
  EXPECT_THROW(integ.Integrate(&plain, f.depth, f.camera, f.cam_from_world, c), Error);
}

TEST(Integrator, ThreadCountDoesNotChangeResults) {
  std::vector<uint8_t> first;
  for (int threads : {1, 2, 3}) {
    TsdfMapOptions mo;
    mo.voxel_size = 0.03;
    TsdfMap map(mo);
    IntegratorOptions io;
    io.threads = threads;
    TsdfIntegrator integ(io);
    std::mt19937 rng(5);
    const AnalyticScene scene = AnalyticScene::Garden(3);
    for (int i = 0; i < 4; ++i) {
      Frame f = RenderFrame(scene, 160, 120, 0.8 * i, 3.0, 0.6, mo.class_ids, &rng, true);
      integ.Integrate(&map, f.depth, f.camera, f.cam_from_world, {&f.scores, nullptr});
    }
    const std::vector<uint8_t> bytes = SerializeMap(map);
    if (first.empty())
      first = bytes;
    else
      EXPECT_TRUE(bytes == first) << "map differs with " << threads << " threads";
  }
}

// The AVX2 voxel update must give the scalar update's map bit for bit, for every semantic mode,
// fusion rule, weighting, and both the unrolled 9-class and the generic class-count code.
TEST(Integrator, VectorUpdateMatchesScalarBitForBit) {
  if (!IntegratorVectorPathAvailable()) GTEST_SKIP() << "this CPU or build has no AVX2 path";
  struct Case {
    int semantics;  // 0 none, 1 labels, 2 scores
    SemanticFusion fusion;
    DepthWeighting weighting;
    int classes;  // 9 (default ids) or 4
    int weights = 0;  // per-pixel weights: 0 none, 1 depth, 2 depth and class
  };
  const Case cases[] = {{2, SemanticFusion::kAverage, DepthWeighting::kConstant, 9},
                        {1, SemanticFusion::kAverage, DepthWeighting::kConstant, 9},
                        {0, SemanticFusion::kAverage, DepthWeighting::kInverseSquare, 9},
                        {2, SemanticFusion::kBayesian, DepthWeighting::kInverseSquare, 9},
                        {1, SemanticFusion::kBayesian, DepthWeighting::kConstant, 4},
                        {2, SemanticFusion::kAverage, DepthWeighting::kInverseSquare, 4},
                        {2, SemanticFusion::kAverage, DepthWeighting::kConstant, 9, 2},
                        {1, SemanticFusion::kBayesian, DepthWeighting::kInverseSquare, 9, 1},
                        {0, SemanticFusion::kAverage, DepthWeighting::kConstant, 9, 1}};
  const AnalyticScene scene = AnalyticScene::Garden(3);
  for (const Case& c : cases) {
    TsdfMapOptions mo;
    mo.voxel_size = 0.04;
    mo.semantic_fusion = c.fusion;
    if (c.classes == 4)
      mo.class_ids = {ClassTable::kGrass, ClassTable::kHedge, ClassTable::kTopiary, ClassTable::kTree};
    std::vector<uint8_t> bytes[2];
    size_t updated[2] = {0, 0};
    for (int vec = 0; vec < 2; ++vec) {
      TsdfMap map(mo);
      IntegratorOptions io;
      io.weighting = c.weighting;
      io.max_weight = 4.0;
      io.vectorize = vec == 1;
      TsdfIntegrator integ(io);
      std::mt19937 rng(11);
      for (int i = 0; i < 6; ++i) {
        const Frame f = RenderFrame(scene, 160, 120, 0.7 * i, 2.0 + 0.5 * i, 0.6, mo.class_ids, &rng, true);
        SemanticFrame sem;
        if (c.semantics == 1) sem.labels = &f.labels;
        if (c.semantics == 2) sem.scores = &f.scores;
        const ImageF wd = RandomWeights(160, 120, &rng), wc = RandomWeights(160, 120, &rng);
        if (c.weights >= 1) sem.depth_weight = &wd;
        if (c.weights >= 2) sem.class_weight = &wc;
        updated[vec] += integ.Integrate(&map, f.depth, f.camera, f.cam_from_world, sem).voxels_updated;
      }
      bytes[vec] = SerializeMap(map);
    }
    EXPECT_GT(updated[0], 10000u);
    EXPECT_EQ(updated[0], updated[1]) << "semantics " << c.semantics << " classes " << c.classes;
    EXPECT_TRUE(bytes[0] == bytes[1])
        << "vector and scalar maps differ: semantics " << c.semantics << " fusion "
        << SemanticFusionName(c.fusion) << " classes " << c.classes;
  }
}

// The AVX2 and the scalar probability checks accept exactly the same pixels, also at the
// tolerance boundary and for NaN / negative / too large values.
TEST(Integrator, VectorProbabilityCheckMatchesScalar) {
  if (!IntegratorVectorPathAvailable()) GTEST_SKIP() << "this CPU or build has no AVX2 path";
  const AnalyticScene scene = AnalyticScene::Garden(3);
  std::mt19937 rng(3);
  TsdfMapOptions mo;
  mo.voxel_size = 0.05;
  Frame f = RenderFrame(scene, 64, 48, 0.3, 2.5, 0.6, mo.class_ids, &rng, false);
  std::uniform_int_distribution<int> pick(0, 64 * 48 - 1), chan(0, 8);
  std::uniform_real_distribution<float> U(-1, 1);
  int rejected = 0;
  for (int trial = 0; trial < 300; ++trial) {
    ClassScores s = f.scores;
    const int p = pick(rng), c = chan(rng);
    float* q = s.data.data() + static_cast<size_t>(p) * 9;
    const int kind = trial % 5;
    if (kind == 0) q[c] += 0.01f + 1e-6f * U(rng);  // at the tolerance boundary
    if (kind == 1) q[c] -= 0.01f + 1e-6f * U(rng);
    if (kind == 2) q[c] = std::numeric_limits<float>::quiet_NaN();
    if (kind == 3) q[c] = -1e-3f;
    if (kind == 4) q[c] += 2.0f;
    std::string msg[2];
    for (int vec = 0; vec < 2; ++vec) {
      TsdfMap map(mo);
      IntegratorOptions io;
      io.vectorize = vec == 1;
      TsdfIntegrator integ(io);
      try {
        integ.Integrate(&map, f.depth, f.camera, f.cam_from_world, {&s, nullptr});
      } catch (const Error& e) {
        msg[vec] = e.what();
      }
    }
    EXPECT_EQ(msg[0], msg[1]) << "trial " << trial;
    rejected += !msg[0].empty();
  }
  EXPECT_GT(rejected, 100);  // NaN, negative and > 2 values are always rejected where depth is used
  EXPECT_LT(rejected, 300);  // pixels without a used depth are never checked
}

TEST(Integrator, SpherePlaneTsdfRmseBelowTwoVoxels) {
  const AnalyticScene scene = SpherePlane();
  TsdfMapOptions mo;
  mo.voxel_size = 0.03;
  TsdfMap map(mo);
  IntegratorOptions io;
  io.max_range = 5.0;
  TsdfIntegrator integ(io);
  std::mt19937 rng(9);
  for (int i = 0; i < 12; ++i) {
    const Frame f =
        RenderFrame(scene, 160, 120, 6.283 * i / 12, 2.0, 1.0 + 0.3 * (i % 3), mo.class_ids, &rng, false);
    integ.Integrate(&map, f.depth, f.camera, f.cam_from_world, {nullptr, &f.labels});
  }
  double se = 0;
  size_t n = 0, label_ok = 0, label_n = 0;
  for (int32_t s = 0; s < map.num_blocks(); ++s) {
    const Eigen::Vector3i b = map.block_index(s);
    for (int vi = 0; vi < 512; ++vi) {
      if (map.weight(s)[vi] < 2 * TsdfMap::kWeightUnits) continue;
      const Eigen::Vector3i g = b * 8 + Eigen::Vector3i(vi & 7, (vi >> 3) & 7, vi >> 6);
      uint8_t gt_label;
      const double sdf = scene.SignedDistance(g.cast<double>() * mo.voxel_size, &gt_label);
      if (std::abs(sdf) > 1.0 * mo.voxel_size) continue;  // near the surface
      const double e = map.DistanceMetres(map.distance(s)[vi]) - sdf;
      se += e * e;
      ++n;
      const int c = map.ArgmaxChannel(s, vi);
      if (c >= 0 && std::abs(sdf) < 0.5 * mo.voxel_size) {
        ++label_n;
        label_ok += map.class_ids()[c] == gt_label;
      }
    }
  }
  ASSERT_GT(n, 5000u);
  const double rmse = std::sqrt(se / n);
  RecordProperty("tsdf_rmse_voxels", std::to_string(rmse / mo.voxel_size));
  EXPECT_LT(rmse, 2 * mo.voxel_size);
  EXPECT_GT(static_cast<double>(label_ok) / label_n, 0.95);
}

TEST(Integrator, BadInput) {
  TsdfMap map;
  IntegratorOptions io;
  TsdfIntegrator integ(io);
  const PinholeCamera cam(100, 100, 31.5, 23.5, 64, 48);
  DepthImage depth(64, 48, 2.0f);
  const Rigid3d pose;
  auto msg = [&](auto&& f) -> std::string {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  // Size mismatches.
  EXPECT_NE(
      msg([&] { integ.Integrate(&map, DepthImage(32, 48, 1.0f), cam, pose); }).find("depth map is 32x48"),
      std::string::npos);
  LabelImage small_labels(64, 47);
  EXPECT_NE(msg([&] {
              integ.Integrate(&map, depth, cam, pose, {nullptr, &small_labels});
            }).find("label image"),
            std::string::npos);
  ClassScores wrong_c(64, 48, 4);
  EXPECT_NE(msg([&] {
              integ.Integrate(&map, depth, cam, pose, {&wrong_c, nullptr});
            }).find("channels"),
            std::string::npos);
  // Non-rigid pose.
  Rigid3d bad = pose;
  bad.rotation.coeffs() *= 1.1;
  EXPECT_NE(msg([&] { integ.Integrate(&map, depth, cam, bad); }).find("not a rigid transform"),
            std::string::npos);
  bad = pose;
  bad.translation.x() = std::nan("");
  EXPECT_THROW(integ.Integrate(&map, depth, cam, bad), Error);
  // Voxel size <= 0 and truncation below one voxel.
  TsdfMapOptions mo;
  mo.voxel_size = 0;
  EXPECT_THROW(TsdfMap{mo}, Error);
  IntegratorOptions t = io;
  t.truncation = 0.01;  // < 3 cm voxel
  EXPECT_NE(msg([&] { TsdfIntegrator(t).Integrate(&map, depth, cam, pose); }).find("below one voxel"),
            std::string::npos);
  t = io;
  t.max_range = 0.2;
  EXPECT_THROW(t.Check(0.03), Error);
  // Probabilities: within tolerance -> normalised; beyond -> error naming the pixel.
  ClassScores sc(64, 48, 9);
  for (float& v : sc.data) v = 1.0f / 9 * 1.005f;
  EXPECT_NO_THROW(integ.Integrate(&map, depth, cam, pose, {&sc, nullptr}));
  sc.pixel(5, 7)[2] += 0.5f;
  EXPECT_NE(msg([&] {
              integ.Integrate(&map, depth, cam, pose, {&sc, nullptr});
            }).find("pixel (5, 7)"),
            std::string::npos);
  sc.pixel(5, 7)[2] -= 0.5f;
  sc.pixel(1, 1)[0] = -0.01f;
  EXPECT_THROW(integ.Integrate(&map, depth, cam, pose, {&sc, nullptr}), Error);
  // Probabilities of pixels without a usable depth are not checked.
  depth(1, 1) = 0;
  EXPECT_NO_THROW(integ.Integrate(&map, depth, cam, pose, {&sc, nullptr}));
}

TEST(Integrator, NonFiniteDepthsAreSkippedAndCounted) {
  TsdfMapOptions mo;
  mo.voxel_size = 0.05;
  TsdfMap a(mo), b(mo);
  const PinholeCamera cam(60, 60, 31.5, 23.5, 64, 48);
  DepthImage depth(64, 48, 2.0f);
  TsdfIntegrator integ;
  integ.Integrate(&a, depth, cam, Rigid3d());
  DepthImage bad = depth;
  size_t n = 0;
  for (int y = 0; y < 48; y += 5)
    for (int x = 0; x < 64; x += 3) {
      bad(x, y) =
          (n++ % 2) ? std::numeric_limits<float>::quiet_NaN() : -std::numeric_limits<float>::infinity();
    }
  const IntegrateStats s = integ.Integrate(&b, bad, cam, Rigid3d());
  EXPECT_EQ(s.pixels_nonfinite, n);
  EXPECT_EQ(s.pixels_used, 64u * 48u - n);
  // No voxel holds a NaN-derived value: every observed distance is finite and within truncation.
  for (int32_t sl = 0; sl < b.num_blocks(); ++sl)
    for (int vi = 0; vi < 512; ++vi)
      if (b.weight(sl)[vi]) {
        EXPECT_LE(std::abs(b.DistanceMetres(b.distance(sl)[vi])), 0.15f + 1e-6f);
      }
  EXPECT_EQ(a.num_blocks(), b.num_blocks());  // a flat wall: neighbours cover the skipped pixels
}

}  // namespace
}  // namespace geosem
