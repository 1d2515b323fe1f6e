// geosem run: the online pipeline on a sequence, pair by pair (docs/pipeline.md).
//
//   geosem run --sequence DIR [--model FILE] [--depth net|sgbm|elas|gt] [--labels net|gt|none]
//              [--voxel 0.03] [--range 0.5,5] [--filter none|gradient|erosion] [--pairs 0,1,2,3,4]
//              --out OUT
//
// Defaults are the paper's best setting: network depth and labels (class probabilities fused),
// Background + gradient filter, 3 cm voxels, 0.5-5 m. Writes
//   OUT/mesh.ply          binary PLY, class colours, vertex property `label`
//   OUT/submission.ply    the 3DRMS submission (ASCII, per-face colour, labels 1-8)
//   OUT/map.gstsdf        the semantic TSDF (map/map_io.h)
//   OUT/timings.json      frame_ms (per stereo pair, first stage to mesh update) and one list per
//                         stage (load_ms, stereo_ms, net_ms, filter_ms, integrate_ms, mesh_ms),
//                         per_pair_ms (wall / pairs), medians
//   OUT/metrics.json      2D metrics of the fused inputs when the sequence has GT depth + labels
//   OUT/submission.eval.json, OUT/heat/   3D evaluation (eval mesh) when the GT cloud exists
//   OUT/frames/vcam_k/    sample frames: _dmap.bin (depth before filters), _fused_dmap.bin,
//                         _raw_dmap.bin (stereo), _sem.png (labels)
//   OUT/run.json          the command, every option, counts
//   OUT/geosem-manifest.json   written last (io/run_folder.h): every file with size and CRC-32; a
//                         folder without it is an unfinished run (a rerun replaces it); a finished
//                         run is replaced only with --overwrite
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "run_context.h"
#include "map_outputs.h"
#include "geosem/eval/mesh_eval_files.h"
#include "geosem/eval/net_eval.h"
#include "geosem/io/run_layout.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/map/map_io.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/map_file.h"
#include "geosem/pipeline/mapper.h"
#include "geosem/pipeline/run_options.h"
#include "geosem/pipeline/sequence_source.h"
#include "geosem/pipeline/stream_record.h"

namespace {

using namespace geosem;
namespace fs = std::filesystem;

struct RunArgs {
  std::string sequence;
  std::string out;
  pipeline::RunChoices choices;  // --depth, --labels, --filter, --gradient, --range, ... (run_options.h)
  std::vector<int> pairs = {0, 1, 2, 3, 4};
  std::vector<double> range = cli::DefaultRange();
  int save_frames = 5;
  bool no_eval = false;
  std::string gt;  // GT cloud (default: <sequence root>/model_10mm_<scene>.ply when it exists)
  bool quiet = false;
  bool no_overlap = false;
  std::string net_work_size;    // WxH; "" = the model's
  bool overwrite = false;
  std::string map_in;  // a saved map to continue ("" = a new map)
  pipeline::GivenFusionSettings given;  // fusion flags given (with --map-in the others come from the map)
};

int RunRun(const RunArgs& a, pipeline::MapperOptions o, pipeline::SequenceSourceOptions so) {
  GEOSEM_CHECK(!a.sequence.empty(), "--sequence is required");
  GEOSEM_CHECK(!a.out.empty(), "--out is required");
  GEOSEM_CHECK(FileExists(a.sequence), a.sequence, ": sequence folder does not exist (--sequence)");
  GEOSEM_CHECK(a.range.size() == 2, "--range expects min,max");
  GEOSEM_CHECK(a.save_frames >= 0, "--save-frames must be >= 0, got ", a.save_frames);
  GEOSEM_CHECK(a.gt.empty() || FileExists(a.gt), a.gt, ": GT cloud does not exist (--gt)");
  {
    OutputGuard guard;
    guard.InputFolder(a.sequence, "--sequence");
    if (!a.gt.empty()) guard.InputFile(a.gt, "--gt");
    if (!o.model.empty()) guard.InputFile(o.model, "--model");
    if (!a.map_in.empty()) {
      guard.InputFile(a.map_in, "--map-in");
      guard.OutputFile(io::run_layout::RunFile(a.out, io::run_layout::kMap), "--out's map");
    }
    guard.OutputFolder(a.out, "--out");
    guard.Check();
    GEOSEM_CHECK(a.map_in.empty() || !PathIsInside(ResolvePath(a.map_in), ResolvePath(a.out)), "--map-in ", a.map_in,
                 " lies inside --out ", a.out, ": a continued run writes a new map beside the old one; choose another --out");
    io::VerifyIfGeosemFolder(a.sequence, "--sequence");
  }
  pipeline::RunChoices choices = a.choices;
  choices.min_range = a.range[0];
  choices.max_range = a.range[1];
  choices.overlap = !a.no_overlap;
  pipeline::ApplyRunChoices(choices, &o);
  std::string map_in_meta;
  std::optional<TsdfMap> map_in;
  if (!a.map_in.empty()) {
    map_in.emplace(LoadMap(a.map_in, &map_in_meta));
    pipeline::GivenFusionSettings given = a.given;
    given.semantic_fusion = choices.bayes;  // --bayes over an averaged map: StartFrom refuses it, naming both
    pipeline::ApplyMapSettings(*map_in, map_in_meta, "--map-in " + a.map_in, given, &o);
  }
  if (!a.net_work_size.empty()) cli::ParseSize(a.net_work_size, "--net-work-size", &o.net_work_width, &o.net_work_height);
  cli::RequireDistinct(a.pairs, "--pairs", "pair");
  so.cams.clear();
  for (int p : a.pairs) {
    GEOSEM_CHECK(p >= 0, "--pairs: pair ", p, " is negative");
    so.cams.push_back(2 * p);
  }
  so.stereo = o.NeedsStereo();
  so.rgb = o.NeedsStereo();
  so.skip_missing = o.skip_bad_frames;

  const io::Sequence seq = io::Sequence::Open(a.sequence);
  // The GT cloud the run is evaluated against is read before the pipeline runs: an empty or
  // unreadable one is refused now, not after minutes of mapping.
  std::string gt = a.gt;
  if (gt.empty() && !seq.scene().empty()) {
    const std::string p = io::GtModelPath(seq.root(), seq.scene());
    if (FileExists(p)) gt = p;
  }
  if (!a.no_eval && !gt.empty()) {
    const PointCloud cloud = io::ReadPlyPointCloud(gt);
    GEOSEM_CHECK(!cloud.points.empty(), gt, ": the GT cloud has no points: nothing to evaluate the run against (",
                 a.gt.empty() ? "found beside the sequence; pass --no-eval" : "--gt", ")");
  }
  pipeline::SequenceSource source(seq, so);
  pipeline::Mapper mapper(o);
  if (map_in) mapper.StartFrom(std::move(*map_in), a.map_in);
  io::RunFolder run_folder = cli::BeginRunFolder(a.out, a.overwrite);

  // Sample frames saved for the report: evenly spread over the stream.
  const size_t n = source.size();
  const size_t every = a.save_frames > 0 ? std::max<size_t>(1, n / static_cast<size_t>(a.save_frames)) : 0;
  eval::NetEval ev2d;
  eval::DepthEvaluator fused_eval(eval::DepthMetricsOptions::SurfaceProtocol());
  bool have_2d = false, have_raw = false;
  pipeline::StreamRecord record;  // per pair, in stream order
  Stopwatch stream_watch;
  Progress progress("run", n, "pairs", !a.quiet);
  mapper.ProcessStream([&](pipeline::FrameInput* in) { return source.Next(in); },
                       [&](pipeline::FrameReport& r) {
                         const double done_ms = stream_watch.ElapsedMs();
                         if (r.skipped) {
                           std::fprintf(stderr, "\ngeosem run: skipped %s: %s\n", r.where.c_str(), r.error.c_str());
                         } else {
                           if (!r.gt_labels.empty() && !r.labels.empty()) {
                             ev2d.Add(r.gt_labels, r.gt_depth, r.labels, r.depth,
                                      r.raw_depth.empty() ? nullptr : &r.raw_depth, r.where);
                             if (!r.gt_depth.empty())
                               fused_eval.Add(r.fused_depth, r.gt_depth, r.where, &r.gt_labels);
                             have_2d = true;
                             have_raw = have_raw || !r.raw_depth.empty();
                           }
                           if (every > 0 && r.index % every == 0 && r.index / every < static_cast<size_t>(a.save_frames))
                             pipeline::WriteSampleFrame(io::run_layout::RunFile(a.out, io::run_layout::kFramesDir), r);
                         }
                         record.Add(r, done_ms);
                         progress.Advance();
                       });
  progress.Finish();
  const double stream_ms = stream_watch.ElapsedMs();
  // The map file: the map as fused, saved before the evidence filter (map_outputs.h).
  const TriangleMesh mesh = mapper.Finish([&](const TsdfMap& fused, double min_weight) {
    SaveMap(io::run_layout::RunFile(a.out, io::run_layout::kMap), fused,
            cli::MapMetadata(fused, mapper.options().integrate,
                             cli::MapInput(a.sequence, source.jobs(), a.choices.depth, a.choices.labels)
                                 .WithUncertainty(mapper.options().uncertainty_weighting),
                             map_in_meta, min_weight));
  });
  const pipeline::MapperSummary& sum = mapper.summary();
  const TsdfMap& map = mapper.map();
  GEOSEM_CHECK(sum.skipped < sum.frames, seq.dir(), ": every frame failed (", sum.skipped, " skipped)");
  if (sum.min_weight_used != o.min_weight)
    std::fprintf(stderr,
                 "geosem run: warning: only %.2f %% of the observed voxels were seen %g times (a short sequence?): the "
                 "evidence filter was relaxed from --min-weight %g to %g; pass --min-weight to choose\n",
                 100 * sum.kept_fraction_at_min_weight, o.min_weight, o.min_weight, sum.min_weight_used);
  GEOSEM_CHECK(mesh.num_faces() > 0, "the map has no surface (", map.num_blocks(),
               " blocks); check --range, --pairs, --filter, --min-weight (a short sequence sees few surfaces often enough) and the depth source");

  const std::string sub_path = io::run_layout::RunFile(a.out, io::run_layout::kSubmission);
  const TriangleMesh sub = cli::WriteMeshOutputs(a.out, mesh);

  const nlohmann::json t = record.TimingsJson(sum, stream_ms, o.overlap);
  io::run_layout::WriteJson(io::run_layout::RunFile(a.out, io::run_layout::kTimings), t);
  const nlohmann::json& med = t["median"];
  // 2D metrics.
  if (have_2d) {
    nlohmann::json m = ev2d.Json(have_raw);
    m["depth_fused"] = eval::NetEval::DepthJson(fused_eval.Result());
    m["depth_fused_note"] = "the depth after the filters (what was fused), on its own pixels";
    m["depth_source"] = a.choices.depth;
    m["labels_source"] = a.choices.labels;
    m["sequence"] = a.sequence;
    m["frames"] = sum.frames - sum.skipped;
    io::run_layout::WriteJson(io::run_layout::RunFile(a.out, io::run_layout::kMetrics), m);
    std::printf("2D: %s\n", ev2d.Line(have_raw).c_str());
  }
  // 3D evaluation against the GT cloud.
  nlohmann::json eval_json = nullptr;
  if (!a.no_eval && !gt.empty()) {
    eval::MeshEvalFiles e;
    e.mesh = sub_path;
    e.gt = gt;
    e.heatmaps = io::run_layout::RunFile(a.out, io::run_layout::kHeatDir);
    e.quiet = a.quiet;
    const eval::MeshEvalFilesResult er = eval::EvaluateMeshFiles(e);
    std::fputs(eval::FormatReport(er.report).c_str(), stdout);
    std::printf("\nwrote %s, %s/gt_to_mesh.ply, %s/mesh_to_gt.ply\n", er.json_path.c_str(), e.heatmaps.c_str(),
                e.heatmaps.c_str());
    std::fflush(stdout);
    eval_json = io::run_layout::RunFile(a.out, io::run_layout::kSubmissionEval);
  }
  // The completion record, last.
  nlohmann::json r;
  r["complete"] = true;
  r["command"] = cli::CurrentRunInfo().command_line;
  r["sequence"] = a.sequence;
  r["gt"] = gt.empty() ? nlohmann::json(nullptr) : nlohmann::json(gt);
  r["options"] = o.ToString();
  r["filter"] = a.choices.filter;
  r["pairs"] = a.pairs;
  r["model"] = mapper.model_path().empty() ? nlohmann::json(nullptr) : nlohmann::json(mapper.model_path());
  r["model_config"] = mapper.model_description().empty() ? nlohmann::json(nullptr)
                                                         : nlohmann::json::parse(mapper.model_description());
  r["frames"] = sum.frames;
  r["skipped"] = sum.skipped;
  r["min_weight_used"] = sum.min_weight_used;
  r["kept_fraction_at_min_weight"] = sum.kept_fraction_at_min_weight;  // observed voxels seen --min-weight times
  r["cameras"] = source.cameras();
  r["inputs_left_out"] = source.skipped();
  r["skipped_frames"] = sum.skipped_frames;
  r["pixels_used"] = sum.pixels_used;
  r["blocks"] = map.num_blocks();
  r["voxels_observed"] = map.num_voxels_observed();
  r["voxels_filtered"] = sum.voxels_filtered;
  r["map_memory_bytes"] = map.memory_bytes();
  r["mesh_vertices"] = mesh.num_vertices();
  r["mesh_faces"] = mesh.num_faces();
  r["submission_faces"] = sub.num_faces();
  r["eval"] = eval_json;
  r["files"] = {io::run_layout::kMesh, io::run_layout::kSubmission, io::run_layout::kMap, io::run_layout::kTimings};
  io::run_layout::WriteJson(io::run_layout::RunFile(a.out, io::run_layout::kRunJson), r);
  run_folder.Finish();
  std::printf("run: %zu pairs of left cameras %s (%zu skipped), %.0f ms per pair (median frame %.0f ms: stereo %.0f, net %.0f, filter "
              "%.1f, integrate %.1f, mesh %.1f), mesh %zu vertices %zu faces -> %s\n",
              sum.frames, cli::CamListString(source.cameras()).c_str(), sum.skipped + source.skipped(), stream_ms / std::max<size_t>(1, sum.frames), med["frame_ms"].get<double>(),
              med["stereo_ms"].get<double>(), med["net_ms"].get<double>(), med["filter_ms"].get<double>(),
              med["integrate_ms"].get<double>(), med["mesh_ms"].get<double>(), mesh.num_vertices(), mesh.num_faces(),
              a.out.c_str());
  return 0;
}

geosem::cli::Registrar reg(
    {"run", "The online pipeline: stereo -> network -> filters -> semantic fusion -> mesh, pair by pair",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<RunArgs>();
       // Flags bind straight onto the library's options; their defaults are the structs' own.
       auto o = std::make_shared<pipeline::MapperOptions>();
       auto so = std::make_shared<pipeline::SequenceSourceOptions>();
       app.add_option("--sequence", a->sequence, "Sequence folder (<env>_<scene> with vcam_<k>/)")->required();
       app.add_option("--out", a->out, "Output folder")->required();
       // The fusion and network settings are declared once, in the library (FusionOptions,
       // NetworkOptions: flag, help, and the field whose value is the default).
       const auto fusion = cli::AddFlags(app, cli::WithAdaptiveMinWeight(pipeline::FusionOptions(o.get())));
       cli::AddFlags(app, pipeline::NetworkOptions(o.get()));
       const auto choice = cli::AddFlags(app, pipeline::RunChoiceOptions(&a->choices));
       app.add_option("--net-threads", o->net_threads, "LibTorch threads (0 = all cores)")->capture_default_str();
       app.add_option("--check-stereo", o->check_stereo,
                      "Stereo that --stereo-support / --stereo-agreement judge by: sgbm or elas (default: the "
                      "network's input; another method runs in addition)");
       CLI::Option* f_range = app.add_option("--range", a->range, "Depth range min,max in metres")->delimiter(',')->expected(2)
           ->default_str(cli::ListDefault(a->range));
       app.add_option("--map-in", a->map_in,
                      "Continue this saved map (a run's map.gstsdf): same world frame; voxel size, truncation, range "
                      "and weighting come from it");
       CLI::Option* grad = app.add_option("--gradient", o->filter.max_relative_gradient,
                                          "Relative depth-gradient threshold of the gradient filter (default 0.05)");
       CLI::Option* radius =
           app.add_option("--erosion-radius", o->filter.erosion_radius, "Erosion radius in pixels (default 2)");
       app.add_option("--net-work-size", a->net_work_size, "Network working resolution WxH (default: the model's)");
       app.add_option("--pairs", a->pairs, "Stereo pairs of the rig to use (pair i = vcam_2i, vcam_2i+1)")
           ->delimiter(',')->default_str(cli::ListDefault(a->pairs));
       app.add_option("--first-frame", so->first_frame, "First frame number (-1 = from the start)")
           ->capture_default_str();
       app.add_option("--last-frame", so->last_frame, "Last frame number (-1 = to the end)")->capture_default_str();
       app.add_option("--frame-step", so->frame_step, "Use every n-th rig position")->capture_default_str();
       app.add_flag("--no-overlap", a->no_overlap, "Run the stages one after the other (same map)");
       app.add_flag("--skip-bad-frames", o->skip_bad_frames, "Report and skip a frame that fails, go on");
       app.add_option("--save-frames", a->save_frames, "Sample frames written to OUT/frames (0 = none)")
           ->capture_default_str();
       app.add_option("--gt", a->gt, "GT cloud for the 3D evaluation (default: the sequence's model_10mm_*.ply)");
       app.add_flag("--no-eval", a->no_eval, "Skip the 3D evaluation");
       app.add_flag("--quiet", a->quiet, "No progress line");
       cli::AddOverwriteFlag(app, &a->overwrite);
       return [=] {
         auto given = [&](const char* flag) { return fusion.at(flag)->count() > 0; };
         a->given = {given("--voxel"),          given("--trunc"),      f_range->count() > 0,
                     choice.at("--weighting")->count() > 0, given("--max-weight"), given("--weight-ref-depth")};
         o->adapt_min_weight = !given("--min-weight");
         a->choices.min_weight_given = given("--min-weight");
         if (grad->count() > 0) a->choices.gradient = o->filter.max_relative_gradient;
         if (radius->count() > 0) a->choices.erosion_radius = o->filter.erosion_radius;
         return RunRun(*a, *o, *so);
       };
     }});

}  // namespace
