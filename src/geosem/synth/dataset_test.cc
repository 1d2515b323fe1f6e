// Tests of the written dataset, read back through io/: GT depth and poses against the GT point
// cloud, stereo consistency of the images, determinism, and scene dependence.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/synth/synth.h"
#include "geosem/synth/test_util.h"

namespace geosem::synth {
namespace {

using testing::TempDir;

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// One written dataset shared by the tests of this file: scene 1, clear, one rig position, at
// half resolution (the properties tested do not depend on the image size), full 1 cm GT cloud.
class WrittenDataset : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<TempDir>("dataset");
    options_.scene = 1;
    options_.env = "clear";
    options_.frames = 1;
    options_.width = 320;
    options_.height = 240;
    options_.show_progress = false;
    WriteSyntheticDataset(dir_->path(), options_);
  }
  static void TearDownTestSuite() { dir_.reset(); }
  static std::string SeqDir() { return dir_->path() + "/clear_0001"; }

  static std::unique_ptr<TempDir> dir_;
  static SynthOptions options_;
};
std::unique_ptr<TempDir> WrittenDataset::dir_;
SynthOptions WrittenDataset::options_;

TEST_F(WrittenDataset, LayoutIsComplete) {
  const io::Sequence seq = io::Sequence::Open(SeqDir());
  EXPECT_EQ(seq.env(), "clear");
  EXPECT_EQ(seq.scene(), "0001");
  ASSERT_EQ(seq.cameras().size(), 10u);
  for (int c = 0; c < 10; ++c) {
    ASSERT_EQ(seq.frames(c), std::vector<int>{1});
    for (const char* suffix : {io::kImageSuffix, io::kLabelSuffix, io::kCamSuffix, io::kDepthSuffix})
      EXPECT_TRUE(seq.Has(c, 1, suffix)) << c << suffix;
  }
  EXPECT_EQ(seq.StereoPairs().size(), 5u);
  EXPECT_TRUE(std::filesystem::exists(io::GtModelPath(dir_->path(), "0001")));
  const io::CheckReport report = io::CheckDataset(dir_->path(), false);
  EXPECT_TRUE(report.problems.empty()) << report.problems.front();
}

// Back-projecting GT depth with the written pose lands on the GT cloud, with the same label.
TEST_F(WrittenDataset, DepthBackProjectsOntoGtCloudWithSameLabel) {
  const PointCloud cloud = io::ReadPlyPointCloud(io::GtModelPath(dir_->path(), "0001"));
  ASSERT_GT(cloud.size(), 1000000u);
  ASSERT_EQ(cloud.labels.size(), cloud.size());
  for (uint8_t l : cloud.labels) ASSERT_TRUE(l >= 1 && l <= 8) << int(l);
  const io::Sequence seq = io::Sequence::Open(SeqDir());
  // Only GT points near the rig matter: keep those within 15 m to make the tree smaller.
  const View v0 = seq.LoadView(0, 1);
  const Eigen::Vector3f c0 = CameraCenterInWorld(v0.cam_from_world).cast<float>();
  std::vector<Eigen::Vector3f> near;
  std::vector<uint8_t> near_labels;
  for (size_t i = 0; i < cloud.size(); ++i)
    if ((cloud.points[i] - c0).norm() < 15.0f) {
      near.push_back(cloud.points[i]);
      near_labels.push_back(cloud.labels[i]);
    }
  const testing::PointIndex index(near);
  std::vector<double> dist;
  size_t same = 0, total = 0, sky = 0;
  for (int cam = 0; cam < 10; ++cam) {
    const View v = seq.LoadView(cam, 1);
    ASSERT_EQ(v.depth.width(), 320);
    const Rigid3d world_from_cam = v.cam_from_world.Inverse();
    for (int y = 1; y < v.depth.height(); y += 3)
      for (int x = 1; x < v.depth.width(); x += 3) {
        const float d = v.depth(x, y);
        const uint8_t l = v.labels(x, y);
        if (d == 0) {
          EXPECT_EQ(l, ClassTable::kBackground);  // the sky
          ++sky;
          continue;
        }
        if (l == ClassTable::kBackground || d > 15) continue;  // not in the GT cloud
        const Eigen::Vector3d p = world_from_cam * v.camera.Unproject(x, y, d);
        float nd;
        const size_t k = index.Nearest(p.cast<float>(), &nd);
        dist.push_back(nd);
        ++total;
        same += near_labels[k] == l;
      }
  }
  ASSERT_GT(total, 20000u);
  EXPECT_GT(sky, 0u);
  const double med = Median(dist);
  std::printf("back-projection: %zu pixels, median distance to GT cloud %.4f m, same label %.4f\n", total, med,
              double(same) / total);
  EXPECT_LT(med, 0.01);
  EXPECT_GE(double(same) / total, 0.95);
  // A wrong pose must fail: shift the cameras by 5 cm and the distances grow.
  std::vector<double> shifted;
  const View v = seq.LoadView(0, 1);
  const Rigid3d world_from_cam = v.cam_from_world.Inverse();
  for (int y = 2; y < v.depth.height(); y += 4)
    for (int x = 2; x < v.depth.width(); x += 4) {
      const float d = v.depth(x, y);
      if (d == 0 || d > 15 || v.labels(x, y) == ClassTable::kBackground) continue;
      const Eigen::Vector3d p = world_from_cam * v.camera.Unproject(x, y, d) + Eigen::Vector3d(0.05, 0, 0.03);
      float nd;
      index.Nearest(p.cast<float>(), &nd);
      shifted.push_back(nd);
    }
  EXPECT_GT(Median(shifted), 0.015);
}

// The right image warped into the left with GT depth matches the left image wherever the
// point is visible in both (the right camera's own GT depth agrees).
TEST_F(WrittenDataset, RightImageWarpsOntoLeftWithGtDepth) {
  const io::Sequence seq = io::Sequence::Open(SeqDir());
  std::vector<double> diff_true, diff_wrong;
  size_t occluded = 0, visible = 0;
  for (int pair = 0; pair < 5; ++pair) {
    const StereoFrame f = seq.LoadStereo(2 * pair, 1);
    const Rigid3d right_from_left = f.right.cam_from_world * f.left.cam_from_world.Inverse();
    auto sample = [&](const ImageRgb& im, double u, double v, double* out) {
      const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
      if (x0 < 0 || y0 < 0 || x0 + 1 >= im.width() || y0 + 1 >= im.height()) return false;
      const double a = u - x0, b = v - y0;
      for (int k = 0; k < 3; ++k) {
        auto ch = [&](int x, int y) {
          const Rgb8& p = im(x, y);
          return double(k == 0 ? p.r : (k == 1 ? p.g : p.b));
        };
        out[k] = (1 - a) * (1 - b) * ch(x0, y0) + a * (1 - b) * ch(x0 + 1, y0) + (1 - a) * b * ch(x0, y0 + 1) + a * b * ch(x0 + 1, y0 + 1);
      }
      return true;
    };
    for (int y = 2; y < f.left.depth.height() - 2; y += 2)
      for (int x = 2; x < f.left.depth.width() - 2; x += 2) {
        const float d = f.left.depth(x, y);
        // Near points only: there the 3 cm baseline gives disparities of 2+ pixels, so a wrong
        // depth shows (far points barely move between the eyes).
        if (d == 0 || d > 3.0f) continue;
        for (double scale : {1.0, 0.5}) {
          const Eigen::Vector3d pr = right_from_left * f.left.camera.Unproject(x, y, d * scale);
          const Eigen::Vector2d uv = f.right.camera.Project(pr);
          const int xr = static_cast<int>(std::lround(uv.x())), yr = static_cast<int>(std::lround(uv.y()));
          if (xr < 0 || yr < 0 || xr >= f.right.depth.width() || yr >= f.right.depth.height()) continue;
          if (scale == 1.0) {
            // Occlusion test with the right camera's GT depth.
            if (std::abs(f.right.depth(xr, yr) - pr.z()) > 0.02 * pr.z()) {
              ++occluded;
              break;
            }
            ++visible;
          }
          double c[3];
          if (!sample(f.right.rgb, uv.x(), uv.y(), c)) continue;
          const Rgb8 l = f.left.rgb(x, y);
          const double e = (std::abs(c[0] - l.r) + std::abs(c[1] - l.g) + std::abs(c[2] - l.b)) / 3;
          (scale == 1.0 ? diff_true : diff_wrong).push_back(e);
        }
      }
  }
  ASSERT_GT(visible, 5000u);
  const double med_true = Median(diff_true), med_wrong = Median(diff_wrong);
  std::printf("stereo warp: %zu visible, %zu occluded; median |diff| %.2f with GT depth, %.2f with 0.5 x depth\n",
              visible, occluded, med_true, med_wrong);
  EXPECT_LT(med_true, 6.0);
  EXPECT_GT(med_wrong, 1.5 * med_true);
  EXPECT_LT(double(occluded) / (occluded + visible), 0.1);
}

// Same options give byte-identical files, whatever the thread count; another scene differs.
TEST(SynthDeterminism, SameOptionsGiveIdenticalFilesAndScenesDiffer) {
  TempDir a("det_a"), b("det_b"), c("det_c");
  SynthOptions o;
  o.scene = 7;
  o.env = "sunset";
  o.frames = 1;
  o.width = 128;
  o.height = 96;
  o.gt_spacing_m = 0.05;
  o.show_progress = false;
  o.threads = 1;
  WriteSyntheticDataset(a.path(), o);
  o.threads = 2;
  WriteSyntheticDataset(b.path(), o);
  size_t files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(a.path())) {
    if (!e.is_regular_file()) continue;
    const std::string rel = std::filesystem::relative(e.path(), a.path()).string();
    const auto bytes_a = testing::ReadBytes(e.path().string());
    const auto bytes_b = testing::ReadBytes(b.path() + "/" + rel);
    ASSERT_FALSE(bytes_a.empty()) << rel;
    EXPECT_TRUE(bytes_a == bytes_b) << rel << " differs between 1 and 2 threads";
    ++files;
  }
  EXPECT_EQ(files, 10u * 4 + 1);
  // The in-memory renders equal the written files.
  const auto views = RenderSyntheticViews(o);
  ASSERT_EQ(views.size(), 10u);
  const io::Sequence seq_a = io::Sequence::Open(a.path() + "/sunset_0007");
  for (const auto& v : views) {
    const View w = seq_a.LoadView(v.cam, v.frame);
    EXPECT_TRUE(w.rgb == v.rgb) << v.cam;
    EXPECT_TRUE(w.labels == v.labels) << v.cam;
    EXPECT_TRUE(w.depth == v.depth) << v.cam;
    EXPECT_LT(w.cam_from_world.rotation.angularDistance(v.cam_from_world.rotation), 1e-6);
    EXPECT_LT((w.cam_from_world.translation - v.cam_from_world.translation).norm(), 1e-6);
  }
  // Another scene: different images, labels and GT cloud.
  o.scene = 8;
  WriteSyntheticDataset(c.path(), o);
  const View va = io::Sequence::Open(a.path() + "/sunset_0007").LoadView(0, 1);
  const View vc = io::Sequence::Open(c.path() + "/sunset_0008").LoadView(0, 1);
  size_t label_diff = 0;
  for (size_t i = 0; i < va.labels.size(); ++i) label_diff += va.labels.data()[i] != vc.labels.data()[i];
  EXPECT_GT(label_diff, va.labels.size() / 10);
  EXPECT_FALSE(va.rgb == vc.rgb);
  const PointCloud ga = io::ReadPlyPointCloud(io::GtModelPath(a.path(), "0007"));
  const PointCloud gc = io::ReadPlyPointCloud(io::GtModelPath(c.path(), "0008"));
  EXPECT_NE(ga.size(), gc.size());
}

TEST(SynthOptionsCheck, BadInputThrows) {
  SynthOptions o;
  o.env = "foggy";
  EXPECT_THROW(o.Check(), Error);
  try {
    o.Check();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("twilight"), std::string::npos) << e.what();
  }
  o = SynthOptions();
  o.frames = 0;
  EXPECT_THROW(o.Check(), Error);
  o = SynthOptions();
  o.baseline_m = -1;
  EXPECT_THROW(o.Check(), Error);
  o = SynthOptions();
  o.show_progress = false;
  EXPECT_THROW(WriteSyntheticDataset("/proc/geosem_cannot_write_here", o), Error);
}

}  // namespace
}  // namespace geosem::synth
