#include "geosem/pipeline/mapper.h"

#include <tbb/parallel_pipeline.h>

#include <memory>
#include <sstream>

#include "geosem/core/error.h"
#include "geosem/core/timing.h"

namespace geosem::pipeline {

void MapperOptions::Check() const {
  PerceptionOptions::Check();
  SemanticMapperOptions::Check();
}

std::string MapperOptions::ToString() const {
  std::ostringstream os;
  os << PerceptionOptions::ToString() << " " << SemanticMapperOptions::ToString() << " overlap=" << overlap
     << " skip_bad_frames=" << skip_bad_frames << " threads=" << threads;
  return os.str();
}

namespace {
// The options as the Mapper runs them: no classes fused without labels, the integration and
// meshing threads set from `threads`. Each half checks its own options when it is built.
MapperOptions Resolved(MapperOptions o) {
  if (o.labels == LabelSource::kNone) o.map.class_ids.clear();
  static_cast<SemanticMapperOptions&>(o) = o.mapping().WithThreadsApplied();
  return o;
}
}  // namespace

struct Mapper::Impl {
  // The map first: its options are checked before the network is loaded.
  SemanticMapper mapper;
  Perception perception;
  int next_index = 0;
  size_t frames = 0, skipped = 0;
  double wall_ms = 0;
  std::vector<std::string> skipped_frames;
  explicit Impl(const MapperOptions& o) : mapper(o.mapping()), perception(o.perception(), o.map.class_ids) {}
};

struct Mapper::Work {
  Perception::Job job;
  FrameReport rep;
  Stopwatch watch;  // started when the frame's first stage began
};

Mapper::Mapper(const MapperOptions& options) : options_(Resolved(options)), impl_(std::make_unique<Impl>(options_)) {}

Mapper::~Mapper() = default;

const TsdfMap& Mapper::map() const { return impl_->mapper.map(); }
std::string Mapper::model_path() const { return impl_->perception.model_path(); }
std::string Mapper::model_description() const { return impl_->perception.model_description(); }
Perception& Mapper::perception() { return impl_->perception; }
SemanticMapper& Mapper::semantic_mapper() { return impl_->mapper; }

MapperSummary Mapper::summary() const {
  MapperSummary s;
  static_cast<SemanticMapperSummary&>(s) = impl_->mapper.summary();
  s.frames = impl_->frames;
  s.skipped = impl_->skipped;
  s.wall_ms = impl_->wall_ms;
  s.skipped_frames = impl_->skipped_frames;
  return s;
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
  GEOSEM_CHECK(!impl_->mapper.finished(), "Mapper: frames given after Finish()");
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
  Perception& perception = impl_->perception;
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
                                        FrameInput in;
                                        bool more = false;
                                        if (skip) {
                                          try {
                                            more = next(&in);
                                          } catch (const Error& e) {
                                            more = true;
                                            w->rep.skipped = true;
                                            w->rep.error = e.what();
                                          }
                                        } else {
                                          more = next(&in);
                                        }
                                        if (!more) {
                                          end = true;
                                          fc.stop();
                                          return nullptr;
                                        }
                                        ++impl_->next_index;
                                        w->rep.times.load_ms = w->watch.ElapsedMs();
                                        w->job.pair = std::move(in.pair);
                                        Perception::Start(&w->job, in.where);
                                        w->rep.cam = w->job.out.cam;
                                        w->rep.frame = w->job.out.frame;
                                        w->rep.where = in.where;
                                        return w;
                                      }) &
          tbb::make_filter<WorkPtr, WorkPtr>(tbb::filter_mode::serial_in_order,
                                             [&](WorkPtr w) {
                                               guarded(w.get(), [&] { perception.RunStereo(&w->job); });
                                               return w;
                                             }) &
          tbb::make_filter<WorkPtr, WorkPtr>(tbb::filter_mode::serial_in_order,
                                             [&](WorkPtr w) {
                                               guarded(w.get(), [&] { perception.RunNetwork(&w->job); });
                                               return w;
                                             }) &
          tbb::make_filter<WorkPtr, void>(tbb::filter_mode::serial_in_order, [&](WorkPtr w) {
            guarded(w.get(), [&] { Fuse(w.get()); });
            ++impl_->frames;
            if (w->rep.skipped) {
              ++impl_->skipped;
              impl_->skipped_frames.push_back(w->rep.error);
            }
            w->rep.times.frame_ms = w->watch.ElapsedMs();
            on_frame(w->rep);
          }));
  impl_->wall_ms += wall.ElapsedMs();
}

void Mapper::Fuse(Work* w) {
  impl_->perception.Finish(&w->job);
  PerceivedFrame& f = w->job.out;
  const IntegrationReport ir = impl_->mapper.Integrate(f);
  FrameReport& r = w->rep;
  r.times.stereo_ms = f.stereo_ms;
  r.times.net_ms = f.net_ms;
  r.times.filter_ms = f.filter_ms;
  r.times.integrate_ms = ir.integrate_ms;
  r.times.mesh_ms = ir.mesh_ms;
  r.mesh_blocks = ir.mesh_blocks;
  r.mesh_faces = ir.mesh_faces;
  r.filter = f.filter;
  r.integrate = ir.integrate;
  // Hand the images out without copying (the frame is done with them).
  r.raw_depth = std::move(f.raw_depth);
  r.depth = std::move(f.depth);
  r.fused_depth = std::move(f.fused_depth);
  r.labels = std::move(f.labels);
  if (options_.keep_scores) r.scores = std::move(f.scores);
  r.gt_labels = std::move(f.gt_labels);
  r.gt_depth = std::move(f.gt_depth);
}

void Mapper::StartFrom(TsdfMap map, const std::string& where) {
  GEOSEM_CHECK(impl_->next_index == 0, "Mapper::StartFrom: call before the first frame");
  impl_->mapper.StartFrom(std::move(map), where);
}

TriangleMesh Mapper::Finish(const BeforeFilterFn& before_filter) { return impl_->mapper.Finish(before_filter); }

TriangleMesh Mapper::CurrentMesh() { return impl_->mapper.CurrentMesh(); }

}  // namespace geosem::pipeline
