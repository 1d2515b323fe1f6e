// geosem infer --sequence DIR [--model FILE] [--cams 0,2,4,6,8] --out OUT [--scores]:
// stereo + the multi-task network on the left camera of each pair (docs/net.md). Writes
//   OUT/vcam_k/vcam_k_fNNNNN_dmap.bin    refined depth (3DRMS format)
//   OUT/vcam_k/vcam_k_fNNNNN_sem.png     class ids (8-bit single channel, palette = class colours)
//   OUT/vcam_k/vcam_k_fNNNNN_scores.bin  class probabilities, quantised (--scores; io/class_scores.h)
//   OUT/vcam_k/vcam_k_fNNNNN_dmap.png    colourised refined depth (unless --no-vis)
//   OUT/vcam_k/vcam_k_fNNNNN_dsigma.bin  expected |depth error| (m; --uncertainty, a model with the head)
//   OUT/vcam_k/vcam_k_fNNNNN_sconf.bin   confidence of the predicted class (--uncertainty)
//   OUT/vcam_k/vcam_k_fNNNNN_dsigma_stereo.bin, _dsigma_flip.bin   the baselines (--uncertainty-baselines)
//   OUT/timings.json                     infer_ms (network per frame, stereo excluded), stereo_ms
//   OUT/metrics.json                     2D metrics when the sequence has GT labels and depth
// A semantics-only model (unet, fusenet) writes no depth files; a depth-only model (fusenet-d,
// d3net) writes no _sem.png / _scores.bin; a model without a depth input (unet, d3net) runs no stereo.
#ifdef GEOSEM_HAVE_TORCH
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "run_context.h"
#include "geosem/eval/net_eval.h"
#include "geosem/eval/uncertainty_metrics.h"
#include "geosem/io/run_layout.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/io/class_scores.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"
#include "geosem/net/model_file.h"
#include "geosem/net/train.h"
#include "geosem/pipeline/perception.h"
#include "geosem/stereo/visualize.h"

namespace {

using namespace geosem;
namespace fs = std::filesystem;

template <typename T>
Image<T> FlipX(const Image<T>& im) {
  Image<T> out(im.width(), im.height());
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x) out(x, y) = im(im.width() - 1 - x, y);
  return out;
}

struct InferArgs {
  // The network's settings (--model, --device, --flip-average, --full-res-raw: declared once,
  // pipeline::NetworkOptions) and --threads bind onto these.
  pipeline::PerceptionOptions net;
  std::string sequence, out, cams;
  std::string depth_input;  // default: the model's
  bool scores = false;
  bool uncertainty = false;
  bool uncertainty_baselines = false;
  bool no_vis = false;
  bool quiet = false;
  bool skip_bad_frames = false;  // a camera or frame with missing images is skipped (named), not an error
  int ndisp = 64;

  std::string work_size;
  bool overwrite = false;
};

int RunInfer(const InferArgs& a) {
  GEOSEM_CHECK(!a.out.empty(), "--out is required");
  GEOSEM_CHECK(a.net.net_threads >= 0, "--threads must be >= 0 (0 = all cores), got ", a.net.net_threads);
  const std::string model_path = a.net.model.empty() ? net::DefaultModelPath() : a.net.model;
  {
    OutputGuard guard;
    guard.InputFolder(a.sequence, "--sequence");
    guard.InputFile(model_path, "--model");
    guard.OutputFolder(a.out, "--out");
    guard.Check();
  }
  // The network through the pipeline's Perception, in its network-only mode: any model, the raw
  // depth input given here (or the model's own), no filters and no map.
  pipeline::PerceptionOptions po = a.net;
  po.network_only = true;
  po.model = model_path;
  po.fuse_scores = a.scores;
  po.uncertainty = a.uncertainty;
  po.network_input = a.depth_input;
  po.network_disparities = a.ndisp;

  if (!a.work_size.empty()) cli::ParseSize(a.work_size, "--work-size", &po.net_work_width, &po.net_work_height);
  pipeline::Perception perception(po, {});
  const bool no_stereo = perception.network_input_none();
  const stereo::RawDepthOptions& raw = perception.network_input();
  if (!no_stereo && !perception.model_stereo_config().empty() && raw.ToString() != perception.model_stereo_config())
    std::fprintf(stderr, "infer: warning: raw depth '%s' differs from what %s was trained on ('%s')\n",
                 raw.ToString().c_str(), model_path.c_str(), perception.model_stereo_config().c_str());

  // One sequence (outputs in OUT/vcam_k/) or a root of sequences (outputs in OUT/<name>/vcam_k/).
  std::vector<std::string> seq_dirs = net::ExpandSequences({a.sequence});
  const bool single = seq_dirs.size() == 1 && fs::equivalent(seq_dirs[0], a.sequence);
  struct Job {
    size_t seq;
    int cam, frame;
  };
  std::vector<io::Sequence> seqs;
  std::vector<Job> jobs;
  std::vector<int> all_cams;
  for (const auto& d : seq_dirs) {
    io::VerifyIfGeosemFolder(d, "--sequence");
    seqs.push_back(io::Sequence::Open(d));
    const io::Sequence& seq = seqs.back();
    const std::vector<int> cams = cli::SelectLeftCams(seq, a.cams, a.skip_bad_frames);
    const std::string out_dir = single ? a.out : a.out + "/" + seq.name();
    for (const auto& [k, f] : cli::StereoFrames(seq, cams, a.skip_bad_frames)) jobs.push_back({seqs.size() - 1, k, f});
    for (int k : cams) {
      if (std::find(all_cams.begin(), all_cams.end(), k) == all_cams.end()) all_cams.push_back(k);
    }
  }
  GEOSEM_CHECK(!jobs.empty(), a.sequence, ": no frame with both images of a selected pair");
  io::RunFolder run_folder = cli::BeginRunFolder(a.out, a.overwrite);
  for (const Job& j : jobs)
    EnsureDirectory((single ? a.out : a.out + "/" + seqs[j.seq].name()) + "/vcam_" + std::to_string(j.cam));

  Progress progress("infer", jobs.size(), "frames", !a.quiet);
  std::vector<double> infer_ms, stereo_ms;
  eval::NetEval ev;
  size_t evaluated = 0;
  // Uncertainty against GT: sparsification of the learned sigma and of the baselines, reliability.
  eval::SparsificationAccumulator sp_net, sp_stereo, sp_flip;
  eval::ReliabilityAccumulator rel_acc(15);
  for (const Job& j : jobs) {
    const io::Sequence& seq = seqs[j.seq];
    const int cam = j.cam, frame = j.frame;
    const std::string out_dir = single ? a.out : a.out + "/" + seq.name();
    pipeline::Perception::Job job;
    job.pair = seq.LoadStereo(cam, frame, io::ViewParts{true, true, true});
    pipeline::Perception::Start(&job, seq.Path(cam, frame, io::kImageSuffix));
    perception.RunStereo(&job);
    stereo_ms.push_back(job.out.stereo_ms);
    perception.RunNetwork(&job);
    infer_ms.push_back(job.out.net_ms);
    const DepthImage& rawd = job.out.raw_depth;
    const View& left = job.pair.left;
    ImageF dist_stereo, flip_diff;
    if (a.uncertainty_baselines && !job.net_depth.empty()) {
      dist_stereo = eval::DistanceToValidDepth(rawd);
      // The mirrored pass: the same network on the flipped image and raw depth, flipped back.
      pipeline::Perception::Job mirror;
      mirror.pair.left.rgb = FlipX(left.rgb);
      mirror.out.raw_depth = FlipX(rawd);
      mirror.out.where = job.out.where;
      perception.RunNetwork(&mirror);
      const DepthImage back = FlipX(mirror.net_depth);
      flip_diff = ImageF(back.width(), back.height());
      for (size_t i = 0; i < back.size(); ++i) flip_diff.data()[i] = std::abs(job.net_depth.data()[i] - back.data()[i]);
    }
    if (a.uncertainty && !job.net_sigma.empty())
      io::WriteDmap(io::FramePath(out_dir, cam, frame, io::kDepthSigmaSuffix), job.net_sigma);
    if (a.uncertainty && !job.net_confidence.empty())
      io::WriteDmap(io::FramePath(out_dir, cam, frame, io::kClassConfidenceSuffix), job.net_confidence);
    if (!dist_stereo.empty()) io::WriteDmap(io::FramePath(out_dir, cam, frame, io::kDepthSigmaStereoSuffix), dist_stereo);
    if (!flip_diff.empty()) io::WriteDmap(io::FramePath(out_dir, cam, frame, io::kDepthSigmaFlipSuffix), flip_diff);
    if (!job.net_depth.empty()) io::WriteDmap(io::FramePath(out_dir, cam, frame, io::kDepthSuffix), job.net_depth);
    if (!job.net_labels.empty()) io::WriteLabelPng(io::FramePath(out_dir, cam, frame, io::kPredLabelSuffix), job.net_labels);
    if (a.scores && !job.net_labels.empty())
      io::WriteClassScores(io::FramePath(out_dir, cam, frame, io::kScoresSuffix), job.net_scores, 1);
    if (!a.no_vis && !job.net_depth.empty())
      io::WritePngRgb(io::FramePath(out_dir, cam, frame, "_dmap.png"), stereo::ColorizeDepth(job.net_depth, 0.3f, 10.f));
    if (!left.labels.empty() && !left.depth.empty()) {
      ev.Add(left.labels, left.depth, job.net_labels, job.net_depth, no_stereo ? nullptr : &rawd,
             seq.Path(cam, frame, io::kLabelSuffix));
      ++evaluated;
      const std::string where = seq.Path(cam, frame, io::kDepthSuffix);
      const DepthImage* support = no_stereo ? nullptr : &rawd;
      if (!job.net_sigma.empty()) sp_net.Add(job.net_depth, job.net_sigma, left.depth, left.labels, where, support);
      if (!dist_stereo.empty()) sp_stereo.Add(job.net_depth, dist_stereo, left.depth, left.labels, where, support);
      if (!flip_diff.empty()) sp_flip.Add(job.net_depth, flip_diff, left.depth, left.labels, where, support);
      if (!job.net_confidence.empty()) rel_acc.Add(job.net_labels, job.net_confidence, left.labels, where);
    }
    progress.Advance();
  }
  progress.Finish();
  nlohmann::json t;
  t["model"] = model_path;
  t["model_config"] = nlohmann::json::parse(perception.model_description());
  t["parameters"] = perception.num_network_parameters();
  t["raw_depth"] = raw.ToString();
  t["device"] = a.net.device;
  t["frames"] = jobs.size();
  t["infer_ms"] = infer_ms;
  t["stereo_ms"] = stereo_ms;
  t["infer_median_ms"] = Median(infer_ms);
  t["stereo_median_ms"] = Median(stereo_ms);
  if (evaluated > 0) {
    nlohmann::json m = ev.Json(!no_stereo);
    m["frames"] = evaluated;
    m["sequence"] = a.sequence;
    m["sequences"] = seq_dirs;
    m["full_res_raw"] = a.net.full_res_raw;
    m["flip_average"] = a.net.flip_average;
    m["fold_batchnorm"] = !a.net.no_fold_batchnorm;
    m["channels_last"] = !a.net.no_channels_last;
    m["raw_method"] = no_stereo ? std::string("none") : raw.method;
    if (!no_stereo) m["raw_stereo_config"] = raw.ToString();  // every setting of the raw depth (mode, colour)
    if (a.uncertainty || a.uncertainty_baselines) {
      nlohmann::json u;
      auto put = [&](const char* name, const eval::SparsificationAccumulator& acc) {
        const eval::SparsificationCurve c = acc.Curve();
        if (c.pixels == 0) return;
        u["depth"][name] = c.Json();
        std::printf("infer: depth uncertainty %-7s AUSE rel %.5f RMS %.4f m (rel %.4f -> %.4f, RMS %.3f -> %.3f m at 20 %% removed; oracle %.4f / %.3f)\n",
                    name, c.ause_rel, c.ause_rms, c.rel[0], c.rel[10], c.rms[0], c.rms[10], c.oracle_rel[10],
                    c.oracle_rms[10]);
      };
      put("learned", sp_net);
      put("stereo_distance", sp_stereo);
      put("flip", sp_flip);
      const eval::Reliability r = rel_acc.Result();
      if (r.pixels > 0) {
        u["semantics"] = r.Json();
        std::printf("infer: class confidence ECE %.4f (15 bins), MCE %.4f, accuracy %.4f, mean confidence %.4f\n", r.ece,
                    r.mce, r.accuracy, r.mean_confidence);
      }
      m["uncertainty"] = u;
    }
    io::run_layout::WriteJson(io::run_layout::RunFile(a.out, io::run_layout::kMetrics), m);
    std::printf("infer: %s\n", ev.Line(!no_stereo).c_str());
  }
  io::run_layout::WriteJson(io::run_layout::RunFile(a.out, io::run_layout::kTimings), t);
  run_folder.Finish();
  std::printf("infer: %zu frames (left cameras %s), network median %.1f ms per frame (stereo %.1f ms), %s -> %s\n",
              jobs.size(), cli::CamListString(all_cams).c_str(), Median(infer_ms), Median(stereo_ms),
              model_path.c_str(), a.out.c_str());
  return 0;
}

geosem::cli::Registrar reg({"infer", "Stereo + the multi-task network: refined depth and class maps for a sequence",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<InferArgs>();
                              app.add_option("--sequence", a->sequence, "3DRMS-layout sequence folder, or a root of several (outputs in OUT/<name>/, metrics pooled)")->required();
                              cli::AddFlags(app, pipeline::NetworkOptions(&a->net));
                              app.add_option("--cams", a->cams, "Left cameras of the pairs, e.g. 0,2,4,6,8 (default: all)");
                              app.add_option("--out", a->out, "Output folder")->required();
                              app.add_option("--depth-input", a->depth_input, "Raw depth: sgbm, elas, gt or none (default: the model's)");
                              app.add_flag("--scores", a->scores, "Also write the quantised class probabilities (_scores.bin)");
                              app.add_flag("--uncertainty", a->uncertainty, "Also write the expected |depth error| (_dsigma.bin; a model with the uncertainty head) and the class confidence (_sconf.bin); metrics.json gets their calibration");
                              app.add_flag("--uncertainty-baselines", a->uncertainty_baselines, "Also write the baseline uncertainties: distance to the nearest stereo pixel (_dsigma_stereo.bin) and the mirrored pass's disagreement (_dsigma_flip.bin; 2x network time)");
                              app.add_flag("--no-vis", a->no_vis, "Do not write the colourised depth PNGs");
                              app.add_option("--threads", a->net.net_threads, "LibTorch threads (0 = all cores)")->capture_default_str();
                              app.add_option("--ndisp", a->ndisp, "Stereo disparities searched")->default_val(64)->check(geosem::cli::Positive());
                              app.add_option("--work-size", a->work_size, "Working resolution WxH (default: the model's)");
                              app.add_flag("--quiet", a->quiet, "No progress line");
                              app.add_flag("--skip-bad-frames", a->skip_bad_frames,
                                           "Go on without a camera or frame whose images are missing (each named on stderr)");
                              cli::AddOverwriteFlag(app, &a->overwrite);
                              return [a] { return RunInfer(*a); };
                            }});

}  // namespace
#endif  // GEOSEM_HAVE_TORCH
