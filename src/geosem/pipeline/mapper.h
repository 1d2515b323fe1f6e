// The online semantic mapper: stereo pairs in, one at a time, a labelled mesh out, as a robot
// runs it (ARCHITECTURE.md "pipeline/", docs/pipeline.md).
//
//   pipeline::MapperOptions o;                      // defaults: the paper's best setting
//   pipeline::Mapper mapper(o);                     // loads the network
//   for (...) mapper.Process(pipeline::FrameInput::Stereo(pair));   // the map and mesh update
//   TriangleMesh mesh = mapper.Finish();            // evidence filter + final mesh
//
// Per frame (one stereo pair, or one view with a given depth map):
//   1. stereo   raw depth of the pair (SGBM / ELAS, stereo/raw_depth.h), when the depth source
//               is a stereo method or the network needs it as input;
//   2. network  refined depth + class probabilities (net::DepthSemanticsPredictor), when the
//               depth or the labels come from it;
//   3. filter   Background, relative depth gradient, optional stereo support / agreement
//               (against the network's input stereo, or check_stereo run beside it) and
//               erosion (filter/depth_filter.h) on the depth to be fused, with the labels of
//               the label source;
//   4. fuse     TSDF + class-probability integration (integrate/), then the incremental mesher
//               re-meshes the touched blocks (mesh/) so the mesh is current after every frame.
// ProcessStream overlaps the stages of consecutive frames (stereo of frame k+1 while the network
// runs on frame k, fusion of frame k-1 meanwhile; tbb::parallel_pipeline, each stage in frame
// order). Every stage is a pure function of its frame except fusion, which runs strictly in
// frame order, so the map is bit-identical to the sequential run (tested).
//
// Sources (MapperOptions::depth / labels):
//   depth  net | sgbm | elas | gt | given   ("given": FrameInput::depth, e.g. files of a folder)
//   labels net | gt | none | given          ("given": FrameInput::labels or ::scores)
// The network is only loaded when a source is "net"; without LibTorch (GEOSEM_WITH_TORCH=OFF)
// "net" is an error that says so.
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
#include "geosem/stereo/raw_depth.h"

namespace geosem::pipeline {

struct MapperOptions {
  std::string depth = "net";   // net | sgbm | elas | gt | given
  std::string labels = "net";  // net | gt | none | given
  // Network labels: fuse the class probabilities (true) or the argmax labels as one-hot (false).
  bool fuse_scores = true;
  std::string model;           // model file; "" = the shipped model (net::DefaultModelPath())
  int net_threads = 0;         // LibTorch threads (0 = all cores)
  bool flip_average = false;   // network test-time mirror averaging (2x the network time)
  int net_work_width = 0;      // network working resolution (0 = the model's; net::PredictorOptions)
  int net_work_height = 0;
  bool full_res_raw = false;   // network depth: the upsampled correction added to the full-
                               // resolution raw depth (net::PredictorOptions::full_res_raw)
  // Stereo for depth = sgbm | elas (method is set from `depth`) and for the network's input (the
  // model's own settings, stored in the model file, win; a mismatch is an error).
  stereo::RawDepthOptions stereo;
  // Default: the paper's gradient filter (Background removal + relative gradient 0.05).
  filter::DepthFilterOptions filter = filter::DepthFilterOptions::Preset("gradient");
  // The raw stereo the filters' stereo-support and stereo-agreement steps judge the network's
  // depth by: "" = the network's own input; sgbm | elas: that method, run in addition when it
  // is not the network's input (an independent second estimate for the agreement test).
  std::string check_stereo;
  TsdfMapOptions map;          // voxel 3 cm, classes 1..9, running-average label fusion
  IntegratorOptions integrate; // range 0.5-5 m, truncation 3 voxels
  MeshOptions mesh;
  // Evidence filter before the final mesh: voxels observed less than this (observations) are
  // removed. 4 for the network pipeline: its dense depth makes surfaces seen by one to three
  // views whose errors fusion cannot average out (docs/pipeline.md, the sweep: 3DRMS accuracy
  // 0.069 -> 0.038 m for completeness 24.7 -> 17.8 % on 8 rig positions). geosem fuse keeps 2.
  double min_weight = 4.0;
  // A short sequence sees few voxels min_weight times: with this on (the CLI's default when
  // --min-weight is not given), a threshold that would keep less than 1 % of the observed voxels
  // is halved, down to 1 observation, and MapperSummary says what was used (docs/pipeline.md).
  bool adapt_min_weight = false;
  bool incremental = true;     // re-mesh touched blocks after every frame (false: mesh at Finish)
  bool overlap = true;         // ProcessStream overlaps stages (same map either way)
  bool skip_bad_frames = false;  // a frame that fails is reported and skipped, the run goes on
  int threads = 0;             // integration / meshing threads (0 = all cores)
  bool keep_scores = false;    // hand the fused class probabilities out in FrameReport::scores

  void Check() const;  // throws geosem::Error naming the flag (--depth, --labels, ...)
  // Every setting, one "key=value" per field, for the run's JSON.
  std::string ToString() const;
  bool NeedsNetwork() const { return depth == "net" || labels == "net"; }
  bool NeedsStereo() const { return depth == "sgbm" || depth == "elas" || NeedsNetwork(); }
};

// One frame's input. `pair.left` always has its camera and pose; `pair.left.rgb` and
// `pair.right` are needed when stereo or the network runs; GT depth / labels in `pair.left` when
// a source is "gt" (and, when present otherwise, they are handed through to the report for
// evaluation).
struct FrameInput {
  StereoFrame pair;
  DepthImage depth;    // depth = "given"
  DepthImage raw_depth;  // optional: the raw stereo depth behind a given depth (stereo-support filter)
  LabelImage labels;   // labels = "given" (hard labels)
  ClassScores scores;  // labels = "given" (probabilities: fused; `labels`, when also given, are
                       // what the filters use, else the argmax of the probabilities)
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
  DepthImage depth;          // the depth given to the filters (network / stereo / gt / given)
  DepthImage fused_depth;    // after the filters: what was fused
  LabelImage labels;         // the labels fused (argmax for probabilities); empty for none
  ClassScores scores;        // the probabilities fused (only with MapperOptions::keep_scores)
  LabelImage gt_labels;      // from the input, when present
  DepthImage gt_depth;
};

struct MapperSummary {
  size_t frames = 0, skipped = 0;
  size_t pixels_used = 0, pixels_nonfinite = 0;
  size_t blocks_before_filter = 0, voxels_filtered = 0;
  double min_weight_used = 0;     // the evidence threshold applied (min_weight, or relaxed)
  double kept_fraction_at_min_weight = 0;  // observed voxels with weight >= min_weight (before any relaxing)
  double filter_weight_ms = 0;  // evidence filter at Finish
  double final_mesh_ms = 0;     // final meshing at Finish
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

  // Continues a saved map (geosem run --map-in): it must have options.map's voxel size, class ids
  // and semantic fusion, else geosem::Error naming `where` and what differs. Call before the
  // first frame; the map is then integrated into exactly as if its frames had been fused here.
  void StartFrom(TsdfMap map, const std::string& where);

  // The evidence filter (voxels below min_weight removed) and the final mesh. Call once, after
  // the last frame. `before_filter`, when given, sees the map as fused (before the filter) and
  // the threshold about to be applied: e.g. to save it (what run and fuse do) without a copy.
  using BeforeFilterFn = std::function<void(const TsdfMap& map, double min_weight)>;
  TriangleMesh Finish(const BeforeFilterFn& before_filter = nullptr);

  // The current mesh (incremental: the blocks meshed so far; otherwise a full extraction).
  TriangleMesh CurrentMesh();

  const TsdfMap& map() const;
  const MapperSummary& summary() const { return summary_; }
  // The network's model file and configuration line ("" when no network is loaded).
  std::string model_path() const;
  std::string model_description() const;

 private:
  struct Impl;
  struct Work;
  void RunStereo(Work* w);
  void RunNetwork(Work* w);
  void RunFuse(Work* w);
  MapperOptions options_;
  std::unique_ptr<Impl> impl_;
  MapperSummary summary_;
};

}  // namespace geosem::pipeline
