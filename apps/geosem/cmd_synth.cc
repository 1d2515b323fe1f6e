// geosem synth --scene 0001 --env clear --frames N --out DIR: renders a procedural garden in the
// 3DRMS 2018 layout (DIR/<env>_<scene>/vcam_k/..., DIR/model_10mm_<scene>.ply).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "command.h"
#include "run_context.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/error.h"
#include "geosem/core/timing.h"
#include "geosem/synth/contact_sheet.h"
#include "geosem/synth/garden.h"
#include "geosem/synth/synth.h"

namespace {

struct SynthArgs {
  geosem::synth::SynthOptions options;
  std::string scene = "0001";  // scene number, 1-4 digits (required)
  std::string out;             // dataset root (required)
  std::string contact_sheet;   // if set: also write a contact sheet PNG of the new sequence here
  bool quiet = false;          // no progress line
  bool no_gt = false;          // skip model_10mm_<scene>.ply
  bool overwrite = false;      // replace a finished synth of the same sequence

  void Check() const {
    GEOSEM_CHECK(!out.empty(), "--out is required");
    GEOSEM_CHECK(!scene.empty() && scene.size() <= 4 && scene.find_first_not_of("0123456789") == std::string::npos,
                 "--scene must be a number of 1-4 digits (e.g. 0001), got '", scene, "'");
  }
};

int RunSynth(SynthArgs& args) {
  args.Check();
  args.options.scene = std::stoi(args.scene);
  args.options.show_progress = !args.quiet;
  args.options.write_gt_model = !args.no_gt;
  args.options.Check();
  const std::string seq = args.out + "/" + args.options.SequenceName();
  if (!args.contact_sheet.empty()) {
    geosem::OutputGuard guard;
    guard.InputFolder(seq, "the new sequence");
    guard.OutputFile(args.contact_sheet, "--contact-sheet");
    guard.Check(/*arm=*/false);  // the sequence is this command's own output
  }
  {
    // What synth writes in --out (the sequence folder and the GT cloud) must not be a link: the
    // rest of the folder (a dataset root holding other sequences) is left as it is.
    geosem::OutputGuard guard;
    guard.OutputFolder(args.out, "--out");
    guard.Check();
    const std::string model = args.out + "/model_10mm_" + args.options.SceneName() + ".ply";
    for (const std::string& p : {seq, model}) {
      std::error_code ec;
      if (std::filesystem::is_symlink(std::filesystem::symlink_status(p, ec)))
        geosem::Fail("--out ", args.out, ": ", p, " is a symbolic link (to ", std::filesystem::read_symlink(p, ec).string(),
                     "): geosem never writes or removes through a link inside an output folder; remove the link, or "
                     "choose another folder");
    }
  }
  // The sequence folder is the run folder: a second synth into it is refused unless --overwrite
  // (a re-render with other settings never mixes with the old frames).
  geosem::io::RunFolder run_folder = geosem::cli::BeginRunFolder(seq, args.overwrite, "--out");
  geosem::Stopwatch watch;
  geosem::synth::WriteSyntheticDataset(args.out, args.options);
  run_folder.Finish();
  std::printf("wrote %s (%d rig positions x 10 cameras, %dx%d)\n", seq.c_str(), args.options.frames,
              args.options.width, args.options.height);
  if (args.options.write_gt_model)
    std::printf("wrote %s/model_10mm_%s.ply\n", args.out.c_str(), args.options.SceneName().c_str());
  {
    // The route is a closed loop along the paved path: how much of it these frames cover, and
    // what covers it once (a whole-garden map: docs/pipeline.md).
    const double loop = geosem::synth::BuildGarden(args.options.scene).RouteLength();
    const double driven = args.options.frames > 1 ? (args.options.frames - 1) * args.options.frame_step_m : 0.0;
    std::printf("route: a %.1f m loop; %d rig positions %.2f m apart drive %.1f m (%.0f %% of it); one loop is "
                "--frames %d at --step %.2f\n",
                loop, args.options.frames, args.options.frame_step_m, driven, 100.0 * driven / loop,
                static_cast<int>(std::ceil(loop / args.options.frame_step_m)), args.options.frame_step_m);
  }
  if (!args.contact_sheet.empty()) {
    geosem::synth::ContactSheetOptions cs;
    geosem::synth::WriteContactSheet({seq}, args.contact_sheet, cs);
    std::printf("wrote %s\n", args.contact_sheet.c_str());
  }
  std::printf("done in %.1f s\n", watch.ElapsedSeconds());
  std::fflush(stdout);
  return 0;
}

geosem::cli::Registrar reg(
    {"synth", "Render a procedural 3DRMS-style garden (RGB, GT labels, GT depth, cameras, GT point cloud)",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto args = std::make_shared<SynthArgs>();
       auto& o = args->options;
       app.add_option("--scene", args->scene, "Scene number (0-9999, written with 4 digits); fixes the garden")
           ->default_val("0001");
       app.add_option("--env", o.env, "Lighting: clear, cloudy, overcast, sunset, twilight")->default_val(o.env);
       app.add_option("--style", o.style, "Camera style: default, or real2017 (colour cast, vignetting, other texture like the real 2017 camera; transfer tests)")->default_val(o.style);
       app.add_option("--frames", o.frames, "Rig positions; each writes one image per camera")->default_val(o.frames);
       app.add_option("--first-frame", o.first_frame, "Frame number of the first rig position")
           ->default_val(o.first_frame);
       app.add_option("--out", args->out, "Dataset root folder (created if missing)")->required();
       app.add_option("--width", o.width, "Image width")->default_val(o.width);
       app.add_option("--height", o.height, "Image height")->default_val(o.height);
       app.add_option("--fov", o.hfov_deg, "Horizontal field of view, degrees")->default_val(o.hfov_deg);
       app.add_option("--baseline", o.baseline_m, "Stereo baseline of each pair, metres")->default_val(o.baseline_m);
       app.add_option("--camera-height", o.camera_height_m, "Camera height above the ground, metres")
           ->default_val(o.camera_height_m);
       app.add_option("--tilt", o.tilt_deg, "Cameras look this many degrees below the horizon")->default_val(o.tilt_deg);
       app.add_option("--step", o.frame_step_m, "Distance driven between rig positions, metres")
           ->default_val(o.frame_step_m);
       app.add_option("--gt-spacing", o.gt_spacing_m, "GT point cloud spacing, metres")->default_val(o.gt_spacing_m);
       app.add_flag("--no-gt", args->no_gt, "Do not write model_10mm_<scene>.ply");
       app.add_option("--ao-samples", o.ao_samples, "Ambient-occlusion rays per pixel (0 = off)")
           ->default_val(o.ao_samples);
       app.add_flag("!--no-noise", o.sensor_noise, "No sensor noise");
       app.add_option("--blur", o.blur, "Weight of the slight 3x3 blur (0..1)")->default_val(o.blur);
       app.add_option("--threads", o.threads, "Threads (0 = all cores)")->default_val(o.threads);
       app.add_option("--contact-sheet", args->contact_sheet,
                      "Also write a contact sheet PNG (RGB | labels | depth of sample frames) here");
       app.add_flag("--quiet", args->quiet, "No progress line");
       geosem::cli::AddOverwriteFlag(app, &args->overwrite);
       return [args] { return RunSynth(*args); };
     }});

}  // namespace
