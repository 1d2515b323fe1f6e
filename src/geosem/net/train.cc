#include "geosem/net/train.h"

#include <tbb/parallel_for.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/parallel.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/net/distributed_impl.h"
#include "geosem/net/model.h"
#include "geosem/net/model_io.h"
#include "geosem/net/predictor_impl.h"
#include "geosem/net/resample.h"

namespace geosem::net {

namespace {
std::string FormatFixed(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4f", v);
  return b;
}
}  // namespace

namespace F = torch::nn::functional;
namespace fs = std::filesystem;

void TrainOptions::Check() const {
  model.Check();
  if (model.depth_input != "none") {
    raw.Check();
    GEOSEM_CHECK(raw.method == model.depth_input, "raw depth method '", raw.method, "' differs from the model's depth input '",
                 model.depth_input, "'");
  }
  GEOSEM_CHECK(max_images >= 0, "max_images must be >= 0, got ", max_images);
  for (const auto& f : freeze)
    GEOSEM_CHECK(f == "encoder" || f == "semantics" || f == "depth" || f == "uncertainty", "--freeze: unknown part '", f,
                 "' (parts: encoder, semantics, depth, uncertainty)");
  GEOSEM_CHECK(uncertainty_weight > 0 && std::isfinite(uncertainty_weight), "--uncertainty-weight must be > 0, got ",
               uncertainty_weight);
  GEOSEM_CHECK(!data.empty(), "training needs --data DIR");
  GEOSEM_CHECK(!cams.empty(), "training needs at least one camera");
  for (int c : cams) GEOSEM_CHECK(c >= 0 && c % 2 == 0, "--cams lists left cameras (even indices), got ", c);
  GEOSEM_CHECK(epochs >= 1, "--epochs must be >= 1, got ", epochs);
  GEOSEM_CHECK(batch >= 1, "--batch must be >= 1, got ", batch);
  GEOSEM_CHECK(crop_width >= 16 && crop_height >= 16, "--crop must be at least 16x16, got ", crop_width, "x", crop_height);
  GEOSEM_CHECK(crop_width <= model.work_width && crop_height <= model.work_height, "--crop ", crop_width, "x", crop_height,
               " must fit the working resolution ", model.work_width, "x", model.work_height);
  GEOSEM_CHECK(lr > 0 && lr_min > 0 && lr_min <= lr, "learning rates must satisfy 0 < lr_min <= lr, got ", lr_min, ", ", lr);
  GEOSEM_CHECK(alpha >= 0 && alpha <= 1, "--alpha must be in [0, 1], got ", alpha);
  GEOSEM_CHECK(depth_scale > 0, "depth_scale must be > 0, got ", depth_scale);
  GEOSEM_CHECK(scale_min > 0 && scale_max >= scale_min, "scale augmentation needs 0 < min <= max, got ", scale_min, "..",
               scale_max);
  GEOSEM_CHECK(jitter >= 0 && jitter < 1, "--jitter must be in [0, 1), got ", jitter);
  GEOSEM_CHECK(!out.empty(), "training needs --out model.pt");
  GEOSEM_CHECK(checkpoint_minutes > 0, "--checkpoint-minutes must be > 0, got ", checkpoint_minutes);
  GEOSEM_CHECK(threads >= 0, "--threads must be >= 0");
  GEOSEM_CHECK(max_steps >= 0, "max_steps must be >= 0");
  GEOSEM_CHECK(val_every >= 1, "--val-every must be >= 1");
  GEOSEM_CHECK(bucket_mb > 0, "--bucket-mb must be > 0, got ", bucket_mb);
  GEOSEM_CHECK(batchnorm == "sync" || batchnorm == "local", "--batchnorm '", batchnorm, "': must be sync or local");
  dist.Check();
}

double LearningRateAt(const TrainOptions& o, int64_t step, int64_t total) {
  const double t = total <= 1 ? 1.0 : std::min(1.0, double(step) / double(total - 1));
  return o.lr_min + 0.5 * (o.lr - o.lr_min) * (1.0 + std::cos(M_PI * t));
}

std::vector<std::string> ExpandSequences(const std::vector<std::string>& dirs) {
  std::vector<std::string> out;
  auto is_seq = [](const fs::path& p) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(p, ec))
      if (e.is_directory() && e.path().filename().string().rfind("vcam_", 0) == 0) return true;
    return false;
  };
  for (const auto& d : dirs) {
    GEOSEM_CHECK(fs::is_directory(d), d, ": no such folder");
    if (is_seq(d)) {
      out.push_back(d);
      continue;
    }
    std::vector<std::string> sub;
    for (const auto& e : fs::directory_iterator(d))
      if (e.is_directory() && is_seq(e.path())) sub.push_back(e.path().string());
    GEOSEM_CHECK(!sub.empty(), d, ": holds no 3DRMS sequence (no vcam_k/ folder in it or its sub-folders)");
    std::sort(sub.begin(), sub.end());
    out.insert(out.end(), sub.begin(), sub.end());
  }
  return out;
}

namespace {

using Jobs = std::vector<std::pair<int, int>>;

// The (left cam, frame) jobs of a sequence, after checking that every needed file exists.
Jobs SequenceJobs(const io::Sequence& seq, const std::vector<int>& cams, bool need_gt_depth, bool need_right = true) {
  Jobs jobs;
  const auto cams_here = seq.cameras();
  for (int k : cams) {
    if (std::find(cams_here.begin(), cams_here.end(), k) == cams_here.end()) continue;
    for (int f : seq.frames(k)) {
      for (const char* suf : {io::kImageSuffix, io::kCamSuffix, io::kLabelSuffix, io::kDepthSuffix}) {
        if (suf == io::kDepthSuffix && !need_gt_depth) continue;
        GEOSEM_CHECK(seq.Has(k, f, suf), seq.Path(k, f, suf), ": missing (training needs image, camera, labels",
                     need_gt_depth ? " and GT depth)" : ")");
      }
      if (need_right)
        for (const char* suf : {io::kImageSuffix, io::kCamSuffix})
          GEOSEM_CHECK(seq.Has(k + 1, f, suf), seq.Path(k + 1, f, suf), ": missing (the right image of the stereo pair)");
      jobs.push_back({k, f});
    }
  }
  GEOSEM_CHECK(!jobs.empty(), seq.dir(), ": no frame of the selected left cameras");
  return jobs;
}

struct TrainImage {
  cv::Mat rgb;      // CV_8UC3 working resolution
  cv::Mat labels;   // CV_8U
  cv::Mat gt;       // CV_32F z (0 = invalid)
  cv::Mat lam, mask;// raw lambda / validity, CV_32F
  cv::Mat fill;     // hole prior lambda (FillLambda), CV_32F, empty without hole_prior
};

uint64_t Mix(uint64_t a, uint64_t b) {
  uint64_t z = a + 0x9e3779b97f4a7c15ull * (b + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

struct Batch {
  torch::Tensor rgb, depth_in, raw_lam, raw_mask, fill_lam, gt_lam, gt_mask, target;
};

// One augmented crop into row `slot` of the batch tensors.
void MakeSample(const TrainImage& im, const TrainOptions& o, uint64_t key, Batch* b, int slot) {
  std::mt19937_64 rng(key);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const int cw = o.crop_width, ch = o.crop_height, W = im.rgb.cols, H = im.rgb.rows;
  double s = o.scale_min + (o.scale_max - o.scale_min) * U(rng);
  s = std::max({s, double(cw) / W, double(ch) / H});
  // Region of the working image that becomes the crop.
  const double rw = cw / s, rh = ch / s;
  const double x0 = U(rng) * (W - rw), y0 = U(rng) * (H - rh);
  const bool flip = o.flip && U(rng) < 0.5;
  const double bright = 1 + o.jitter * (2 * U(rng) - 1), contrast = 1 + o.jitter * (2 * U(rng) - 1),
               sat = 1 + o.jitter * (2 * U(rng) - 1);
  // Affine map crop -> working image: x_w = x0 + (x_c + 0.5) / s - 0.5.
  cv::Mat M = (cv::Mat_<double>(2, 3) << 1.0 / s, 0, x0 + 0.5 / s - 0.5, 0, 1.0 / s, y0 + 0.5 / s - 0.5);
  if (flip) M = (cv::Mat_<double>(2, 3) << -1.0 / s, 0, x0 + (cw - 0.5) / s - 0.5, 0, 1.0 / s, y0 + 0.5 / s - 0.5);
  const int warp = cv::WARP_INVERSE_MAP;
  cv::Mat rgb, lab, gt, ml, m;
  cv::warpAffine(im.rgb, rgb, M, cv::Size(cw, ch), cv::INTER_LINEAR | warp, cv::BORDER_REFLECT);
  cv::warpAffine(im.labels, lab, M, cv::Size(cw, ch), cv::INTER_NEAREST | warp, cv::BORDER_CONSTANT, 0);
  if (!im.gt.empty()) cv::warpAffine(im.gt, gt, M, cv::Size(cw, ch), cv::INTER_NEAREST | warp, cv::BORDER_CONSTANT, 0);
  else gt = cv::Mat::zeros(ch, cw, CV_32F);
  cv::warpAffine(im.lam.mul(im.mask), ml, M, cv::Size(cw, ch), cv::INTER_LINEAR | warp, cv::BORDER_CONSTANT, 0);
  cv::warpAffine(im.mask, m, M, cv::Size(cw, ch), cv::INTER_LINEAR | warp, cv::BORDER_CONSTANT, 0);
  cv::Mat fill;
  if (!im.fill.empty()) cv::warpAffine(im.fill, fill, M, cv::Size(cw, ch), cv::INTER_LINEAR | warp, cv::BORDER_REFLECT);
  // Colour jitter on floats.
  cv::Mat f;
  rgb.convertTo(f, CV_32FC3);
  cv::Mat gray;
  cv::cvtColor(f, gray, cv::COLOR_RGB2GRAY);
  const double mean_gray = cv::mean(gray)[0];
  cv::Mat gray3;
  cv::cvtColor(gray, gray3, cv::COLOR_GRAY2RGB);
  f = gray3 + (f - gray3) * sat;
  f = (f - cv::Scalar::all(mean_gray)) * contrast + cv::Scalar::all(mean_gray);
  f = f * bright;
  f.convertTo(rgb, CV_8UC3);  // saturating
  b->rgb[slot].copy_(RgbToTensor(rgb.ptr<uint8_t>(), cw, ch));
  torch::Tensor t_lam = b->raw_lam[slot][0], t_m = b->raw_mask[slot][0], t_gl = b->gt_lam[slot][0],
                t_gm = b->gt_mask[slot][0], t_t = b->target[slot];
  auto acc_lam = t_lam.accessor<float, 2>();
  auto acc_m = t_m.accessor<float, 2>();
  auto acc_gl = t_gl.accessor<float, 2>();
  auto acc_gm = t_gm.accessor<float, 2>();
  auto acc_t = t_t.accessor<int64_t, 2>();
  const int C = o.model.num_classes;
  for (int y = 0; y < ch; ++y) {
    for (int x = 0; x < cw; ++x) {
      const float mm = m.at<float>(y, x);
      const bool ok = mm >= 0.5f;
      acc_m[y][x] = ok ? 1.f : 0.f;
      acc_lam[y][x] = ok ? ml.at<float>(y, x) / mm : 0.f;
      const uint8_t id = ClassTable::ToChallengeId(lab.at<uint8_t>(y, x));
      acc_t[y][x] = (id >= 1 && id <= C) ? id - 1 : -100;
      const float z = gt.at<float>(y, x);
      const bool gok = ValidDepth(z) && z >= 0.3f && z <= 60.f && id != ClassTable::kUnknown && id != ClassTable::kBackground;
      acc_gm[y][x] = gok ? 1.f : 0.f;
      acc_gl[y][x] = gok ? -std::log(z) : 0.f;
    }
  }
  if (!fill.empty()) {
    b->fill_lam[slot][0].copy_(torch::from_blob(fill.ptr<float>(), {ch, cw}, torch::kFloat32));
    b->depth_in[slot].copy_(EncodeDepthInput(b->raw_lam[slot], b->raw_mask[slot], b->fill_lam[slot]));
  } else {
    b->depth_in[slot].copy_(EncodeDepthInput(b->raw_lam[slot], b->raw_mask[slot]));
  }
}

nlohmann::json SettingsJson(const TrainOptions& o, const std::vector<std::string>& image_names) {
  // "batch" is the global batch (ranks x --batch): a checkpoint resumes with any world size that
  // keeps it, and one written by a single process (world 1) reads the same.
  nlohmann::json j;
  j["model"] = nlohmann::json::parse(o.model.ToJson());
  j["raw"] = o.raw.ToString();
  j["cams"] = o.cams;
  j["epochs"] = o.epochs;
  j["batch"] = int64_t(o.batch) * o.dist.world_size;
  j["crop"] = {o.crop_width, o.crop_height};
  j["lr"] = {o.lr, o.lr_min};
  j["alpha"] = o.alpha;
  j["depth_scale"] = o.depth_scale;
  j["class_weights"] = o.class_weights;
  j["scale"] = {o.scale_min, o.scale_max};
  j["flip"] = o.flip;
  j["jitter"] = o.jitter;
  j["seed"] = o.seed;
  uint64_t h = 1469598103934665603ull;
  for (const auto& n : image_names)
    for (unsigned char c : n) h = (h ^ c) * 1099511628211ull;
  j["images"] = image_names.size();
  j["images_hash"] = std::to_string(h);
  // Only when used, so checkpoints written before these options still resume.
  if (!o.init.empty()) j["init"] = o.init;
  if (!o.freeze.empty()) j["freeze"] = o.freeze;
  if (o.model.uncertainty) j["uncertainty_weight"] = o.uncertainty_weight;
  return j;
}

std::vector<float> ClassWeights(const TrainOptions& o, const std::vector<TrainImage>& ims) {
  const int C = o.model.num_classes;
  if (o.class_weights == "none") return {};
  if (o.class_weights == "sqrt") {
    std::vector<double> n(C, 0);
    for (const auto& im : ims)
      for (int i = 0; i < im.labels.rows * im.labels.cols; ++i) {
        const uint8_t id = ClassTable::ToChallengeId(im.labels.ptr<uint8_t>()[i]);
        if (id >= 1 && id <= C) n[id - 1] += 1;
      }
    std::vector<double> present;
    for (double v : n)
      if (v > 0) present.push_back(v);
    GEOSEM_CHECK(!present.empty(), "class weights: the training labels hold no class 1..", C);
    std::nth_element(present.begin(), present.begin() + present.size() / 2, present.end());
    const double med = present[present.size() / 2];
    std::vector<float> w(C, 1.f);
    for (int c = 0; c < C; ++c)
      if (n[c] > 0) w[c] = float(std::clamp(std::sqrt(med / n[c]), 0.2, 5.0));
    return w;
  }
  std::vector<float> w;
  std::stringstream ss(o.class_weights);
  std::string tok;
  while (std::getline(ss, tok, ',')) {
    try {
      w.push_back(std::stof(tok));
    } catch (const std::exception&) {
      Fail("--class-weights: '", tok, "' is not a number (give none, sqrt or ", C, " comma-separated weights)");
    }
  }
  GEOSEM_CHECK(int(w.size()) == C, "--class-weights: ", w.size(), " weights given, the model has ", C, " classes");
  for (float v : w) GEOSEM_CHECK(v >= 0 && std::isfinite(v), "--class-weights: weights must be finite and >= 0");
  return w;
}

std::string FormatDuration(double s) {
  char buf[32];
  if (s < 90) std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 5400) std::snprintf(buf, sizeof buf, "%.0fm", s / 60);
  else std::snprintf(buf, sizeof buf, "%.1fh", s / 3600);
  return buf;
}

void SetLr(torch::optim::Adam& opt, double lr) {
  for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
}

}  // namespace

std::vector<EvalFrame> LoadEvalFrames(const std::vector<std::string>& dirs, const std::vector<int>& cams,
                                      const RawDepthOptions& raw, bool show_progress, bool with_raw) {
  std::vector<EvalFrame> out;
  for (const auto& dir : ExpandSequences(dirs)) {
    const io::Sequence seq = io::Sequence::Open(dir);
    const Jobs jobs = SequenceJobs(seq, cams, true, with_raw);
    const std::vector<DepthImage> raws =
        with_raw ? CachedRawDepth(seq, jobs, raw, show_progress) : std::vector<DepthImage>(jobs.size());
    const size_t base = out.size();
    out.resize(base + jobs.size());
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
      EvalFrame& e = out[base + i];
      e.view = seq.LoadView(jobs[i].first, jobs[i].second);
      e.raw = raws[i];
      e.name = seq.name() + "/" + io::FrameStem(jobs[i].first, jobs[i].second);
    });
  }
  return out;
}

TrainResult Train(const TrainOptions& o) {
  o.Check();
  Stopwatch wall;
  TrainResult result;
  torch::set_num_threads(ResolveThreads(o.threads));
  const torch::Device device = ParseDevice(o.device);
  const std::string ckpt_path = o.checkpoint.empty() ? o.out + ".ckpt" : o.checkpoint;
  // Distributed: rank 0 (the lead) writes every file and the log.
  const int rank = o.dist.rank, world = o.dist.world_size;
  const bool lead = rank == 0;
  const bool show = o.progress && lead;
  // Output folders must be writable before hours of work.
  if (lead)
    for (const std::string& p : {o.out, ckpt_path}) {
      const fs::path parent = fs::path(p).parent_path();
      if (!parent.empty()) EnsureDirectory(parent.string());
    }

  // ---- Which losses: a task is trained when the arch has it and its part is not frozen.
  auto frozen = [&](const std::string& part) { return std::find(o.freeze.begin(), o.freeze.end(), part) != o.freeze.end(); };
  const bool train_sem = o.model.HasSemantics() && !frozen("semantics");
  const bool train_depth = o.model.HasDepth() && !frozen("depth");
  const bool train_unc = o.model.HasUncertainty() && !frozen("uncertainty");
  GEOSEM_CHECK(train_sem || train_depth || train_unc, "--freeze ", [&] {
    std::string l;
    for (const auto& f : o.freeze) l += (l.empty() ? "" : ",") + f;
    return l;
  }(), ": nothing left to train in the ", o.model.arch, " model (every output part is frozen)");
  const bool with_raw = o.model.depth_input != "none";

  // ---- Data: check every file first, then raw depth (cached), then working-resolution images.
  const std::vector<std::string> seq_dirs = ExpandSequences(o.data);
  std::vector<io::Sequence> seqs;
  std::vector<Jobs> seq_jobs;
  for (const auto& d : seq_dirs) {
    seqs.push_back(io::Sequence::Open(d));
    seq_jobs.push_back(SequenceJobs(seqs.back(), o.cams, train_depth || train_unc, with_raw));
  }
  if (o.max_images > 0) {  // an evenly spaced subset of the sorted image list
    size_t total = 0;
    for (const auto& j : seq_jobs) total += j.size();
    if (size_t(o.max_images) < total) {
      std::vector<char> keep(total, 0);
      for (int i = 0; i < o.max_images; ++i) keep[size_t((double(i) + 0.5) * double(total) / o.max_images)] = 1;
      size_t g = 0;
      for (size_t s = 0; s < seqs.size(); ++s) {
        Jobs kept;
        for (const auto& j : seq_jobs[s])
          if (keep[g++]) kept.push_back(j);
        seq_jobs[s] = kept;
      }
      for (size_t s = seqs.size(); s-- > 0;)
        if (seq_jobs[s].empty()) {
          seqs.erase(seqs.begin() + s);
          seq_jobs.erase(seq_jobs.begin() + s);
        }
    }
  }
  std::vector<std::string> names;
  for (size_t s = 0; s < seqs.size(); ++s)
    for (const auto& j : seq_jobs[s]) names.push_back(seqs[s].name() + "/" + io::FrameStem(j.first, j.second));
  if (!o.val.empty() && lead) {  // validation files are checked before training starts too
    for (const auto& d : ExpandSequences(o.val)) SequenceJobs(io::Sequence::Open(d), o.cams, true, with_raw);
  }
  const nlohmann::json settings = SettingsJson(o, names);

  // ---- Distributed: rendezvous (every rank with the same settings), then the raw-depth cache
  // shared out (rank r computes every world-th missing entry; on a shared file system the others
  // then read it, elsewhere they compute the rest).
  std::unique_ptr<DistContext> dist;
  if (o.dist.active()) {
    nlohmann::json rv = settings;
    rv["world_size"] = world;
    rv["local_batch"] = o.batch;
    rv["max_steps"] = o.max_steps;
    rv["resume"] = o.resume;
    rv["backend"] = o.dist.backend;
    rv["device"] = o.device;
    rv["batchnorm"] = o.batchnorm;
    dist = DistContext::Connect(o.dist, rv.dump());
    if (show)
      std::fprintf(stderr, "train: rank 0 of %d joined at %s (global batch %d = %d x %d)\n", world, o.dist.init.c_str(),
                   world * o.batch, world, o.batch);
    if (with_raw) {
      for (size_t s = 0; s < seqs.size(); ++s) {
        Jobs mine;
        for (size_t i = rank; i < seq_jobs[s].size(); i += world) mine.push_back(seq_jobs[s][i]);
        if (!mine.empty()) CachedRawDepth(seqs[s], mine, o.raw, show);
      }
      dist->WaitAll("raw-depth-cache");
    }
  }
  const int Ww = o.model.work_width, Hw = o.model.work_height;
  std::vector<TrainImage> ims(names.size());
  {
    size_t base = 0;
    for (size_t s = 0; s < seqs.size(); ++s) {
      const std::vector<DepthImage> raws =
          with_raw ? CachedRawDepth(seqs[s], seq_jobs[s], o.raw, show) : std::vector<DepthImage>(seq_jobs[s].size());
      tbb::parallel_for(size_t(0), seq_jobs[s].size(), [&](size_t i) {
        const View v = seqs[s].LoadView(seq_jobs[s][i].first, seq_jobs[s][i].second);
        const std::string where = seqs[s].Path(v.cam, v.frame, io::kImageSuffix);
        GEOSEM_CHECK(!v.labels.empty(), seqs[s].Path(v.cam, v.frame, io::kLabelSuffix), ": missing labels");
        GEOSEM_CHECK(v.labels.SameSize(v.rgb), seqs[s].Path(v.cam, v.frame, io::kLabelSuffix), ": size differs from ", where);
        TrainImage& t = ims[base + i];
        t.rgb = ResizeRgb(v.rgb, Ww, Hw);
        t.labels = ResizeLabels(v.labels, Ww, Hw);
        if (!v.depth.empty()) t.gt = ResizeDepthNearest(v.depth, Ww, Hw);
        if (with_raw) {
          RawDepthToLambda(raws[i], Ww, Hw, &t.lam, &t.mask);
        } else {
          t.lam = cv::Mat::zeros(Hw, Ww, CV_32F);
          t.mask = cv::Mat::zeros(Hw, Ww, CV_32F);
        }
        if (o.model.hole_prior && with_raw) t.fill = FillLambda(t.lam, t.mask, float(kLambdaCenter));
      });
      base += seq_jobs[s].size();
    }
  }
  const int N = int(ims.size());
  GEOSEM_CHECK(N >= 1, "no training image");
  result.num_images = N;
  std::vector<EvalFrame> val_frames;
  if (!o.val.empty() && lead) val_frames = LoadEvalFrames(o.val, o.cams, o.raw, show, with_raw);
  const std::vector<float> class_w = ClassWeights(o, ims);
  if (dist) dist->WaitAll("data-loaded");

  // ---- Model, optimiser, state (fresh or from the checkpoint).
  torch::manual_seed(o.seed);
  Net net = MakeNet(o.model);
  net->set_channels_last_training(o.channels_last && o.device == "cpu");
  // Parts to freeze: every name must be a part of this arch.
  const auto parts = net->Parts();
  std::vector<std::string> frozen_children;
  for (const auto& f : o.freeze) {
    auto it = std::find_if(parts.begin(), parts.end(), [&](const auto& p) { return p.first == f; });
    if (it == parts.end()) {
      std::string have;
      for (const auto& p : parts) have += (have.empty() ? "" : ", ") + p.first;
      Fail("--freeze: the ", o.model.arch, " model has no part '", f, "' (its parts: ", have, ")");
    }
    frozen_children.insert(frozen_children.end(), it->second.begin(), it->second.end());
  }
  // The checkpoint to resume from: rank 0's file, sent to every rank (no shared file system needed).
  std::string ckpt_bytes;
  if (o.resume && lead && FileExists(ckpt_path)) {
    {
      torch::serialize::InputArchive check;
      OpenArchive(check, ckpt_path);  // a damaged file is one line naming it
    }
    const std::vector<uint8_t> bytes = ReadFileBytes(ckpt_path);
    ckpt_bytes.assign(bytes.begin(), bytes.end());
  }
  if (dist) ckpt_bytes = dist->BroadcastBytes(ckpt_bytes, "sending the checkpoint to every rank");
  const bool has_ckpt = !ckpt_bytes.empty();
  if (!o.init.empty() && !has_ckpt) {
    ModelFileInfo init_info;
    const ModelFileInfo head = ReadModelFileInfo(o.init);
    GEOSEM_CHECK(head.config.SameArchitecture(o.model), o.init, ": --init model is a ", head.config.arch, " of width ",
                 head.config.width, " with ", head.config.num_classes, " classes (residual ", head.config.residual,
                 ", hole prior ", head.config.hole_prior, "); this training builds a ", o.model.arch, " of width ",
                 o.model.width, " with ", o.model.num_classes, " classes (residual ", o.model.residual, ", hole prior ",
                 o.model.hole_prior, ")");
    Net init = LoadModelFile(o.init, &init_info);
    CopyWeights(init, net);
  }
  std::vector<torch::Tensor> trainable;
  {
    std::vector<bool> is_frozen;
    for (const auto& child : net->named_children()) {
      const bool fz = std::find(frozen_children.begin(), frozen_children.end(), child.key()) != frozen_children.end();
      for (auto& p : child.value()->parameters()) {
        p.set_requires_grad(!fz);
        if (!fz) trainable.push_back(p);
      }
    }
  }
  // Train mode everywhere but in the frozen parts (their BatchNorm keeps its running statistics).
  auto train_mode = [&] {
    net->train();
    for (const auto& child : net->named_children())
      if (std::find(frozen_children.begin(), frozen_children.end(), child.key()) != frozen_children.end())
        child.value()->eval();
  };
  net->to(device);
  if (dist && !has_ckpt) {  // every rank starts from rank 0's weights (and BatchNorm statistics)
    torch::NoGradGuard ng;
    for (auto& p : net->parameters()) {
      torch::Tensor t = p.detach();
      dist->Broadcast(t, 0, "sending the initial weights");
    }
    for (auto& b : net->buffers()) {
      torch::Tensor t = b.detach();
      dist->Broadcast(t, 0, "sending the initial weights");
    }
  }
  torch::optim::Adam opt(trainable, torch::optim::AdamOptions(o.lr));
  // A step trains on the global batch: `batch` crops on each of the `world` ranks.
  const int64_t global_batch = int64_t(o.batch) * world;
  const int64_t steps_per_epoch = std::max<int64_t>(1, N / global_batch);
  const int64_t total_steps = steps_per_epoch * o.epochs;
  int epoch = 0;
  int64_t step_in_epoch = 0, global_step = 0;
  nlohmann::json history = nlohmann::json::array();
  double epoch_loss_sum = 0, epoch_ld_sum = 0, epoch_lc_sum = 0, epoch_lu_sum = 0;
  int64_t epoch_loss_n = 0;
  if (has_ckpt) {
    torch::serialize::InputArchive ar;
    try {
      ar.load_from(ckpt_bytes.data(), ckpt_bytes.size());
    } catch (const std::exception& e) {
      Fail(ckpt_path, ": not a readable checkpoint (", FirstLine(e.what()), ")");
    }
    c10::IValue st;
    GEOSEM_CHECK(ar.try_read("train_state", st) && st.isString(), ckpt_path, ": not a geosem training checkpoint");
    const auto state = nlohmann::json::parse(st.toStringRef());
    const auto& saved = state.at("settings");
    for (auto it = settings.begin(); it != settings.end(); ++it) {
      if (it.key() == "batch" && saved.contains("batch") && saved["batch"] != it.value())
        Fail(ckpt_path, ": checkpoint was written with a global batch of ", saved["batch"].dump(), " crops (ranks x --batch), now ",
             it.value().dump(), " (", world, " x ", o.batch, "); resume with --batch such that --world-size x --batch = ",
             saved["batch"].dump());
      GEOSEM_CHECK(saved.contains(it.key()) && saved[it.key()] == it.value(), ckpt_path,
                   ": checkpoint was written for other training settings ('", it.key(), "' was ",
                   saved.contains(it.key()) ? saved[it.key()].dump() : "absent", ", now ", it.value().dump(), ")");
    }
    torch::serialize::InputArchive mar;
    GEOSEM_CHECK(ar.try_read("model", mar), ckpt_path, ": checkpoint has no model");
    Net loaded = ReadModel(mar, ckpt_path);
    CopyWeights(loaded, net);
    torch::serialize::InputArchive oar;
    GEOSEM_CHECK(ar.try_read("optim", oar), ckpt_path, ": checkpoint has no optimiser state");
    opt.load(oar);
    if (!device.is_cpu()) {  // the archive's Adam moments come back on the CPU
      for (auto& kv : opt.state()) {
        auto& st = static_cast<torch::optim::AdamParamState&>(*kv.second);
        st.exp_avg(st.exp_avg().to(device));
        st.exp_avg_sq(st.exp_avg_sq().to(device));
        if (st.max_exp_avg_sq().defined()) st.max_exp_avg_sq(st.max_exp_avg_sq().to(device));
      }
    }
    epoch = state.at("epoch");
    step_in_epoch = state.at("step_in_epoch");
    global_step = state.at("global_step");
    history = state.at("history");
    epoch_loss_sum = state.value("epoch_loss_sum", 0.0);
    epoch_ld_sum = state.value("epoch_ld_sum", 0.0);
    epoch_lc_sum = state.value("epoch_lc_sum", 0.0);
    epoch_lu_sum = state.value("epoch_lu_sum", 0.0);
    epoch_loss_n = state.value("epoch_loss_n", int64_t(0));
    SetLr(opt, state.at("lr").get<double>());  // LibTorch's load does not restore it
    result.resumed = true;
    if (show)
      std::fprintf(stderr, "train: resumed from %s at epoch %d step %lld/%lld (global step %lld, lr %.3g)\n",
                   ckpt_path.c_str(), epoch + 1, (long long)step_in_epoch, (long long)steps_per_epoch,
                   (long long)global_step, state.at("lr").get<double>());
  }
  torch::Tensor weight_t;
  if (!class_w.empty()) weight_t = torch::tensor(class_w).to(device);

  double current_lr = LearningRateAt(o, global_step, total_steps);
  auto save_checkpoint = [&] {
    torch::serialize::OutputArchive ar, mar, oar;
    WriteModel(mar, net, "{}", false);
    ar.write("model", mar);
    opt.save(oar);
    ar.write("optim", oar);
    nlohmann::json state;
    state["settings"] = settings;
    state["epoch"] = epoch;
    state["step_in_epoch"] = step_in_epoch;
    state["global_step"] = global_step;
    state["lr"] = current_lr;
    state["history"] = history;
    state["epoch_loss_sum"] = epoch_loss_sum;
    state["epoch_ld_sum"] = epoch_ld_sum;
    state["epoch_lc_sum"] = epoch_lc_sum;
    state["epoch_lu_sum"] = epoch_lu_sum;
    state["epoch_loss_n"] = epoch_loss_n;
    ar.write("train_state", c10::IValue(state.dump()));
    SaveArchiveAtomic(ar, ckpt_path);
  };

  if (show)
    std::fprintf(stderr, "train: %s width %.3g, %lld parameters, %d images (%zu sequences), %d validation frames, "
                 "%lld steps/epoch x %d epochs, batch %lld of %dx%d crops%s, %d threads%s\n",
                 o.model.arch.c_str(), o.model.width, (long long)CountParameters(*net), N, seqs.size(), int(val_frames.size()),
                 (long long)steps_per_epoch, o.epochs, (long long)global_batch, o.crop_width, o.crop_height,
                 world > 1 ? (" (" + std::to_string(world) + " ranks x " + std::to_string(o.batch) + ")").c_str() : "",
                 torch::get_num_threads(), world > 1 ? " per rank" : "");
  // Gradients summed over the ranks, bucketed, overlapping backward.
  std::unique_ptr<GradientBuckets> buckets;
  if (dist) buckets = std::make_unique<GradientBuckets>(*dist, trainable, o.bucket_mb);
  std::vector<double> step_times, comm_times;
  Stopwatch since_ckpt, since_print;
  int64_t steps_here = 0;
  const int B = o.batch, cw = o.crop_width, chh = o.crop_height;
  bool stopped = false;
  train_mode();
  for (; epoch < o.epochs && !stopped; ++epoch) {
    std::vector<int> perm(N);
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), std::mt19937_64(Mix(o.seed, 1000003ull + epoch)));
    for (; step_in_epoch < steps_per_epoch; ++step_in_epoch) {
      if (o.max_steps > 0 && global_step >= o.max_steps) {
        stopped = true;
        break;
      }
      current_lr = LearningRateAt(o, global_step, total_steps);
      SetLr(opt, current_lr);
      Batch b;
      b.rgb = torch::empty({B, 3, chh, cw});
      b.depth_in = torch::empty({B, 2, chh, cw});
      b.raw_lam = torch::empty({B, 1, chh, cw});
      b.raw_mask = torch::empty({B, 1, chh, cw});
      b.gt_lam = torch::empty({B, 1, chh, cw});
      if (o.model.hole_prior && with_raw) b.fill_lam = torch::empty({B, 1, chh, cw});
      b.gt_mask = torch::empty({B, 1, chh, cw});
      b.target = torch::empty({B, chh, cw}, torch::kInt64);
      // This rank's shard of the global batch: slots rank*B .. rank*B+B-1 (the augmentation key is
      // the global slot, so any world size with the same global batch draws the same crops).
      tbb::parallel_for(0, B, [&](int slot) {
        const int64_t gslot = int64_t(rank) * B + slot;
        const int idx = perm[(step_in_epoch * global_batch + gslot) % N];
        MakeSample(ims[idx], o, Mix(Mix(o.seed, epoch), Mix(step_in_epoch, gslot)), &b, slot);
      });
      Stopwatch step_watch;
      const double wait0 = dist ? dist->wait_seconds() : 0.0;
      SyncBatchNormScope sync_bn(o.batchnorm == "sync" ? dist.get() : nullptr);
      const NetOutput out = net->forward(b.rgb.to(device), with_raw ? b.depth_in.to(device) : torch::Tensor());
      torch::Tensor loss = torch::zeros({}, torch::TensorOptions().device(device));
      torch::Tensor ld = torch::zeros({}), lc = torch::zeros({}), lu = torch::zeros({});
      {
        // Both tasks: alpha / (1 - alpha); one task (single-task arch or the other one frozen): weight 1.
        // Each mean is a sum over this rank's pixels divided by the count over the global batch, so
        // the ranks' losses add up to the global batch's loss (and their gradients to its gradient).
        const double wd = train_sem ? o.alpha : 1.0, wc = train_depth ? 1 - o.alpha : 1.0;
        const torch::Tensor gm = b.gt_mask.to(device);
        const torch::Tensor tgt = b.target.to(device);
        double n_depth = 0, n_sem = 0;
        {
          torch::NoGradGuard ng;
          if (train_depth || train_unc) n_depth = gm.sum().item<double>();
          if (train_sem) {
            const torch::Tensor valid = tgt != -100;
            n_sem = weight_t.defined()
                        ? weight_t.index_select(0, tgt.clamp_min(0).flatten()).view(tgt.sizes()).masked_fill(~valid, 0).sum().item<double>()
                        : valid.sum().item<double>();
          }
        }
        torch::Tensor counts = torch::tensor({n_depth, n_sem}, torch::kDouble);
        if (dist) dist->AllReduceSum(counts, "all-reducing the loss's pixel counts");
        if (train_depth || train_unc) {
          const torch::Tensor lam = ComposeLambda(b.raw_lam.to(device), b.raw_mask.to(device), out.depth_head, o.model.residual,
                                                  b.fill_lam.defined() ? b.fill_lam.to(device) : torch::Tensor());
          const torch::Tensor err = (lam - b.gt_lam.to(device)).abs();
          const double nd = std::max(1.0, counts[0].item<double>());
          if (train_depth) {
            ld = (err * gm).sum() / nd * o.depth_scale;
            if (wd > 0) loss = loss + wd * ld;
          }
          if (train_unc) {
            // Laplace negative log-likelihood |e| / b + log b of the lambda error (in lambda: the
            // depth loss's working quantity up to the constant factor depth_scale, which only
            // shifts the NLL by a constant). The error is detached: the uncertainty head learns
            // the scale of the errors the depth head makes (b = E|e| at the optimum), and the
            // depth head keeps its L1 loss, so its accuracy cannot be traded for lower confidence.
            const torch::Tensor lb = out.log_b;
            lu = ((err.detach() * torch::exp(-lb) + lb) * gm).sum() / nd;
            loss = loss + o.uncertainty_weight * lu;
          }
        }
        if (train_sem) {
          auto ce = F::CrossEntropyFuncOptions().ignore_index(-100).reduction(torch::kSum);
          if (weight_t.defined()) ce.weight(weight_t);
          lc = F::cross_entropy(out.logits, tgt, ce) / std::max(1e-12, counts[1].item<double>());
          if (wc > 0) loss = loss + wc * lc;
        }
      }
      opt.zero_grad();
      if (buckets) buckets->BeginStep();
      loss.backward();
      if (buckets) buckets->Finish();
      opt.step();
      ++global_step;
      ++steps_here;
      // The logged losses are the global batch's (the ranks' shares summed).
      torch::Tensor lvals =
          torch::tensor({loss.item<double>(), ld.item<double>(), lc.item<double>(), lu.item<double>()}, torch::kDouble);
      if (dist) dist->AllReduceSum(lvals, "all-reducing the loss");
      step_times.push_back(step_watch.ElapsedSeconds());
      comm_times.push_back(dist ? dist->wait_seconds() - wait0 : 0.0);
      const double lv = lvals[0].item<double>();
      GEOSEM_CHECK(std::isfinite(lv), "training diverged: loss is ", lv, " at global step ", global_step);
      epoch_loss_sum += lv;
      epoch_ld_sum += lvals[1].item<double>();
      epoch_lc_sum += lvals[2].item<double>();
      epoch_lu_sum += lvals[3].item<double>();
      ++epoch_loss_n;
      if (show && (since_print.ElapsedSeconds() > 20 || step_in_epoch + 1 == steps_per_epoch)) {
        since_print.Restart();
        const double el = wall.ElapsedSeconds();
        const double rate = steps_here / std::max(1e-9, el);
        const double eta = (total_steps - global_step) / std::max(1e-9, rate);
        std::fprintf(stderr,
                     "train: epoch %d/%d step %lld/%lld loss %.4f (depth %.4f, sem %.4f%s) lr %.2e  %.1f img/s  elapsed %s  eta %s\n",
                     epoch + 1, o.epochs, (long long)step_in_epoch + 1, (long long)steps_per_epoch,
                     epoch_loss_sum / epoch_loss_n, epoch_ld_sum / epoch_loss_n, epoch_lc_sum / epoch_loss_n,
                     o.model.uncertainty ? (", uncertainty NLL " + FormatFixed(epoch_lu_sum / epoch_loss_n)).c_str() : "",
                     current_lr,
                     rate * global_batch, FormatDuration(el).c_str(), FormatDuration(eta).c_str());
      }
      if (lead && since_ckpt.ElapsedSeconds() > o.checkpoint_minutes * 60) {
        ++step_in_epoch;  // the checkpoint resumes after this step
        save_checkpoint();
        --step_in_epoch;
        since_ckpt.Restart();
      }
    }
    if (stopped) break;
    // ---- Epoch end: history, validation, checkpoint.
    nlohmann::json h;
    h["epoch"] = epoch + 1;
    h["loss"] = epoch_loss_sum / std::max<int64_t>(1, epoch_loss_n);
    h["depth_loss"] = epoch_ld_sum / std::max<int64_t>(1, epoch_loss_n);
    h["sem_loss"] = epoch_lc_sum / std::max<int64_t>(1, epoch_loss_n);
    if (o.model.uncertainty) h["uncertainty_nll"] = epoch_lu_sum / std::max<int64_t>(1, epoch_loss_n);
    h["lr"] = current_lr;
    h["elapsed_s"] = wall.ElapsedSeconds();
    result.last_loss = h["loss"];
    if (lead && o.validate && !val_frames.empty() && ((epoch + 1) % o.val_every == 0 || epoch + 1 == o.epochs)) {
      PredictorOptions po;
      po.device = o.device;
      const DepthSemanticsPredictor pred = MakePredictor(net, po);
      const ValidationResult v = o.validate(pred, val_frames);
      train_mode();
      h["val"] = nlohmann::json::parse(v.json);
      h["val_score"] = v.score;
      if (show) std::fprintf(stderr, "train: epoch %d validation: %s\n", epoch + 1, v.line.c_str());
    }
    history.push_back(h);
    epoch_loss_sum = epoch_ld_sum = epoch_lc_sum = epoch_lu_sum = 0;
    epoch_loss_n = 0;
    step_in_epoch = 0;
    ++epoch;
    if (lead) save_checkpoint();
    --epoch;
    since_ckpt.Restart();
    // The others wait (for as long as rank 0's heartbeat goes on) while rank 0 validates and saves.
    if (dist) dist->WaitAll("epoch-" + std::to_string(epoch + 1));
  }
  if (stopped && lead) save_checkpoint();
  result.epochs_done = epoch;
  result.steps = global_step;
  result.lr = current_lr;
  result.train_seconds = wall.ElapsedSeconds();
  result.history_json = history.dump();
  result.step_seconds = Median(step_times);
  result.comm_seconds = Median(comm_times);
  if (!stopped && lead) {
    nlohmann::json info;
    info["settings"] = settings;
    info["history"] = history;
    info["train_seconds_last_run"] = result.train_seconds;
    info["steps"] = global_step;
    info["step_seconds_median"] = result.step_seconds;
    if (world > 1)
      info["distributed"] = {{"world_size", world}, {"local_batch", o.batch}, {"backend", o.dist.backend},
                             {"step_seconds_median", result.step_seconds}, {"comm_seconds_median", result.comm_seconds}};
    SaveModelFile(o.out, net, info.dump(), true);
    WriteFileAtomic(o.out + ".train.json", [&](std::ostream& os) { os << info.dump(1) << "\n"; });
  }
  if (dist) dist->Leave();
  return result;
}

}  // namespace geosem::net
