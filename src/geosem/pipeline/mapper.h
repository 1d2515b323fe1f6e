// The online semantic mapper: stereo pairs in, one at a time, a labelled mesh out, as a robot
// runs it (ARCHITECTURE.md "pipeline/", docs/pipeline.md). It is the composition of the two
// halves, overlapped: Perception (perception.h: stereo, the network, the filters) makes a
// perceived frame of each pair, and SemanticMapper (semantic_mapper.h: integration, the
// incremental mesh) fuses it.
//
//   pipeline::MapperOptions o;                      // defaults: the paper's best setting
//   pipeline::Mapper mapper(o);                     // loads the network
//   for (...) mapper.Process({pair, "garden/vcam_0_f00001"});   // the map and mesh update
//   TriangleMesh mesh = mapper.Finish();            // evidence filter + final mesh
//
// ProcessStream overlaps the stages of consecutive frames (stereo of frame k+1 while the network
// runs on frame k, fusion of frame k-1 meanwhile; tbb::parallel_pipeline, each stage in frame
// order). Every stage is a pure function of its frame except fusion, which runs strictly in
// frame order, so the map is bit-identical to the sequential run (tested).
//
// Sources (MapperOptions::depth / labels, perception.h):
//   depth  net | sgbm | elas | gt
//   labels net | gt | none
// Depth and labels that come from elsewhere (files, a cache, Python) go to SemanticMapper
// directly. The network is only loaded when a source is "net"; without LibTorch
// (GEOSEM_WITH_TORCH=OFF) "net" is an error that says so.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "geosem/core/frame.h"
#include "geosem/core/geometry.h"
#include "geosem/core/image.h"
#include "geosem/filter/depth_filter.h"
#include "geosem/integrate/integrator.h"
#include "geosem/map/tsdf_map.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/perception.h"
#include "geosem/pipeline/semantic_mapper.h"

namespace geosem::pipeline {

// The options of both halves (PerceptionOptions, SemanticMapperOptions) and of running them.
struct MapperOptions : PerceptionOptions, SemanticMapperOptions {
  bool overlap = true;           // ProcessStream overlaps stages (same map either way)
  bool skip_bad_frames = false;  // a frame that fails is reported and skipped, the run goes on
  bool keep_scores = false;      // hand the fused class probabilities out in FrameReport::scores

  void Check() const;  // throws geosem::Error naming the flag (--depth, --labels, ...)
  // Every setting, one "key=value" per field, for the run's JSON.
  std::string ToString() const;
  const PerceptionOptions& perception() const { return *this; }
  const SemanticMapperOptions& mapping() const { return *this; }
};

// One frame's input: a stereo pair; `pair.left` always has its camera and pose, `pair.left.rgb`
// and `pair.right` are needed when stereo or the network runs, GT depth / labels in `pair.left`
// when a source is "gt" (and, when present otherwise, they are handed through for evaluation).
struct FrameInput {
  StereoFrame pair;
  std::string where;   // names the frame in errors, e.g. "clear_0288/vcam_0_f00001"
};

struct StageTimes {
  double load_ms = 0;       // filled by the caller (ProcessStream: its `next` callback)
  double stereo_ms = 0;
  double net_ms = 0;
  double filter_ms = 0;
  double integrate_ms = 0;
  double mesh_ms = 0;       // incremental re-meshing after this frame
  double frame_ms = 0;      // wall time from the frame's first stage to its mesh update
};

// What happened to one frame; the images are handed out for evaluation and sample outputs.
struct FrameReport {
  int index = 0;             // position in the stream
  int cam = -1, frame = -1;  // from pair.left
  std::string where;
  bool skipped = false;      // failed with skip_bad_frames: `error` says why
  std::string error;
  StageTimes times;
  size_t mesh_blocks = 0;    // blocks re-meshed after this frame (incremental)
  size_t mesh_faces = 0;     // triangles those blocks gave (the meshing work done)
  filter::FilterStats filter;
  IntegrateStats integrate;
  DepthImage raw_depth;      // stereo depth: the network's input when it runs, else the fused
                             // stereo (empty if no stereo ran)
  DepthImage depth;          // the depth given to the filters (network / stereo / gt)
  DepthImage fused_depth;    // after the filters: what was fused
  LabelImage labels;         // the labels fused (argmax for probabilities); empty for none
  ClassScores scores;        // the probabilities fused (only with MapperOptions::keep_scores)
  LabelImage gt_labels;      // from the input, when present
  DepthImage gt_depth;
};

// The SemanticMapper's summary (frames: every frame of the stream, skipped ones included) and
// the stream's.
struct MapperSummary : SemanticMapperSummary {
  size_t skipped = 0;
  double wall_ms = 0;           // Process / ProcessStream wall time, all frames
  std::vector<std::string> skipped_frames;  // "where: error"
};

class Mapper {
 public:
  // Loads the network when a source needs it. Throws geosem::Error on invalid options, a missing
  // or invalid model, or a model whose classes differ from the map's.
  explicit Mapper(const MapperOptions& options);
  ~Mapper();
  Mapper(const Mapper&) = delete;
  Mapper& operator=(const Mapper&) = delete;

  const MapperOptions& options() const { return options_; }

  // Runs every stage on one frame and updates the map (and the mesh when incremental).
  FrameReport Process(FrameInput input);

  // Pulls frames from `next` (false = end of stream; it may throw geosem::Error) and processes
  // them with the stages overlapped when options.overlap (up to 3 frames in flight), calling
  // `on_frame` in frame order after each frame's fusion. Same map as Process on each frame.
  using NextFn = std::function<bool(FrameInput* input)>;
  using FrameFn = std::function<void(FrameReport& report)>;
  void ProcessStream(const NextFn& next, const FrameFn& on_frame);

  // SemanticMapper::StartFrom / Finish / CurrentMesh.
  void StartFrom(TsdfMap map, const std::string& where);
  using BeforeFilterFn = SemanticMapper::BeforeFilterFn;
  TriangleMesh Finish(const BeforeFilterFn& before_filter = nullptr);
  TriangleMesh CurrentMesh();

  const TsdfMap& map() const;
  MapperSummary summary() const;
  // The network's model file and configuration line ("" when no network is loaded).
  std::string model_path() const;
  std::string model_description() const;
  Perception& perception();
  SemanticMapper& semantic_mapper();

 private:
  struct Impl;
  struct Work;
  void Fuse(Work* w);  // the last stage: perception's last step, then integration
  MapperOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace geosem::pipeline
