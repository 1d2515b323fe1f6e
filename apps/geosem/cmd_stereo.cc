// geosem stereo: disparity / depth from stereo (docs/stereo.md).
//
//   geosem stereo --sequence DIR --method sgbm|elas [--cams 0,2,4,6,8] --out OUT
//       writes OUT/vcam_k/vcam_k_fNNNNN_dmap.bin (3DRMS depth, left camera of each pair) and
//       OUT/vcam_k/vcam_k_fNNNNN_dmap.png (colourised depth) for every frame.
//   geosem stereo --left L.png --right R.png (--calib calib.txt | --ndisp N) --method sgbm|elas
//                 [--preset middlebury|robotics] --out D.pfm
//       writes the left disparity as PFM (invalid = inf) and D.png (colourised disparity).
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "run_context.h"
#include "geosem/io/run_layout.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/parallel.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/io/pfm.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"
#include "geosem/stereo/calib.h"
#include "geosem/stereo/depth.h"
#include "geosem/stereo/factory.h"
#include "geosem/stereo/visualize.h"

namespace {

using namespace geosem;

struct StereoArgs {
  // Sequence mode.
  std::string sequence;  // 3DRMS-layout sequence folder
  std::string cams;      // left cameras "0,2,4" (default: every left camera 0,2,4,6,8 with its pair)
  // Pair mode.
  std::string left, right;  // rectified pair images (PNG)
  std::string calib;        // Middlebury / ETH3D calib.txt (gives ndisp unless --ndisp)
  // Both.
  std::string out;             // sequence mode: output folder; pair mode: the .pfm file
  std::string method = "sgbm"; // sgbm | elas
  std::string preset;          // elas only: middlebury | robotics (default robotics: sparse, raw-ish)
  int ndisp = 0;               // disparities searched; 0 = calib.txt's ndisp (pair mode) or 64 (sequence mode)
  int min_disparity = 0;       // smallest disparity searched
  std::string sgbm_mode = "sgbm";  // sgbm | hh | 3way | hh4
  bool speckle = false;            // SGBM: the reference's speckle filter (window 100, range 2); off = raw
  int speckle_window = -1;         // SGBM speckle window override (-1 = per --speckle)
  int speckle_range = -1;          // SGBM speckle range override (-1 = 2)
  bool gray = false;               // SGBM: match on gray instead of colour
  double min_depth = 0;            // sequence mode: depths below become 0
  double max_depth = 0;            // sequence mode: depths above become 0 (0 = no clip)
  double vis_max_depth = 10;       // sequence mode: far end of the depth colour scale (metres)
  bool no_vis = false;             // no PNG visualisation
  int threads = 0;                 // frames processed in parallel (0 = all cores)
  bool quiet = false;              // no progress line
  bool skip_bad_frames = false;    // a camera or frame with missing images is skipped (named), not an error
  bool overwrite = false;          // sequence mode: replace a finished run in --out

  // The preview PNG pair mode writes beside the .pfm.
  std::string PairPng() const { return out.substr(0, out.size() - 4) + ".png"; }

  void Check() const {
    const bool seq = !sequence.empty();
    const bool pair = !left.empty() || !right.empty();
    GEOSEM_CHECK(seq != pair, "give either --sequence DIR or --left L.png --right R.png");
    GEOSEM_CHECK(!out.empty(), "--out is required");
    GEOSEM_CHECK(method == "sgbm" || method == "elas", "--method must be sgbm or elas, got '", method, "'");
    GEOSEM_CHECK(preset.empty() || preset == "middlebury" || preset == "robotics",
                 "--preset must be middlebury or robotics, got '", preset, "'");
    GEOSEM_CHECK(preset.empty() || method == "elas", "--preset selects ELAS parameters; it needs --method elas");
    GEOSEM_CHECK(ndisp >= 0, "--ndisp must be > 0, got ", ndisp);
    GEOSEM_CHECK(min_disparity >= 0, "--min-disparity must be >= 0, got ", min_disparity);
    GEOSEM_CHECK(threads >= 0, "--threads must be >= 0, got ", threads);
    GEOSEM_CHECK(vis_max_depth > 0, "--vis-max-depth must be > 0, got ", vis_max_depth);
    if (pair) {
      GEOSEM_CHECK(!left.empty() && !right.empty(), "pair mode needs both --left and --right");
      GEOSEM_CHECK(!calib.empty() || ndisp > 0, "pair mode needs --calib calib.txt or --ndisp N");
      GEOSEM_CHECK(out.size() > 4 && out.substr(out.size() - 4) == ".pfm", out, ": --out must be a .pfm file in pair mode");
    } else {
      GEOSEM_CHECK(calib.empty(), "--calib is for pair mode (--left/--right)");
    }
  }

  stereo::MatcherConfig Config(int num_disparities) const {
    stereo::MatcherConfig c;
    c.min_disparity = min_disparity;
    c.num_disparities = num_disparities;
    c.sgbm.mode = stereo::SgbmModeFromName(sgbm_mode);
    c.sgbm.use_color = !gray;
    if (speckle) c.sgbm = [&] { auto o = stereo::SgbmOptions::Reference(); o.mode = c.sgbm.mode; o.use_color = !gray; return o; }();
    if (speckle_window >= 0) c.sgbm.speckle_window = speckle_window;
    if (speckle_range >= 0) c.sgbm.speckle_range = speckle_range;
    c.elas = preset == "middlebury" ? stereo::ElasOptions::Middlebury() : stereo::ElasOptions::Robotics();
    c.Check();
    return c;
  }
};

int RunPair(const StereoArgs& a) {
  OutputGuard guard;
  guard.InputFile(a.left, "--left");
  guard.InputFile(a.right, "--right");
  if (!a.calib.empty()) guard.InputFile(a.calib, "--calib");
  guard.OutputFile(a.out, "--out");
  if (!a.no_vis) guard.OutputFile(a.PairPng(), "--out's preview PNG");
  guard.Check();
  const ImageRgb left = io::ReadPngRgb(a.left);
  const ImageRgb right = io::ReadPngRgb(a.right);
  GEOSEM_CHECK(!left.empty(), a.left, ": empty image");
  GEOSEM_CHECK(!right.empty(), a.right, ": empty image");
  GEOSEM_CHECK(left.SameSize(right), a.right, ": right image is ", right.width(), "x", right.height(), " but left image ",
               a.left, " is ", left.width(), "x", left.height());
  int ndisp = a.ndisp;
  std::string range_source = "--ndisp";
  if (!a.calib.empty()) {
    const stereo::TwoViewCalib c = stereo::ReadTwoViewCalib(a.calib);
    GEOSEM_CHECK((c.width == 0 || c.width == left.width()) && (c.height == 0 || c.height == left.height()), a.calib,
                 ": calibration is for ", c.width, "x", c.height, " images but ", a.left, " is ", left.width(), "x",
                 left.height());
    if (ndisp == 0) {
      GEOSEM_CHECK(c.ndisp > 0, a.calib, ": no ndisp field; pass --ndisp N");
      ndisp = c.ndisp;
      range_source = a.calib + " (ndisp=" + std::to_string(c.ndisp) + ")";
    }
  }
  const stereo::MatcherConfig config = a.Config(ndisp);
  config.CheckFitsWidth(a.method, left.width(), range_source);
  const auto matcher = stereo::CreateMatcher(a.method, config);
  Stopwatch watch;
  DisparityImage disp = matcher->ComputeRgb(left, right);
  const double ms = watch.ElapsedMs();
  size_t valid = 0;
  ImageF pfm(disp.width(), disp.height());
  for (size_t i = 0; i < disp.size(); ++i) {
    const float d = disp.data()[i];
    const bool ok = stereo::IsValidDisparity(d);
    valid += ok;
    pfm.data()[i] = ok ? d : std::numeric_limits<float>::infinity();
  }
  io::WritePfm(a.out, pfm);
  const std::string png = a.PairPng();
  if (!a.no_vis) io::WritePngRgb(png, stereo::ColorizeDisparity(disp, float(config.min_disparity + config.num_disparities)));
  std::printf("%s: %dx%d, %s, %.1f ms, density %.4f -> %s%s\n", a.method.c_str(), left.width(), left.height(),
              config.ToString(a.method).c_str(), ms, double(valid) / disp.size(), a.out.c_str(),
              a.no_vis ? "" : (" + " + png).c_str());
  return 0;
}

int RunSequence(const StereoArgs& a) {
  OutputGuard guard;
  guard.InputFolder(a.sequence, "--sequence");
  guard.OutputFolder(a.out, "--out");
  guard.Check();
  io::VerifyIfGeosemFolder(a.sequence, "--sequence");
  const io::Sequence seq = io::Sequence::Open(a.sequence);
  const std::vector<int> cams = cli::SelectLeftCams(seq, a.cams, a.skip_bad_frames);
  struct Job {
    int cam, frame;
  };
  std::vector<Job> jobs;
  for (const auto& [k, f] : cli::StereoFrames(seq, cams, a.skip_bad_frames)) jobs.push_back({k, f});
  GEOSEM_CHECK(!jobs.empty(), a.sequence, ": no frame with both images of a selected pair");
  const int ndisp = a.ndisp > 0 ? a.ndisp : 64;
  const stereo::MatcherConfig config = a.Config(ndisp);
  {
    const std::string first = seq.Path(jobs[0].cam, jobs[0].frame, io::kImageSuffix);
    int w = 0, h = 0;
    io::ReadPngSize(first, &w, &h);
    config.CheckFitsWidth(a.method, w, first + " (--ndisp " + std::to_string(ndisp) + ")");
  }
  const auto matcher = stereo::CreateMatcher(a.method, config);
  stereo::StereoDepthOptions depth_options;
  depth_options.min_depth_m = a.min_depth;
  depth_options.max_depth_m = a.max_depth;
  depth_options.Check();
  io::RunFolder run_folder = cli::BeginRunFolder(a.out, a.overwrite);
  for (int k : cams) EnsureDirectory(a.out + "/vcam_" + std::to_string(k));

  Progress progress("stereo " + a.method, jobs.size(), "frames", !a.quiet);
  std::vector<double> frame_ms(jobs.size(), 0);
  std::vector<double> density(jobs.size(), 0);
  std::atomic<size_t> rectified_here{0};  // frames whose pair needed rectification
  io::ViewParts parts;
  parts.labels = false;
  parts.depth = false;
  auto work = [&] {
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
      const Job& j = jobs[i];
      const StereoFrame frame = seq.LoadStereo(j.cam, j.frame, parts);
      Stopwatch watch;
      const stereo::StereoDepthResult res =
          stereo::ComputeStereoDepth(frame, *matcher, depth_options, seq.Path(j.cam, j.frame, io::kImageSuffix));
      frame_ms[i] = watch.ElapsedMs();
      const DepthImage& depth = res.depth;
      if (!res.rectification.already_rectified) ++rectified_here;
      size_t valid = 0;
      for (float z : depth.vec()) valid += z > 0;
      density[i] = double(valid) / depth.size();
      io::WriteDmap(io::FramePath(a.out, j.cam, j.frame, io::kDepthSuffix), depth);
      if (!a.no_vis)
        io::WritePngRgb(io::FramePath(a.out, j.cam, j.frame, "_dmap.png"),
                        stereo::ColorizeDepth(depth, 0.3f, float(a.vis_max_depth)));
      progress.Advance();
    });
  };
  RunWithThreadLimit(a.threads, work);
  progress.Finish();
  double mean_density = 0;
  for (double d : density) mean_density += d / density.size();
  nlohmann::json run;
  run["method"] = a.method;
  run["config"] = config.ToString(a.method);
  run["sequence"] = a.sequence;
  run["cams"] = cams;
  run["frames"] = jobs.size();
  run["depth_from_stereo_ms"] = frame_ms;
  run["median_ms"] = Median(frame_ms);
  run["mean_density"] = mean_density;
  run["frames_rectified_by_geosem"] = rectified_here.load();
  io::run_layout::WriteJson(io::run_layout::RunFile(a.out, io::run_layout::kStereoRun), run);
  run_folder.Finish();
  std::printf("%s: %zu frames of %zu camera pair(s) (left cameras %s; %zu needed rectification), median %.1f ms per "
              "frame, mean density %.3f -> %s\n",
              a.method.c_str(), jobs.size(), cams.size(), cli::CamListString(cams).c_str(), rectified_here.load(),
              Median(frame_ms), mean_density, a.out.c_str());
  return 0;
}

int RunStereo(const StereoArgs& a) {
  a.Check();
  return a.sequence.empty() ? RunPair(a) : RunSequence(a);
}

geosem::cli::Registrar reg({"stereo", "Stereo depth (SGBM or ELAS) for a 3DRMS sequence, or disparity for one rectified pair",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<StereoArgs>();
                              app.add_option("--sequence", a->sequence, "3DRMS-layout sequence folder (sequence mode)");
                              app.add_option("--cams", a->cams, "Left cameras of the pairs, e.g. 0,2,4,6,8 (default: all)");
                              app.add_option("--left", a->left, "Left image of a rectified pair (pair mode)");
                              app.add_option("--right", a->right, "Right image of a rectified pair (pair mode)");
                              app.add_option("--calib", a->calib, "Middlebury / ETH3D calib.txt (pair mode; gives ndisp)");
                              app.add_option("--ndisp", a->ndisp, "Disparities searched (default: calib.txt's ndisp, or 64 for sequences)")
                                  ->check(geosem::cli::Positive());
                              app.add_option("--min-disparity", a->min_disparity, "Smallest disparity searched")->default_val(0)->check(geosem::cli::NonNegative());
                              app.add_option("--out", a->out, "Sequence mode: output folder; pair mode: disparity .pfm")->required();
                              app.add_option("--method", a->method, "sgbm or elas")->default_val("sgbm");
                              app.add_option("--preset", a->preset, "ELAS parameters: middlebury (dense) or robotics (sparse; default)");
                              app.add_option("--sgbm-mode", a->sgbm_mode, "SGBM variant: sgbm, hh, 3way, hh4")->default_val("sgbm");
                              app.add_flag("--speckle", a->speckle, "SGBM: speckle filter of the reference (window 100, range 2); default raw");
                              app.add_option("--speckle-window", a->speckle_window, "SGBM speckle window (pixels; 0 = off)")->check(geosem::cli::NonNegative());
                              app.add_option("--speckle-range", a->speckle_range, "SGBM speckle range (pixels)")->check(geosem::cli::NonNegative());
                              app.add_flag("--gray", a->gray, "SGBM: match on gray images instead of colour");
                              app.add_option("--min-depth", a->min_depth, "Sequence mode: depths below become invalid (m)")->default_val(0);
                              app.add_option("--max-depth", a->max_depth, "Sequence mode: depths above become invalid (m; 0 = no clip)")->default_val(0);
                              app.add_option("--vis-max-depth", a->vis_max_depth, "Far end of the depth colour scale (m)")->default_val(10);
                              app.add_flag("--no-vis", a->no_vis, "Do not write the PNG visualisations");
                              app.add_option("--threads", a->threads, "Frames in parallel (0 = all cores)")->default_val(0);
                              app.add_flag("--quiet", a->quiet, "No progress line");
                              app.add_flag("--skip-bad-frames", a->skip_bad_frames,
                                           "Go on without a camera or frame whose images are missing (each named on stderr)");
                              cli::AddOverwriteFlag(app, &a->overwrite);
                              return [a] { return RunStereo(*a); };
                            }});

}  // namespace
