#include "geosem/pipeline/semantic_mapper.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "geosem/core/error.h"
#include "geosem/core/timing.h"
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
  map.Check();
  integrate.Check(map.voxel_size);
  mesh.Check();
}

std::string SemanticMapperOptions::ToString() const {
  std::ostringstream os;
  os << "map={" << map.ToString() << "} integrate={" << integrate.ToString() << "} mesh={min_weight=" << mesh.min_weight
     << " max_crossing_jump=" << mesh.max_crossing_jump << "} min_weight=" << min_weight
     << " adapt_min_weight=" << adapt_min_weight << " incremental=" << incremental;
  return os.str();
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
  return o;
}
}  // namespace

SemanticMapper::SemanticMapper(const SemanticMapperOptions& options)
    : options_(Checked(options)), map_(options_.map), integrator_(options_.integrate), mesher_(options_.mesh) {}

IntegrationReport SemanticMapper::Integrate(const DepthImage& depth, const PinholeCamera& camera,
                                            const Rigid3d& cam_from_world, const LabelImage* labels,
                                            const ClassScores* scores) {
  GEOSEM_CHECK(!finished_, "SemanticMapper: frames given after Finish()");
  IntegrationReport r;
  SemanticFrame sem;
  if (scores && !scores->data.empty())
    sem.scores = scores;
  else if (labels && !labels->empty())
    sem.labels = labels;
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
  return Integrate(f.fused_depth, f.camera, f.cam_from_world, &f.labels, &f.scores);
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
