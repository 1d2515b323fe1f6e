#include "geosem/stereo/sgbm.h"

#include <algorithm>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "geosem/core/error.h"
#include "geosem/core/timing.h"
#include "geosem/stereo/matcher.h"

namespace geosem::stereo {

SgbmMode SgbmModeFromName(const std::string& name) {
  if (name == "sgbm") return SgbmMode::kSgbm;
  if (name == "hh") return SgbmMode::kHH;
  if (name == "3way") return SgbmMode::k3Way;
  if (name == "hh4") return SgbmMode::kHH4;
  Fail("SGBM mode '", name, "': expected one of sgbm, hh, 3way, hh4");
}

const char* SgbmModeName(SgbmMode mode) {
  switch (mode) {
    case SgbmMode::kSgbm: return "sgbm";
    case SgbmMode::kHH: return "hh";
    case SgbmMode::k3Way: return "3way";
    case SgbmMode::kHH4: return "hh4";
  }
  return "?";
}

SgbmOptions SgbmOptions::Reference() {
  SgbmOptions o;
  o.speckle_window = 100;
  o.speckle_range = 2;
  return o;
}

void SgbmOptions::Check() const {
  GEOSEM_CHECK(block_size >= 1 && block_size <= 11 && block_size % 2 == 1, "SgbmOptions.block_size: expected an odd number in 1..11, got ", block_size);
  GEOSEM_CHECK(p1 >= 0, "SgbmOptions.p1: expected >= 0 (0 = automatic), got ", p1);
  GEOSEM_CHECK(p2 >= 0, "SgbmOptions.p2: expected >= 0 (0 = automatic), got ", p2);
  GEOSEM_CHECK(p1 == 0 || p2 == 0 || p2 > p1, "SgbmOptions.p2: expected > p1 (", p1, "), got ", p2);
  GEOSEM_CHECK(uniqueness_ratio >= 0 && uniqueness_ratio <= 100, "SgbmOptions.uniqueness_ratio: expected 0..100, got ", uniqueness_ratio);
  GEOSEM_CHECK(speckle_window >= 0, "--speckle-window (SgbmOptions.speckle_window) must be >= 0, got ", speckle_window);
  GEOSEM_CHECK(speckle_range >= 0, "--speckle-range (SgbmOptions.speckle_range) must be >= 0, got ", speckle_range);
  GEOSEM_CHECK(disp12_max_diff >= 0, "SgbmOptions.disp12_max_diff: expected >= 0, got ", disp12_max_diff);
  GEOSEM_CHECK(pre_filter_cap >= 0 && pre_filter_cap <= 63, "SgbmOptions.pre_filter_cap: expected 0..63, got ", pre_filter_cap);
}

std::string SgbmOptions::ToString() const {
  std::ostringstream os;
  os << "block_size=" << block_size << " p1=" << p1 << " p2=" << p2 << " uniqueness_ratio=" << uniqueness_ratio
     << " speckle_window=" << speckle_window << " speckle_range=" << speckle_range
     << " disp12_max_diff=" << disp12_max_diff << " pre_filter_cap=" << pre_filter_cap << " mode=" << SgbmModeName(mode)
     << " use_color=" << (use_color ? "true" : "false");
  if (pad_left) os << " pad_left=true";  // only when set: the settings strings of older models stay the same
  return os.str();
}

int SgbmSearchedDisparities(int num_disparities) { return (num_disparities + 15) / 16 * 16; }

namespace {

int CvMode(SgbmMode mode) {
  switch (mode) {
    case SgbmMode::kSgbm: return cv::StereoSGBM::MODE_SGBM;
    case SgbmMode::kHH: return cv::StereoSGBM::MODE_HH;
    case SgbmMode::k3Way: return cv::StereoSGBM::MODE_SGBM_3WAY;
    case SgbmMode::kHH4: return cv::StereoSGBM::MODE_HH4;
  }
  return cv::StereoSGBM::MODE_SGBM;
}

class SgbmMatcher final : public StereoMatcher {
 public:
  SgbmMatcher(const SgbmOptions& o, int min_disparity, int num_disparities)
      : options_(o), min_disparity_(min_disparity), num_disparities_(SgbmSearchedDisparities(num_disparities)) {}

  std::string name() const override { return "sgbm"; }

  DisparityImage Compute(const ImageGray& left, const ImageGray& right) const override {
    CheckPair(left, right);
    cv::Mat l(left.height(), left.width(), CV_8UC1, const_cast<uint8_t*>(left.data()));
    cv::Mat r(right.height(), right.width(), CV_8UC1, const_cast<uint8_t*>(right.data()));
    return Run(l, r, 1);
  }

  DisparityImage ComputeRgb(const ImageRgb& left, const ImageRgb& right) const override {
    if (!options_.use_color) return StereoMatcher::ComputeRgb(left, right);
    CheckPair(left, right);
    // Channel order does not matter to SGBM's cost (a sum over channels), so RGB goes in as is.
    cv::Mat l(left.height(), left.width(), CV_8UC3, const_cast<Rgb8*>(left.data()));
    cv::Mat r(right.height(), right.width(), CV_8UC3, const_cast<Rgb8*>(right.data()));
    return Run(l, r, 3);
  }

 private:
  template <typename T>
  void CheckPair(const Image<T>& left, const Image<T>& right) const {
    GEOSEM_CHECK(!left.empty() && !right.empty(), "sgbm: empty input image");
    GEOSEM_CHECK(left.SameSize(right), "sgbm: left image is ", left.width(), "x", left.height(), " but right is ",
                 right.width(), "x", right.height());
    GEOSEM_CHECK(min_disparity_ + num_disparities_ < left.width(), "sgbm: disparity range ", min_disparity_, "..",
                 min_disparity_ + num_disparities_ - 1, " (searched in steps of 16) does not fit an image ", left.width(),
                 " pixels wide");
  }

  DisparityImage Run(const cv::Mat& l, const cv::Mat& r, int channels) const {
    ScopedTimer timer("stereo/sgbm");
    const int area = options_.block_size * options_.block_size;
    const int p1 = options_.p1 > 0 ? options_.p1 : 8 * channels * area;
    const int p2 = options_.p2 > 0 ? options_.p2 : 32 * channels * area;
    // cv::StereoSGBM::compute is not const: one object per call keeps the matcher thread safe
    // (creation only stores parameters).
    cv::Ptr<cv::StereoSGBM> sgbm =
        cv::StereoSGBM::create(min_disparity_, num_disparities_, options_.block_size, p1, std::max(p2, p1 + 1),
                               options_.disp12_max_diff, options_.pre_filter_cap, options_.uniqueness_ratio,
                               options_.speckle_window, options_.speckle_range, CvMode(options_.mode));
    const int pad = options_.pad_left ? min_disparity_ + num_disparities_ : 0;
    cv::Mat fixed;
    if (pad > 0) {
      cv::Mat lp, rp;
      cv::copyMakeBorder(l, lp, 0, 0, pad, 0, cv::BORDER_REPLICATE);
      cv::copyMakeBorder(r, rp, 0, 0, pad, 0, cv::BORDER_REPLICATE);
      cv::Mat full;
      sgbm->compute(lp, rp, full);
      fixed = full.colRange(pad, pad + l.cols);
    } else {
      sgbm->compute(l, r, fixed);
    }
    GEOSEM_CHECK(fixed.type() == CV_16SC1 && fixed.rows == l.rows && fixed.cols == l.cols,
                 "sgbm: unexpected OpenCV output type");
    DisparityImage out(l.cols, l.rows, kInvalidDisparity);
    const int min_fixed = min_disparity_ * cv::StereoMatcher::DISP_SCALE;
    constexpr float kScale = 1.0f / cv::StereoMatcher::DISP_SCALE;
    for (int y = 0; y < l.rows; ++y) {
      const int16_t* src = fixed.ptr<int16_t>(y);
      float* dst = out.row(y);
      for (int x = 0; x < l.cols; ++x)
        if (src[x] >= min_fixed) dst[x] = src[x] * kScale;
      // With the padding, a disparity above x matched the replicated border, not the image.
      if (pad > 0)
        for (int x = 0; x < std::min(pad, l.cols); ++x)
          if (dst[x] > float(x)) dst[x] = kInvalidDisparity;
    }
    return out;
  }

  SgbmOptions options_;
  int min_disparity_;
  int num_disparities_;
};

}  // namespace

std::unique_ptr<StereoMatcher> MakeSgbmMatcher(const SgbmOptions& options, int min_disparity, int num_disparities) {
  options.Check();
  GEOSEM_CHECK(min_disparity >= 0, "sgbm: min_disparity must be >= 0, got ", min_disparity);
  GEOSEM_CHECK(num_disparities > 0, "sgbm: num_disparities must be > 0, got ", num_disparities);
  return std::make_unique<SgbmMatcher>(options, min_disparity, num_disparities);
}

}  // namespace geosem::stereo
