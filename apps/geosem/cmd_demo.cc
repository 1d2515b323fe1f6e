// geosem demo --out DIR: a small end-to-end run of what geosem can do so far, as a sequence of
// named stages (later issues append stereo, fusion and evaluation stages to the list).
//
//   1. synth          a small garden (scene 1, clear, 2 rig positions x 10 cameras) in the
//                     3DRMS layout under DIR/data, with its GT point cloud
//   2. overview       DIR/overview.png: a bird's-eye render of the garden beside its GT labels
//   3. contact-sheet  DIR/contact_sheet.png: RGB | labels | depth of sample frames
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "run_context.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/timing.h"
#include "geosem/io/png.h"
#include "geosem/synth/contact_sheet.h"
#include "geosem/synth/synth.h"

namespace {

struct DemoArgs {
  std::string out = "demo-out";  // output folder (created)
  int scene = 1;                 // garden scene number
  std::string env = "clear";     // lighting preset
  int frames = 2;                // rig positions
  int threads = 0;               // 0 = all cores
  bool quiet = false;            // no progress lines

  void Check() const {
    GEOSEM_CHECK(!out.empty(), "--out must name a folder");
    GEOSEM_CHECK(frames >= 1 && frames <= 50, "--frames must be in 1..50, got ", frames);
  }
};

// What the stages share: the arguments and the files written so far.
struct DemoContext {
  const DemoArgs& args;
  std::string data_root;
  std::string sequence_dir;
  std::vector<std::string> written;
};

struct DemoStage {
  const char* name;
  std::function<void(DemoContext&)> run;
};

std::vector<DemoStage> Stages() {
  return {
      {"synth",
       [](DemoContext& c) {
         geosem::synth::SynthOptions o;
         o.scene = c.args.scene;
         o.env = c.args.env;
         o.frames = c.args.frames;
         o.threads = c.args.threads;
         o.show_progress = !c.args.quiet;
         c.data_root = c.args.out + "/data";
         c.sequence_dir = c.data_root + "/" + o.SequenceName();
         // The sequence is a run folder like synth's (io/run_folder.h); scripts/demo.sh decides
         // when an earlier demo's data is replaced.
         geosem::io::RunFolder rf = geosem::cli::BeginRunFolder(c.sequence_dir, /*overwrite=*/true);
         geosem::synth::WriteSyntheticDataset(c.data_root, o);
         rf.Finish();
         c.written.push_back(c.sequence_dir + "/ (" + std::to_string(o.frames * 10) + " images with labels, depth, cameras)");
         c.written.push_back(geosem::io::GtModelPath(c.data_root, o.SceneName()) + " (GT point cloud)");
       }},
      {"overview",
       [](DemoContext& c) {
         const std::string path = c.args.out + "/overview.png";
         geosem::io::WritePngRgb(path, geosem::synth::RenderGardenOverview(c.args.scene, c.args.env, 640, 480, c.args.threads));
         c.written.push_back(path + " (bird's-eye render | GT labels)");
       }},
      {"contact-sheet",
       [](DemoContext& c) {
         const std::string path = c.args.out + "/contact_sheet.png";
         geosem::synth::ContactSheetOptions cs;
         cs.cams = {0, 2, 4, 6, 8};
         cs.frames_per_sequence = 2;
         geosem::synth::WriteContactSheet({c.sequence_dir}, path, cs);
         c.written.push_back(path + " (RGB | labels | depth, cameras 0 2 4 6 8)");
       }},
  };
}

int RunDemo(const DemoArgs& args) {
  args.Check();
  geosem::EnsureDirectory(args.out);
  DemoContext ctx{args, "", "", {}};
  geosem::Stopwatch total;
  for (const auto& stage : Stages()) {
    geosem::Stopwatch w;
    std::printf("[demo] %s ...\n", stage.name);
    std::fflush(stdout);
    stage.run(ctx);
    std::printf("[demo] %s done in %.1f s\n", stage.name, w.ElapsedSeconds());
  }
  std::printf("[demo] wrote:\n");
  for (const auto& f : ctx.written) std::printf("  %s\n", f.c_str());
  std::printf("[demo] finished in %.1f s\n", total.ElapsedSeconds());
  std::fflush(stdout);
  return 0;
}

geosem::cli::Registrar reg({"demo", "Generate a small garden and write pictures of it (overview with labels, contact sheet)",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto args = std::make_shared<DemoArgs>();
                              app.add_option("--out", args->out, "Output folder")->default_val(args->out);
                              app.add_option("--scene", args->scene, "Garden scene number")->default_val(args->scene);
                              app.add_option("--env", args->env, "Lighting preset")->default_val(args->env);
                              app.add_option("--frames", args->frames, "Rig positions")->default_val(args->frames);
                              app.add_option("--threads", args->threads, "Threads (0 = all cores)")
                                  ->default_val(args->threads);
                              app.add_flag("--quiet", args->quiet, "No progress lines");
                              return [args] { return RunDemo(*args); };
                            }});

}  // namespace
