// EvaluateSemanticsFolder on a tiny generated sequence (two cameras, two frames, palette and gray
// predictions) against a brute-force reference from the definitions, with the class and depth
// restrictions; missing files and bad input; ParseClassList.
#include "geosem/eval/semantic_eval.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <random>

#include "geosem/core/error.h"
#include "geosem/core/testing.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"

namespace geosem::eval {
namespace {

constexpr int kW = 13, kH = 9;

struct Frame {
  int cam, frame;
  LabelImage gt, pred;
  DepthImage depth;
};

// <dir>/clear_0001 (GT: _gtr.png, _dmap.bin) and <dir>/pred (_sem.png: palette for vcam_0, 8-bit
// gray for vcam_2). Raw ids 0..11 (10 and 11 map to Background), predictions right 2/3 of the time.
std::vector<Frame> WriteFolders(const std::string& dir) {
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> L(0, 11);
  std::uniform_real_distribution<float> Z(0, 12);
  std::vector<Frame> frames;
  for (int cam : {0, 2})
    for (int f : {3, 4}) {
      Frame fr{cam, f, LabelImage(kW, kH), LabelImage(kW, kH), DepthImage(kW, kH)};
      for (size_t i = 0; i < fr.gt.size(); ++i) {
        fr.gt.data()[i] = static_cast<uint8_t>(L(rng));
        fr.pred.data()[i] = rng() % 3 ? fr.gt.data()[i] : static_cast<uint8_t>(L(rng));
        const float z = Z(rng);
        fr.depth.data()[i] = z < 1 ? 0.0f : z;  // some pixels without GT depth
      }
      for (const std::string& d : {dir + "/clear_0001/vcam_" + std::to_string(cam), dir + "/pred/vcam_" + std::to_string(cam)})
        std::filesystem::create_directories(d);
      io::WriteLabelPng(io::FramePath(dir + "/clear_0001", cam, f, io::kLabelSuffix), fr.gt);
      io::WriteDmap(io::FramePath(dir + "/clear_0001", cam, f, io::kDepthSuffix), fr.depth);
      const std::string pp = io::FramePath(dir + "/pred", cam, f, io::kPredLabelSuffix);
      if (cam == 0)
        io::WriteLabelPng(pp, fr.pred);
      else
        io::WritePngGray8(pp, fr.pred);
      frames.push_back(std::move(fr));
    }
  return frames;
}

SemanticFolderOptions Cams(std::vector<int> cams) {
  SemanticFolderOptions o;
  o.cams = std::move(cams);
  return o;
}

// Brute force from the definitions (docs/eval.md).
struct Ref {
  std::map<std::pair<int, int>, double> m;  // (gt, pred) -> count
  double n = 0, unknown = 0, cls = 0, depth = 0;
};
Ref Reference(const std::vector<Frame>& frames, const std::vector<int>& cams, const std::vector<int>& classes,
              double zmin, double zmax, bool range) {
  auto map = [](int v) { return v > 9 ? 9 : v; };
  Ref r;
  for (const Frame& f : frames) {
    if (std::find(cams.begin(), cams.end(), f.cam) == cams.end()) continue;
    for (size_t i = 0; i < f.gt.size(); ++i) {
      const int g = map(f.gt.data()[i]), p = map(f.pred.data()[i]);
      const double z = f.depth.data()[i];
      if (g == 0) {
        r.unknown += 1;
      } else if (std::find(classes.begin(), classes.end(), g) == classes.end()) {
        r.cls += 1;
      } else if (range && !(z > 0 && z >= zmin && z <= zmax)) {
        r.depth += 1;
      } else {
        r.m[{g, p}] += 1;
        r.n += 1;
      }
    }
  }
  return r;
}

double RefMeanIou(const Ref& r, int first, int last) {
  double sum = 0;
  int n = 0;
  for (int c = first; c <= last; ++c) {
    double tp = 0, g = 0, p = 0;
    for (const auto& [k, v] : r.m) {
      tp += (k.first == c && k.second == c) * v;
      g += (k.first == c) * v;
      p += (k.second == c) * v;
    }
    if (g + p - tp > 0) sum += tp / (g + p - tp), ++n;
  }
  return n ? sum / n : std::nan("");
}

void ExpectMatches(const SemanticFolderResult& res, const Ref& ref) {
  EXPECT_EQ(res.matrix.total(), static_cast<uint64_t>(ref.n));
  EXPECT_EQ(res.ignored_unknown, static_cast<uint64_t>(ref.unknown));
  EXPECT_EQ(res.ignored_class, static_cast<uint64_t>(ref.cls));
  EXPECT_EQ(res.ignored_depth, static_cast<uint64_t>(ref.depth));
  EXPECT_EQ(res.pixels, res.matrix.total() + res.ignored_unknown + res.ignored_class + res.ignored_depth);
  for (int g = 0; g < 10; ++g)
    for (int p = 0; p < 10; ++p) {
      const auto it = ref.m.find({g, p});
      EXPECT_EQ(res.matrix.at(g, p), it == ref.m.end() ? 0u : static_cast<uint64_t>(it->second)) << g << "," << p;
    }
  double correct = 0;
  for (const auto& [k, v] : ref.m) correct += (k.first == k.second) * v;
  const SemanticScores s = res.matrix.Scores();
  EXPECT_NEAR(s.overall_accuracy, correct / ref.n, 1e-12);
  EXPECT_NEAR(MeanIouOver(s, {1, 2, 3, 4, 5, 6, 7, 8}), RefMeanIou(ref, 1, 8), 1e-12);
  EXPECT_NEAR(MeanIouOver(s, {1, 2, 3, 4, 5, 6, 7, 8, 9}), RefMeanIou(ref, 1, 9), 1e-12);
  EXPECT_NEAR(s.mean_iou, RefMeanIou(ref, 1, 9), 1e-12);
}

TEST(EvaluateSemanticsFolder, MatchesBruteForceOnGeneratedSequence) {
  testing::TempDir dir("sem_folder");
  const std::vector<Frame> frames = WriteFolders(dir.path());
  const std::string pred = dir / "pred", seq = dir / "clear_0001";
  const std::vector<int> all = {1, 2, 3, 4, 5, 6, 7, 8, 9};

  // Defaults: both cameras of the prediction folder, every class, no depth range.
  SemanticFolderOptions o;
  const SemanticFolderResult r = EvaluateSemanticsFolder(pred, seq, o);
  EXPECT_EQ(r.frames, 4u);
  EXPECT_EQ(r.frames_missing, 0u);
  EXPECT_EQ(r.pixels, 4u * kW * kH);
  ASSERT_EQ(r.per_camera.size(), 2u);
  EXPECT_EQ(r.per_camera[0].first, 0);
  EXPECT_EQ(r.per_camera[1].first, 2);
  EXPECT_EQ(r.frames_per_camera[1].second, 2u);
  ExpectMatches(r, Reference(frames, {0, 2}, all, 0, 0, false));
  EXPECT_EQ(r.per_camera[0].second.total() + r.per_camera[1].second.total(), r.matrix.total());

  // JSON and report.
  const nlohmann::json j = SemanticFolderToJson(r, o);
  EXPECT_EQ(j["frames"], 4);
  EXPECT_NEAR(j["mean_iou_1_8"].get<double>(), RefMeanIou(Reference(frames, {0, 2}, all, 0, 0, false), 1, 8), 1e-12);
  EXPECT_EQ(j["per_class"].size(), 9u);
  EXPECT_EQ(j["per_class"][3]["name"], "Hedge");
  EXPECT_EQ(j["confusion"].size(), 10u);
  EXPECT_TRUE(j["depth_range_m"].is_null());
  EXPECT_EQ(j["classes"].size(), 9u);
  EXPECT_TRUE(j["per_camera"].contains("vcam_2"));
  const std::string text = FormatSemanticFolder(r);
  EXPECT_NE(text.find("mIoU classes 1-8"), std::string::npos);
  EXPECT_NE(text.find("Background"), std::string::npos);

  // One camera, classes 1-8, GT depth in [2, 9] m.
  o.cams = {2};
  o.classes = ParseClassList("1-8");
  o.min_depth_m = 2;
  o.max_depth_m = 9;
  const SemanticFolderResult rr = EvaluateSemanticsFolder(pred, seq, o);
  EXPECT_EQ(rr.frames, 2u);
  ExpectMatches(rr, Reference(frames, {2}, {1, 2, 3, 4, 5, 6, 7, 8}, 2, 9, true));
  EXPECT_GT(rr.ignored_depth, 0u);
  EXPECT_EQ(rr.matrix.at(9, 9), 0u);  // Background GT is not counted
  const nlohmann::json jj = SemanticFolderToJson(rr, o);
  EXPECT_EQ(jj["depth_range_m"][0], 2.0);
  EXPECT_EQ(jj["classes"].size(), 8u);

  // Only a minimum depth: the maximum is open.
  SemanticFolderOptions near_only;
  near_only.min_depth_m = 5;
  ExpectMatches(EvaluateSemanticsFolder(pred, seq, near_only), Reference(frames, {0, 2}, all, 5, 1e30, true));

  // Perfect predictions score 1.
  testing::TempDir perfect("sem_folder_perfect");
  for (const Frame& f : frames) {
    std::filesystem::create_directories(perfect / ("vcam_" + std::to_string(f.cam)));
    io::WriteLabelPng(io::FramePath(perfect.path(), f.cam, f.frame, io::kPredLabelSuffix), f.gt);
  }
  const SemanticScores ps = EvaluateSemanticsFolder(perfect.path(), seq).matrix.Scores();
  EXPECT_DOUBLE_EQ(ps.overall_accuracy, 1.0);
  EXPECT_DOUBLE_EQ(ps.mean_iou, 1.0);
}

TEST(EvaluateSemanticsFolder, MissingAndBadInput) {
  testing::TempDir dir("sem_folder_bad");
  const std::vector<Frame> frames = WriteFolders(dir.path());
  const std::string pred = dir / "pred", seq = dir / "clear_0001";
  const std::string gone = io::FramePath(pred, 2, 4, io::kPredLabelSuffix);
  std::filesystem::remove(gone);
  try {
    EvaluateSemanticsFolder(pred, seq);
    FAIL() << "expected an error for the missing prediction";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(gone), std::string::npos) << e.what();
  }
  SemanticFolderOptions o;
  o.allow_missing = true;
  const SemanticFolderResult r = EvaluateSemanticsFolder(pred, seq, o);
  EXPECT_EQ(r.frames, 3u);
  EXPECT_EQ(r.frames_missing, 1u);

  // A camera without GT labels, a folder that does not exist, bad options.
  o.cams = {4};
  EXPECT_THROW(EvaluateSemanticsFolder(pred, seq, o), Error);
  EXPECT_THROW(EvaluateSemanticsFolder(dir / "nothing", seq), Error);
  SemanticFolderOptions bad;
  bad.min_depth_m = 3;
  bad.max_depth_m = 2;
  EXPECT_THROW(EvaluateSemanticsFolder(pred, seq, bad), Error);
  bad = SemanticFolderOptions();
  bad.classes = {0};
  EXPECT_THROW(EvaluateSemanticsFolder(pred, seq, bad), Error);

  // A prediction of the wrong size.
  const std::string p0 = io::FramePath(pred, 0, 3, io::kPredLabelSuffix);
  io::WriteLabelPng(p0, LabelImage(kW + 1, kH));
  try {
    EvaluateSemanticsFolder(pred, seq, Cams({0}));
    FAIL() << "expected a size error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(p0), std::string::npos) << e.what();
  }
  io::WriteLabelPng(p0, frames[0].pred);

  // A depth range needs the GT _dmap.bin.
  const std::string d0 = io::FramePath(seq, 0, 3, io::kDepthSuffix);
  std::filesystem::remove(d0);
  SemanticFolderOptions ranged = Cams({0});
  ranged.max_depth_m = 8;
  try {
    EvaluateSemanticsFolder(pred, seq, ranged);
    FAIL() << "expected a missing-depth error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(d0), std::string::npos) << e.what();
  }
  EXPECT_EQ(EvaluateSemanticsFolder(pred, seq, Cams({0})).frames, 2u);  // no range: no depth read
}

TEST(ParseClassList, IdsRangesAndNames) {
  EXPECT_EQ(ParseClassList("1-8"), (std::vector<uint8_t>{1, 2, 3, 4, 5, 6, 7, 8}));
  EXPECT_EQ(ParseClassList("9,1,3-4,3"), (std::vector<uint8_t>{1, 3, 4, 9}));
  EXPECT_EQ(ParseClassList("grass,Hedge"), (std::vector<uint8_t>{1, 4}));
  EXPECT_EQ(ParseClassList("Grass-Pavement"), (std::vector<uint8_t>{1, 2, 3}));
  for (const char* bad : {"", "0", "10", "1-", "5-2", "1,,2", "lawn", "unknown", "99999999999"})
    EXPECT_THROW(ParseClassList(bad), Error) << bad;
}

}  // namespace
}  // namespace geosem::eval
