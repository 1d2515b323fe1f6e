// SGBM speed on 640x480 pairs (crops of the real Motorcycle and playground pairs, 64
// disparities): OpenCV's modes (SGBM = the reference, 3WAY, HH4, HH), colour vs gray, 1 and 2
// OpenCV threads; and DepthFromStereo end to end (already rectified, and with rectification).
// Real time; report medians:
//   bench_stereo_sgbm --benchmark_repetitions=9 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <map>
#include <opencv2/core.hpp>
#include <string>

#include "geosem/io/png.h"
#include "geosem/io/rdms.h"
#include "geosem/stereo/depth.h"
#include "geosem/stereo/factory.h"

namespace {

using namespace geosem;

const std::string kData = std::string(GEOSEM_SHARED_DATA) + "/stereo/";
constexpr int kW = 640, kH = 480, kNdisp = 64;

ImageRgb Crop(const ImageRgb& img, int x0, int y0) {
  ImageRgb out(kW, kH);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) out(x, y) = img(x0 + x, y0 + y);
  return out;
}

struct Pair {
  ImageRgb left, right;
};

// 0: Motorcycle crop, 1: playground crop (both stay rectified: same window in both images).
const Pair& GetPair(int which) {
  static std::map<int, Pair> cache;
  auto it = cache.find(which);
  if (it != cache.end()) return it->second;
  Pair p;
  if (which == 0) {
    const std::string dir = kData + "middlebury2014-motorcycle-quarter/";
    p.left = Crop(io::ReadPngRgb(dir + "im0.png"), 60, 8);
    p.right = Crop(io::ReadPngRgb(dir + "im1.png"), 60, 8);
  } else {
    const std::string dir = kData + "playground/";
    p.left = Crop(io::ReadPngRgb(dir + "im0.png"), 150, 5);
    p.right = Crop(io::ReadPngRgb(dir + "im1.png"), 150, 5);
  }
  return cache[which] = std::move(p);
}

// args: pair, mode (SgbmMode), threads, colour
void BM_Sgbm(benchmark::State& state) {
  const Pair& p = GetPair(static_cast<int>(state.range(0)));
  stereo::MatcherConfig c;
  c.num_disparities = kNdisp;
  c.sgbm = stereo::SgbmOptions::Reference();
  c.sgbm.mode = static_cast<stereo::SgbmMode>(state.range(1));
  c.sgbm.use_color = state.range(3) != 0;
  const auto m = stereo::CreateMatcher("sgbm", c);
  const int old_threads = cv::getNumThreads();
  cv::setNumThreads(static_cast<int>(state.range(2)));
  for (auto _ : state) benchmark::DoNotOptimize(m->ComputeRgb(p.left, p.right));
  cv::setNumThreads(old_threads);
  state.SetLabel(std::string(state.range(0) ? "playground" : "motorcycle") + " " + stereo::SgbmModeName(c.sgbm.mode) +
                 (c.sgbm.use_color ? " rgb" : " gray") + " cv_threads=" + std::to_string(state.range(2)));
}

void SgbmArgs(benchmark::internal::Benchmark* b) {
  for (int pair : {0, 1})
    for (int mode : {0, 2, 3})
      for (int threads : {1, 2})
        for (int color : {1, 0}) b->Args({pair, mode, threads, color});
  b->Args({1, 1, 2, 1});  // MODE_HH, once
}
BENCHMARK(BM_Sgbm)->Apply(SgbmArgs)->Unit(benchmark::kMillisecond)->UseRealTime();

// DepthFromStereo on the playground crop seen as a 3DRMS-like frame (f = 457 px, 3 cm baseline):
// arg 0 = already rectified; 1 = right camera turned 0.5 degrees, so the pair is rectified first.
void BM_DepthFromStereo(benchmark::State& state) {
  const Pair& p = GetPair(1);
  StereoFrame f;
  f.left.rgb = p.left;
  f.right.rgb = p.right;
  f.left.camera = f.right.camera = PinholeCamera(457.0, 457.0, 319.5, 239.5, kW, kH);
  f.right.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.03, 0, 0));
  if (state.range(0) == 1)
    f.right.cam_from_world =
        Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * M_PI / 180, Eigen::Vector3d::UnitY())), Eigen::Vector3d(-0.03, 0, 0));
  stereo::MatcherConfig c;
  c.num_disparities = kNdisp;
  const auto m = stereo::CreateMatcher(state.range(1) ? "elas" : "sgbm", c);
  for (auto _ : state) benchmark::DoNotOptimize(stereo::DepthFromStereo(f, *m));
  state.SetLabel(std::string(state.range(1) ? "elas" : "sgbm") + (state.range(0) ? " with rectification" : " rectified input"));
}
BENCHMARK(BM_DepthFromStereo)->Args({0, 0})->Args({1, 0})->Args({0, 1})->Args({1, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
