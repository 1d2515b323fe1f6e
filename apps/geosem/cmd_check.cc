// geosem check --dataset DIR: reads every file of a 3DRMS-layout dataset and reports each problem.
#include <cstdio>
#include <memory>
#include <string>

#include "command.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/io/rdms.h"

namespace {

struct CheckArgs {
  std::string dataset;        // dataset root or a single <env>_<scene> sequence folder (required)
  bool quiet = false;         // no progress line
  size_t max_problems = 0;    // print at most this many problems (0 = all); the count is always exact

  void Check() const {
    GEOSEM_CHECK(!dataset.empty(), "--dataset is required");
    GEOSEM_CHECK(geosem::FileExists(dataset), dataset, ": dataset folder does not exist");
  }
};

int RunCheck(const CheckArgs& args) {
  args.Check();
  const geosem::io::CheckReport report = geosem::io::CheckDataset(args.dataset, !args.quiet);
  size_t shown = 0;
  for (const auto& p : report.problems) {
    if (args.max_problems && shown >= args.max_problems) break;
    std::printf("%s\n", p.c_str());
    ++shown;
  }
  if (shown < report.problems.size()) std::printf("... and %zu more problems\n", report.problems.size() - shown);
  std::printf("checked %zu sequences, %zu frames (%zu images), %zu files: %zu problems\n", report.sequences,
              report.frames, report.images, report.files_checked, report.problems.size());
  std::fflush(stdout);
  return report.problems.empty() ? 0 : 2;
}

geosem::cli::Registrar reg({"check", "Read every file of a 3DRMS-layout dataset and report each problem (exit 2 if any)",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto args = std::make_shared<CheckArgs>();
                              app.add_option("--dataset", args->dataset,
                                             "Dataset root (sequence folders + model_10mm_<scene>.ply) or one "
                                             "<env>_<scene> sequence folder")
                                  ->required();
                              app.add_flag("--quiet", args->quiet, "No progress line");
                              app.add_option("--max-problems", args->max_problems,
                                             "Print at most this many problems (0 = all)")
                                  ->default_val(0);
                              return [args] { return RunCheck(*args); };
                            }});

}  // namespace
