// geosem fuse: semantic TSDF fusion of a 3DRMS-layout sequence into a labelled mesh.
//
//   geosem fuse --sequence DIR --depth gt|DIR --labels gt|none|DIR --voxel 0.03 --trunc 0.09
//               --range 0.5,5 --cams 0,2,4,6,8 --out OUT
//
// Writes OUT/mesh.ply (binary, class colours, vertex property `label`), OUT/submission.ply (3DRMS
// format: ASCII, per-face colour, labels 1-8), OUT/map.gstsdf (map/map_io.h) and
// OUT/timings.json (integrate_ms per depth map, mesh_ms, counts, bytes).
// --depth DIR / --labels DIR read DIR/vcam_k/vcam_k_fNNNNN_dmap.bin / _sem.png.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/integrate/integrator.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/map/map_io.h"
#include "geosem/mesh/mesher.h"

namespace {

using namespace geosem;

struct FuseArgs {
  std::string sequence;                 // sequence folder (required)
  std::string depth = "gt";             // "gt" (_dmap.bin of the sequence) or a folder of _dmap.bin
  std::string labels = "gt";            // "gt" (_gtr.png), "none", or a folder of _sem.png
  double voxel = 0.03;                  // voxel size, metres
  double trunc = 0.0;                   // truncation, metres (0 = 3 voxels)
  std::vector<double> range = {0.5, 5.0};  // depth range min,max in metres
  std::vector<int> cams = {0, 2, 4, 6, 8};  // cameras to fuse (left eyes by default)
  std::string out;                      // output folder (required)
  int first_frame = -1;                 // first frame number to use (-1 = all)
  int last_frame = -1;                  // last frame number to use (-1 = all)
  int frame_step = 1;                   // use every n-th frame
  double min_weight = 2.0;              // evidence filter: voxels below this weight are removed
  double max_weight = 256.0;            // weight cap (observations)
  std::string weighting = "constant";   // constant | inverse-square
  bool bayes = false;                   // Bayesian log-probability fusion instead of averaging
  bool incremental = false;             // mesh dirty blocks after every frame (times in timings.json)
  double max_jump = 0.0;                // mesher: max distance jump across a crossing (voxels, 0 = off)
  int alloc_stride = 4;                 // block allocation pixel stride
  int threads = 0;                      // 0 = all cores
  bool quiet = false;                   // no progress line

  void Check() const {
    GEOSEM_CHECK(!sequence.empty(), "--sequence is required");
    GEOSEM_CHECK(!out.empty(), "--out is required");
    GEOSEM_CHECK(range.size() == 2, "--range expects two numbers min,max, got ", range.size());
    GEOSEM_CHECK(!cams.empty(), "--cams is empty");
    for (int c : cams) GEOSEM_CHECK(c >= 0, "--cams: camera index ", c, " is negative");
    GEOSEM_CHECK(frame_step >= 1, "--frame-step must be >= 1, got ", frame_step);
    GEOSEM_CHECK(weighting == "constant" || weighting == "inverse-square",
                 "--weighting expects constant or inverse-square, got '", weighting, "'");
    GEOSEM_CHECK(depth == "gt" || FileExists(depth), "--depth: folder '", depth, "' does not exist");
    GEOSEM_CHECK(labels == "gt" || labels == "none" || FileExists(labels), "--labels: folder '", labels,
                 "' does not exist");
    GEOSEM_CHECK(std::isfinite(min_weight) && min_weight >= 0, "--min-weight must be >= 0, got ", min_weight);
  }
};

int RunFuse(const FuseArgs& args) {
  args.Check();
  TsdfMapOptions map_opts;
  map_opts.voxel_size = args.voxel;
  if (args.labels == "none") map_opts.class_ids.clear();
  map_opts.semantic_fusion = args.bayes ? SemanticFusion::kBayesian : SemanticFusion::kAverage;
  IntegratorOptions int_opts;
  int_opts.min_range = args.range[0];
  int_opts.max_range = args.range[1];
  int_opts.truncation = args.trunc;
  int_opts.weighting = args.weighting == "constant" ? DepthWeighting::kConstant : DepthWeighting::kInverseSquare;
  int_opts.max_weight = args.max_weight;
  int_opts.alloc_stride = args.alloc_stride;
  int_opts.threads = args.threads;
  MeshOptions mesh_opts;
  mesh_opts.max_crossing_jump = args.max_jump;
  mesh_opts.threads = args.threads;
  map_opts.Check();
  int_opts.Check(args.voxel);
  mesh_opts.Check();

  const io::Sequence seq = io::Sequence::Open(args.sequence);
  const std::vector<int> seq_cams = seq.cameras();
  for (int c : args.cams)
    GEOSEM_CHECK(std::binary_search(seq_cams.begin(), seq_cams.end(), c), seq.dir(), ": --cams: no vcam_", c,
                 " folder");
  // (camera, frame) jobs in frame order.
  std::vector<std::pair<int, int>> jobs;
  const std::vector<int> all_frames = seq.frames();
  int kept = 0;
  for (int f : all_frames) {
    if (args.first_frame >= 0 && f < args.first_frame) continue;
    if (args.last_frame >= 0 && f > args.last_frame) continue;
    if (kept++ % args.frame_step != 0) continue;
    for (int c : args.cams) {
      const std::vector<int> fr = seq.frames(c);
      if (std::binary_search(fr.begin(), fr.end(), f)) jobs.emplace_back(c, f);
    }
  }
  GEOSEM_CHECK(!jobs.empty(), seq.dir(), ": no frames to fuse for cameras and frame range given");
  EnsureDirectory(args.out);

  TsdfMap map(map_opts);
  TsdfIntegrator integrator(int_opts);
  IncrementalMesher mesher(mesh_opts);
  std::vector<double> integrate_ms, mesh_update_ms, load_ms;
  size_t nonfinite = 0, used = 0;
  Progress progress("fuse", jobs.size(), "depth maps", !args.quiet);
  for (const auto& [cam, frame] : jobs) {
    Stopwatch load_watch;
    io::ViewParts parts;
    parts.rgb = false;
    parts.depth = args.depth == "gt";
    parts.labels = args.labels == "gt";
    View view = seq.LoadView(cam, frame, parts);
    const int w = view.camera.width, h = view.camera.height;
    if (args.depth == "gt") {
      GEOSEM_CHECK(!view.depth.empty(), seq.Path(cam, frame, io::kDepthSuffix), ": missing (--depth gt)");
    } else {
      view.depth = io::ReadDmap(io::FramePath(args.depth, cam, frame, io::kDepthSuffix), w, h);
    }
    LabelImage labels;
    if (args.labels == "gt") {
      GEOSEM_CHECK(!view.labels.empty(), seq.Path(cam, frame, io::kLabelSuffix), ": missing (--labels gt)");
      labels = std::move(view.labels);
    } else if (args.labels != "none") {
      const std::string p = io::FramePath(args.labels, cam, frame, io::kPredLabelSuffix);
      labels = io::ReadLabelPng(p);
      GEOSEM_CHECK(labels.SameSize(w, h), p, ": label image is ", labels.width(), "x", labels.height(), ", expected ",
                   w, "x", h);
    }
    // Ids above 9 (real 2017 data: 11) are Background for the challenge.
    for (uint8_t& l : labels.vec()) l = ClassTable::ToChallengeId(l);
    load_ms.push_back(load_watch.ElapsedMs());
    SemanticFrame sem;
    if (!labels.empty()) sem.labels = &labels;
    Stopwatch watch;
    const IntegrateStats st = integrator.Integrate(&map, view.depth, view.camera, view.cam_from_world, sem);
    integrate_ms.push_back(watch.ElapsedMs());
    nonfinite += st.pixels_nonfinite;
    used += st.pixels_used;
    if (args.incremental) {
      Stopwatch mw;
      mesher.Update(&map);
      mesh_update_ms.push_back(mw.ElapsedMs());
    }
    progress.Advance();
  }
  progress.Finish();

  const size_t blocks_before_filter = map.num_blocks();
  Stopwatch filter_watch;
  const size_t filtered = FilterLowWeightVoxels(&map, args.min_weight);
  const double filter_ms = filter_watch.ElapsedMs();
  Stopwatch mesh_watch;
  TriangleMesh mesh;
  if (args.incremental) {
    mesher.Update(&map);
    mesh = mesher.Assemble();
  } else {
    mesh = ExtractMesh(map, mesh_opts);
  }
  const double mesh_ms = mesh_watch.ElapsedMs();
  GEOSEM_CHECK(mesh.num_faces() > 0, "the fused map has no surface (", map.num_blocks(),
               " blocks); check --range, --cams and the depth maps");

  const std::string mesh_path = args.out + "/mesh.ply", sub_path = args.out + "/submission.ply",
                    map_path = args.out + "/map" + kMapFileExtension, json_path = args.out + "/timings.json";
  WriteLabelledMeshPly(mesh_path, mesh);
  const TriangleMesh sub = MakeSubmissionMesh(mesh);
  {
    io::PlyWriteOptions o;
    o.format = io::PlyFormat::kAscii;
    io::WritePlyMesh(sub_path, sub, o);
  }
  SaveMap(map_path, map);

  nlohmann::json j;
  j["integrate_ms"] = integrate_ms;
  j["integrate_ms_median"] = Median(integrate_ms);
  j["mesh_ms"] = mesh_ms;
  if (args.incremental) j["mesh_update_ms"] = mesh_update_ms;
  j["filter_ms"] = filter_ms;
  j["load_ms_median"] = Median(load_ms);
  j["depth_maps"] = jobs.size();
  j["pixels_used"] = used;
  j["pixels_nonfinite"] = nonfinite;
  j["blocks"] = map.num_blocks();
  j["blocks_before_filter"] = blocks_before_filter;
  j["voxels_filtered"] = filtered;
  j["voxels_allocated"] = map.num_voxels_allocated();
  j["voxels_observed"] = map.num_voxels_observed();
  j["bytes_per_voxel"] = map.bytes_per_voxel();
  j["voxel_bytes"] = map.voxel_bytes();
  j["map_memory_bytes"] = map.memory_bytes();
  j["mesh_vertices"] = mesh.num_vertices();
  j["mesh_faces"] = mesh.num_faces();
  j["submission_faces"] = sub.num_faces();
  j["map_options"] = map_opts.ToString();
  j["integrator_options"] = int_opts.ToString();
  const std::string text = j.dump(2) + "\n";
  WriteFileAtomic(json_path, text.data(), text.size());
  std::printf("fused %zu depth maps: %d blocks, %zu observed voxels (%zu B/voxel), mesh %zu vertices %zu faces; "
              "integrate median %.1f ms, mesh %.1f ms -> %s\n",
              jobs.size(), map.num_blocks(), map.num_voxels_observed(), map.bytes_per_voxel(), mesh.num_vertices(),
              mesh.num_faces(), Median(integrate_ms), mesh_ms, args.out.c_str());
  return 0;
}

geosem::cli::Registrar reg(
    {"fuse", "Fuse depth maps and labels of a sequence into a semantic TSDF and a labelled mesh",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<FuseArgs>();
       app.add_option("--sequence", a->sequence, "Sequence folder (<env>_<scene> with vcam_<k>/)")->required();
       app.add_option("--depth", a->depth, "gt (the sequence's _dmap.bin) or a folder DIR/vcam_k/..._dmap.bin")
           ->default_val("gt");
       app.add_option("--labels", a->labels, "gt (_gtr.png), none, or a folder DIR/vcam_k/..._sem.png")
           ->default_val("gt");
       app.add_option("--voxel", a->voxel, "Voxel size in metres")->default_val(0.03);
       app.add_option("--trunc", a->trunc, "Truncation distance in metres (0 = 3 voxels)")->default_val(0.0);
       app.add_option("--range", a->range, "Depth range min,max in metres")->delimiter(',')->expected(2)
           ->default_str("0.5,5");
       app.add_option("--cams", a->cams, "Cameras to fuse, comma separated")->delimiter(',')->default_str("0,2,4,6,8");
       app.add_option("--out", a->out, "Output folder")->required();
       app.add_option("--first-frame", a->first_frame, "First frame number (-1 = from the start)")->default_val(-1);
       app.add_option("--last-frame", a->last_frame, "Last frame number (-1 = to the end)")->default_val(-1);
       app.add_option("--frame-step", a->frame_step, "Use every n-th frame")->default_val(1);
       app.add_option("--min-weight", a->min_weight,
                      "Evidence filter after fusion: remove voxels with weight below this (observations)")
           ->default_val(2.0);
       app.add_option("--max-weight", a->max_weight, "Weight cap in observations")->default_val(256.0);
       app.add_option("--weighting", a->weighting, "constant or inverse-square")->default_val("constant");
       app.add_flag("--bayes", a->bayes, "Bayesian log-probability label fusion instead of averaging");
       app.add_flag("--incremental", a->incremental, "Mesh the dirty blocks after every depth map");
       app.add_option("--max-jump", a->max_jump, "Mesher: max distance jump across a zero crossing (voxels; 0 = off)")
           ->default_val(0.0);
       app.add_option("--alloc-stride", a->alloc_stride, "Block allocation pixel stride")->default_val(4);
       app.add_option("--threads", a->threads, "Worker threads (0 = all cores)")->default_val(0);
       app.add_flag("--quiet", a->quiet, "No progress line");
       return [a] { return RunFuse(*a); };
     }});

}  // namespace
