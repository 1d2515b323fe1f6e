#include "geosem/io/rdms.h"

#include <gtest/gtest.h>

#include <sys/resource.h>

#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/fs.h"
#include "geosem/io/ply.h"
#include "geosem/io/png.h"
#include "geosem/io/test_util.h"

namespace geosem::io {
namespace {
using testing::ExpectErrorNaming;
using testing::SharedData;
using testing::TempDir;
namespace fs = std::filesystem;

TEST(Rdms, NamesAndPaths) {
  EXPECT_EQ(FrameStem(3, 12), "vcam_3_f00012");
  EXPECT_EQ(FrameStem(0, 123456), "vcam_0_f123456");
  EXPECT_EQ(FramePath("/d/clear_0001", 7, 5, kDepthSuffix), "/d/clear_0001/vcam_7/vcam_7_f00005_dmap.bin");
  EXPECT_EQ(GtModelPath("/d", "0001"), "/d/model_10mm_0001.ply");
  EXPECT_EQ(Environments().size(), 5u);
  for (const auto& e : Environments()) EXPECT_NO_THROW(CheckEnvironment(e));
  try {
    CheckEnvironment("foggy");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("foggy"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("twilight"), std::string::npos);
  }
}

Rigid3d RandomPose(std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond q(n(*rng), n(*rng), n(*rng), n(*rng));
  q.normalize();
  return Rigid3d(q, Eigen::Vector3d(n(*rng) * 5, n(*rng) * 5, n(*rng)));
}

TEST(Rdms, CamTxtRoundTripsExactly) {
  TempDir dir("cam_rt");
  std::mt19937 rng(7);
  for (int i = 0; i < 50; ++i) {
    const PinholeCamera cam(457.123456789012345 + i, 458.9876543210987, 319.5 + 1e-9 * i, 239.25, 640, 480);
    const Rigid3d pose = RandomPose(&rng);
    const std::string path = dir / "c.txt";
    WriteCamTxt(path, cam, pose);
    const CamFile back = ReadCamTxt(path, 640, 480);
    EXPECT_EQ(back.camera, cam);
    EXPECT_EQ(back.cam_from_world.rotation.coeffs(), pose.rotation.coeffs()) << i;
    EXPECT_EQ(back.cam_from_world.translation, pose.translation) << i;
    // Independent parse with strtod: 11 numbers in the documented order.
    std::istringstream in(ReadFileText(path));
    std::vector<double> v;
    std::string tok;
    while (in >> tok) v.push_back(std::strtod(tok.c_str(), nullptr));
    ASSERT_EQ(v.size(), 11u);
    EXPECT_EQ(v[0], cam.fx);
    EXPECT_EQ(v[3], cam.cy);
    EXPECT_EQ(v[4], pose.rotation.w());
    EXPECT_EQ(v[7], pose.rotation.z());
    EXPECT_EQ(v[10], pose.translation.z());
  }
  // The file is cam_from_world: a world point maps to the camera with R(q) x + t.
  testing::WriteText(dir / "rot.txt", "500 500 320 240 0.7071067811865476 0 0 0.7071067811865476 1 2 3\n");
  const CamFile c = ReadCamTxt(dir / "rot.txt", 640, 480);
  const Eigen::Vector3d p = c.cam_from_world * Eigen::Vector3d(1, 0, 0);  // 90 deg about z: x -> y
  EXPECT_NEAR(p.x(), 1, 1e-12);
  EXPECT_NEAR(p.y(), 3, 1e-12);
  EXPECT_NEAR(p.z(), 3, 1e-12);
  EXPECT_EQ(c.camera.width, 640);
  // A slightly non-unit quaternion (within 1e-3) is accepted and normalised.
  testing::WriteText(dir / "near.txt", "500 500 320 240 1.0005 0 0 0 0 0 0");
  EXPECT_NEAR(ReadCamTxt(dir / "near.txt", 640, 480).cam_from_world.rotation.norm(), 1.0, 1e-15);
}

TEST(Rdms, CamTxtBadInputNamesTheFile) {
  TempDir dir("cam_bad");
  const std::string p = dir / "vcam_0_f00001_cam.txt";
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "cannot open");
  testing::WriteText(p, "500 500 320 240 1 0 0 0 0 0\n");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "found 10");
  testing::WriteText(p, "500 500 320 240 1 0 0 0 0 0 0 1\n");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "found 12");
  testing::WriteText(p, "500 500 320 240 0.9 0.1 0 0 0 0 0\n");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "not unit");
  testing::WriteText(p, "500 500 320 240 1 0 0 0 nan 0 0\n");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "tx");
  testing::WriteText(p, "500 500 320 240 1 0 0 0 0 inf 0\n");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "ty");
  testing::WriteText(p, "500 500 320 240 1 0 0 0 0 0 zero\n");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "zero");
  testing::WriteText(p, "-500 500 320 240 1 0 0 0 0 0 0\n");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "focal");
  testing::WriteText(p, "");
  ExpectErrorNaming([&] { ReadCamTxt(p, 640, 480); }, p, "found 0");
  // Writing a non-unit quaternion is refused and leaves nothing behind.
  const std::string out = dir / "w_cam.txt";
  ExpectErrorNaming(
      [&] { WriteCamTxt(out, PinholeCamera(1, 1, 0, 0, 2, 2), Rigid3d(Eigen::Quaterniond(2, 0, 0, 0), Eigen::Vector3d::Zero())); }, out,
      "non-unit");
  EXPECT_FALSE(FileExists(out));
}

TEST(Rdms, DmapRoundTripAndRawLayoutIsColumnMajorBigEndian) {
  TempDir dir("dmap");
  const int w = 5, h = 3;
  DepthImage d(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) d(x, y) = 1.0f + x + 0.125f * y;
  d(4, 2) = 0;  // invalid
  const std::string path = dir / "d.bin";
  WriteDmap(path, d);
  EXPECT_EQ(ReadDmap(path, w, h), d);
  const auto b = testing::Bytes(path);
  ASSERT_EQ(b.size(), size_t(w * h * 4));
  for (int x = 0; x < w; ++x)
    for (int y = 0; y < h; ++y) {
      const size_t i = (size_t(x) * h + y) * 4;  // Fortran order
      const uint32_t u = uint32_t(b[i]) << 24 | uint32_t(b[i + 1]) << 16 | uint32_t(b[i + 2]) << 8 | b[i + 3];
      float f;
      std::memcpy(&f, &u, 4);
      ASSERT_EQ(f, d(x, y)) << x << "," << y;
    }
  // 1.0f big-endian is 3f 80 00 00: the first element is (0, 0).
  EXPECT_EQ(b[0], 0x3f);
  EXPECT_EQ(b[1], 0x80);
  // A hand-made file: element (x, y) at index x * height + y.
  std::vector<uint8_t> raw;
  for (int i = 0; i < 6; ++i) {
    const float f = float(i);
    uint32_t u;
    std::memcpy(&u, &f, 4);
    raw.insert(raw.end(), {uint8_t(u >> 24), uint8_t(u >> 16), uint8_t(u >> 8), uint8_t(u)});
  }
  testing::WriteBytes(dir / "hand.bin", raw);
  const DepthImage hd = ReadDmap(dir / "hand.bin", 3, 2);  // width 3, height 2
  EXPECT_EQ(hd(0, 0), 0.f);
  EXPECT_EQ(hd(0, 1), 1.f);
  EXPECT_EQ(hd(1, 0), 2.f);
  EXPECT_EQ(hd(2, 1), 5.f);
}

TEST(Rdms, DmapWrongSizeOrTruncatedNamesFileAndSizes) {
  TempDir dir("dmap_bad");
  const std::string p = dir / "vcam_0_f00000_dmap.bin";
  ExpectErrorNaming([&] { ReadDmap(p, 4, 4); }, p, "cannot open");
  WriteDmap(p, DepthImage(8, 6, 2.f));
  ExpectErrorNaming([&] { ReadDmap(p, 640, 480); }, p, "640x480");
  ExpectErrorNaming([&] { ReadDmap(p, 6, 8 + 1); }, p, "192 bytes");
  testing::Truncate(p, 100);
  ExpectErrorNaming([&] { ReadDmap(p, 8, 6); }, p, "100 bytes");
}

TEST(Rdms, LabelPngUsesClassColoursAndPaddedPalette) {
  TempDir dir("label");
  LabelImage l(12, 4);
  for (int x = 0; x < 12; ++x)
    for (int y = 0; y < 4; ++y) l(x, y) = uint8_t((x + y) % 12);
  const std::string p = dir / "vcam_0_f00000_gtr.png";
  WriteLabelPng(p, l);
  EXPECT_EQ(ReadLabelPng(p), l);
  std::vector<Rgb8> pal;
  ReadPngIndices(p, &pal);
  ASSERT_EQ(pal.size(), 12u);
  for (uint8_t id = 0; id < ClassTable::kNumIds; ++id) EXPECT_EQ(pal[id], ClassTable::Color(id));
  EXPECT_EQ(pal[11], ClassTable::Color(ClassTable::kBackground));
  EXPECT_TRUE(ReadPngInfo(p).palette);
  // OpenCV (independent) sees the class colours.
  const cv::Mat m = cv::imread(p, cv::IMREAD_COLOR);
  const Rgb8 c = ClassTable::Color(l(3, 1));
  EXPECT_EQ(m.at<cv::Vec3b>(1, 3), cv::Vec3b(c.b, c.g, c.r));
  // Id 12 has no palette entry: refused, and nothing is written.
  l(0, 0) = 12;
  ExpectErrorNaming([&] { WriteLabelPng(dir / "bad_gtr.png", l); }, dir / "bad_gtr.png", "index 12");
  EXPECT_FALSE(FileExists(dir / "bad_gtr.png"));
}

TEST(RdmsRealData, Rdms2017LabelsReadAsIds) {
  const LabelImage l = ReadLabelPng(SharedData("3drms/real-2017-sample/uvc_camera_cam_0_f00140_gtr.png"));
  std::set<int> ids(l.vec().begin(), l.vec().end());
  EXPECT_EQ(ids, (std::set<int>{0, 1, 2, 3, 4, 5, 7, 8, 9, 11}));
  std::set<int> challenge;
  for (uint8_t id : l.vec()) challenge.insert(ClassTable::ToChallengeId(id));
  EXPECT_EQ(challenge, (std::set<int>{0, 1, 2, 3, 4, 5, 7, 8, 9}));
}

// A small hand-made dataset written with the io writers.
struct MiniDataset {
  static constexpr int kW = 16, kH = 12;
  std::string root, seq;
  std::vector<int> cams{0, 1, 2, 3};
  std::vector<int> frames{0, 1, 2};

  explicit MiniDataset(const std::string& r) : root(r), seq(r + "/clear_0001") {
    std::mt19937 rng(9);
    for (int cam : cams) {
      EnsureDirectory(seq + "/vcam_" + std::to_string(cam));
      for (int f : frames) {
        ImageRgb rgb(kW, kH);
        for (auto& p : rgb.vec()) p = Rgb8{uint8_t(rng()), uint8_t(cam * 10), uint8_t(f)};
        WritePngRgb(FramePath(seq, cam, f, kImageSuffix), rgb);
        LabelImage lab(kW, kH);
        for (auto& v : lab.vec()) v = uint8_t(rng() % 10);
        WriteLabelPng(FramePath(seq, cam, f, kLabelSuffix), lab);
        DepthImage d(kW, kH);
        for (auto& v : d.vec()) v = 0.5f + float(rng() % 1000) / 100.f;
        WriteDmap(FramePath(seq, cam, f, kDepthSuffix), d);
        WriteCamTxt(FramePath(seq, cam, f, kCamSuffix), PinholeCamera(20 + cam, 20 + cam, 7.5, 5.5, kW, kH),
                    // A rig moving along y; each pair's right camera 10 cm to the right of its left one.
                    Rigid3d(Eigen::Quaterniond(1, 0, 0, 0), Eigen::Vector3d(-0.1 * cam, f, 0)));
      }
    }
    PointCloud gt;
    for (int i = 0; i < 100; ++i) {
      gt.points.emplace_back(i * 0.01f, 0, 0);
      gt.labels.push_back(uint8_t(1 + i % 8));
    }
    PlyWriteOptions o;
    o.label_property = "scalar_s";
    WritePlyPointCloud(GtModelPath(root, "0001"), gt, o);
  }
};

TEST(Rdms, SequenceEnumeratesAndLoads) {
  TempDir dir("seq");
  MiniDataset ds(dir.path());
  EnsureDirectory(ds.seq + "/vcam_7");  // an empty camera folder, without its partner vcam_6
  testing::WriteText(ds.seq + "/vcam_0/notes.txt", "ignored");
  const Sequence s = Sequence::Open(ds.seq + "/");
  EXPECT_EQ(s.name(), "clear_0001");
  EXPECT_EQ(s.env(), "clear");
  EXPECT_EQ(s.scene(), "0001");
  EXPECT_EQ(s.root(), dir.path());
  EXPECT_EQ(s.cameras(), (std::vector<int>{0, 1, 2, 3, 7}));
  EXPECT_EQ(s.frames(2), ds.frames);
  EXPECT_TRUE(s.frames(7).empty());
  EXPECT_EQ(s.frames(), ds.frames);
  EXPECT_EQ(s.StereoPairs(), (std::vector<std::pair<int, int>>{{0, 1}, {2, 3}}));
  EXPECT_TRUE(s.Has(1, 2, kCamSuffix));
  EXPECT_FALSE(s.Has(1, 3, kCamSuffix));

  const View v = s.LoadView(3, 2);
  EXPECT_EQ(v.cam, 3);
  EXPECT_EQ(v.frame, 2);
  EXPECT_EQ(v.rgb, ReadPngRgb(s.Path(3, 2, kImageSuffix)));
  EXPECT_EQ(v.camera, PinholeCamera(23, 23, 7.5, 5.5, ds.kW, ds.kH));
  EXPECT_EQ(v.cam_from_world.translation, Eigen::Vector3d(-0.1 * 3, 2, 0));
  EXPECT_EQ(v.labels, ReadLabelPng(s.Path(3, 2, kLabelSuffix)));
  EXPECT_EQ(v.depth, ReadDmap(s.Path(3, 2, kDepthSuffix), ds.kW, ds.kH));
  ViewParts none;
  none.rgb = none.labels = none.depth = false;
  const View v2 = s.LoadView(3, 2, none);
  EXPECT_TRUE(v2.rgb.empty());
  EXPECT_TRUE(v2.labels.empty());
  EXPECT_TRUE(v2.depth.empty());
  EXPECT_EQ(v2.camera.width, ds.kW);  // size from the PNG header
  EXPECT_EQ(v2.camera.height, ds.kH);

  const StereoFrame sf = s.LoadStereo(2, 1);
  EXPECT_EQ(sf.left.cam, 2);
  EXPECT_EQ(sf.right.cam, 3);
  EXPECT_EQ(sf.right.frame, 1);
  EXPECT_THROW(s.LoadStereo(1, 1), Error);
  EXPECT_THROW(s.LoadStereo(6, 1), Error);

  // Optional parts absent: still loads.
  fs::remove(s.Path(0, 0, kLabelSuffix));
  fs::remove(s.Path(0, 0, kDepthSuffix));
  const View v3 = s.LoadView(0, 0);
  EXPECT_TRUE(v3.labels.empty());
  EXPECT_TRUE(v3.depth.empty());
  // A depth map of another size: error naming the dmap and the image.
  WriteDmap(s.Path(1, 0, kDepthSuffix), DepthImage(ds.kW + 1, ds.kH));
  ExpectErrorNaming([&] { s.LoadView(1, 0); }, s.Path(1, 0, kDepthSuffix), s.Path(1, 0, kImageSuffix));
  // A label image of another size.
  WriteLabelPng(s.Path(1, 1, kLabelSuffix), LabelImage(ds.kW, ds.kH + 2));
  ExpectErrorNaming([&] { s.LoadView(1, 1); }, s.Path(1, 1, kLabelSuffix), "expected 16x12");
  // Missing image.
  fs::remove(s.Path(2, 2, kImageSuffix));
  ExpectErrorNaming([&] { s.LoadView(2, 2); }, s.Path(2, 2, kImageSuffix), "missing");

  ExpectErrorNaming([&] { Sequence::Open(dir / "nope"); }, dir / "nope", "does not exist");
  ExpectErrorNaming([&] { Sequence::Open(ds.seq + "/vcam_0"); }, ds.seq + "/vcam_0", "no vcam_");
}

TEST(Rdms, DatasetOpensSequencesAndModels) {
  TempDir dir("dataset");
  MiniDataset ds(dir.path());
  EnsureDirectory(dir / "not_a_sequence");
  const Dataset d = Dataset::Open(dir.path());
  ASSERT_EQ(d.sequences().size(), 1u);
  EXPECT_EQ(d.sequences()[0].name(), "clear_0001");
  EXPECT_EQ(d.gt_scenes(), std::vector<std::string>{"0001"});
  const PointCloud gt = ReadPlyPointCloud(GtModelPath(dir.path(), "0001"));
  EXPECT_EQ(gt.size(), 100u);
  EXPECT_EQ(gt.labels[9], 2);
  ExpectErrorNaming([&] { Dataset::Open(dir / "not_a_sequence"); }, dir / "not_a_sequence", "not a dataset");
}

bool HasProblem(const CheckReport& r, const std::string& file, const std::string& what) {
  for (const auto& p : r.problems)
    if (p.rfind(file + ": ", 0) == 0 && p.find(what) != std::string::npos) return true;
  return false;
}

std::string Dump(const CheckReport& r) {
  std::string s;
  for (const auto& p : r.problems) s += p + "\n";
  return s;
}

TEST(Rdms, CheckDatasetCleanThenEachProblem) {
  TempDir dir("check");
  MiniDataset ds(dir.path());
  const size_t n_frames = ds.cams.size() * ds.frames.size();
  {
    const CheckReport r = CheckDataset(dir.path(), false);
    EXPECT_TRUE(r.problems.empty()) << Dump(r);
    EXPECT_EQ(r.sequences, 1u);
    EXPECT_EQ(r.frames, ds.frames.size());
    EXPECT_EQ(r.images, n_frames);
    EXPECT_EQ(r.files_checked, 4 * n_frames + 1);
    // A single sequence folder works too.
    const CheckReport r1 = CheckDataset(ds.seq, false);
    EXPECT_TRUE(r1.problems.empty()) << Dump(r1);
    EXPECT_EQ(r1.files_checked, 4 * n_frames + 1);
  }
  const std::string seq = ds.seq;
  auto path = [&](int cam, int f, const char* s) { return FramePath(seq, cam, f, s); };
  // 1. truncated image
  testing::Truncate(path(0, 0, kImageSuffix), 60);
  // 2. missing cam.txt
  fs::remove(path(0, 1, kCamSuffix));
  // 3. dmap of the wrong size
  WriteDmap(path(1, 0, kDepthSuffix), DepthImage(ds.kW, ds.kH - 1, 1.f));
  // 4. label with id 12 (palette padded to 13 so the PNG itself is valid)
  {
    LabelImage l(ds.kW, ds.kH, 1);
    l(3, 3) = 12;
    std::vector<Rgb8> pal(13);
    WritePngPalette(path(1, 1, kLabelSuffix), l, pal);
  }
  // 5. label image that is RGB, not palette
  WritePngRgb(path(1, 2, kLabelSuffix), ImageRgb(ds.kW, ds.kH));
  // 6. non-unit quaternion
  testing::WriteText(path(2, 0, kCamSuffix), "20 20 7.5 5.5 0.5 0 0 0 0 0 0\n");
  // 7. cam.txt with 10 numbers
  testing::WriteText(path(2, 1, kCamSuffix), "20 20 7.5 5.5 1 0 0 0 0 0\n");
  // 8. NaN depth and negative depth
  {
    DepthImage d(ds.kW, ds.kH, 1.f);
    d(2, 2) = std::nanf("");
    WriteDmap(path(2, 2, kDepthSuffix), d);
    d(2, 2) = -1.f;
    WriteDmap(path(3, 0, kDepthSuffix), d);
  }
  // 9. a frame only one camera of a pair has
  WriteCamTxt(path(3, 5, kCamSuffix), PinholeCamera(1, 1, 0, 0, 1, 1), Rigid3d());
  // 10. label image of another size
  WriteLabelPng(path(3, 1, kLabelSuffix), LabelImage(ds.kW + 1, ds.kH));
  // 11. GT model without labels
  {
    PointCloud gt;
    gt.points.emplace_back(0, 0, 0);
    WritePlyPointCloud(GtModelPath(dir.path(), "0001"), gt);
  }

  const CheckReport r = CheckDataset(dir.path(), false);
  const std::string dump = Dump(r);
  EXPECT_TRUE(HasProblem(r, path(0, 0, kImageSuffix), "truncated")) << dump;
  EXPECT_TRUE(HasProblem(r, path(0, 1, kCamSuffix), "missing")) << dump;
  EXPECT_TRUE(HasProblem(r, path(1, 0, kDepthSuffix), "bytes")) << dump;
  EXPECT_TRUE(HasProblem(r, path(1, 1, kLabelSuffix), "12")) << dump;
  EXPECT_TRUE(HasProblem(r, path(1, 2, kLabelSuffix), "palette")) << dump;
  EXPECT_TRUE(HasProblem(r, path(2, 0, kCamSuffix), "not unit")) << dump;
  EXPECT_TRUE(HasProblem(r, path(2, 1, kCamSuffix), "found 10")) << dump;
  EXPECT_TRUE(HasProblem(r, path(2, 2, kDepthSuffix), "not finite")) << dump;
  EXPECT_TRUE(HasProblem(r, path(3, 0, kDepthSuffix), "negative")) << dump;
  EXPECT_TRUE(HasProblem(r, seq + "/vcam_2", "frame 5 missing")) << dump;
  EXPECT_TRUE(HasProblem(r, path(3, 5, kImageSuffix), "missing")) << dump;
  EXPECT_TRUE(HasProblem(r, path(3, 1, kLabelSuffix), "17x12")) << dump;
  EXPECT_TRUE(HasProblem(r, GtModelPath(dir.path(), "0001"), "no label")) << dump;
  // Frame 0 of vcam_0 has no readable image, so its dmap cannot be size-checked: reported too.
  EXPECT_TRUE(HasProblem(r, path(0, 0, kDepthSuffix), "not checked")) << dump;
  // Nothing else: exactly these problems (vcam_3 frame 5 lacks 3 files).
  EXPECT_EQ(r.problems.size(), 14u + 3u - 1u) << dump;
  EXPECT_EQ(r.frames, 4u);

  // A missing GT model of a dataset root is a problem; a missing folder is an error.
  fs::remove(GtModelPath(dir.path(), "0001"));
  EXPECT_TRUE(HasProblem(CheckDataset(dir.path(), false), GtModelPath(dir.path(), "0001"), "missing"));
  EXPECT_THROW(CheckDataset(dir / "nope", false), Error);
}

}  // namespace
}  // namespace geosem::io

namespace geosem::io {
namespace {

// Restores the file size limit and SIGXFSZ handling when it goes out of scope.
class FileSizeLimit {
 public:
  explicit FileSizeLimit(rlim_t bytes) {
    getrlimit(RLIMIT_FSIZE, &old_);
    old_handler_ = std::signal(SIGXFSZ, SIG_IGN);  // a write past the limit fails with EFBIG
    rlimit r = old_;
    r.rlim_cur = bytes;
    ok_ = setrlimit(RLIMIT_FSIZE, &r) == 0;
  }
  ~FileSizeLimit() {
    setrlimit(RLIMIT_FSIZE, &old_);
    std::signal(SIGXFSZ, old_handler_);
  }
  bool ok() const { return ok_; }

 private:
  rlimit old_{};
  void (*old_handler_)(int) = nullptr;
  bool ok_ = false;
};

// A write that fails half-way (the disk is "full" after 4 KiB) throws an error naming the file
// and leaves neither a partial file nor a temporary behind; an existing file stays intact.
TEST(Rdms, WriteFailingHalfWayLeavesNoPartialFile) {
  TempDir dir("write_fail");
  const std::string keep = dir / "old_dmap.bin";
  WriteDmap(keep, DepthImage(4, 4, 1.f));
  const auto old_bytes = testing::Bytes(keep);
  std::mt19937 rng(11);
  ImageRgb noise(256, 256);
  for (auto& p : noise.vec()) p = Rgb8{uint8_t(rng()), uint8_t(rng()), uint8_t(rng())};
  PointCloud cloud;
  for (int i = 0; i < 10000; ++i) cloud.points.emplace_back(float(i), 0.f, 1.f);
  {
    FileSizeLimit limit(4096);
    ASSERT_TRUE(limit.ok());
    ExpectErrorNaming([&] { WritePngRgb(dir / "a_undist.png", noise); }, dir / "a_undist.png", "write");
    ExpectErrorNaming([&] { WriteDmap(dir / "a_dmap.bin", DepthImage(64, 64, 2.f)); }, dir / "a_dmap.bin", "write");
    ExpectErrorNaming([&] { WriteDmap(keep, DepthImage(64, 64, 2.f)); }, keep, "write");
    ExpectErrorNaming([&] { WritePlyPointCloud(dir / "a.ply", cloud); }, dir / "a.ply", "write");
    LabelImage labels(256, 256);
    for (auto& v : labels.vec()) v = uint8_t(rng() % 10);
    ExpectErrorNaming([&] { WriteLabelPng(dir / "a_gtr.png", labels); }, dir / "a_gtr.png", "write");
  }
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"old_dmap.bin"});
  EXPECT_EQ(testing::Bytes(keep), old_bytes);
  // Without the limit the same writes succeed.
  WritePngRgb(dir / "a_undist.png", noise);
  EXPECT_EQ(ReadPngRgb(dir / "a_undist.png"), noise);
}

}  // namespace
}  // namespace geosem::io
