#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "geosem/core/camera.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/pose.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"

namespace geosem {

TEST(Camera, ProjectUnprojectRoundTrip) {
  PinholeCamera cam(500, 510, 319.5, 239.5, 640, 480);
  const Eigen::Vector3d p(0.3, -0.2, 4.0);
  const Eigen::Vector2d uv = cam.Project(p);
  const Eigen::Vector3d q = cam.Unproject(uv.x(), uv.y(), 4.0);
  EXPECT_LT((p - q).norm(), 1e-12);
}

TEST(Camera, FovGivesExpectedFocal) {
  auto cam = PinholeCamera::FromHorizontalFov(M_PI / 2, 640, 480);
  EXPECT_NEAR(cam.fx, 320.0, 1e-9);  // tan(45deg) = 1
  EXPECT_THROW(PinholeCamera(0, 1, 0, 0, 10, 10).Check("x"), Error);
}

TEST(Pose, InverseAndComposition) {
  const Rigid3d a = Rigid3d::FromWxyz(0.9, 0.1, -0.3, 0.2, Eigen::Vector3d(1, 2, 3), "t", 0.1);
  const Rigid3d id = a * a.Inverse();
  EXPECT_LT((id.R() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_LT(id.translation.norm(), 1e-12);
  const Eigen::Vector3d p(0.5, -1, 2);
  EXPECT_LT((a.Inverse() * (a * p) - p).norm(), 1e-12);
}

TEST(Pose, RejectsNonUnitQuaternionWithFileName) {
  try {
    Rigid3d::FromWxyz(1, 1, 0, 0, Eigen::Vector3d::Zero(), "cam.txt");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cam.txt"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("not unit"), std::string::npos);
  }
  Eigen::Matrix3d shear = Eigen::Matrix3d::Identity();
  shear(0, 1) = 0.1;
  EXPECT_THROW(Rigid3d::FromMatrix(shear, Eigen::Vector3d::Zero(), "pose"), Error);
}

TEST(Pose, StereoBaselineProblemAcceptsSidewaysPairsOnly) {
  // A rig looking along +y from (1, 2, 1.5); the right camera 12 cm to its right, then moved.
  const Eigen::Vector3d eye(1, 2, 1.5), ahead(0, 1, 0), right_dir(1, 0, 0);
  const Rigid3d left = LookAt(eye, eye + ahead);
  auto at = [&](const Eigen::Vector3d& c) { return LookAt(c, c + ahead); };
  EXPECT_EQ(StereoBaselineProblem(left, at(eye + 0.12 * right_dir)), "");
  EXPECT_EQ(StereoBaselineProblem(left, at(eye - 0.12 * right_dir)), "");  // swapped sides: still a pair
  EXPECT_NE(StereoBaselineProblem(left, at(eye + 0.3 * ahead)).find("mostly along the optical axis"), std::string::npos);
  EXPECT_NE(StereoBaselineProblem(left, at(eye + 0.12 * Eigen::Vector3d::UnitZ())).find("mostly vertical"),
            std::string::npos);
  EXPECT_NE(StereoBaselineProblem(left, left).find("the two cameras coincide"), std::string::npos);
}

TEST(Pose, LookAtPointsOpticalAxisAtTarget) {
  const Eigen::Vector3d eye(1, 2, 0.6), target(5, 3, 0.2);
  const Rigid3d cam_from_world = LookAt(eye, target);
  const Eigen::Vector3d t_in_cam = cam_from_world * target;
  EXPECT_NEAR(t_in_cam.x(), 0, 1e-9);
  EXPECT_NEAR(t_in_cam.y(), 0, 1e-9);
  EXPECT_NEAR(t_in_cam.z(), (target - eye).norm(), 1e-9);
  // World up (z) appears as image up (-y) for a point above the target.
  EXPECT_LT((cam_from_world * (target + Eigen::Vector3d(0, 0, 1))).y(), 0);
  EXPECT_LT((CameraCenterInWorld(cam_from_world) - eye).norm(), 1e-12);
}

TEST(ClassTable, MatchesCalibrationFiles) {
  // colors.yaml: Grass [0, 0.8, 0], Rose [0.9, 0, 0], Pavement [0.7, 0.8, 0.9].
  EXPECT_EQ(ClassTable::Color(ClassTable::kGrass), (Rgb8{0, 204, 0}));
  EXPECT_EQ(ClassTable::Color(ClassTable::kRose), (Rgb8{230, 0, 0}));
  EXPECT_EQ(ClassTable::Color(ClassTable::kPavement), (Rgb8{179, 204, 230}));
  EXPECT_STREQ(ClassTable::Name(8), "Tree");
  EXPECT_EQ(ClassTable::IdFromName("background"), 9);
  EXPECT_THROW(ClassTable::IdFromName("lava"), Error);
  EXPECT_EQ(ClassTable::ToChallengeId(11), 9);
  EXPECT_EQ(ClassTable::ToChallengeId(5), 5);
  // Every name in labels.yaml appears with its id.
  std::ifstream in(std::string(GEOSEM_SHARED_DATA) + "/3drms/calibration/labels.yaml");
  ASSERT_TRUE(in.good());
  std::string line;
  int found = 0;
  while (std::getline(in, line)) {
    for (const auto& c : ClassTable::All()) {
      const std::string key = std::string("  ") + c.name + ":";
      if (line.rfind(key, 0) == 0) {
        EXPECT_EQ(std::stoi(line.substr(key.size())), c.id) << c.name;
        ++found;
      }
    }
  }
  EXPECT_EQ(found, ClassTable::kNumIds);
}

TEST(Fs, AtomicWriteLeavesOldFileOnFailure) {
  const std::string dir = ::testing::TempDir() + "/geosem_fs_test";
  EnsureDirectory(dir);
  const std::string path = dir + "/a.txt";
  WriteFileAtomic(path, "old", 3);
  EXPECT_THROW(WriteFileAtomic(path, [](std::ostream& o) {
                 o << "partial";
                 Fail("boom");
               }),
               Error);
  EXPECT_EQ(ReadFileText(path), "old");
  for (auto& e : std::filesystem::directory_iterator(dir)) EXPECT_EQ(e.path().filename(), "a.txt");
  EXPECT_THROW(ReadFileBytes(dir + "/missing.bin"), Error);
}

TEST(Timing, MedianAndSummary) {
  EXPECT_DOUBLE_EQ(Median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(Median({4, 1, 2, 3}), 2.5);
  Timers t;
  t.Add("x", 1);
  t.Add("x", 3);
  EXPECT_EQ(t.Summary()["x"].count, 2u);
  EXPECT_DOUBLE_EQ(t.Summary()["x"].total_ms, 4);
}

TEST(Progress, FormatsRateAndEta) {
  const std::string s = Progress::Format(10, 40, 5.0, "frames");
  EXPECT_NE(s.find("10/40 frames"), std::string::npos);
  EXPECT_NE(s.find("2.00 frames/s"), std::string::npos);
  EXPECT_NE(s.find("eta 15s"), std::string::npos);
}

}  // namespace geosem
