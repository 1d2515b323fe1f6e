#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/integrate/integrator.h"
#include "geosem/io/ply.h"
#include "geosem/mesh/marching_cubes.h"
#include "geosem/mesh/mesher.h"
#include "geosem/testing/analytic_scene.h"

namespace geosem {
namespace {

std::string ReadFileHeader(const std::string& path) {
  const std::string text = ReadFileText(path);
  return text.substr(0, text.find("end_header"));
}

// Writes an analytic SDF (in metres, clamped to +-trunc) into every voxel of the blocks covering
// [lo, hi], with labels from a function.
template <typename Sdf, typename Label>
void FillMap(TsdfMap* map, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double trunc, Sdf sdf,
             Label label) {
  const double bs = map->block_size();
  const Eigen::Vector3i b0 = (lo / bs).array().floor().cast<int>(),
                        b1 = (hi / bs).array().floor().cast<int>();
  const int C = map->num_classes();
  for (int bz = b0.z(); bz <= b1.z(); ++bz)
    for (int by = b0.y(); by <= b1.y(); ++by)
      for (int bx = b0.x(); bx <= b1.x(); ++bx) {
        const int32_t s = map->AllocateBlock(Eigen::Vector3i(bx, by, bz));
        for (int vi = 0; vi < 512; ++vi) {
          const Eigen::Vector3i g =
              Eigen::Vector3i(bx, by, bz) * 8 + Eigen::Vector3i(vi & 7, (vi >> 3) & 7, vi >> 6);
          const Eigen::Vector3d p = g.cast<double>() * map->voxel_size();
          const double d = std::max(-trunc, std::min(trunc, sdf(p)));
          map->distance(s)[vi] = static_cast<int16_t>(std::lround(d / map->voxel_size() * 512));
          map->weight(s)[vi] = 64;
          if (C > 0) {
            map->sem_weight(s)[vi] = 64;
            const uint8_t l = label(p);
            for (int c = 0; c < C; ++c) map->scores(s)[vi * C + c] = map->class_ids()[c] == l ? 60000 : 500;
          }
          map->SetDirty(s);
        }
      }
}

// Every undirected edge is shared by exactly two faces, in opposite directions.
void ExpectClosedOriented(const TriangleMesh& m) {
  std::map<std::pair<int, int>, int> directed;
  for (const auto& f : m.faces)
    for (int k = 0; k < 3; ++k) ++directed[{f[k], f[(k + 1) % 3]}];
  size_t bad = 0;
  for (const auto& [e, n] : directed) {
    if (n != 1) ++bad;
    auto it = directed.find({e.second, e.first});
    if (it == directed.end() || it->second != 1) ++bad;
  }
  EXPECT_EQ(bad, 0u) << "edges not shared by exactly two oppositely oriented faces";
}

TEST(MarchingCubes, TableIsConsistent) {
  const McTable& t = MarchingCubesTable();
  EXPECT_TRUE(t.triangles[0].empty());
  EXPECT_TRUE(t.triangles[255].empty());
  for (int c = 1; c < 255; ++c) {
    EXPECT_FALSE(t.triangles[c].empty()) << c;
    // Every sign-changing edge of the case is used, and no other.
    std::set<int> used;
    for (const auto& tri : t.triangles[c])
      for (int e : tri) used.insert(e);
    for (int e = 0; e < 12; ++e) {
      const bool change = ((c >> t.edge_corners[e][0]) & 1) != ((c >> t.edge_corners[e][1]) & 1);
      EXPECT_EQ(change, used.count(e) == 1) << "case " << c << " edge " << e;
    }
  }
  // Complementary cases give the same edges.
  EXPECT_EQ(t.triangles[1].size(), 1u);
  EXPECT_EQ(t.triangles[254].size(), 1u);
}

TEST(Mesher, SphereIsClosedAccurateAndWelded) {
  TsdfMapOptions mo;
  mo.voxel_size = 0.02;
  TsdfMap map(mo);
  const Eigen::Vector3d c(0.013, -0.021, 0.037);
  const double r = 0.31, trunc = 0.06;
  FillMap(
      &map, c - Eigen::Vector3d::Constant(r + 0.1), c + Eigen::Vector3d::Constant(r + 0.1), trunc,
      [&](const Eigen::Vector3d& p) { return (p - c).norm() - r; },
      [&](const Eigen::Vector3d& p) { return p.z() > c.z() ? ClassTable::kTree : ClassTable::kHedge; });
  ASSERT_GT(map.num_blocks(), 8);  // the sphere spans several blocks
  MeshOptions opts;
  const TriangleMesh mesh = ExtractMesh(map, opts);
  ASSERT_GT(mesh.num_faces(), 1000u);
  double max_err = 0;
  for (const auto& v : mesh.vertices)
    max_err = std::max(max_err, std::abs((v.cast<double>() - c).norm() - r));
  // Linear interpolation of an exact SDF on a sphere of 15 voxels radius: error << 0.1 voxel.
  EXPECT_LT(max_err, 0.1 * mo.voxel_size);
  ExpectClosedOriented(mesh);
  // No duplicated vertices (across block boundaries in particular).
  std::set<std::array<float, 3>> pos;
  for (const auto& v : mesh.vertices) pos.insert({v.x(), v.y(), v.z()});
  EXPECT_EQ(pos.size(), mesh.num_vertices());
  // Outward orientation: face normals point away from the centre.
  size_t outward = 0;
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d a = mesh.vertices[f[0]].cast<double>(), b = mesh.vertices[f[1]].cast<double>(),
                          d = mesh.vertices[f[2]].cast<double>();
    outward += (b - a).cross(d - a).dot((a + b + d) / 3 - c) > 0;
  }
  EXPECT_EQ(outward, mesh.num_faces());
  // Euler characteristic of a sphere.
  std::set<std::pair<int, int>> edges;
  for (const auto& f : mesh.faces)
    for (int k = 0; k < 3; ++k)
      edges.insert({std::min(f[k], f[(k + 1) % 3]), std::max(f[k], f[(k + 1) % 3])});
  EXPECT_EQ(static_cast<long>(mesh.num_vertices()) - static_cast<long>(edges.size()) +
                static_cast<long>(mesh.num_faces()),
            2);
  // Labels: upper half Tree, lower half Hedge (away from the equator).
  size_t wrong = 0, checked = 0;
  for (size_t i = 0; i < mesh.num_vertices(); ++i) {
    const double dz = mesh.vertices[i].z() - c.z();
    if (std::abs(dz) < 2 * mo.voxel_size) continue;
    ++checked;
    wrong += mesh.vertex_labels[i] != (dz > 0 ? ClassTable::kTree : ClassTable::kHedge);
  }
  EXPECT_GT(checked, 100u);
  EXPECT_EQ(wrong, 0u);
  ASSERT_EQ(mesh.face_labels.size(), mesh.num_faces());
  ASSERT_EQ(mesh.vertex_colors.size(), mesh.num_vertices());
}

TEST(Mesher, IncrementalEqualsFullAfterLocalChange) {
  TsdfMapOptions mo;
  mo.voxel_size = 0.05;
  TsdfMap map(mo);
  const Eigen::Vector3d c(0.2, 0.1, 0.0);
  auto sphere = [&](double r) { return [=](const Eigen::Vector3d& p) { return (p - c).norm() - r; }; };
  auto lab = [](const Eigen::Vector3d&) { return ClassTable::kTopiary; };
  FillMap(&map, c - Eigen::Vector3d::Constant(1.2), c + Eigen::Vector3d::Constant(1.2), 0.15, sphere(0.8),
          lab);
  IncrementalMesher inc;
  inc.Update(&map);
  EXPECT_TRUE(map.DirtyBlocks().empty());
  // Change a corner region only: add a second small sphere there (union).
  const Eigen::Vector3d c2 = c + Eigen::Vector3d(0.75, 0.75, 0.0);
  FillMap(
      &map, c2 - Eigen::Vector3d::Constant(0.25), c2 + Eigen::Vector3d::Constant(0.25), 0.15,
      [&](const Eigen::Vector3d& p) { return std::min((p - c).norm() - 0.8, (p - c2).norm() - 0.2); }, lab);
  const size_t dirty = map.DirtyBlocks().size();
  ASSERT_GT(dirty, 0u);
  const size_t meshed = inc.Update(&map);
  EXPECT_LE(meshed, dirty * 8);
  EXPECT_LT(meshed, static_cast<size_t>(map.num_blocks()));
  const TriangleMesh a = inc.Assemble();
  const TriangleMesh b = ExtractMesh(map);
  ASSERT_EQ(a.num_vertices(), b.num_vertices());
  ASSERT_EQ(a.num_faces(), b.num_faces());
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.vertex_labels, b.vertex_labels);
  ExpectClosedOriented(a);
}

TEST(Mesher, SameMeshForAnyThreadCount) {
  TsdfMapOptions mo;
  mo.voxel_size = 0.05;
  TsdfMap map(mo);
  const Eigen::Vector3d c(0.2, 0.1, 0.0), c2(0.9, 0.8, 0.1);
  FillMap(
      &map, c - Eigen::Vector3d::Constant(1.2), c + Eigen::Vector3d::Constant(1.2), 0.15,
      [&](const Eigen::Vector3d& p) { return std::min((p - c).norm() - 0.8, (p - c2).norm() - 0.3); },
      [&](const Eigen::Vector3d& p) { return p.z() > 0.3 ? ClassTable::kTopiary : ClassTable::kGrass; });
  TriangleMesh first;
  for (int threads : {1, 2, 3, 0}) {
    MeshOptions o;
    o.threads = threads;
    IncrementalMesher mesher(o);
    mesher.UpdateAll(map);
    const TriangleMesh m = mesher.Assemble();
    ASSERT_GT(m.num_faces(), 0u);
    if (threads == 1) {
      first = m;
      continue;
    }
    EXPECT_EQ(m.vertices, first.vertices) << threads << " threads";
    EXPECT_EQ(m.faces, first.faces) << threads << " threads";
    EXPECT_EQ(m.vertex_labels, first.vertex_labels) << threads << " threads";
  }
}

TEST(Mesher, WritesLabelledPlyAndSubmission) {
  TsdfMapOptions mo;
  mo.voxel_size = 0.05;
  TsdfMap map(mo);
  // A ground plane z = 0 (Grass for x < 0, Background for x >= 0).
  FillMap(
      &map, Eigen::Vector3d(-0.5, -0.5, -0.2), Eigen::Vector3d(0.5, 0.5, 0.2), 0.15,
      [](const Eigen::Vector3d& p) { return p.z() - 0.013; },
      [](const Eigen::Vector3d& p) { return p.x() < 0 ? ClassTable::kGrass : ClassTable::kBackground; });
  const TriangleMesh mesh = ExtractMesh(map);
  ASSERT_GT(mesh.num_faces(), 0u);
  const testing::TempDir tmp("mesh_writers");
  const std::filesystem::path dir = tmp.path();
  const std::string p1 = (dir / "mesh.ply").string(), p2 = (dir / "submission.ply").string();
  WriteLabelledMeshPly(p1, mesh);
  WriteSubmissionPly(p2, mesh);
  const std::string header = ReadFileHeader(p1);
  EXPECT_NE(header.find("binary_little_endian"), std::string::npos);
  EXPECT_NE(header.find("property uchar label"), std::string::npos);
  const TriangleMesh back = io::ReadPlyMesh(p1);
  EXPECT_EQ(back.vertex_labels, mesh.vertex_labels);
  EXPECT_EQ(back.num_faces(), mesh.num_faces());
  const TriangleMesh sub = io::ReadPlyMesh(p2);
  EXPECT_NE(ReadFileHeader(p2).find("format ascii"), std::string::npos);
  size_t grass_faces = 0;
  for (uint8_t l : mesh.face_labels) grass_faces += l == ClassTable::kGrass;
  EXPECT_GT(grass_faces, 0u);
  EXPECT_LT(grass_faces, mesh.num_faces());
  ASSERT_EQ(sub.num_faces(), grass_faces);  // Background faces dropped
  for (const Rgb8& c : sub.face_colors) EXPECT_EQ(c, ClassTable::Color(ClassTable::kGrass));
  for (const auto& v : sub.vertices) EXPECT_LT(v.x(), 0.05f);
}

TEST(Mesher, OptionsCheck) {
  MeshOptions o;
  o.min_weight = -1;
  EXPECT_THROW(o.Check(), Error);
  o.min_weight = 0;
  o.max_crossing_jump = std::nan("");
  EXPECT_THROW(IncrementalMesher{o}, Error);
}

}  // namespace
}  // namespace geosem
