#include "geosem/synth/synth.h"

#include <tbb/parallel_for.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/parallel.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/io/ply.h"
#include "geosem/io/png.h"
#include "geosem/synth/garden.h"
#include "geosem/synth/noise.h"
#include "geosem/synth/render.h"
#include "geosem/synth/rig.h"
#include "geosem/synth/style.h"

namespace geosem::synth {
namespace {

constexpr uint64_t kStyleSeed = 0x5171e0ull;  // the style pattern's seed, beside the noise seed

RigOptions MakeRigOptions(const SynthOptions& o) {
  RigOptions r;
  r.baseline_m = o.baseline_m;
  r.camera_height_m = o.camera_height_m;
  r.radius_m = o.rig_radius_m;
  r.tilt_deg = o.tilt_deg;
  return r;
}

RenderOptions MakeRenderOptions(const SynthOptions& o) {
  RenderOptions r;
  r.ao_samples = o.ao_samples;
  r.sensor_noise = o.sensor_noise;
  r.blur = o.blur;
  return r;
}

struct ViewJob {
  int cam, frame;
  Rigid3d cam_from_world;
};

std::vector<ViewJob> PlanViews(const SynthOptions& o, const Garden& garden, const std::vector<int>& cams) {
  const std::vector<RigPose> traj = RigTrajectory(garden, o.frames, o.frame_step_m);
  std::vector<ViewJob> jobs;
  for (size_t k = 0; k < traj.size(); ++k) {
    const auto poses = RigCameraPoses(traj[k], MakeRigOptions(o));
    for (int c = 0; c < kRigCameras; ++c) {
      if (!cams.empty() && std::find(cams.begin(), cams.end(), c) == cams.end()) continue;
      jobs.push_back({c, o.first_frame + static_cast<int>(k), poses[c]});
    }
  }
  return jobs;
}

}  // namespace

void SynthOptions::Check() const {
  GEOSEM_CHECK(scene >= 0 && scene <= 9999, "synth: --scene must be in 0..9999, got ", scene);
  MakeEnvironment(env, scene);  // throws for an unknown name
  GEOSEM_CHECK(frames >= 1 && frames <= 100000, "synth: --frames must be in 1..100000, got ", frames);
  GEOSEM_CHECK(first_frame >= 0 && first_frame + frames - 1 <= 99999,
               "synth: frame numbers must fit 5 digits (first_frame ", first_frame, ", frames ", frames, ")");
  GEOSEM_CHECK(width >= 8 && width <= 8192 && height >= 8 && height <= 8192, "synth: image size must be in 8..8192, got ",
               width, "x", height);
  GEOSEM_CHECK(std::isfinite(hfov_deg) && hfov_deg >= 10 && hfov_deg <= 150, "synth: --fov must be in [10, 150] degrees, got ",
               hfov_deg);
  GEOSEM_CHECK(std::isfinite(gt_spacing_m) && gt_spacing_m >= 0.002 && gt_spacing_m <= 1.0,
               "synth: GT spacing must be in [0.002, 1] m, got ", gt_spacing_m);
  GEOSEM_CHECK(threads >= 0, "synth: --threads must be >= 0, got ", threads);
  GEOSEM_CHECK(std::isfinite(frame_step_m) && frame_step_m > 0 && frame_step_m < 5, "synth: --step must be in (0, 5) m, got ",
               frame_step_m);
  MakeRigOptions(*this).Check();
  MakeRenderOptions(*this).Check();
  GEOSEM_CHECK(KnownStyle(style), "synth: --style must be default or real2017, got '", style, "'");
}

std::string SynthOptions::SceneName() const {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%04d", scene);
  return buf;
}

std::string SynthOptions::SequenceName() const { return env + "_" + SceneName(); }

uint64_t NoiseSeed(int scene, int cam, int frame) {
  return Hash(0x5E75012ull, static_cast<uint64_t>(scene), static_cast<uint64_t>(cam), static_cast<uint64_t>(frame));
}

std::vector<View> RenderSyntheticViews(const SynthOptions& options, const std::vector<int>& cams) {
  options.Check();
  for (int c : cams) GEOSEM_CHECK(c >= 0 && c < kRigCameras, "synth: camera index must be in 0..9, got ", c);
  std::vector<View> views;
  RunWithThreadLimit(options.threads, [&] {
    const Garden garden = BuildGarden(options.scene);
    const GardenRenderer renderer(garden, options.threads);
    const Environment env = MakeEnvironment(options.env, options.scene);
    const PinholeCamera camera = PinholeCamera::FromHorizontalFov(options.hfov_deg * M_PI / 180, options.width, options.height);
    const auto jobs = PlanViews(options, garden, cams);
    views.resize(jobs.size());
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
      const ViewJob& j = jobs[i];
      RenderedView r = renderer.Render(camera, j.cam_from_world, env, NoiseSeed(options.scene, j.cam, j.frame),
                                       MakeRenderOptions(options));
      View& v = views[i];
      v.cam = j.cam;
      v.frame = j.frame;
      v.camera = camera;
      v.cam_from_world = j.cam_from_world;
      ApplyStyle(options.style, NoiseSeed(options.scene, j.cam, j.frame) ^ kStyleSeed, &r.rgb);
      v.rgb = std::move(r.rgb);
      v.labels = std::move(r.labels);
      v.depth = std::move(r.depth);
    });
  });
  return views;
}

void WriteSyntheticDataset(const std::string& out_root, const SynthOptions& options) {
  options.Check();
  GEOSEM_CHECK(!out_root.empty(), "synth: --out must name a folder");
  EnsureDirectory(out_root);
  const std::string seq_dir = out_root + "/" + options.SequenceName();
  EnsureDirectory(seq_dir);
  for (int c = 0; c < kRigCameras; ++c) EnsureDirectory(seq_dir + "/vcam_" + std::to_string(c));

  RunWithThreadLimit(options.threads, [&] {
    Stopwatch watch;
    const Garden garden = BuildGarden(options.scene);
    const GardenRenderer renderer(garden, options.threads);
    Timers::Global().Add("synth/build_garden", watch.ElapsedMs());
    if (options.show_progress)
      std::fprintf(stderr, "synth: garden %s built (%zu triangles) in %.1f s\n", options.SceneName().c_str(),
                   garden.mesh.num_faces(), watch.ElapsedSeconds());
    const Environment env = MakeEnvironment(options.env, options.scene);
    const PinholeCamera camera = PinholeCamera::FromHorizontalFov(options.hfov_deg * M_PI / 180, options.width, options.height);
    const auto jobs = PlanViews(options, garden, {});
    tbb::task_group group;
    if (options.write_gt_model) {
      group.run([&] {
        ScopedTimer t("synth/gt_model");
        PointCloud cloud = SampleGardenCloud(garden, options.gt_spacing_m);
        io::PlyWriteOptions ply;
        ply.label_property = "scalar_s";
        io::WritePlyPointCloud(io::GtModelPath(out_root, options.SceneName()), cloud, ply);
      });
    }
    Progress progress("synth " + options.SequenceName(), jobs.size(), "images", options.show_progress);
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
      const ViewJob& j = jobs[i];
      RenderedView r;
      {
        ScopedTimer t("synth/render");
        r = renderer.Render(camera, j.cam_from_world, env, NoiseSeed(options.scene, j.cam, j.frame),
                            MakeRenderOptions(options));
      }
      ApplyStyle(options.style, NoiseSeed(options.scene, j.cam, j.frame) ^ kStyleSeed, &r.rgb);
      ScopedTimer t("synth/write");
      io::WritePngRgb(io::FramePath(seq_dir, j.cam, j.frame, io::kImageSuffix), r.rgb);
      io::WriteLabelPng(io::FramePath(seq_dir, j.cam, j.frame, io::kLabelSuffix), r.labels);
      io::WriteCamTxt(io::FramePath(seq_dir, j.cam, j.frame, io::kCamSuffix), camera, j.cam_from_world);
      io::WriteDmap(io::FramePath(seq_dir, j.cam, j.frame, io::kDepthSuffix), r.depth);
      progress.Advance();
    });
    group.wait();
    progress.Finish();
  });
}

}  // namespace geosem::synth
