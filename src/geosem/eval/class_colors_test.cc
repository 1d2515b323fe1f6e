#include "geosem/eval/class_colors.h"

#include <gtest/gtest.h>

#include <string>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/eval/test_util.h"
#include "geosem/io/ply.h"

namespace geosem::eval {
namespace {

using testing::GridPlane;

TEST(ClassColors, EveryClassColourMapsBackToItsId) {
  for (const ClassInfo& c : ClassTable::All()) EXPECT_EQ(ClassTable::IdFromColor(c.color), c.id) << c.name;
  // Off by one in one channel is not a class colour: the match is exact.
  Rgb8 grass = ClassTable::Color(ClassTable::kGrass);
  ++grass.g;
  EXPECT_EQ(ClassTable::IdFromColor(grass), -1);
  EXPECT_EQ(ClassTable::IdFromColor(Rgb8{255, 255, 255}), -1);
}

TEST(ClassColors, FaceAndVertexColoursBecomeLabels) {
  TriangleMesh m = GridPlane(0, 1, 0, 1, 0, 4);
  for (size_t f = 0; f < m.faces.size(); ++f) m.face_colors.push_back(ClassTable::Color(1 + f % 8));
  TriangleMesh faces = m;
  EXPECT_EQ(LabelsFromClassColors(&faces), LabelSource::kFaceColors);
  ASSERT_EQ(faces.face_labels.size(), m.faces.size());
  for (size_t f = 0; f < m.faces.size(); ++f) EXPECT_EQ(faces.face_labels[f], 1 + f % 8);
  EXPECT_TRUE(faces.vertex_labels.empty());

  TriangleMesh verts = GridPlane(0, 1, 0, 1, 0, 4);
  for (size_t v = 0; v < verts.vertices.size(); ++v) verts.vertex_colors.push_back(ClassTable::Color(v % 10));
  EXPECT_EQ(LabelsFromClassColors(&verts, "v.ply"), LabelSource::kVertexColors);
  ASSERT_EQ(verts.vertex_labels.size(), verts.vertices.size());
  for (size_t v = 0; v < verts.vertices.size(); ++v) EXPECT_EQ(verts.vertex_labels[v], v % 10);

  // Existing labels win over colours, and nothing is changed.
  TriangleMesh labelled = m;
  labelled.vertex_labels.assign(labelled.vertices.size(), 3);
  labelled.face_colors[0] = Rgb8{1, 2, 3};  // would be an error if it were read
  EXPECT_EQ(LabelsFromClassColors(&labelled), LabelSource::kVertexLabels);
  EXPECT_TRUE(labelled.face_labels.empty());
  TriangleMesh bare = GridPlane(0, 1, 0, 1, 0, 2);
  EXPECT_EQ(LabelsFromClassColors(&bare), LabelSource::kNone);
  EXPECT_TRUE(bare.face_labels.empty() && bare.vertex_labels.empty());
  EXPECT_STREQ(LabelSourceName(LabelSource::kFaceColors), "face colour");
}

TEST(ClassColors, UnknownColourNamesFileFaceAndColour) {
  TriangleMesh m = GridPlane(0, 1, 0, 1, 0, 3);
  m.face_colors.assign(m.faces.size(), ClassTable::Color(ClassTable::kHedge));
  m.face_colors[5] = Rgb8{12, 34, 56};
  try {
    LabelsFromClassColors(&m, "OUT/submission.ply");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("OUT/submission.ply"), std::string::npos) << msg;
    EXPECT_NE(msg.find("face 5 "), std::string::npos) << msg;
    EXPECT_NE(msg.find("(12,34,56)"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  TriangleMesh v = GridPlane(0, 1, 0, 1, 0, 3);
  v.vertex_colors.assign(v.vertices.size(), ClassTable::Color(ClassTable::kTree));
  v.vertex_colors.back() = Rgb8{200, 200, 200};
  try {
    LabelsFromClassColors(&v, "cloud.ply");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("vertex " + std::to_string(v.vertices.size() - 1)),
              std::string::npos);
  }
  TriangleMesh short_colors = GridPlane(0, 1, 0, 1, 0, 3);
  short_colors.face_colors.assign(short_colors.faces.size() - 1, ClassTable::Color(1));
  EXPECT_THROW(LabelsFromClassColors(&short_colors), Error);
}

TEST(ClassColors, SubmissionFormatPlyRoundTrip) {
  // The 3DRMS submission layout: ASCII PLY, per-face colour, no label property.
  TriangleMesh m = GridPlane(0, 2, 0, 1, 0.5f, 6);
  std::vector<uint8_t> want;
  for (size_t f = 0; f < m.faces.size(); ++f) {
    want.push_back(static_cast<uint8_t>(1 + (f * 7) % 8));
    m.face_colors.push_back(ClassTable::Color(want.back()));
  }
  testing::TempDir dir("class_colors");
  io::PlyWriteOptions o;
  o.format = io::PlyFormat::kAscii;
  io::WritePlyMesh(dir / "submission.ply", m, o);
  TriangleMesh back = io::ReadPlyMesh(dir / "submission.ply");
  ASSERT_TRUE(back.face_labels.empty());
  ASSERT_TRUE(back.vertex_labels.empty());
  EXPECT_EQ(LabelsFromClassColors(&back, dir / "submission.ply"), LabelSource::kFaceColors);
  EXPECT_EQ(back.face_labels, want);
}

}  // namespace
}  // namespace geosem::eval
