#include "geosem/pipeline/mapper.h"

#include <tbb/parallel_pipeline.h>

#include <algorithm>

#include <cmath>
#include <condition_variable>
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

void MapperOptions::Check() const {
  GEOSEM_CHECK(depth == "net" || depth == "sgbm" || depth == "elas" || depth == "gt" || depth == "given",
               "--depth expects net, sgbm, elas or gt, got '", depth, "'");
  GEOSEM_CHECK(labels == "net" || labels == "gt" || labels == "none" || labels == "given",
               "--labels expects net, gt or none, got '", labels, "'");
  GEOSEM_CHECK(std::isfinite(min_weight) && min_weight >= 0, "--min-weight must be >= 0, got ", min_weight);
  GEOSEM_CHECK(check_stereo.empty() || check_stereo == "sgbm" || check_stereo == "elas",
               "--check-stereo expects sgbm or elas, got '", check_stereo, "'");
  GEOSEM_CHECK((net_work_width == 0) == (net_work_height == 0) && net_work_width >= 0 && net_work_height >= 0,
               "--net-work-size must give a positive width and height, got ", net_work_width, "x", net_work_height);
  GEOSEM_CHECK(net_threads >= 0, "--net-threads must be >= 0, got ", net_threads);
  GEOSEM_CHECK(threads >= 0, "--threads must be >= 0, got ", threads);
  filter.Check();
  map.Check();
  integrate.Check(map.voxel_size);
  mesh.Check();
  if (depth == "sgbm" || depth == "elas") stereo.Check();
}

std::string MapperOptions::ToString() const {
  std::ostringstream os;
  os << "depth=" << depth << " labels=" << labels << " fuse_scores=" << fuse_scores << " model=" << model
     << " net_threads=" << net_threads << " flip_average=" << flip_average << " full_res_raw=" << full_res_raw;
  if (net_work_width > 0) os << " net_work_size=" << net_work_width << "x" << net_work_height;
  if (!check_stereo.empty()) os << " check_stereo=" << check_stereo;
  os << " stereo={" << stereo.ToString()
     << "} filter={" << filter.ToString() << "} map={" << map.ToString() << "} integrate={"
     << integrate.ToString() << "} mesh={min_weight=" << mesh.min_weight
     << " max_crossing_jump=" << mesh.max_crossing_jump << "} min_weight=" << min_weight
     << " adapt_min_weight=" << adapt_min_weight << " incremental=" << incremental << " overlap=" << overlap << " skip_bad_frames=" << skip_bad_frames
     << " threads=" << threads;
  return os.str();
}

struct Mapper::Impl {
  TsdfMap map;
  TsdfIntegrator integrator;
  IncrementalMesher mesher;
  stereo::RawDepthOptions net_raw;   // the network's input stereo (the model's settings)
  stereo::RawDepthOptions fuse_raw;  // depth = sgbm | elas
  // depth = sgbm | elas with other settings than the network's input: a second stereo run.
  bool fuse_needs_own_stereo = false;
  // The filters' stereo steps judge the network's depth by a stereo run of another method.
  stereo::RawDepthOptions check_raw;
  bool check_needs_own_stereo = false;
  bool finished = false;
  int next_index = 0;
#ifdef GEOSEM_HAVE_TORCH
  std::unique_ptr<net::DepthSemanticsPredictor> predictor;
  std::unique_ptr<DedicatedThread> net_thread;  // every network call runs here
#endif
  std::string model_path, model_description;

  Impl(const MapperOptions& o, const IntegratorOptions& io, const MeshOptions& mo)
      : map(o.map), integrator(io), mesher(mo) {}
};

struct Mapper::Work {
  FrameInput in;
  FrameReport rep;
  Stopwatch watch;        // started when the frame's first stage began
  DepthImage fuse_raw;    // the stereo depth to fuse when it differs from the network's input
  DepthImage check_raw;   // the stereo the filters judge the network's depth by (check_stereo)
  DepthImage net_depth;
  LabelImage net_labels;
  ClassScores net_scores;
};

Mapper::Mapper(const MapperOptions& options) : options_(options) {
  MapperOptions& o = options_;
  if (o.labels == "none") o.map.class_ids.clear();
  o.integrate.threads = o.threads;
  o.mesh.threads = o.threads;
  o.Check();
  impl_ = std::make_unique<Impl>(o, o.integrate, o.mesh);
  impl_->fuse_raw = o.stereo;
  if (o.depth == "sgbm" || o.depth == "elas") impl_->fuse_raw.method = o.depth;
  if (o.NeedsNetwork()) {
#ifdef GEOSEM_HAVE_TORCH
    impl_->model_path = o.model.empty() ? net::DefaultModelPath() : o.model;
    net::PredictorOptions po;
    po.threads = o.net_threads;
    po.scores = o.labels == "net" && o.fuse_scores;
    po.flip_average = o.flip_average;
    po.full_res_raw = o.full_res_raw;
    po.work_width = o.net_work_width;
    po.work_height = o.net_work_height;
    impl_->net_thread = std::make_unique<DedicatedThread>();
    impl_->net_thread->Run([&] {
      impl_->predictor = std::make_unique<net::DepthSemanticsPredictor>(
          net::DepthSemanticsPredictor::Load(impl_->model_path, po));
    });
    const net::ModelConfig& cfg = impl_->predictor->config();
    impl_->model_description = cfg.ToJson();
    GEOSEM_CHECK(cfg.arch == "multitask", impl_->model_path, ": a '", cfg.arch,
                 "' model; the pipeline's network stage needs a multitask model (refined depth and labels)");
    if (o.labels == "net") {
      // Channel c of the network is class id c + 1; the map's channel c must be the same class.
      std::vector<uint8_t> ids;
      for (int c = 0; c < cfg.num_classes; ++c) ids.push_back(static_cast<uint8_t>(c + 1));
      GEOSEM_CHECK(ids == o.map.class_ids, impl_->model_path, ": the model predicts ", cfg.num_classes,
                   " classes (ids 1..", cfg.num_classes, "), the map fuses ", o.map.class_ids.size(),
                   " (a model for another class table)");
    }
    stereo::RawDepthOptions raw;
    raw.method = cfg.depth_input;
    GEOSEM_CHECK(raw.method != "gt", impl_->model_path,
                 ": the model was trained on GT depth input; the pipeline needs a stereo-input model");
    GEOSEM_CHECK(cfg.stereo_config.empty() || raw.ToString() == cfg.stereo_config, impl_->model_path,
                 ": the model's stereo settings (", cfg.stereo_config, ") differ from this build's (", raw.ToString(),
                 ")");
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
  impl_->fuse_needs_own_stereo = (o.depth == "sgbm" || o.depth == "elas") && own_run(impl_->fuse_raw);
  if (o.depth == "net" && !o.check_stereo.empty()) {
    impl_->check_raw = o.stereo;
    impl_->check_raw.method = o.check_stereo;
    impl_->check_needs_own_stereo = own_run(impl_->check_raw);
  }
}

Mapper::~Mapper() = default;

const TsdfMap& Mapper::map() const { return impl_->map; }
std::string Mapper::model_path() const { return impl_->model_path; }
std::string Mapper::model_description() const { return impl_->model_description; }

void Mapper::RunStereo(Work* w) {
  if (w->rep.skipped || !options_.NeedsStereo()) return;
  Stopwatch sw;
  const std::string& where = w->rep.where;
  // rep.raw_depth: the network's input when the network runs, else the stereo depth to fuse.
  if (options_.NeedsNetwork()) w->rep.raw_depth = stereo::ComputeRawDepth(w->in.pair, impl_->net_raw, where);
  if (impl_->fuse_needs_own_stereo) {
    DepthImage d = stereo::ComputeRawDepth(w->in.pair, impl_->fuse_raw, where);
    (options_.NeedsNetwork() ? w->fuse_raw : w->rep.raw_depth) = std::move(d);
  }
  if (impl_->check_needs_own_stereo) w->check_raw = stereo::ComputeRawDepth(w->in.pair, impl_->check_raw, where);
  w->rep.times.stereo_ms = sw.ElapsedMs();
}

void Mapper::RunNetwork(Work* w) {
  if (w->rep.skipped || !options_.NeedsNetwork()) return;
#ifdef GEOSEM_HAVE_TORCH
  Stopwatch sw;
  net::Prediction p;
  impl_->net_thread->Run([&] { p = impl_->predictor->Predict(w->in.pair.left.rgb, w->rep.raw_depth); });
  w->net_depth = std::move(p.depth);
  w->net_labels = std::move(p.labels);
  w->net_scores = std::move(p.scores);
  w->rep.times.net_ms = sw.ElapsedMs();
#endif
}

void Mapper::RunFuse(Work* w) {
  if (w->rep.skipped) return;
  FrameReport& r = w->rep;
  const View& left = w->in.pair.left;
  const int W = left.camera.width, H = left.camera.height;
  // The depth to fuse.
  const std::string& d = options_.depth;
  if (d == "net") {
    r.depth = std::move(w->net_depth);
  } else if (d == "sgbm" || d == "elas") {
    r.depth = w->fuse_raw.empty() ? r.raw_depth : std::move(w->fuse_raw);
  } else if (d == "gt") {
    GEOSEM_CHECK(!left.depth.empty(), r.where, ": no GT depth (_dmap.bin) for --depth gt");
    r.depth = left.depth;
  } else {
    GEOSEM_CHECK(!w->in.depth.empty(), r.where, ": no depth map given");
    r.depth = std::move(w->in.depth);
  }
  GEOSEM_CHECK(r.depth.SameSize(W, H), r.where, ": depth map is ", r.depth.width(), "x", r.depth.height(),
               ", the camera's image is ", W, "x", H);
  // The labels (or probabilities) to fuse.
  const ClassScores* scores = nullptr;
  const std::string& l = options_.labels;
  if (l == "net") {
    r.labels = std::move(w->net_labels);
    if (options_.fuse_scores) scores = &w->net_scores;
  } else if (l == "gt") {
    GEOSEM_CHECK(!left.labels.empty(), r.where, ": no GT labels (_gtr.png) for --labels gt");
    r.labels = left.labels;
  } else if (l == "given") {
    if (!w->in.scores.data.empty()) {
      GEOSEM_CHECK(w->in.scores.width == W && w->in.scores.height == H &&
                       w->in.scores.num_classes == impl_->map.num_classes(),
                   r.where, ": class scores are ", w->in.scores.width, "x", w->in.scores.height, "x",
                   w->in.scores.num_classes, ", expected ", W, "x", H, "x", impl_->map.num_classes());
      scores = &w->in.scores;
      r.labels = w->in.labels.empty() ? ArgmaxLabels(w->in.scores, impl_->map.class_ids()) : std::move(w->in.labels);
    } else {
      r.labels = std::move(w->in.labels);
    }
  }
  if (!r.labels.empty()) {
    GEOSEM_CHECK(r.labels.SameSize(W, H), r.where, ": label image is ", r.labels.width(), "x", r.labels.height(),
                 ", expected ", W, "x", H);
    // Ids above 9 (real 2017 data: 11) are Background for the challenge.
    for (uint8_t& v : r.labels.vec()) v = ClassTable::ToChallengeId(v);
  }
  // Filters.
  Stopwatch fw;
  r.fused_depth = r.depth;
  if (!options_.filter.IsNoOp(!r.labels.empty()))
    r.filter = filter::FilterDepth(&r.fused_depth, r.labels.empty() ? nullptr : &r.labels, options_.filter,
                                   !w->in.raw_depth.empty() ? &w->in.raw_depth
                                   : !w->check_raw.empty() ? &w->check_raw
                                                           : &r.raw_depth);
  r.times.filter_ms = fw.ElapsedMs();
  // Fusion.
  SemanticFrame sem;
  if (scores)
    sem.scores = scores;
  else if (!r.labels.empty())
    sem.labels = &r.labels;
  Stopwatch iw;
  r.integrate = impl_->integrator.Integrate(&impl_->map, r.fused_depth, left.camera, left.cam_from_world, sem);
  r.times.integrate_ms = iw.ElapsedMs();
  if (options_.incremental) {
    Stopwatch mw;
    r.mesh_blocks = impl_->mesher.Update(&impl_->map);
    r.mesh_faces = impl_->mesher.last_update_faces();
    r.times.mesh_ms = mw.ElapsedMs();
  }
  // Hand the inputs out without copying (the frame is done with them).
  if (options_.keep_scores && scores) r.scores = std::move(scores == &w->net_scores ? w->net_scores : w->in.scores);
  r.gt_labels = std::move(w->in.pair.left.labels);
  r.gt_depth = std::move(w->in.pair.left.depth);
  summary_.pixels_used += r.integrate.pixels_used;
  summary_.pixels_nonfinite += r.integrate.pixels_nonfinite;
}

FrameReport Mapper::Process(FrameInput input) {
  FrameReport out;
  ProcessStream(
      [&, done = false](FrameInput* in) mutable {
        if (done) return false;
        *in = std::move(input);
        done = true;
        return true;
      },
      [&](FrameReport& r) { out = std::move(r); });
  return out;
}

void Mapper::ProcessStream(const NextFn& next, const FrameFn& on_frame) {
  GEOSEM_CHECK(!impl_->finished, "Mapper: frames given after Finish()");
  using WorkPtr = std::shared_ptr<Work>;
  Stopwatch wall;
  const bool skip = options_.skip_bad_frames;
  // Runs one stage; with skip_bad_frames a geosem::Error marks the frame skipped instead.
  auto guarded = [skip](Work* w, auto&& fn) {
    if (w->rep.skipped) return;
    if (!skip) return fn();
    try {
      fn();
    } catch (const Error& e) {
      w->rep.skipped = true;
      w->rep.error = e.what();
    }
  };
  bool end = false;
  tbb::parallel_pipeline(
      options_.overlap ? 3 : 1,
      tbb::make_filter<void, WorkPtr>(tbb::filter_mode::serial_in_order,
                                      [&](tbb::flow_control& fc) -> WorkPtr {
                                        if (end) {
                                          fc.stop();
                                          return nullptr;
                                        }
                                        auto w = std::make_shared<Work>();
                                        w->rep.index = impl_->next_index;
                                        bool more = false;
                                        if (skip) {
                                          try {
                                            more = next(&w->in);
                                          } catch (const Error& e) {
                                            more = true;
                                            w->rep.skipped = true;
                                            w->rep.error = e.what();
                                          }
                                        } else {
                                          more = next(&w->in);
                                        }
                                        if (!more) {
                                          end = true;
                                          fc.stop();
                                          return nullptr;
                                        }
                                        ++impl_->next_index;
                                        w->rep.times.load_ms = w->watch.ElapsedMs();
                                        w->rep.cam = w->in.pair.left.cam;
                                        w->rep.frame = w->in.pair.left.frame;
                                        w->rep.where = w->in.where;
                                        return w;
                                      }) &
          tbb::make_filter<WorkPtr, WorkPtr>(tbb::filter_mode::serial_in_order,
                                             [&](WorkPtr w) {
                                               guarded(w.get(), [&] { RunStereo(w.get()); });
                                               return w;
                                             }) &
          tbb::make_filter<WorkPtr, WorkPtr>(tbb::filter_mode::serial_in_order,
                                             [&](WorkPtr w) {
                                               guarded(w.get(), [&] { RunNetwork(w.get()); });
                                               return w;
                                             }) &
          tbb::make_filter<WorkPtr, void>(tbb::filter_mode::serial_in_order, [&](WorkPtr w) {
            guarded(w.get(), [&] { RunFuse(w.get()); });
            ++summary_.frames;
            if (w->rep.skipped) {
              ++summary_.skipped;
              summary_.skipped_frames.push_back(w->rep.error);
            }
            w->rep.times.frame_ms = w->watch.ElapsedMs();
            on_frame(w->rep);
          }));
  summary_.wall_ms += wall.ElapsedMs();
}

TriangleMesh Mapper::Finish(const BeforeFilterFn& before_filter) {
  GEOSEM_CHECK(!impl_->finished, "Mapper: Finish() called twice");
  impl_->finished = true;
  summary_.blocks_before_filter = impl_->map.num_blocks();
  double threshold = options_.min_weight;
  const size_t observed = impl_->map.num_voxels_observed();
  size_t kept = CountVoxelsWithWeightAtLeast(impl_->map, threshold);
  summary_.kept_fraction_at_min_weight = observed > 0 ? double(kept) / observed : 0.0;
  if (options_.adapt_min_weight)
    while (threshold > 1 && kept * 100 < observed) {
      threshold = std::max(1.0, threshold / 2);
      kept = CountVoxelsWithWeightAtLeast(impl_->map, threshold);
    }
  summary_.min_weight_used = threshold;
  if (before_filter) before_filter(impl_->map, threshold);
  Stopwatch fw;
  summary_.voxels_filtered = FilterLowWeightVoxels(&impl_->map, threshold);
  summary_.filter_weight_ms = fw.ElapsedMs();
  Stopwatch mw;
  TriangleMesh mesh;
  if (options_.incremental) {
    impl_->mesher.Update(&impl_->map);
    mesh = impl_->mesher.Assemble();
  } else {
    mesh = ExtractMesh(impl_->map, options_.mesh);
  }
  summary_.final_mesh_ms = mw.ElapsedMs();
  return mesh;
}

void Mapper::StartFrom(TsdfMap map, const std::string& where) {
  GEOSEM_CHECK(impl_->next_index == 0 && !impl_->finished, "Mapper::StartFrom: call before the first frame");
  const TsdfMapOptions& want = options_.map;
  GEOSEM_CHECK(map.voxel_size() == want.voxel_size, where, ": the map's voxel size is ", map.voxel_size(),
               " m, this run's is ", want.voxel_size, " m (--voxel): a map continues at its own voxel size");
  GEOSEM_CHECK(map.class_ids() == want.class_ids, where, ": the map has ", map.num_classes(),
               " classes, this run fuses ", want.class_ids.size(), " (another class table)");
  GEOSEM_CHECK(map.semantic_fusion() == want.semantic_fusion, where, ": the map fuses classes by ",
               SemanticFusionName(map.semantic_fusion()), ", this run by ", SemanticFusionName(want.semantic_fusion),
               " (--bayes)");
  for (int32_t s = 0; s < map.num_blocks(); ++s) map.SetDirty(s);
  impl_->map = std::move(map);
}

TriangleMesh Mapper::CurrentMesh() {
  if (options_.incremental) return impl_->mesher.Assemble();
  return ExtractMesh(impl_->map, options_.mesh);
}

}  // namespace geosem::pipeline
