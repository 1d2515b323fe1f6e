#include "geosem/pipeline/perception.h"

#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <exception>
#include <functional>
#include <mutex>
#include <sstream>
#include <thread>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/timing.h"

#ifdef GEOSEM_HAVE_TORCH
#include "geosem/net/model_file.h"
#include "geosem/net/predictor.h"
#endif

namespace geosem::pipeline {

namespace {

LabelImage ArgmaxLabels(const ClassScores& s, const std::vector<uint8_t>& ids) {
  LabelImage l(s.width, s.height, 0);
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      const float* p = s.pixel(x, y);
      int best = 0;
      for (int c = 1; c < s.num_classes; ++c)
        if (p[c] > p[best]) best = c;
      l(x, y) = ids[best];
    }
  return l;
}

// One long-lived thread that runs jobs handed to it, one at a time. The network runs here: LibTorch's
// intra-op pool (OpenMP) is bound to the thread that calls it, and a pipeline stage runs on any
// TBB worker; calling the network from ever new threads would build a new OpenMP team for each
// (measured: 2.5 s instead of 70 ms per frame, the old teams spinning).
class DedicatedThread {
 public:
  DedicatedThread() : thread_([this] { Loop(); }) {}
  ~DedicatedThread() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  // Runs `job` on the thread and waits for it; rethrows what it threw.
  void Run(std::function<void()> job) {
    std::unique_lock<std::mutex> lock(mu_);
    job_ = std::move(job);
    error_ = nullptr;
    pending_ = true;
    cv_.notify_all();
    cv_.wait(lock, [this] { return !pending_; });
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void Loop() {
    std::unique_lock<std::mutex> lock(mu_);
    for (;;) {
      cv_.wait(lock, [this] { return pending_ || stop_; });
      if (stop_) return;
      lock.unlock();
      std::exception_ptr err;
      try {
        job_();
      } catch (...) {
        err = std::current_exception();
      }
      lock.lock();
      error_ = err;
      pending_ = false;
      cv_.notify_all();
    }
  }
  std::mutex mu_;
  std::condition_variable cv_;
  std::function<void()> job_;
  std::exception_ptr error_;
  bool pending_ = false, stop_ = false;
  std::thread thread_;
};

}  // namespace

DepthSource ParseDepthSource(const std::string& name) {
  if (name == "net") return DepthSource::kNet;
  if (name == "sgbm") return DepthSource::kSgbm;
  if (name == "elas") return DepthSource::kElas;
  if (name == "gt") return DepthSource::kGt;
  Fail("--depth expects net, sgbm, elas or gt, got '", name, "'");
}

LabelSource ParseLabelSource(const std::string& name) {
  if (name == "net") return LabelSource::kNet;
  if (name == "gt") return LabelSource::kGt;
  if (name == "none") return LabelSource::kNone;
  Fail("--labels expects net, gt or none, got '", name, "'");
}

const char* DepthSourceName(DepthSource s) {
  switch (s) {
    case DepthSource::kNet: return "net";
    case DepthSource::kSgbm: return "sgbm";
    case DepthSource::kElas: return "elas";
    case DepthSource::kGt: return "gt";
  }
  return "?";
}

const char* LabelSourceName(LabelSource s) {
  switch (s) {
    case LabelSource::kNet: return "net";
    case LabelSource::kGt: return "gt";
    case LabelSource::kNone: return "none";
  }
  return "?";
}

void PerceptionOptions::Check() const {
  GEOSEM_CHECK(check_stereo.empty() || check_stereo == "sgbm" || check_stereo == "elas",
               "--check-stereo expects sgbm or elas, got '", check_stereo, "'");
  GEOSEM_CHECK((net_work_width == 0) == (net_work_height == 0) && net_work_width >= 0 && net_work_height >= 0,
               "--net-work-size must give a positive width and height, got ", net_work_width, "x", net_work_height);
  GEOSEM_CHECK(net_threads >= 0, "--net-threads must be >= 0, got ", net_threads);
  filter.Check();
  if (depth == DepthSource::kSgbm || depth == DepthSource::kElas) stereo.Check();
  GEOSEM_CHECK(network_disparities > 0, "--ndisp must be > 0, got ", network_disparities);
  GEOSEM_CHECK(!(network_gray && network_color), "--gray and --color: give one of them");
  if (!network_sgbm_mode.empty()) stereo::SgbmModeFromName(network_sgbm_mode);  // names the known ones
}

std::string PerceptionOptions::ToString() const {
  std::ostringstream os;
  os << "depth=" << DepthSourceName(depth) << " labels=" << LabelSourceName(labels) << " fuse_scores=" << fuse_scores
     << " model=" << model << " net_threads=" << net_threads << " flip_average=" << flip_average
     << " full_res_raw=" << full_res_raw;
  if (no_fold_batchnorm) os << " no_fold_batchnorm=1";
  if (no_channels_last) os << " channels_last=0";
  if (int8) os << " int8=1";
  if (!network_sgbm_mode.empty()) os << " sgbm_mode=" << network_sgbm_mode;
  if (network_gray) os << " gray=1";
  if (network_color) os << " color=1";
  if (network_pad_left) os << " sgbm_pad_left=1";
  if (uncertainty) os << " uncertainty=1";
  if (class_confidence) os << " class_confidence=1";
  if (net_work_width > 0) os << " net_work_size=" << net_work_width << "x" << net_work_height;
  if (!check_stereo.empty()) os << " check_stereo=" << check_stereo;
  os << " stereo={" << stereo.ToString() << "} filter={" << filter.ToString() << "}";
  return os.str();
}

OptionList NetworkOptions(PerceptionOptions* o) {
  OptionList l;
  l.Add("--model", "Network model file (default: the shipped models/multitask_3way_unc.pt, the network with its uncertainty head, or $GEOSEM_MODEL)", &o->model)
      .Add("--device", "The network's device: cpu or cuda (a CUDA LibTorch build)", &o->device)
      .Add("--flip-average", "Network mirror test-time averaging (2x network time)", &o->flip_average)
      .Add("--full-res-raw", "Network depth: add the upsampled correction to the full-resolution raw depth",
           &o->full_res_raw)
      .Add("--no-fold-batchnorm", "Network: keep BatchNorm as separate layers (default: folded into the convolutions at load)",
           &o->no_fold_batchnorm)
      .Add("--no-channels-last", "Network: run on NCHW tensors (default: channels-last, CPU, 10-20 % faster per pair: docs/net.md)",
           &o->no_channels_last)
      .Add("--channels-last", "Network: run on channels-last tensors (the default; kept for old command lines)",
           &o->channels_last)
      .Add("--int8", "Network: run the model's int8 version, MODEL.int8.pt beside it (CPU; made by scripts/quantize_model.py; docs/net.md)",
           &o->int8)
      .Add("--sgbm-mode", "Network input: SGBM variant sgbm, hh, 3way or hh4 (default: the one the model was trained on; docs/stereo.md)",
           &o->network_sgbm_mode)
      .Add("--gray", "Network input: SGBM matches gray images (default: what the model was trained on)",
           &o->network_gray)
      .Add("--color", "Network input: SGBM matches colour images (default: what the model was trained on)",
           &o->network_color)
      .Add("--sgbm-pad-left", "Network input: SGBM also matches the left border, which it otherwise leaves without depth (images padded by the disparity range; docs/stereo.md)",
           &o->network_pad_left);
  return l;
}

namespace {

// --sgbm-mode, --gray, --color over the model's SGBM variant.
void ApplyVariantFlags(const PerceptionOptions& o, stereo::RawDepthOptions* raw) {
  if (!o.network_sgbm_mode.empty()) raw->sgbm_mode = o.network_sgbm_mode;
  if (o.network_gray) raw->gray = true;
  if (o.network_color) raw->gray = false;
  if (o.network_pad_left) raw->pad_left = true;
}

}  // namespace

void FinishFrame(PerceivedFrame* f, const filter::DepthFilterOptions& filter, const DepthImage* stereo,
                 const std::vector<uint8_t>& class_ids) {
  const int W = f->camera.width, H = f->camera.height;
  GEOSEM_CHECK(f->depth.SameSize(W, H), f->where, ": depth map is ", f->depth.width(), "x", f->depth.height(),
               ", the camera's image is ", W, "x", H);
  if (!f->scores.data.empty()) {
    GEOSEM_CHECK(f->scores.width == W && f->scores.height == H &&
                     f->scores.num_classes == static_cast<int>(class_ids.size()),
                 f->where, ": class scores are ", f->scores.width, "x", f->scores.height, "x", f->scores.num_classes,
                 ", expected ", W, "x", H, "x", class_ids.size());
    if (f->labels.empty()) f->labels = ArgmaxLabels(f->scores, class_ids);
  }
  if (!f->labels.empty()) {
    GEOSEM_CHECK(f->labels.SameSize(W, H), f->where, ": label image is ", f->labels.width(), "x", f->labels.height(),
                 ", expected ", W, "x", H);
    // Ids above 9 (real 2017 data: 11) are Background for the challenge.
    for (uint8_t& v : f->labels.vec()) v = ClassTable::ToChallengeId(v);
  }
  Stopwatch fw;
  f->fused_depth = f->depth;
  if (!filter.IsNoOp(!f->labels.empty()))
    f->filter = filter::FilterDepth(&f->fused_depth, f->labels.empty() ? nullptr : &f->labels, filter, stereo);
  f->filter_ms = fw.ElapsedMs();
}

struct Perception::Impl {
  stereo::RawDepthOptions net_raw;   // the network's input stereo (the model's settings)
  stereo::RawDepthOptions fuse_raw;  // depth = sgbm | elas
  // depth = sgbm | elas with other settings than the network's input: a second stereo run.
  bool fuse_needs_own_stereo = false;
  // The filters' stereo steps judge the network's depth by a stereo run of another method.
  stereo::RawDepthOptions check_raw;
  bool check_needs_own_stereo = false;
  bool net_input_none = false;  // network_only: no depth input
  std::string model_stereo_config;
#ifdef GEOSEM_HAVE_TORCH
  std::unique_ptr<net::DepthSemanticsPredictor> predictor;
  std::unique_ptr<DedicatedThread> net_thread;  // every network call runs here
#endif
  std::string model_path, model_description;
};

Perception::Perception(const PerceptionOptions& options, const std::vector<uint8_t>& class_ids)
    : options_(options), class_ids_(class_ids), impl_(std::make_unique<Impl>()) {
  const PerceptionOptions& o = options_;
  o.Check();
  impl_->fuse_raw = o.stereo;
  if (o.depth == DepthSource::kSgbm || o.depth == DepthSource::kElas) impl_->fuse_raw.method = DepthSourceName(o.depth);
  if (o.NeedsNetwork()) {
#ifdef GEOSEM_HAVE_TORCH
    impl_->model_path = o.model.empty() ? net::DefaultModelPath() : o.model;
    net::PredictorOptions po;
    po.device = o.device;
    po.threads = o.net_threads;
    po.scores = o.labels == LabelSource::kNet && o.fuse_scores;
    po.flip_average = o.flip_average;
    po.fold_batchnorm = !o.no_fold_batchnorm;
    po.channels_last = !o.no_channels_last;
    po.int8 = o.int8;
    po.full_res_raw = o.full_res_raw;
    po.uncertainty = o.uncertainty;
    po.class_confidence = o.class_confidence;
    po.work_width = o.net_work_width;
    po.work_height = o.net_work_height;
    impl_->net_thread = std::make_unique<DedicatedThread>();
    impl_->net_thread->Run([&] {
      impl_->predictor = std::make_unique<net::DepthSemanticsPredictor>(
          net::DepthSemanticsPredictor::Load(impl_->model_path, po));
    });
    const net::ModelConfig& cfg = impl_->predictor->config();
    impl_->model_description = cfg.ToJson();
    impl_->model_stereo_config = cfg.stereo_config;
    if (o.network_only) {
      stereo::RawDepthOptions raw;
      raw.method = o.network_input.empty() ? cfg.depth_input : o.network_input;
      impl_->net_input_none = raw.method == "none";
      GEOSEM_CHECK(!impl_->net_input_none || !cfg.UsesDepthInput(), "--depth-input none: the ", cfg.arch,
                   " model needs a raw depth input");
      if (impl_->net_input_none) raw.method = "sgbm";  // unused: the model takes no depth
      raw.num_disparities = o.network_disparities;
      if (raw.method == cfg.depth_input) stereo::ReadSgbmVariant(cfg.stereo_config, &raw);  // the model's variant
      ApplyVariantFlags(o, &raw);
      raw.Check();
      impl_->net_raw = raw;
      return;
    }
    GEOSEM_CHECK(cfg.arch == "multitask", impl_->model_path, ": a '", cfg.arch,
                 "' model; the pipeline's network stage needs a multitask model (refined depth and labels)");
    if (o.labels == LabelSource::kNet) {
      // Channel c of the network is class id c + 1; the map's channel c must be the same class.
      std::vector<uint8_t> ids;
      for (int c = 0; c < cfg.num_classes; ++c) ids.push_back(static_cast<uint8_t>(c + 1));
      GEOSEM_CHECK(ids == class_ids_, impl_->model_path, ": the model predicts ", cfg.num_classes,
                   " classes (ids 1..", cfg.num_classes, "), the map fuses ", class_ids_.size(),
                   " (a model for another class table)");
    }
    stereo::RawDepthOptions raw;
    raw.method = cfg.depth_input;
    GEOSEM_CHECK(raw.method != "gt", impl_->model_path,
                 ": the model was trained on GT depth input; the pipeline needs a stereo-input model");
    stereo::ReadSgbmVariant(cfg.stereo_config, &raw);  // the SGBM variant and input it was trained on
    GEOSEM_CHECK(cfg.stereo_config.empty() || raw.ToString() == cfg.stereo_config, impl_->model_path,
                 ": the model's stereo settings (", cfg.stereo_config, ") differ from this build's (", raw.ToString(),
                 ")");
    // The SGBM variant and input the user chose (an ablation: the model keeps its weights).
    ApplyVariantFlags(o, &raw);
    raw.Check();
    if (!cfg.stereo_config.empty() && raw.ToString() != cfg.stereo_config)
      std::fprintf(stderr, "warning: the network's raw depth '%s' differs from what %s was trained on ('%s')\n",
                   raw.ToString().c_str(), impl_->model_path.c_str(), cfg.stereo_config.c_str());
    impl_->net_raw = raw;
#else
    Fail("--depth/--labels net: this geosem was built without LibTorch (GEOSEM_WITH_TORCH=OFF); use --depth "
         "sgbm|elas|gt and --labels gt|none");
#endif
  }
  // A stereo run of its own unless the network's input stereo is the same run.
  const auto own_run = [&](const stereo::RawDepthOptions& r) {
    return !o.NeedsNetwork() || r.ToString() != impl_->net_raw.ToString();
  };
  impl_->fuse_needs_own_stereo = (o.depth == DepthSource::kSgbm || o.depth == DepthSource::kElas) && own_run(impl_->fuse_raw);
  if (o.depth == DepthSource::kNet && !o.check_stereo.empty()) {
    impl_->check_raw = o.stereo;
    impl_->check_raw.method = o.check_stereo;
    impl_->check_needs_own_stereo = own_run(impl_->check_raw);
  }
}

Perception::~Perception() = default;

std::string Perception::model_path() const { return impl_->model_path; }
std::string Perception::model_description() const { return impl_->model_description; }
const stereo::RawDepthOptions& Perception::network_input() const { return impl_->net_raw; }
bool Perception::network_input_none() const { return impl_->net_input_none; }
std::string Perception::model_stereo_config() const { return impl_->model_stereo_config; }
int64_t Perception::num_network_parameters() const {
#ifdef GEOSEM_HAVE_TORCH
  if (impl_->predictor) return impl_->predictor->num_parameters();
#endif
  return 0;
}

void Perception::Start(Job* job, const std::string& where) {
  PerceivedFrame& f = job->out;
  f.cam = job->pair.left.cam;
  f.frame = job->pair.left.frame;
  f.where = where;
}

void Perception::RunStereo(Job* job) const {
  if (!options_.NeedsStereo()) return;
  Stopwatch sw;
  const std::string& where = job->out.where;
  // out.raw_depth: the network's input when the network runs, else the stereo depth to fuse.
  if (options_.network_only) {
    if (!impl_->net_input_none) job->out.raw_depth = stereo::ComputeRawDepth(job->pair, impl_->net_raw, where);
    job->out.stereo_ms = sw.ElapsedMs();
    return;
  }
  if (options_.NeedsNetwork()) job->out.raw_depth = stereo::ComputeRawDepth(job->pair, impl_->net_raw, where);
  if (impl_->fuse_needs_own_stereo) {
    DepthImage d = stereo::ComputeRawDepth(job->pair, impl_->fuse_raw, where);
    (options_.NeedsNetwork() ? job->fuse_raw : job->out.raw_depth) = std::move(d);
  }
  if (impl_->check_needs_own_stereo) job->check_raw = stereo::ComputeRawDepth(job->pair, impl_->check_raw, where);
  job->out.stereo_ms = sw.ElapsedMs();
}

void Perception::RunNetwork(Job* job) {
  if (!options_.NeedsNetwork()) return;
#ifdef GEOSEM_HAVE_TORCH
  Stopwatch sw;
  net::Prediction p;
  impl_->net_thread->Run([&] { p = impl_->predictor->Predict(job->pair.left.rgb, job->out.raw_depth); });
  job->net_depth = std::move(p.depth);
  job->net_labels = std::move(p.labels);
  job->net_scores = std::move(p.scores);
  job->net_sigma = std::move(p.depth_sigma);
  job->net_confidence = std::move(p.class_confidence);
  job->out.net_ms = sw.ElapsedMs();
#endif
}

void Perception::Finish(Job* job) const {
  PerceivedFrame& f = job->out;
  View& left = job->pair.left;
  f.camera = left.camera;
  f.cam_from_world = left.cam_from_world;
  // The depth to fuse.
  switch (options_.depth) {
    case DepthSource::kNet:
      f.depth = std::move(job->net_depth);
      f.depth_sigma = std::move(job->net_sigma);
      break;
    case DepthSource::kSgbm:
    case DepthSource::kElas:
      f.depth = job->fuse_raw.empty() ? f.raw_depth : std::move(job->fuse_raw);
      break;
    case DepthSource::kGt:
      GEOSEM_CHECK(!left.depth.empty(), f.where, ": no GT depth (_dmap.bin) for --depth gt");
      f.depth = left.depth;
      break;
  }
  // The labels (or probabilities) to fuse.
  if (options_.labels == LabelSource::kNet) {
    f.labels = std::move(job->net_labels);
    if (options_.fuse_scores) f.scores = std::move(job->net_scores);
    f.class_confidence = std::move(job->net_confidence);
  } else if (options_.labels == LabelSource::kGt) {
    GEOSEM_CHECK(!left.labels.empty(), f.where, ": no GT labels (_gtr.png) for --labels gt");
    f.labels = left.labels;
  }
  FinishFrame(&f, options_.filter, !job->check_raw.empty() ? &job->check_raw : &f.raw_depth, class_ids_);
  f.gt_labels = std::move(left.labels);
  f.gt_depth = std::move(left.depth);
}

PerceivedFrame Perception::Perceive(StereoFrame pair, const std::string& where) {
  Job job;
  job.pair = std::move(pair);
  Start(&job, where);
  RunStereo(&job);
  RunNetwork(&job);
  Finish(&job);
  return std::move(job.out);
}

}  // namespace geosem::pipeline
