// The semantic map fed by its caller: depth maps with their camera, pose and labels or class
// probabilities in, one at a time; a semantic TSDF and its labelled mesh, kept current, out (the
// shape of nvblox's Mapper::integrateDepth). Where the depth and labels come from is the
// caller's business: Perception (perception.h) for stereo pairs, files of an earlier run
// (geosem fuse), a Python loop.
//
//   pipeline::SemanticMapper mapper(options);
//   for (...) mapper.Integrate(depth, camera, cam_from_world, &labels, &scores);
//   TriangleMesh mesh = mapper.Finish();   // evidence filter + final mesh
#pragma once

#include <functional>
#include <string>

#include "geosem/core/geometry.h"
#include "geosem/core/image.h"
#include "geosem/core/options.h"
#include "geosem/integrate/integrator.h"
#include "geosem/map/tsdf_map.h"
#include "geosem/mesh/mesher.h"

namespace geosem::pipeline {

struct PerceivedFrame;

// Observation weights from what the network knows about its own error (docs/fusion.md,
// "Weighting by uncertainty"; geosem run / fuse --weighting):
//   none        every observation weighs 1 (times the range weighting)
//   depth       the TSDF (and class) weight of a pixel is min(1, (sigma_ref / sigma)^2), sigma the
//               network's expected |depth error| (PerceivedFrame::depth_sigma, _dsigma.bin)
//   classes     the class evidence's weight is the class confidence (PerceivedFrame::class_confidence)
//   both        the two together ("uncertainty")
//   stereo-distance  the baseline: the depth weight 1 / (1 + dist / stereo_distance_ref)^2, dist
//               the pixels to the nearest raw stereo depth (eval::DistanceToValidDepth)
enum class UncertaintyWeighting { kNone, kDepth, kClasses, kBoth, kStereoDistance };
// The evidence threshold (accumulated weight) of the uncertainty-weighted default pipeline
// (docs/pipeline.md, "Uncertainty-weighted fusion": chosen on the held-out gardens).
inline constexpr double kUncertaintyMinWeight = 0.75;
struct UncertaintyWeightOptions {
  UncertaintyWeighting mode = UncertaintyWeighting::kNone;
  double sigma_ref = 0.03;          // m: an expected error at or below this weighs 1 (a voxel)
  double stereo_distance_ref = 8;   // pixels, the baseline's scale
  bool NeedsDepthSigma() const { return mode == UncertaintyWeighting::kDepth || mode == UncertaintyWeighting::kBoth; }
  bool NeedsConfidence() const { return mode == UncertaintyWeighting::kClasses || mode == UncertaintyWeighting::kBoth; }
  bool NeedsStereo() const { return mode == UncertaintyWeighting::kStereoDistance; }
  void Check() const;  // throws geosem::Error naming --sigma-ref
};
// "uncertainty" (= both), "uncertainty-depth", "uncertainty-classes", "stereo-distance", "none".
const char* UncertaintyWeightingName(UncertaintyWeighting m);
// The per-pixel depth and class weights of one frame (each left empty when the mode has none).
// depth_sigma / confidence / stereo: the frame's (needed by the mode: else geosem::Error naming
// `where`); values are checked (finite, >= 0; confidence <= 1), sizes against `width` x `height`.
void UncertaintyWeights(const UncertaintyWeightOptions& o, int width, int height, const DepthImage* depth_sigma,
                        const ImageF* confidence, const DepthImage* stereo, const std::string& where, ImageF* depth_w,
                        ImageF* class_w);

struct SemanticMapperOptions {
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
  // is halved, down to 1 observation, and the summary says what was used (docs/pipeline.md).
  bool adapt_min_weight = false;
  // The evidence filter's view rule (TsdfMapOptions::evidence_views): a voxel seen in at least
  // `evidence_views` frames also passes when its weight plus `evidence_views_bonus` (observations)
  // reaches the threshold. -1 = auto: 8 views, bonus 0.5 when the depth is weighted by the network's uncertainty
  // (there one view of a far surface weighs a fraction of an observation), off otherwise
  // (docs/pipeline.md, "The view rule"). The resolved rule is stored with the map.
  int evidence_views = -1;
  double evidence_views_bonus = 0.5;
  bool incremental = true;     // re-mesh touched blocks after every frame (false: mesh at Finish)
  // Observation weights from the network's uncertainty (Integrate(PerceivedFrame) applies them).
  UncertaintyWeightOptions uncertainty_weighting;
  int threads = 0;             // integration / meshing threads (0 = all cores)

  void Check() const;  // throws geosem::Error naming the flag
  std::string ToString() const;
  // A copy with `threads` given to the integrator and the mesher (what the SemanticMapper runs).
  SemanticMapperOptions WithThreadsApplied() const;
  // The view rule after `auto` is resolved: {views (0 = off), bonus}.
  std::pair<int, double> EvidenceRule() const;
};

// The fusion settings users choose, declared once (core/options.h) for geosem run, geosem fuse
// and the Python Mapper and Pipeline: --voxel, --trunc, --max-weight, --weight-ref-depth,
// --min-weight, --alloc-stride, --max-jump, --threads, bound to the fields of `o` (whose values
// are the defaults shown). --range, --weighting and --bayes are run's choices (run_options.h).
OptionList FusionOptions(SemanticMapperOptions* o);

// The defaults for depth maps that come from files or a caller (geosem fuse, the Python
// Mapper): evidence filter 2 observations (not the network pipeline's 4: such depth has no
// dense fill-in to weed out) and one mesh at the end instead of re-meshing after every frame.
SemanticMapperOptions FileFusionDefaults();

// What integrating one frame did.
struct IntegrationReport {
  IntegrateStats integrate;
  size_t mesh_blocks = 0;  // blocks re-meshed after it (incremental)
  size_t mesh_faces = 0;   // triangles those blocks gave (the meshing work done)
  double integrate_ms = 0, mesh_ms = 0;
};

struct SemanticMapperSummary {
  size_t frames = 0;
  size_t pixels_used = 0, pixels_nonfinite = 0;
  size_t blocks_before_filter = 0, voxels_filtered = 0;
  double min_weight_used = 0;     // the evidence threshold applied (min_weight, or relaxed)
  double kept_fraction_at_min_weight = 0;  // observed voxels with weight >= min_weight (before any relaxing)
  double filter_weight_ms = 0;  // evidence filter at Finish
  double final_mesh_ms = 0;     // final meshing at Finish
};

class SemanticMapper {
 public:
  explicit SemanticMapper(const SemanticMapperOptions& options);  // geosem::Error on invalid options

  const SemanticMapperOptions& options() const { return options_; }

  // Fuses one depth map (metres, 0 / non-finite = none) seen by `camera` at `cam_from_world`,
  // with class probabilities (`scores`, channels = the map's class ids) or else hard labels, or
  // neither (geometry only); then re-meshes what changed when incremental. Frames must come in
  // order: the map is the same whichever thread calls.
  // depth_weight / class_weight: per-pixel weights in [0, 1] (SemanticFrame; null = 1).
  IntegrationReport Integrate(const DepthImage& depth, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                              const LabelImage* labels = nullptr, const ClassScores* scores = nullptr,
                              const ImageF* depth_weight = nullptr, const ImageF* class_weight = nullptr);
  // A perceived frame's fused depth with its scores, or else its labels, weighted by its
  // uncertainty as options.uncertainty_weighting says.
  IntegrationReport Integrate(const PerceivedFrame& frame);

  // Continues a saved map (geosem run --map-in): it must have options.map's voxel size, class ids
  // and semantic fusion, else geosem::Error naming `where` and what differs. Call before the
  // first frame; the map is then integrated into exactly as if its frames had been fused here.
  void StartFrom(TsdfMap map, const std::string& where);

  // The evidence filter (voxels below min_weight removed) and the final mesh. Call once, after
  // the last frame. `before_filter`, when given, sees the map as fused (before the filter) and
  // the threshold about to be applied: e.g. to save it (what run and fuse do) without a copy.
  using BeforeFilterFn = std::function<void(const TsdfMap& map, double min_weight)>;
  TriangleMesh Finish(const BeforeFilterFn& before_filter = nullptr);
  bool finished() const { return finished_; }

  // The current mesh (incremental: the blocks meshed so far; otherwise a full extraction).
  TriangleMesh CurrentMesh();

  const TsdfMap& map() const { return map_; }
  const SemanticMapperSummary& summary() const { return summary_; }

 private:
  SemanticMapperOptions options_;
  TsdfMap map_;
  TsdfIntegrator integrator_;
  IncrementalMesher mesher_;
  SemanticMapperSummary summary_;
  bool finished_ = false;
};

}  // namespace geosem::pipeline
