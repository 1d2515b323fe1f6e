#include "geosem/pipeline/semantic_mapper.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <tuple>

#include "geosem/core/error.h"
#include "geosem/core/timing.h"
#include "geosem/eval/uncertainty_metrics.h"
#include "geosem/io/rdms.h"
#include "geosem/pipeline/perception.h"

namespace geosem::pipeline {

OptionList FusionOptions(SemanticMapperOptions* o) {
  OptionList l;
  l.Add("--voxel", "Voxel size in metres", &o->map.voxel_size)
      .Add("--trunc", "Truncation in metres (0 = 3 voxels)", &o->integrate.truncation)
      .Add("--min-weight", "Evidence filter: remove voxels observed fewer times than this at the end", &o->min_weight)
      .Add("--max-weight", "Weight cap in observations", &o->integrate.max_weight)
      .Add("--weight-ref-depth", "Reference depth (m) of --weighting inverse-square: weight min(1, (ref/d)^2)",
           &o->integrate.weight_ref_depth)
      .Add("--alloc-stride", "Block allocation: every n-th pixel in x and y casts its truncation band",
           &o->integrate.alloc_stride)
      .Add("--max-jump", "Mesher: max distance jump across a zero crossing (voxels; 0 = off)", &o->mesh.max_crossing_jump)
      .Add("--sigma-ref", "--weighting uncertainty: an expected depth error (m) at or below this weighs 1, above it (ref/sigma)^2",
           &o->uncertainty_weighting.sigma_ref)
      .Add("--evidence-views", "Evidence filter's view rule: a voxel seen in at least this many frames also passes when its "
           "weight plus --evidence-views-bonus reaches --min-weight (-1 = auto: 8 with uncertainty weighting, else off; 0 = off)",
           &o->evidence_views)
      .Add("--evidence-views-bonus", "Evidence filter's view rule: observations credited to a voxel seen in --evidence-views frames",
           &o->evidence_views_bonus)
      .Add("--threads", "Integration / meshing threads (0 = all cores)", &o->threads);
  return l;
}

SemanticMapperOptions FileFusionDefaults() {
  SemanticMapperOptions o;
  o.min_weight = 2.0;
  o.incremental = false;
  return o;
}

void SemanticMapperOptions::Check() const {
  GEOSEM_CHECK(std::isfinite(min_weight) && min_weight >= 0, "--min-weight must be >= 0, got ", min_weight);
  GEOSEM_CHECK(threads >= 0, "--threads must be >= 0, got ", threads);
  GEOSEM_CHECK(evidence_views >= -1 && evidence_views <= 255, "--evidence-views must be -1 (auto), 0 (off) or 1 to 255, got ",
               evidence_views);
  GEOSEM_CHECK(std::isfinite(evidence_views_bonus) && evidence_views_bonus >= 0 && evidence_views_bonus <= 1000,
               "--evidence-views-bonus must be 0 to 1000 observations, got ", evidence_views_bonus);
  uncertainty_weighting.Check();
  map.Check();
  integrate.Check(map.voxel_size);
  mesh.Check();
}

std::string SemanticMapperOptions::ToString() const {
  std::ostringstream os;
  os << "map={" << map.ToString() << "} integrate={" << integrate.ToString() << "} mesh={min_weight=" << mesh.min_weight
     << " max_crossing_jump=" << mesh.max_crossing_jump << "} min_weight=" << min_weight
     << " adapt_min_weight=" << adapt_min_weight << " incremental=" << incremental;
  if (const auto [views, bonus] = EvidenceRule(); views > 0) os << " evidence_views=" << views << " evidence_views_bonus=" << bonus;
  if (uncertainty_weighting.mode != UncertaintyWeighting::kNone)
    os << " uncertainty_weighting=" << UncertaintyWeightingName(uncertainty_weighting.mode)
       << " sigma_ref=" << uncertainty_weighting.sigma_ref;
  return os.str();
}

std::pair<int, double> SemanticMapperOptions::EvidenceRule() const {
  // Measured on held-out gardens (docs/pipeline.md, "The view rule"): whole loops reach 97.9 % of
  // GT depth's completeness instead of 95.8 %, 10 rig positions at twilight keep 0.0215 m.
  constexpr int kAutoViews = 8;
  const int views = evidence_views >= 0 ? evidence_views : uncertainty_weighting.NeedsDepthSigma() ? kAutoViews : 0;
  return {views, views > 0 ? evidence_views_bonus : 0.0};  // off: the map's options as without the rule
}

SemanticMapperOptions SemanticMapperOptions::WithThreadsApplied() const {
  SemanticMapperOptions o = *this;
  o.integrate.threads = threads;
  o.mesh.threads = threads;
  return o;
}

namespace {
SemanticMapperOptions Checked(const SemanticMapperOptions& options) {
  SemanticMapperOptions o = options.WithThreadsApplied();
  o.Check();
  std::tie(o.map.evidence_views, o.map.evidence_views_bonus) = o.EvidenceRule();  // the map keeps its rule
  return o;
}
}  // namespace

SemanticMapper::SemanticMapper(const SemanticMapperOptions& options)
    : options_(Checked(options)), map_(options_.map), integrator_(options_.integrate), mesher_(options_.mesh) {}

IntegrationReport SemanticMapper::Integrate(const DepthImage& depth, const PinholeCamera& camera,
                                            const Rigid3d& cam_from_world, const LabelImage* labels,
                                            const ClassScores* scores, const ImageF* depth_weight,
                                            const ImageF* class_weight) {
  GEOSEM_CHECK(!finished_, "SemanticMapper: frames given after Finish()");
  IntegrationReport r;
  SemanticFrame sem;
  if (scores && !scores->data.empty())
    sem.scores = scores;
  else if (labels && !labels->empty())
    sem.labels = labels;
  sem.depth_weight = depth_weight && !depth_weight->empty() ? depth_weight : nullptr;
  sem.class_weight = class_weight && !class_weight->empty() ? class_weight : nullptr;
  Stopwatch iw;
  r.integrate = integrator_.Integrate(&map_, depth, camera, cam_from_world, sem);
  r.integrate_ms = iw.ElapsedMs();
  if (options_.incremental) {
    Stopwatch mw;
    r.mesh_blocks = mesher_.Update(&map_);
    r.mesh_faces = mesher_.last_update_faces();
    r.mesh_ms = mw.ElapsedMs();
  }
  ++summary_.frames;
  summary_.pixels_used += r.integrate.pixels_used;
  summary_.pixels_nonfinite += r.integrate.pixels_nonfinite;
  return r;
}

IntegrationReport SemanticMapper::Integrate(const PerceivedFrame& f) {
  const UncertaintyWeightOptions& u = options_.uncertainty_weighting;
  if (u.mode == UncertaintyWeighting::kNone)
    return Integrate(f.fused_depth, f.camera, f.cam_from_world, &f.labels, &f.scores);
  ImageF wd, wc;
  UncertaintyWeights(u, f.camera.width, f.camera.height, f.depth_sigma.empty() ? nullptr : &f.depth_sigma,
                     f.class_confidence.empty() ? nullptr : &f.class_confidence,
                     f.raw_depth.empty() ? nullptr : &f.raw_depth, f.where, &wd, &wc);
  return Integrate(f.fused_depth, f.camera, f.cam_from_world, &f.labels, &f.scores, &wd, &wc);
}

const char* UncertaintyWeightingName(UncertaintyWeighting m) {
  switch (m) {
    case UncertaintyWeighting::kNone: return "none";
    case UncertaintyWeighting::kDepth: return "uncertainty-depth";
    case UncertaintyWeighting::kClasses: return "uncertainty-classes";
    case UncertaintyWeighting::kBoth: return "uncertainty";
    case UncertaintyWeighting::kStereoDistance: return "stereo-distance";
  }
  return "?";
}

void UncertaintyWeightOptions::Check() const {
  GEOSEM_CHECK(std::isfinite(sigma_ref) && sigma_ref > 0, "--sigma-ref must be > 0 metres, got ", sigma_ref);
  GEOSEM_CHECK(std::isfinite(stereo_distance_ref) && stereo_distance_ref > 0, "stereo_distance_ref must be > 0 pixels, got ",
               stereo_distance_ref);
}

void UncertaintyWeights(const UncertaintyWeightOptions& o, int width, int height, const DepthImage* depth_sigma,
                        const ImageF* confidence, const DepthImage* stereo, const std::string& where, ImageF* depth_w,
                        ImageF* class_w) {
  o.Check();
  *depth_w = ImageF();
  *class_w = ImageF();
  const char* flag = UncertaintyWeightingName(o.mode);
  if (o.NeedsDepthSigma()) {
    GEOSEM_CHECK(depth_sigma != nullptr, where, ": --weighting ", flag,
                 " needs the network's depth uncertainty (a model with the uncertainty head and network depth, or "
                 "_dsigma.bin files)");
    GEOSEM_CHECK(depth_sigma->SameSize(width, height), where, ": depth uncertainty is ", depth_sigma->width(), "x",
                 depth_sigma->height(), ", the camera's image is ", width, "x", height);
    // One pass: the weight, and the check (a bad value is reported by the readers' one policy).
    *depth_w = ImageF(width, height, 1.f);
    const double r2 = o.sigma_ref * o.sigma_ref;
    for (size_t i = 0; i < depth_w->size(); ++i) {
      const double sg = depth_sigma->data()[i];
      if (!(std::isfinite(sg) && sg >= 0))
        io::ValidateUncertaintyMap(*depth_sigma, where + " (depth uncertainty)", io::UncertaintyKind::kDepthSigma);
      depth_w->data()[i] = sg * sg > r2 ? static_cast<float>(r2 / (sg * sg)) : 1.f;
    }
  }
  if (o.NeedsStereo()) {
    GEOSEM_CHECK(stereo != nullptr && stereo->SameSize(width, height), where, ": --weighting stereo-distance needs the raw stereo depth of the frame");
    const ImageF dist = eval::DistanceToValidDepth(*stereo);
    *depth_w = ImageF(width, height);
    for (size_t i = 0; i < dist.size(); ++i) {
      const double q = 1.0 + dist.data()[i] / o.stereo_distance_ref;
      depth_w->data()[i] = static_cast<float>(1.0 / (q * q));
    }
  }
  if (o.NeedsConfidence()) {
    GEOSEM_CHECK(confidence != nullptr, where, ": --weighting ", flag,
                 " needs the network's class confidence (network labels with --uncertainty, or _sconf.bin files)");
    GEOSEM_CHECK(confidence->SameSize(width, height), where, ": class confidence is ", confidence->width(), "x",
                 confidence->height(), ", the camera's image is ", width, "x", height);
    *class_w = *confidence;
    for (const float c : class_w->vec())
      if (!(std::isfinite(c) && c >= 0 && c <= 1)) {
        io::ValidateUncertaintyMap(*confidence, where + " (class confidence)", io::UncertaintyKind::kConfidence);
        break;
      }
  }
}

void SemanticMapper::StartFrom(TsdfMap map, const std::string& where) {
  GEOSEM_CHECK(summary_.frames == 0 && !finished_, "SemanticMapper::StartFrom: call before the first frame");
  const TsdfMapOptions& want = options_.map;
  GEOSEM_CHECK(map.voxel_size() == want.voxel_size, where, ": the map's voxel size is ", map.voxel_size(),
               " m, this run's is ", want.voxel_size, " m (--voxel): a map continues at its own voxel size");
  GEOSEM_CHECK(map.class_ids() == want.class_ids, where, ": the map has ", map.num_classes(),
               " classes, this run fuses ", want.class_ids.size(), " (another class table)");
  GEOSEM_CHECK(map.semantic_fusion() == want.semantic_fusion, where, ": the map fuses classes by ",
               SemanticFusionName(map.semantic_fusion()), ", this run by ", SemanticFusionName(want.semantic_fusion),
               " (--bayes)");
  for (int32_t s = 0; s < map.num_blocks(); ++s) map.SetDirty(s);
  // This run's view rule (a map of format 1-2 has no view counts: they start from this run's).
  map.SetEvidenceRule(want.evidence_views, want.evidence_views_bonus);
  map_ = std::move(map);
}

TriangleMesh SemanticMapper::Finish(const BeforeFilterFn& before_filter) {
  GEOSEM_CHECK(!finished_, "SemanticMapper: Finish() called twice");
  finished_ = true;
  summary_.blocks_before_filter = map_.num_blocks();
  double threshold = options_.min_weight;
  const size_t observed = map_.num_voxels_observed();
  size_t kept = CountVoxelsWithWeightAtLeast(map_, threshold);
  summary_.kept_fraction_at_min_weight = observed > 0 ? double(kept) / observed : 0.0;
  if (options_.adapt_min_weight)
    while (threshold > 1 && kept * 100 < observed) {
      threshold = std::max(1.0, threshold / 2);
      kept = CountVoxelsWithWeightAtLeast(map_, threshold);
    }
  summary_.min_weight_used = threshold;
  if (before_filter) before_filter(map_, threshold);
  Stopwatch fw;
  summary_.voxels_filtered = FilterLowWeightVoxels(&map_, threshold);
  summary_.filter_weight_ms = fw.ElapsedMs();
  Stopwatch mw;
  TriangleMesh mesh;
  if (options_.incremental) {
    mesher_.Update(&map_);
    mesh = mesher_.Assemble();
  } else {
    mesh = ExtractMesh(map_, options_.mesh);
  }
  summary_.final_mesh_ms = mw.ElapsedMs();
  return mesh;
}

TriangleMesh SemanticMapper::CurrentMesh() {
  if (options_.incremental) return mesher_.Assemble();
  return ExtractMesh(map_, options_.mesh);
}

}  // namespace geosem::pipeline
