#include "geosem/io/ply.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "geosem/core/fs.h"
#include "geosem/io/test_util.h"

namespace geosem::io {
namespace {
using testing::ExpectErrorNaming;
using testing::TempDir;
using testing::WriteText;

PointCloud RandomCloud(size_t n, unsigned seed, bool all_attributes) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-20.f, 20.f);
  PointCloud c;
  for (size_t i = 0; i < n; ++i) {
    c.points.emplace_back(u(rng), u(rng), u(rng) * 1e-3f);
    if (all_attributes) {
      c.colors.push_back(Rgb8{uint8_t(rng()), uint8_t(rng()), uint8_t(rng())});
      c.labels.push_back(uint8_t(rng() % 12));
      c.normals.push_back(Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized());
      c.scalars.push_back(u(rng) * 1e5f);
    }
  }
  return c;
}

TriangleMesh RandomMesh(size_t nv, size_t nf, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-5.f, 5.f);
  TriangleMesh m;
  for (size_t i = 0; i < nv; ++i) {
    m.vertices.emplace_back(u(rng), u(rng), u(rng));
    m.vertex_colors.push_back(Rgb8{uint8_t(rng()), uint8_t(rng()), uint8_t(rng())});
    m.vertex_labels.push_back(uint8_t(rng() % 10));
  }
  for (size_t f = 0; f < nf; ++f) {
    m.faces.emplace_back(int(rng() % nv), int(rng() % nv), int(rng() % nv));
    m.face_colors.push_back(Rgb8{uint8_t(rng()), uint8_t(rng()), uint8_t(rng())});
    m.face_labels.push_back(uint8_t(rng() % 10));
  }
  return m;
}

void ExpectSameCloud(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) ASSERT_EQ(a.points[i], b.points[i]) << i;
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(a.labels, b.labels);
  ASSERT_EQ(a.normals.size(), b.normals.size());
  for (size_t i = 0; i < a.normals.size(); ++i) ASSERT_EQ(a.normals[i], b.normals[i]) << i;
  EXPECT_EQ(a.scalars, b.scalars);
}

void ExpectSameMesh(const TriangleMesh& a, const TriangleMesh& b) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  for (size_t i = 0; i < a.vertices.size(); ++i) ASSERT_EQ(a.vertices[i], b.vertices[i]) << i;
  EXPECT_EQ(a.vertex_colors, b.vertex_colors);
  EXPECT_EQ(a.vertex_labels, b.vertex_labels);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.face_colors, b.face_colors);
  EXPECT_EQ(a.face_labels, b.face_labels);
}

std::string Header(const std::string& path) {
  const std::string s = ReadFileText(path);
  return s.substr(0, s.find("end_header"));
}

TEST(Ply, PointCloudRoundTripBinaryAndAsciiExact) {
  TempDir dir("ply_cloud");
  const PointCloud c = RandomCloud(500, 1, true);
  for (PlyFormat f : {PlyFormat::kBinaryLittleEndian, PlyFormat::kAscii}) {
    const std::string path = dir / (f == PlyFormat::kAscii ? "a.ply" : "b.ply");
    PlyWriteOptions o;
    o.format = f;
    o.scalar_property = "error";
    WritePlyPointCloud(path, c, o);
    ExpectSameCloud(ReadPlyPointCloud(path), c);
    const std::string h = Header(path);
    EXPECT_NE(h.find(f == PlyFormat::kAscii ? "format ascii" : "format binary_little_endian"), std::string::npos);
    EXPECT_NE(h.find("property float error"), std::string::npos);
    EXPECT_NE(h.find("property uchar label"), std::string::npos);
  }
  // Points only.
  const PointCloud bare = RandomCloud(10, 2, false);
  WritePlyPointCloud(dir / "bare.ply", bare);
  ExpectSameCloud(ReadPlyPointCloud(dir / "bare.ply"), bare);
}

TEST(Ply, MeshRoundTripWithFaceColoursAndLabels) {
  TempDir dir("ply_mesh");
  const TriangleMesh m = RandomMesh(100, 250, 3);
  for (PlyFormat f : {PlyFormat::kBinaryLittleEndian, PlyFormat::kAscii}) {
    const std::string path = dir / (f == PlyFormat::kAscii ? "a.ply" : "b.ply");
    PlyWriteOptions o;
    o.format = f;
    WritePlyMesh(path, m, o);
    ExpectSameMesh(ReadPlyMesh(path), m);
  }
  // ASCII with per-face colour only (the 3DRMS submission format): one face line is
  // "3 i j k r g b".
  TriangleMesh sub;
  sub.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  sub.faces = {{0, 1, 2}};
  sub.face_colors = {{10, 20, 30}};
  PlyWriteOptions o;
  o.format = PlyFormat::kAscii;
  WritePlyMesh(dir / "sub.ply", sub, o);
  const std::string text = ReadFileText(dir / "sub.ply");
  EXPECT_NE(text.find("element face 1\nproperty list uchar int vertex_indices\nproperty uchar red\n"
                      "property uchar green\nproperty uchar blue\nend_header\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("\n3 0 1 2 10 20 30\n"), std::string::npos) << text;
  ExpectSameMesh(ReadPlyMesh(dir / "sub.ply"), sub);
  // A mesh read as a point cloud keeps the vertices.
  const PointCloud pc = ReadPlyPointCloud(dir / "b.ply");
  EXPECT_EQ(pc.points.size(), m.vertices.size());
  EXPECT_EQ(pc.labels, m.vertex_labels);
}

TEST(Ply, BinaryLayoutDecodedByHand) {
  TempDir dir("ply_layout");
  TriangleMesh m;
  m.vertices = {{1.5f, -2.f, 3.25f}, {0, 0, 0}, {1, 1, 1}};
  m.vertex_colors = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}};
  m.vertex_labels = {5, 6, 7};
  m.faces = {{2, 1, 0}};
  WritePlyMesh(dir / "m.ply", m);
  const auto b = testing::Bytes(dir / "m.ply");
  const std::string s(b.begin(), b.end());
  const size_t body = s.find("end_header\n") + 11;
  ASSERT_EQ(b.size(), body + 3 * (12 + 3 + 1) + (1 + 12));
  auto f32 = [&](size_t off) {
    const uint32_t u = uint32_t(b[off]) | uint32_t(b[off + 1]) << 8 | uint32_t(b[off + 2]) << 16 |
                       uint32_t(b[off + 3]) << 24;
    float f;
    std::memcpy(&f, &u, 4);
    return f;
  };
  EXPECT_EQ(f32(body), 1.5f);
  EXPECT_EQ(f32(body + 4), -2.f);
  EXPECT_EQ(f32(body + 8), 3.25f);
  EXPECT_EQ(b[body + 12], 1);
  EXPECT_EQ(b[body + 15], 5);  // label
  const size_t face = body + 3 * 16;
  EXPECT_EQ(b[face], 3);
  EXPECT_EQ(b[face + 1], 2);  // little-endian int 2
  EXPECT_EQ(b[face + 5], 1);
  EXPECT_EQ(b[face + 9], 0);
}

TEST(Ply, RdmsScalarSLabelsAsFloat) {
  TempDir dir("ply_scalar_s");
  PointCloud c = RandomCloud(50, 4, false);
  for (size_t i = 0; i < c.size(); ++i) c.labels.push_back(uint8_t(i % 10));
  PlyWriteOptions o;
  o.label_property = "scalar_s";
  WritePlyPointCloud(dir / "gt.ply", c, o);
  EXPECT_NE(Header(dir / "gt.ply").find("property float scalar_s"), std::string::npos);
  EXPECT_EQ(ReadPlyPointCloud(dir / "gt.ply").labels, c.labels);
}

TEST(Ply, HandWrittenAsciiWithQuadsOtherTypesAndExtraElements) {
  TempDir dir("ply_ascii");
  const std::string path = dir / "q.ply";
  testing::WriteText(path,
                     "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\n"
                     "element vertex 5\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\n"
                     "property float red\r\nproperty float green\r\nproperty float blue\r\nproperty float alpha\r\n"
                     "property int class\r\nproperty short quality\r\n"
                     "element face 2\r\nproperty list int uint vertex_index\r\nproperty int label\r\n"
                     "element edge 1\r\nproperty list uchar int vertex_indices\r\n"
                     "end_header\r\n"
                     "0 0 0 1 0 0.5 1 3 -7\r\n1 0 0 0 1 0 1 4 8\r\n1 1 0 0 0 1 1 5 9\r\n0 1 0 0 0 0 1 6 10\r\n"
                     "0.5 0.5 +1e-1 1 1 1 1 11 11\r\n"
                     "4 0 1 2 3 2\r\n3 4 3 2 8\r\n"
                     "2 0 4\r\n");
  const TriangleMesh m = ReadPlyMesh(path);
  ASSERT_EQ(m.vertices.size(), 5u);
  EXPECT_FLOAT_EQ(m.vertices[4].z(), 0.1f);
  EXPECT_EQ(m.vertex_colors[0], (Rgb8{255, 0, 128}));  // float colours are 0..1
  EXPECT_EQ(m.vertex_labels, (std::vector<uint8_t>{3, 4, 5, 6, 11}));
  // The quad is fan-triangulated into (0,1,2), (0,2,3); the face label repeats.
  ASSERT_EQ(m.faces.size(), 3u);
  EXPECT_EQ(m.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.faces[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(m.faces[2], Eigen::Vector3i(4, 3, 2));
  EXPECT_EQ(m.face_labels, (std::vector<uint8_t>{2, 2, 8}));
  EXPECT_TRUE(m.face_colors.empty());
  // The first unnamed vertex property (quality) is the scalar.
  const PointCloud c = ReadPlyPointCloud(path);
  EXPECT_EQ(c.scalars, (std::vector<float>{-7, 8, 9, 10, 11}));
  EXPECT_TRUE(c.normals.empty());
}

void PutBE(std::vector<uint8_t>* b, const void* v, size_t n) {
  const uint8_t* p = static_cast<const uint8_t*>(v);
  for (size_t i = 0; i < n; ++i) b->push_back(p[n - 1 - i]);  // host is little-endian (x86/arm)
}

TEST(Ply, HandWrittenBinaryBigEndian) {
  TempDir dir("ply_be");
  const std::string h =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty ushort label\n"
      "element face 1\nproperty list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\n"
      "property uchar blue\nend_header\n";
  std::vector<uint8_t> b(h.begin(), h.end());
  for (int i = 0; i < 3; ++i) {
    for (float f : {float(i), 2.f * i, -1.f, 0.f, 0.f, 1.f}) PutBE(&b, &f, 4);
    b.insert(b.end(), {uint8_t(10 * i), uint8_t(20 * i), uint8_t(30 * i)});
    const uint16_t label = uint16_t(i + 1);
    PutBE(&b, &label, 2);
  }
  b.push_back(3);
  for (int idx : {0, 1, 2}) PutBE(&b, &idx, 4);
  b.insert(b.end(), {200, 100, 50});
  testing::WriteBytes(dir / "be.ply", b);
  const PointCloud c = ReadPlyPointCloud(dir / "be.ply");
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.points[2], Eigen::Vector3f(2, 4, -1));
  EXPECT_EQ(c.normals[1], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(c.colors[2], (Rgb8{20, 40, 60}));
  EXPECT_EQ(c.labels, (std::vector<uint8_t>{1, 2, 3}));
  const TriangleMesh m = ReadPlyMesh(dir / "be.ply");
  EXPECT_EQ(m.faces, (std::vector<Eigen::Vector3i>{{0, 1, 2}}));
  EXPECT_EQ(m.face_colors, (std::vector<Rgb8>{{200, 100, 50}}));
}

TEST(Ply, BadInputNamesTheFile) {
  TempDir dir("ply_bad");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "missing.ply"); }, dir / "missing.ply", "cannot open");
  testing::WriteText(dir / "notply.ply", "OFF\n3 1 0\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "notply.ply"); }, dir / "notply.ply", "not a PLY");
  testing::WriteText(dir / "noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "noend.ply"); }, dir / "noend.ply", "end_header");
  testing::WriteText(dir / "type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n1\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "type.ply"); }, dir / "type.ply", "float128");
  testing::WriteText(dir / "fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "fmt.ply"); }, dir / "fmt.ply", "format");
  testing::WriteText(dir / "noxyz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float u\nend_header\n1\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "noxyz.ply"); }, dir / "noxyz.ply", "x, y, z");
  testing::WriteText(dir / "nan.ply",
                     "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                     "property float z\nend_header\n1 abc 3\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "nan.ply"); }, dir / "nan.ply", "not a number");
  testing::WriteText(dir / "lab.ply",
                     "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                     "property float z\nproperty int label\nend_header\n1 2 3 300\n");
  ExpectErrorNaming([&] { ReadPlyPointCloud(dir / "lab.ply"); }, dir / "lab.ply", "label");

  // A header that promises far more data than the file has: an error, not a huge allocation.
  testing::WriteText(dir / "huge.ply",
                     "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\n"
                     "property float y\nproperty float z\nend_header\n0123456789ab");
  ExpectErrorNaming([&] { ReadPlyPointCloud(dir / "huge.ply"); }, dir / "huge.ply", "truncated");

  // Truncated binary body, at several cut points.
  const TriangleMesh m = RandomMesh(40, 60, 5);
  WritePlyMesh(dir / "full.ply", m);
  const size_t n = testing::Bytes(dir / "full.ply").size();
  for (size_t keep : {n - 1, n - 60 * 13 / 2, n - 60 * 13 - 100}) {
    const std::string cut = dir / ("cut" + std::to_string(keep) + ".ply");
    testing::WriteBytes(cut, testing::Bytes(dir / "full.ply"));
    testing::Truncate(cut, keep);
    ExpectErrorNaming([&] { ReadPlyMesh(cut); }, cut, "truncated");
  }
  // Truncated ASCII body.
  PlyWriteOptions ascii;
  ascii.format = PlyFormat::kAscii;
  WritePlyMesh(dir / "fulla.ply", m, ascii);
  testing::Truncate(dir / "fulla.ply", testing::Bytes(dir / "fulla.ply").size() - 40);
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "fulla.ply"); }, dir / "fulla.ply", "truncated");

  // Face index out of range (binary and ASCII).
  testing::WriteText(dir / "range.ply",
                     "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                     "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                     "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "range.ply"); }, dir / "range.ply", "out of range");
  testing::WriteText(dir / "neg.ply",
                     "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                     "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                     "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "neg.ply"); }, dir / "neg.ply", "out of range");
  TriangleMesh bad = m;
  WritePlyMesh(dir / "range_b.ply", bad);
  auto bytes = testing::Bytes(dir / "range_b.ply");
  // Last face: count(1) i(4) j(4) k(4) r g b label -> k starts 8 bytes before the end.
  const size_t k = bytes.size() - 4 - 4;
  bytes[k] = 40, bytes[k + 1] = 0, bytes[k + 2] = 0, bytes[k + 3] = 0;  // index 40 of 40 vertices
  testing::WriteBytes(dir / "range_b.ply", bytes);
  ExpectErrorNaming([&] { ReadPlyMesh(dir / "range_b.ply"); }, dir / "range_b.ply", "out of range");
}

TEST(Ply, FailedWriteLeavesNoFile) {
  TempDir dir("ply_fail");
  TriangleMesh m = RandomMesh(5, 3, 6);
  WritePlyMesh(dir / "m.ply", m);
  const auto before = testing::Bytes(dir / "m.ply");
  TriangleMesh broken = RandomMesh(8, 4, 7);
  broken.faces[2] = Eigen::Vector3i(0, 1, 8);
  ExpectErrorNaming([&] { WritePlyMesh(dir / "m.ply", broken); }, dir / "m.ply", "out of range");
  broken = RandomMesh(8, 4, 7);
  broken.vertex_labels.pop_back();
  ExpectErrorNaming([&] { WritePlyMesh(dir / "m.ply", broken); }, dir / "m.ply", "labels");
  EXPECT_EQ(testing::Bytes(dir / "m.ply"), before);
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"m.ply"});
  ExpectErrorNaming([&] { WritePlyMesh(dir / "no/dir/m.ply", m); }, dir / "no/dir/m.ply", "cannot write");
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"m.ply"});
}

TEST(Ply, ElementWithoutPropertiesAndAHugeCountIsSkippedAtOnce) {
  // Regression (fuzz_ply timeout): an element with no property and a count of 6e18 was iterated.
  TempDir dir("ply_empty_element");
  for (const std::string fmt : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    const std::string p = dir.path() + "/e_" + fmt + ".ply";
    std::string body = "ply\nformat " + fmt + " 1.0\nelement junk 6148914691236517206\nelement vertex 1\n"
                       "property float x\nproperty float y\nproperty float z\nend_header\n";
    if (fmt == "ascii") {
      body += "1 2 3\n";
    } else {
      const float v[3] = {1, 2, 3};
      for (float f : v) {
        uint32_t u;
        std::memcpy(&u, &f, 4);
        for (int b = 0; b < 4; ++b)
          body.push_back(static_cast<char>(fmt == "binary_big_endian" ? (u >> (24 - 8 * b)) & 0xff : (u >> (8 * b)) & 0xff));
      }
    }
    WriteText(p, body);
    const PointCloud c = ReadPlyPointCloud(p);
    ASSERT_EQ(c.points.size(), 1u) << fmt;
    EXPECT_EQ(c.points[0].z(), 3.0f) << fmt;
  }
}

}  // namespace
}  // namespace geosem::io
