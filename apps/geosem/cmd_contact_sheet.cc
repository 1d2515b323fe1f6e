// geosem contact-sheet --dataset DIR --out sheet.png: tiles sample frames of 3DRMS-layout
// sequences (RGB | GT labels | GT depth per camera), one row per sequence and frame.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/error.h"
#include "geosem/synth/contact_sheet.h"

namespace {

struct ContactSheetArgs {
  std::vector<std::string> datasets;  // sequence folders or dataset roots (required)
  std::string out;                    // PNG path (required)
  geosem::synth::ContactSheetOptions options;
};

int RunContactSheet(const ContactSheetArgs& args) {
  GEOSEM_CHECK(!args.out.empty(), "--out is required");
  {
    geosem::OutputGuard guard;
    for (const auto& d : args.datasets) guard.InputFolder(d, "--dataset");
    guard.OutputFile(args.out, "--out");
    guard.Check();
  }
  geosem::synth::WriteContactSheet(args.datasets, args.out, args.options);
  std::printf("wrote %s\n", args.out.c_str());
  return 0;
}

geosem::cli::Registrar reg(
    {"contact-sheet", "Tile sample frames of sequences (RGB | labels | depth) into one PNG",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto args = std::make_shared<ContactSheetArgs>();
       app.add_option("--dataset", args->datasets, "Sequence folder(s) (<env>_<scene>) or dataset root(s)")
           ->required();
       app.add_option("--out", args->out, "Output PNG")->required();
       app.add_option("--cams", args->options.cams, "Cameras to show per frame")->default_str("0 4");
       app.add_option("--frames", args->options.frames_per_sequence, "Frames sampled per sequence")
           ->default_val(args->options.frames_per_sequence);
       app.add_option("--tile-width", args->options.tile_width, "Width of each tile (images are shrunk)")
           ->default_val(args->options.tile_width);
       return [args] { return RunContactSheet(*args); };
     }});

}  // namespace
