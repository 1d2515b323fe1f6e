// SGBM on the real pairs in ../shared/data/stereo against the published OpenCV 4.6
// reference numbers (block 5, P1 = 8*3*25, P2 = 32*3*25, uniqueness 10, speckle window 100,
// range 2), and against cv::StereoSGBM called directly with those parameters.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geosem/eval/disparity_metrics.h"
#include "geosem/io/png.h"
#include "geosem/stereo/factory.h"
#include "geosem/stereo/raw_depth.h"
#include "geosem/stereo/sgbm.h"

namespace geosem::stereo {
namespace {

const std::string kData = std::string(GEOSEM_SHARED_DATA) + "/stereo/";

struct Pair {
  std::string left, right, gt;
  int ndisp;
};

const Pair kMotorcycle{kData + "middlebury2014-motorcycle-quarter/im0.png", kData + "middlebury2014-motorcycle-quarter/im1.png",
                       kData + "middlebury2014-motorcycle-quarter/disp0GT.pfm", 70};
const Pair kPlayground{kData + "playground/im0.png", kData + "playground/im1.png", kData + "playground/disp0.pfm", 64};
const Pair kKitti{kData + "kitti2015-000046/image_2/000046_10.png", kData + "kitti2015-000046/image_3/000046_10.png",
                  kData + "kitti2015-000046/disp_occ_0/000046_10.png", 256};

eval::DisparityMetrics RunSgbm(const Pair& p, const SgbmOptions& sgbm, DisparityImage* out = nullptr) {
  MatcherConfig config;
  config.num_disparities = p.ndisp;
  config.sgbm = sgbm;
  auto matcher = CreateMatcher("sgbm", config);
  const ImageRgb left = io::ReadPngRgb(p.left), right = io::ReadPngRgb(p.right);
  DisparityImage disp = matcher->ComputeRgb(left, right);
  if (out) *out = disp;
  return eval::EvaluateDisparity(disp, eval::ReadDisparityFile(p.gt));
}

// Margin (fraction) allowed around the published numbers.
constexpr double kMargin = 0.003;

TEST(SgbmReference, MotorcycleMatchesPublishedOpenCvNumbers) {
  const auto m = RunSgbm(kMotorcycle, SgbmOptions::Reference());
  EXPECT_NEAR(m.bad_all[1], 0.2164, kMargin);        // bad-2, missing counted as errors
  EXPECT_NEAR(m.bad_predicted[1], 0.0748, kMargin);  // bad-2 over predicted pixels
  EXPECT_NEAR(m.density, 0.85, 0.005);
}

TEST(SgbmReference, PlaygroundMatchesPublishedOpenCvNumbers) {
  const auto m = RunSgbm(kPlayground, SgbmOptions::Reference());
  EXPECT_NEAR(m.bad_all[1], 0.1161, kMargin);
  EXPECT_NEAR(m.bad_predicted[1], 0.0092, kMargin);
}

TEST(SgbmReference, KittiMatchesPublishedOpenCvNumbers) {
  const auto m = RunSgbm(kKitti, SgbmOptions::Reference());
  EXPECT_NEAR(m.d1_all, 0.2081, kMargin);
  EXPECT_NEAR(m.density, 0.81, 0.005);
}

// The configuration matters: gray input with the reference's penalties (P1 = 600, P2 = 2400) or
// the 3-way mode land measurably away from the reference on Motorcycle, which is how the
// reference's colour MODE_SGBM set-up was identified.
TEST(SgbmReference, OtherConfigurationsDoNotReproduceTheReference) {
  SgbmOptions gray = SgbmOptions::Reference();
  gray.use_color = false;
  gray.p1 = 8 * 3 * 25;
  gray.p2 = 32 * 3 * 25;
  const auto g = RunSgbm(kMotorcycle, gray);
  EXPECT_GT(std::abs(g.bad_predicted[1] - 0.0748), 0.015);
  SgbmOptions three_way = SgbmOptions::Reference();
  three_way.mode = SgbmMode::k3Way;
  const auto t = RunSgbm(kMotorcycle, three_way);
  EXPECT_GT(std::abs(t.bad_all[1] - 0.2164), 0.002);
}

// geosem's wrapper gives exactly what cv::StereoSGBM gives on the BGR images OpenCV reads.
TEST(SgbmReference, EqualsDirectOpenCvCall) {
  DisparityImage ours;
  RunSgbm(kPlayground, SgbmOptions::Reference(), &ours);
  const cv::Mat l = cv::imread(kPlayground.left), r = cv::imread(kPlayground.right);
  auto sgbm = cv::StereoSGBM::create(0, 64, 5, 8 * 3 * 25, 32 * 3 * 25, 0, 0, 10, 100, 2, cv::StereoSGBM::MODE_SGBM);
  cv::Mat ref;
  sgbm->compute(l, r, ref);
  ASSERT_EQ(ref.cols, ours.width());
  ASSERT_EQ(ref.rows, ours.height());
  size_t mismatches = 0;
  for (int y = 0; y < ref.rows; ++y)
    for (int x = 0; x < ref.cols; ++x) {
      const int16_t v = ref.at<int16_t>(y, x);
      const float expect = v < 0 ? kInvalidDisparity : v / 16.0f;
      if (ours(x, y) != expect) ++mismatches;
    }
  EXPECT_EQ(mismatches, 0u);
}

TEST(Sgbm, RawOutputHasNoSpeckleFilterByDefault) {
  // The default (raw, as the paper) keeps small speckles the reference filter removes: denser.
  const auto raw = RunSgbm(kMotorcycle, SgbmOptions());
  const auto filtered = RunSgbm(kMotorcycle, SgbmOptions::Reference());
  EXPECT_GT(raw.density, filtered.density);
}

TEST(Sgbm, ModesAllProduceUsableMaps) {
  for (SgbmMode mode : {SgbmMode::kSgbm, SgbmMode::k3Way, SgbmMode::kHH4}) {
    SgbmOptions o = SgbmOptions::Reference();
    o.mode = mode;
    const auto m = RunSgbm(kPlayground, o);
    EXPECT_LT(m.bad_all[1], 0.20) << SgbmModeName(mode);
    EXPECT_GT(m.density, 0.8) << SgbmModeName(mode);
  }
}

// pad_left: the left border, which SGBM otherwise leaves empty, gets disparities (most of them
// within 2 px of the GT), none that would match outside the right image, and the settings string
// of a matcher without it stays what older model files recorded.
TEST(Sgbm, PadLeftMatchesTheLeftBorder) {
  const DisparityImage gt = eval::ReadDisparityFile(kPlayground.gt);
  SgbmOptions plain = SgbmOptions(), padded = plain;
  padded.pad_left = true;
  DisparityImage a, b;
  RunSgbm(kPlayground, plain, &a);
  RunSgbm(kPlayground, padded, &b);
  const int band = SgbmSearchedDisparities(kPlayground.ndisp);
  size_t band_a = 0, band_b = 0;  // pixels of the band with a disparity, without and with padding
  size_t band_gt = 0, band_bad = 0, rest_gt = 0, rest_bad = 0;  // bad-2 among matchable GT pixels
  for (int y = 0; y < gt.height(); ++y)
    for (int x = 0; x < gt.width(); ++x) {
      const bool in_band = x < band;
      if (in_band) {
        band_a += IsValidDisparity(a(x, y));
        if (IsValidDisparity(b(x, y))) {
          ++band_b;
          EXPECT_LE(b(x, y), float(x)) << "a match outside the right image at x=" << x;
        }
      }
      const float g = gt(x, y);
      // Matchable: the GT match lies inside the right image (a larger disparity has none).
      if (!IsValidDisparity(g) || !(g > 0) || g > float(x) || !IsValidDisparity(b(x, y))) continue;
      const bool bad = std::abs(b(x, y) - g) > 2.0f;
      (in_band ? band_gt : rest_gt) += 1;
      (in_band ? band_bad : rest_bad) += bad;
    }
  const double density = double(band_b) / (size_t(gt.height()) * band);
  const double bad_band = double(band_bad) / band_gt, bad_rest = double(rest_bad) / rest_gt;
  std::printf("pad_left on Playground: left band of %d px: density %.3f (without: %zu pixels); bad-2 %.3f in the "
              "band (%zu matchable GT pixels), %.3f elsewhere\n", band, density, band_a, bad_band, band_gt, bad_rest);
  EXPECT_EQ(band_a, 0u);  // OpenCV leaves it empty
  EXPECT_GT(density, 0.5);
  // Harder than the rest (blocks there reach into the padding; measured 0.079 against 0.010),
  // but 92 % of the matchable pixels within 2 px where there was nothing.
  EXPECT_LT(bad_band, 0.12);
  EXPECT_LT(bad_rest, 0.03);
  EXPECT_EQ(plain.ToString().find("pad_left"), std::string::npos);
  EXPECT_NE(padded.ToString().find("pad_left=true"), std::string::npos);
}

TEST(Sgbm, RejectsBadInput) {
  MatcherConfig config;
  auto m = CreateMatcher("sgbm", config);
  EXPECT_THROW(m->Compute(ImageGray(100, 50), ImageGray(101, 50)), Error);  // different sizes
  EXPECT_THROW(m->Compute(ImageGray(), ImageGray()), Error);                // empty
  EXPECT_THROW(m->Compute(ImageGray(60, 50), ImageGray(60, 50)), Error);    // 64 disparities do not fit 60 px
  EXPECT_THROW(CreateMatcher("nope", config), Error);
  config.sgbm.block_size = 4;
  EXPECT_THROW(CreateMatcher("sgbm", config), Error);
  config = MatcherConfig();
  config.num_disparities = 0;
  EXPECT_THROW(CreateMatcher("sgbm", config), Error);
  EXPECT_THROW(SgbmModeFromName("fast"), Error);
  EXPECT_EQ(SgbmModeFromName("3way"), SgbmMode::k3Way);
}

TEST(RawDepth, ReadsTheSgbmVariantAModelRecords) {
  RawDepthOptions three_way_gray;
  three_way_gray.sgbm_mode = "3way";
  three_way_gray.gray = true;
  RawDepthOptions read;  // sgbm, colour
  ReadSgbmVariant(three_way_gray.ToString(), &read);
  EXPECT_EQ(read.sgbm_mode, "3way");
  EXPECT_TRUE(read.gray);
  EXPECT_EQ(read.ToString(), three_way_gray.ToString());  // every setting round-trips
  ReadSgbmVariant(RawDepthOptions().ToString(), &read);   // and back
  EXPECT_EQ(read.sgbm_mode, "sgbm");
  EXPECT_FALSE(read.gray);
  // Strings without the fields (older files), or of another method, change nothing.
  read.sgbm_mode = "hh4";
  ReadSgbmVariant("", &read);
  ReadSgbmVariant("method=sgbm num_disparities=64", &read);
  RawDepthOptions elas;
  elas.method = "elas";
  ReadSgbmVariant(elas.ToString(), &read);
  EXPECT_EQ(read.sgbm_mode, "hh4");
  // A key inside another key's name is not the key ("premode=" is not "mode=").
  ReadSgbmVariant("method=sgbm premode=hh use_color=false", &read);
  EXPECT_EQ(read.sgbm_mode, "hh4");
  EXPECT_TRUE(read.gray);
  EXPECT_THROW(ReadSgbmVariant("method=sgbm mode=fast", &read), Error);
  EXPECT_THROW(ReadSgbmVariant("method=sgbm use_color=maybe", &read), Error);
  // pad_left round-trips; older strings (without it) leave it as it is.
  RawDepthOptions padded;
  padded.sgbm_mode = "3way";
  padded.pad_left = true;
  RawDepthOptions r2;
  ReadSgbmVariant(padded.ToString(), &r2);
  EXPECT_TRUE(r2.pad_left);
  EXPECT_EQ(r2.ToString(), padded.ToString());
  EXPECT_EQ(RawDepthOptions().ToString().find("pad_left"), std::string::npos);
  EXPECT_THROW(ReadSgbmVariant("method=sgbm pad_left=yes", &r2), Error);
}

TEST(Factory, KnowsSgbmAndElas) {
  const auto names = MatcherNames();
  ASSERT_EQ(names.size(), 2u);
  MatcherConfig config;
  for (const auto& n : names) EXPECT_EQ(CreateMatcher(n, config)->name(), n);
}

}  // namespace
}  // namespace geosem::stereo
