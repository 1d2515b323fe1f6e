#include "geosem/maptools/map_tools.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/testing.h"
#include "geosem/integrate/integrator.h"
#include "geosem/map/map_io.h"
#include "geosem/testing/analytic_scene.h"

namespace geosem::maptools {
namespace {

struct Frame {
  PinholeCamera camera;
  Rigid3d cam_from_world;
  DepthImage depth;
  LabelImage labels;
  ClassScores scores;
};

// Cameras on a circle around a garden-like analytic scene, looking inwards.
std::vector<Frame> Frames(const AnalyticScene& scene, int n, const std::vector<uint8_t>& ids) {
  std::vector<Frame> out;
  for (int i = 0; i < n; ++i) {
    Frame f;
    f.camera = PinholeCamera::FromHorizontalFov(70.0 * M_PI / 180, 160, 120);
    const double a = 2 * M_PI * i / n;
    const Eigen::Vector3d eye(4.0 * std::cos(a), 4.0 * std::sin(a), 1.2);
    f.cam_from_world = LookAt(eye, Eigen::Vector3d(0, 0, 0.3));
    scene.Render(f.camera, f.cam_from_world, 8.0, &f.depth, &f.labels);
    f.scores = SoftScoresFromLabels(f.labels, ids, 0.8f);
    out.push_back(std::move(f));
  }
  return out;
}

AnalyticScene Scene() {
  AnalyticScene s;
  s.AddPlane(Eigen::Vector3d::UnitZ(), 0.0, ClassTable::kGrass);
  s.AddSphere(Eigen::Vector3d(0, 0, 0.5), 0.5, ClassTable::kTopiary);
  s.AddBox(Eigen::Vector3d(0.8, -0.4, 0), Eigen::Vector3d(1.4, 0.4, 0.8), ClassTable::kHedge);
  return s;
}

TsdfMap Fuse(const std::vector<Frame>& frames, size_t begin, size_t end, TsdfMap map) {
  IntegratorOptions io;
  io.max_range = 8.0;
  TsdfIntegrator integ(io);
  for (size_t i = begin; i < end; ++i)
    integ.Integrate(&map, frames[i].depth, frames[i].camera, frames[i].cam_from_world, {&frames[i].scores, nullptr});
  return map;
}

TsdfMapOptions MapOptions(SemanticFusion fusion) {
  TsdfMapOptions mo;
  mo.voxel_size = 0.04;
  mo.semantic_fusion = fusion;
  return mo;
}

// A map saved after k frames, loaded and integrated with the rest, is the map of all frames,
// bit for bit (geosem run --map-in).
TEST(MapTools, ContinuingASavedMapGivesTheMapOfAllFramesBitForBit) {
  const AnalyticScene scene = Scene();
  const auto mo = MapOptions(SemanticFusion::kAverage);
  const auto frames = Frames(scene, 8, mo.class_ids);
  const TsdfMap whole = Fuse(frames, 0, 8, TsdfMap(mo));
  const TsdfMap first = Fuse(frames, 0, 3, TsdfMap(mo));
  std::string meta;
  TsdfMap loaded = DeserializeMap(SerializeMap(first, "{\"x\": 1}"), "saved", &meta);
  EXPECT_EQ(meta, "{\"x\": 1}");
  const TsdfMap continued = Fuse(frames, 3, 8, std::move(loaded));
  EXPECT_TRUE(SerializeMap(continued) == SerializeMap(whole));
  EXPECT_EQ(SummarizeMap(continued).voxel_data_crc32, SummarizeMap(whole).voxel_data_crc32);
}

// Merging the maps of two disjoint halves of a sequence: the same blocks and weights as mapping
// the whole sequence; distances and class scores within rounding of the stored units (a merge
// rounds once where integration rounded after every frame); the same mesh to a fraction of a voxel.
TEST(MapTools, MergingTwoHalvesEqualsTheWholeWithinRounding) {
  const AnalyticScene scene = Scene();
  for (SemanticFusion fusion : {SemanticFusion::kAverage, SemanticFusion::kBayesian}) {
    const auto mo = MapOptions(fusion);
    const auto frames = Frames(scene, 10, mo.class_ids);
    const TsdfMap whole = Fuse(frames, 0, 10, TsdfMap(mo));
    // Interleaved halves: two robots driving the loop, each seeing every other position.
    TsdfMap a(mo), b(mo);
    {
      IntegratorOptions io;
      io.max_range = 8.0;
      TsdfIntegrator integ(io);
      for (size_t i = 0; i < frames.size(); ++i)
        integ.Integrate(i % 2 ? &b : &a, frames[i].depth, frames[i].camera, frames[i].cam_from_world,
                        {&frames[i].scores, nullptr});
    }
    MergeInto(&a, b, 256.0, "b");
    ASSERT_EQ(a.num_blocks(), whole.num_blocks());
    int max_dd = 0;
    size_t voxels = 0, label_diff = 0, weight_diff = 0, views_diff = 0;
    for (int32_t s = 0; s < whole.num_blocks(); ++s) {
      const int32_t t = a.FindBlock(whole.block_key(s));
      ASSERT_GE(t, 0);
      for (int i = 0; i < TsdfMap::kBlockVoxels; ++i) {
        if (whole.weight(s)[i] == 0) {
          EXPECT_EQ(a.weight(t)[i], 0);
          continue;
        }
        ++voxels;
        weight_diff += whole.weight(s)[i] != a.weight(t)[i];
        views_diff += whole.views(s)[i] != a.views(t)[i];  // the two halves' views add up
        max_dd = std::max(max_dd, std::abs(whole.distance(s)[i] - a.distance(t)[i]));
        label_diff += whole.ArgmaxChannel(s, i) != a.ArgmaxChannel(t, i);
      }
    }
    std::printf("merge (%s): %zu observed voxels, max |d_merged - d_whole| = %d units (voxel/512), labels differ for %zu\n",
                SemanticFusionName(fusion), voxels, max_dd, label_diff);
    EXPECT_GT(voxels, 10000u);
    EXPECT_EQ(weight_diff, 0u);
    EXPECT_EQ(views_diff, 0u);
    // Distances in units of voxel/512: rounding after each of 10 updates against one rounding.
    EXPECT_LE(max_dd, 4) << SemanticFusionName(fusion);
    EXPECT_LE(double(label_diff) / voxels, 1e-4) << SemanticFusionName(fusion);
    const TriangleMesh mw = MeshMap(whole, 2.0), mm = MeshMap(a, 2.0);
    EXPECT_NEAR(double(mm.num_faces()) / mw.num_faces(), 1.0, 0.002);
  }
  // Maps that cannot be merged.
  TsdfMap a(MapOptions(SemanticFusion::kAverage));
  auto other_voxel = MapOptions(SemanticFusion::kAverage);
  other_voxel.voxel_size = 0.05;
  EXPECT_NE(testing::ErrorOf([&] { MergeInto(&a, TsdfMap(other_voxel), 256, "B.gstsdf"); }).find("B.gstsdf: voxel size 0.05"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { MergeInto(&a, TsdfMap(MapOptions(SemanticFusion::kBayesian)), 256, "B"); })
                .find("classes fused by bayesian"),
            std::string::npos);
}

// Distances against the scene's exact geometry: within one voxel for >= 99 % of query points
// that lie within the maximum distance of a surface, per class too; against the brute-force
// distance to the mesh's vertices: exactly (k-d trees), or within one voxel for >= 99 % and within
// a tenth of a voxel for >= 99 % of them (the ESDF).
class DistanceFieldTest : public ::testing::TestWithParam<DistanceMethod> {};

TEST_P(DistanceFieldTest, MatchesTheExactGeometryAndBruteForce) {
  const DistanceMethod method = GetParam();
  const bool exact = method == DistanceMethod::kExact;
  const AnalyticScene scene = Scene();
  const auto mo = MapOptions(SemanticFusion::kAverage);
  const auto frames = Frames(scene, 12, mo.class_ids);
  const TsdfMap map = Fuse(frames, 0, 12, TsdfMap(mo));
  const TriangleMesh mesh = MeshMap(map, 2.0);
  ASSERT_GT(mesh.num_vertices(), 1000u);
  const double max_d = 1.0;
  const DistanceField field(map, mesh, max_d, {ClassTable::kHedge, ClassTable::kTree}, method);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(-1.5, 1.5), uz(0.05, 1.5);
  size_t n = 0, within = 0, hedge_n = 0, hedge_within = 0, brute_within = 0, brute_equal = 0;
  float brute_worst = 0;
  for (int q = 0; q < 2000; ++q) {
    const Eigen::Vector3d p(ux(rng), ux(rng), uz(rng));
    const double truth = std::abs(scene.SignedDistance(p));
    if (truth > 0.8 * max_d) continue;
    const auto r = field.Nearest(p);
    // Brute force over the vertices.
    float best = std::numeric_limits<float>::infinity(), best_hedge = best;
    for (size_t i = 0; i < mesh.num_vertices(); ++i) {
      const float d = (mesh.vertices[i] - p.cast<float>()).norm();
      best = std::min(best, d);
      if (mesh.vertex_labels[i] == ClassTable::kHedge) best_hedge = std::min(best_hedge, d);
    }
    ASSERT_TRUE(r.known);
    if (exact) {
      EXPECT_NEAR(std::abs(r.distance), best, 1e-5);
    }
    brute_within += std::abs(std::abs(r.distance) - best) <= mo.voxel_size;
    brute_equal += std::abs(std::abs(r.distance) - best) <= 0.1 * mo.voxel_size;
    brute_worst = std::max(brute_worst, std::abs(std::abs(r.distance) - best));
    ++n;
    within += std::abs(std::abs(r.distance) - truth) <= mo.voxel_size;
    // Per class: the hedge box, against its exact distance.
    const Eigen::Vector3d lo(0.8, -0.4, 0), hi(1.4, 0.4, 0.8);
    const Eigen::Vector3d outside = (lo - p).cwiseMax(p - hi).cwiseMax(Eigen::Vector3d::Zero());
    const double hedge_truth = outside.norm();
    if (hedge_truth > 0 && hedge_truth < 0.8 * max_d) {
      const auto rh = field.NearestOfClass(p, ClassTable::kHedge);
      ASSERT_TRUE(rh.known);
      if (exact) {
        EXPECT_NEAR(std::abs(rh.distance), best_hedge, 1e-5);
      }
      brute_within += std::abs(std::abs(rh.distance) - best_hedge) <= mo.voxel_size;
      brute_equal += std::abs(std::abs(rh.distance) - best_hedge) <= 0.1 * mo.voxel_size;
      brute_worst = std::max(brute_worst, std::abs(std::abs(rh.distance) - best_hedge));
      ++hedge_n;
      hedge_within += std::abs(std::abs(rh.distance) - hedge_truth) <= mo.voxel_size;
    }
  }
  std::printf("distance field (%s): %zu of %zu queries within one voxel of the exact distance, hedge %zu of %zu; "
              "against brute force %zu of %zu within a voxel, %zu within 0.1 voxel, worst %.3f voxel\n",
              DistanceMethodName(method), within, n, hedge_within, hedge_n, brute_within, n + hedge_n, brute_equal,
              brute_worst / mo.voxel_size);
  ASSERT_GT(n, 500u);
  ASSERT_GT(hedge_n, 100u);
  EXPECT_GE(double(within) / n, 0.99) << within << " of " << n;
  EXPECT_GE(double(hedge_within) / hedge_n, 0.99) << hedge_within << " of " << hedge_n;
  EXPECT_GE(double(brute_within) / (n + hedge_n), 0.99) << brute_within << " of " << n + hedge_n;
  EXPECT_GE(double(brute_equal) / (n + hedge_n), 0.99) << brute_equal << " of " << n + hedge_n;
  // Far from everything: the maximum, marked unknown, never garbage.
  const auto far = field.Nearest(Eigen::Vector3d(100, 100, 100));
  EXPECT_FALSE(far.known);
  EXPECT_EQ(far.distance, float(max_d));
  EXPECT_FALSE(field.NearestOfClass(Eigen::Vector3d(0, 0, 0.5), ClassTable::kTree).known);  // no tree in the map
  EXPECT_FALSE(field.Nearest(Eigen::Vector3d(std::nan(""), 0, 0)).known);
  EXPECT_FALSE(field.Nearest(Eigen::Vector3d(1e12, 0, 0)).known);
}

INSTANTIATE_TEST_SUITE_P(Methods, DistanceFieldTest, ::testing::Values(DistanceMethod::kEsdf, DistanceMethod::kExact),
                         [](const auto& info) { return std::string(DistanceMethodName(info.param)); });

// The ESDF against a slow reference: at every voxel it allocated, the distance from the voxel
// centre to its site is the distance to the nearest of all sites (brute force) within a small
// fraction of a voxel, and exactly equal for nearly all voxels; every voxel centre within
// max_distance of a site has a site; far away, unknown. Random sites on a sphere, a plane and a
// scattered cloud, with negative coordinates (blocks below zero).
TEST(Esdf, VoxelDistancesMatchBruteForceOverAllSites) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Eigen::Vector3f> sites;
  std::vector<uint8_t> labels;
  for (int i = 0; i < 800; ++i) {
    Eigen::Vector3f d(u(rng), u(rng), u(rng));
    if (d.norm() < 1e-3f) continue;
    sites.push_back(Eigen::Vector3f(-0.3f, 0.2f, 0.1f) + 0.35f * d.normalized()), labels.push_back(1);
  }
  for (int i = 0; i < 600; ++i) sites.push_back(Eigen::Vector3f(u(rng), u(rng), -0.4f)), labels.push_back(2);
  for (int i = 0; i < 40; ++i) sites.push_back(Eigen::Vector3f(u(rng), u(rng), u(rng))), labels.push_back(3);
  const double h = 0.05, max_d = 0.4;
  const Esdf field(sites, labels, h, max_d);
  size_t checked = 0, equal = 0, missing = 0;
  double worst = 0;
  for (int z = -30; z <= 30; ++z)
    for (int y = -30; y <= 30; ++y)
      for (int x = -30; x <= 30; ++x) {
        const Eigen::Vector3i v(x, y, z);
        const Eigen::Vector3f c = v.cast<float>() * float(h);
        float best = std::numeric_limits<float>::infinity();
        for (const auto& s : sites) best = std::min(best, (c - s).norm());
        const float got = field.VoxelDistance(v);
        if (best <= max_d && !std::isfinite(got)) ++missing;
        if (!std::isfinite(got)) continue;
        ASSERT_GE(got, best - 1e-5f);  // a real site: never nearer than the nearest
        ++checked;
        equal += got - best <= 1e-5f;
        worst = std::max(worst, double(got - best));
      }
  std::printf("ESDF: %zu voxels checked, %zu exactly the nearest site, worst %.3f voxel, %zu blocks, %zu relaxations, "
              "%.1f ms\n", checked, equal, worst / h, field.num_blocks(), field.relaxations(), field.build_ms());
  EXPECT_EQ(missing, 0u);
  ASSERT_GT(checked, 50000u);
  EXPECT_GE(double(equal) / checked, 0.99);
  EXPECT_LE(worst, 0.25 * h);
  // Query points between voxel centres: the nearest of all sites, within a tenth of a voxel.
  std::uniform_real_distribution<double> uq(-1.2, 1.2);
  size_t queries = 0, close = 0;
  for (int q = 0; q < 3000; ++q) {
    const Eigen::Vector3d p(uq(rng), uq(rng), uq(rng));
    double best = 1e9;
    int best_i = -1;
    for (size_t i = 0; i < sites.size(); ++i) {
      const double d = (p - sites[i].cast<double>()).norm();
      if (d < best) best = d, best_i = int(i);
    }
    const auto r = field.Nearest(p);
    if (best > max_d) {
      EXPECT_FALSE(r.known && r.distance < best - 1e-5) << "a site nearer than the nearest";
      continue;
    }
    ASSERT_TRUE(r.known) << p.transpose() << " is " << best << " m from a site";
    ++queries;
    close += std::abs(r.distance - best) <= 0.1 * h;
    if (std::abs(r.distance - best) <= 1e-6) {
      EXPECT_EQ(r.nearest_class, labels[best_i]);
    }
  }
  EXPECT_GE(double(close) / queries, 0.995) << close << " of " << queries;
  EXPECT_FALSE(field.Nearest(Eigen::Vector3d(50, 50, 50)).known);
  EXPECT_EQ(field.Nearest(Eigen::Vector3d(50, 50, 50)).distance, float(max_d));
  EXPECT_THROW(Esdf(sites, labels, 0.0, 1.0), Error);
  EXPECT_THROW(Esdf(sites, labels, 0.05, -1.0), Error);
  EXPECT_THROW(Esdf({Eigen::Vector3f(1e9f, 0, 0)}, {}, 0.05, 1.0), Error);
  const Esdf empty({}, {}, 0.05, 1.0);
  EXPECT_FALSE(empty.Nearest(Eigen::Vector3d::Zero()).known);
  EXPECT_THROW(Esdf(sites, labels, 0.05, 1.0, 8), Error);
  // Six neighbours: faster, a little less exact, still within a third of a voxel everywhere.
  const Esdf six(sites, labels, h, max_d, 6);
  size_t six_checked = 0, six_equal = 0;
  double six_worst = 0;
  for (int z = -30; z <= 30; z += 2)
    for (int y = -30; y <= 30; ++y)
      for (int x = -30; x <= 30; ++x) {
        const Eigen::Vector3i v(x, y, z);
        const float got = six.VoxelDistance(v);
        if (!std::isfinite(got)) continue;
        const Eigen::Vector3f c = v.cast<float>() * float(h);
        float best = std::numeric_limits<float>::infinity();
        for (const auto& s : sites) best = std::min(best, (c - s).norm());
        ++six_checked;
        six_equal += got - best <= 1e-5f;
        six_worst = std::max(six_worst, double(got - best));
      }
  std::printf("ESDF, 6 neighbours: %zu of %zu voxels exact, worst %.3f voxel\n", six_equal, six_checked, six_worst / h);
  EXPECT_GE(double(six_equal) / six_checked, 0.97);
  EXPECT_LE(six_worst, 0.35 * h);
}

// The top-down raster: the highest surface's class per cell (the sphere and the hedge above the
// grass), cells in the documented orientation.
TEST(MapTools, MeshOfALiveMapDoesNotDependOnItsDirtyFlags) {
  // A map meshed incrementally has its dirty flags cleared; MeshMap must still mesh every block
  // (it meshed only the blocks the evidence filter changed, so a live mapper's mesh lost faces).
  const AnalyticScene scene = Scene();
  const auto mo = MapOptions(SemanticFusion::kAverage);
  const auto frames = Frames(scene, 12, mo.class_ids);
  TsdfMap map = Fuse(frames, 0, 12, TsdfMap(mo));
  const TriangleMesh fresh = MeshMap(map, 2.0);
  ASSERT_GT(fresh.num_faces(), 1000u);
  IncrementalMesher live{MeshOptions{}};
  live.Update(&map);
  ASSERT_TRUE(map.DirtyBlocks().empty());
  for (double w : {2.0, 0.0}) {
    const TriangleMesh after = MeshMap(map, w);
    if (w == 2.0) {
      EXPECT_EQ(after.vertices, fresh.vertices);
      EXPECT_EQ(after.faces, fresh.faces);
    }
    EXPECT_EQ(after.num_faces(), (w == 0.0 ? live.Assemble() : fresh).num_faces()) << "min_weight " << w;
  }
}

TEST(MapTools, TopDownRasterShowsTheHighestSurfacesClass) {
  const AnalyticScene scene = Scene();
  const auto mo = MapOptions(SemanticFusion::kAverage);
  const auto frames = Frames(scene, 12, mo.class_ids);
  const TsdfMap map = Fuse(frames, 0, 12, TsdfMap(mo));
  const ClassRaster r = RasterizeTopDown(MeshMap(map, 2.0), 0.1);
  ASSERT_GT(r.width, 10);
  auto at = [&](double x, double y) {
    const int ix = static_cast<int>((x - r.origin_x) / r.resolution);
    const int iy = static_cast<int>((y - r.origin_y) / r.resolution);
    return r.labels[static_cast<size_t>(r.height - 1 - iy) * r.width + ix];
  };
  EXPECT_EQ(at(0.02, 0.02), ClassTable::kTopiary);  // the top of the sphere
  EXPECT_EQ(at(1.1, 0.0), ClassTable::kHedge);      // the top of the box
  EXPECT_EQ(at(-1.2, -1.2), ClassTable::kGrass);
}

TEST(MapTools, MeshOfSomeClassesKeepsOnlyTheirFaces) {
  const AnalyticScene scene = Scene();
  const auto mo = MapOptions(SemanticFusion::kAverage);
  const auto frames = Frames(scene, 8, mo.class_ids);
  const TsdfMap map = Fuse(frames, 0, 8, TsdfMap(mo));
  const TriangleMesh all = MeshMap(map, 2.0);
  const TriangleMesh hedge = MeshMap(map, 2.0, MeshOptions{}, {ClassTable::kHedge});
  ASSERT_GT(hedge.num_faces(), 100u);
  EXPECT_LT(hedge.num_faces(), all.num_faces());
  for (uint8_t l : hedge.vertex_labels) EXPECT_EQ(l, ClassTable::kHedge);
  for (const auto& v : hedge.vertices) EXPECT_GT(v.x(), 0.7f);  // on the box
}

}  // namespace
}  // namespace geosem::maptools
