// geosem fuse: semantic TSDF fusion of a 3DRMS-layout sequence into a labelled mesh.
//
//   geosem fuse --sequence DIR --depth gt|DIR --labels gt|none|DIR --voxel 0.03 --trunc 0.09
//               --range 0.5,5 --cams 0,2,4,6,8 --out OUT
//
// Writes OUT/mesh.ply (binary, class colours, vertex property `label`), OUT/submission.ply (3DRMS
// format: ASCII, per-face colour, labels 1-8), OUT/map.gstsdf (map/map_io.h) and
// OUT/timings.json (integrate_ms per depth map, mesh_ms, counts, bytes).
// --depth DIR / --labels DIR read DIR/vcam_k/vcam_k_fNNNNN_dmap.bin / _sem.png (_scores.bin with
// --scores). The per-frame loop feeds pipeline::SemanticMapper (geosem run is the full pipeline).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "run_context.h"
#include "map_outputs.h"
#include "geosem/io/run_layout.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/integrate/integrator.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/map/map_io.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/perception.h"
#include "geosem/pipeline/run_options.h"
#include "geosem/pipeline/semantic_mapper.h"
#include "geosem/pipeline/sequence_source.h"

namespace {

using namespace geosem;

struct FuseArgs {
  std::string sequence;                 // sequence folder (required)
  std::string depth = "gt";             // "gt" (_dmap.bin of the sequence) or a folder of _dmap.bin
  std::string labels = "gt";            // "gt" (_gtr.png), "none", or a folder of _sem.png
  std::vector<double> range = cli::DefaultRange();  // depth range min,max in metres
  std::vector<int> cams = {0, 2, 4, 6, 8};  // cameras to fuse (left eyes by default)
  std::string out;                      // output folder (required)
  int first_frame = -1;                 // first frame number to use (-1 = all)
  int last_frame = -1;                  // last frame number to use (-1 = all)
  int frame_step = 1;                   // use every n-th frame
  pipeline::RunChoices choices;         // --weighting, --bayes (declared with run's: RunChoiceOptions)
  bool scores = false;                  // --labels DIR: fuse _scores.bin probabilities, not _sem.png
  bool quiet = false;                   // no progress line
  bool overwrite = false;               // replace a finished run in --out
  bool skip_bad_frames = false;         // a camera without one of the sequence's frames: skipped, named
  // The fusion settings (--voxel, --trunc, --min-weight, ...: pipeline::FusionOptions) bind onto
  // these, with geosem fuse's defaults (FileFusionDefaults: evidence filter 2, one mesh at the end).
  pipeline::SemanticMapperOptions mapping = pipeline::FileFusionDefaults();

  // The command's own flags; the fusion settings are checked by SemanticMapperOptions::Check.
  void Check() const {
    GEOSEM_CHECK(!sequence.empty(), "--sequence is required");
    GEOSEM_CHECK(!out.empty(), "--out is required");
    GEOSEM_CHECK(range.size() == 2, "--range expects two numbers min,max, got ", range.size());
    GEOSEM_CHECK(!cams.empty(), "--cams is empty");
    for (int c : cams) GEOSEM_CHECK(c >= 0, "--cams: camera index ", c, " is negative");
    cli::RequireDistinct(cams, "--cams", "camera");
    pipeline::CheckRange(range[0], range[1]);
    GEOSEM_CHECK(frame_step >= 1, "--frame-step must be >= 1, got ", frame_step);
    pipeline::ParseWeighting(choices.weighting);
    GEOSEM_CHECK(depth == "gt" || FileExists(depth), "--depth: folder '", depth, "' does not exist");
    GEOSEM_CHECK(labels == "gt" || labels == "none" || FileExists(labels), "--labels: folder '", labels,
                 "' does not exist");
  }
};

int RunFuse(const FuseArgs& args) {
  args.Check();
  args.mapping.Check();
  OutputGuard guard;
  guard.InputFolder(args.sequence, "--sequence");
  if (args.depth != "gt") guard.InputFolder(args.depth, "--depth");
  if (args.labels != "gt" && args.labels != "none") guard.InputFolder(args.labels, "--labels");
  guard.OutputFolder(args.out, "--out");
  guard.Check();
  // Folders of predictions must be finished geosem runs whose files are the ones they wrote.
  io::VerifyIfGeosemFolder(args.sequence, "--sequence");
  if (args.depth != "gt") io::VerifyRunFolder(args.depth, "--depth");
  if (args.labels != "gt" && args.labels != "none") io::VerifyRunFolder(args.labels, "--labels");
  // The per-frame loop: the semantic map fed the depth and labels of files (or the GT), no
  // stereo, no network, no depth filter.
  pipeline::SemanticMapperOptions o = args.mapping;
  if (args.labels == "none") o.map.class_ids.clear();
  o.map.semantic_fusion = args.choices.bayes ? SemanticFusion::kBayesian : SemanticFusion::kAverage;
  o.integrate.min_range = args.range[0];
  o.integrate.max_range = args.range[1];
  pipeline::ParseWeighting(args.choices.weighting, &o.integrate.weighting, &o.uncertainty_weighting.mode);
  const pipeline::UncertaintyWeightOptions& uw = o.uncertainty_weighting;
  GEOSEM_CHECK(!uw.NeedsStereo(), "--weighting stereo-distance needs the raw stereo depth, which fuse does not have (use geosem run)");
  GEOSEM_CHECK(!uw.NeedsDepthSigma() || args.depth != "gt", "--weighting ", pipeline::UncertaintyWeightingName(uw.mode),
               " needs --depth DIR with the network's _dsigma.bin files (geosem infer --uncertainty), not GT depth");
  GEOSEM_CHECK(!uw.NeedsConfidence() || (args.labels != "gt" && args.labels != "none"), "--weighting ",
               pipeline::UncertaintyWeightingName(uw.mode),
               " needs --labels DIR with the network's _sconf.bin files (geosem infer --uncertainty)");
  pipeline::SemanticMapper mapper(o);
  filter::DepthFilterOptions no_filter = filter::DepthFilterOptions::Preset("none");
  no_filter.remove_background = false;

  const io::Sequence seq = io::Sequence::Open(args.sequence);
  pipeline::SequenceSourceOptions so;
  so.cams = args.cams;
  so.stereo = false;
  so.rgb = false;
  so.gt_depth = args.depth == "gt";
  so.gt_labels = args.labels == "gt";
  if (args.depth != "gt") so.depth_dir = args.depth;
  if (args.labels != "gt" && args.labels != "none") so.labels_dir = args.labels;
  so.scores = args.scores;
  so.depth_sigma = uw.NeedsDepthSigma();
  so.class_confidence = uw.NeedsConfidence();
  so.first_frame = args.first_frame;
  so.last_frame = args.last_frame;
  so.frame_step = args.frame_step;
  so.skip_missing = args.skip_bad_frames;
  pipeline::SequenceSource source(seq, so);
  io::RunFolder run_folder = cli::BeginRunFolder(args.out, args.overwrite);

  std::vector<double> integrate_ms, mesh_update_ms, load_ms;
  Progress progress("fuse", source.size(), "depth maps", !args.quiet);
  pipeline::PerceivedFrame f;
  for (;;) {
    Stopwatch w;
    if (!source.NextPerceived(&f)) break;
    load_ms.push_back(w.ElapsedMs());
    pipeline::FinishFrame(&f, no_filter, nullptr, mapper.map().class_ids());
    const pipeline::IntegrationReport r = mapper.Integrate(f);
    integrate_ms.push_back(r.integrate_ms);
    if (o.incremental) mesh_update_ms.push_back(r.mesh_ms);
    progress.Advance();
  }
  progress.Finish();
  // The map file: the map as fused, saved before the evidence filter (map_outputs.h).
  const TriangleMesh mesh = mapper.Finish([&](const TsdfMap& fused, double min_weight) {
    SaveMap(io::run_layout::RunFile(args.out, io::run_layout::kMap), fused,
            cli::MapMetadata(fused, mapper.options().integrate,
                             cli::MapInput(args.sequence, source.jobs(), args.depth, args.labels)
                                 .WithUncertainty(mapper.options().uncertainty_weighting),
                             "", min_weight));
  });
  const pipeline::SemanticMapperSummary& sum = mapper.summary();
  const TsdfMap& map = mapper.map();
  if (sum.min_weight_used != o.min_weight)
    std::fprintf(stderr,
                 "geosem fuse: warning: only %.2f %% of the observed voxels were seen %g times (a short sequence?): the "
                 "evidence filter was relaxed from --min-weight %g to %g; pass --min-weight to choose\n",
                 100 * sum.kept_fraction_at_min_weight, o.min_weight, o.min_weight, sum.min_weight_used);
  if (mesh.num_faces() == 0 && sum.blocks_before_filter > 0 && map.num_voxels_observed() == 0)
    Fail("the evidence filter (--min-weight ", o.min_weight, ") removed all ", sum.voxels_filtered,
         " observed voxels: no voxel was seen that often; lower --min-weight or fuse more frames");
  GEOSEM_CHECK(mesh.num_faces() > 0, "the fused map has no surface (", map.num_blocks(), " blocks, ",
               sum.pixels_used, " depth pixels used); check --range ", args.range[0], ",", args.range[1],
               " against the depth maps, --voxel ", o.map.voxel_size, ", --cams and --min-weight ", o.min_weight);

  const std::string json_path = io::run_layout::RunFile(args.out, io::run_layout::kTimings);
  const TriangleMesh sub = cli::WriteMeshOutputs(args.out, mesh);

  nlohmann::json j;
  j["integrate_ms"] = integrate_ms;
  j["integrate_ms_median"] = Median(integrate_ms);
  j["mesh_ms"] = sum.final_mesh_ms;
  if (o.incremental) j["mesh_update_ms"] = mesh_update_ms;
  j["filter_ms"] = sum.filter_weight_ms;
  j["load_ms"] = load_ms;
  j["load_ms_median"] = Median(load_ms);
  j["depth_maps"] = source.size();
  j["cameras"] = source.cameras();
  j["depth_maps_left_out"] = source.skipped();
  j["pixels_used"] = sum.pixels_used;
  j["pixels_nonfinite"] = sum.pixels_nonfinite;
  j["blocks"] = map.num_blocks();
  j["blocks_before_filter"] = sum.blocks_before_filter;
  j["voxels_filtered"] = sum.voxels_filtered;
  j["min_weight_used"] = sum.min_weight_used;
  j["voxels_allocated"] = map.num_voxels_allocated();
  j["voxels_observed"] = map.num_voxels_observed();
  j["bytes_per_voxel"] = map.bytes_per_voxel();
  j["voxel_bytes"] = map.voxel_bytes();
  j["map_memory_bytes"] = map.memory_bytes();
  j["mesh_vertices"] = mesh.num_vertices();
  j["mesh_faces"] = mesh.num_faces();
  j["submission_faces"] = sub.num_faces();
  j["map_options"] = mapper.options().map.ToString();
  j["integrator_options"] = mapper.options().integrate.ToString();
  j["mapper_options"] = mapper.options().ToString();
  j["filter_options"] = no_filter.ToString();
  io::run_layout::WriteJson(json_path, j);
  run_folder.Finish();
  std::printf("fused %zu depth maps of cameras %s: %d blocks, %zu observed voxels (%zu B/voxel), mesh %zu vertices %zu faces; "
              "integrate median %.1f ms, mesh %.1f ms -> %s\n",
              source.size(), cli::CamListString(source.cameras()).c_str(), map.num_blocks(), map.num_voxels_observed(), map.bytes_per_voxel(), mesh.num_vertices(),
              mesh.num_faces(), Median(integrate_ms), sum.final_mesh_ms, args.out.c_str());
  return 0;
}

geosem::cli::Registrar reg(
    {"fuse", "Fuse depth maps and labels of a sequence into a semantic TSDF and a labelled mesh",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<FuseArgs>();
       app.add_option("--sequence", a->sequence, "Sequence folder (<env>_<scene> with vcam_<k>/)")->required();
       app.add_option("--depth", a->depth, "gt (the sequence's _dmap.bin) or a folder DIR/vcam_k/..._dmap.bin")
           ->capture_default_str();
       app.add_option("--labels", a->labels, "gt (_gtr.png), none, or a folder DIR/vcam_k/..._sem.png")
           ->capture_default_str();
       app.add_option("--range", a->range, "Depth range min,max in metres")->delimiter(',')->expected(2)
           ->default_str(cli::ListDefault(a->range));
       app.add_option("--cams", a->cams, "Cameras to fuse, comma separated")->delimiter(',')->default_str(cli::ListDefault(a->cams));
       app.add_option("--out", a->out, "Output folder")->required();
       app.add_option("--first-frame", a->first_frame, "First frame number (-1 = from the start)")->capture_default_str();
       app.add_option("--last-frame", a->last_frame, "Last frame number (-1 = to the end)")->capture_default_str();
       app.add_option("--frame-step", a->frame_step, "Use every n-th frame")->capture_default_str();
       const auto fusion = cli::AddFlags(app, cli::WithAdaptiveMinWeight(pipeline::FusionOptions(&a->mapping)));
       cli::AddFlags(app, pipeline::RunChoiceOptions(&a->choices), {"--weighting", "--bayes"});
       app.add_flag("--incremental", a->mapping.incremental, "Mesh the dirty blocks after every depth map");
       app.add_flag("--scores", a->scores,
                    "--labels DIR: fuse the class probabilities of DIR/vcam_k/..._scores.bin (geosem infer --scores)");
       app.add_flag("--quiet", a->quiet, "No progress line");
       app.add_flag("--skip-bad-frames", a->skip_bad_frames,
                    "Go on without a camera's missing frame (each named on stderr) instead of refusing the sequence");
       cli::AddOverwriteFlag(app, &a->overwrite);
       return [a, fusion] {
         a->mapping.adapt_min_weight = fusion.at("--min-weight")->count() == 0;
         return RunFuse(*a);
       };
     }});

}  // namespace
