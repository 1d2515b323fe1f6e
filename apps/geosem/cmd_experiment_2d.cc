// geosem experiment table2|table3 --train DIR --val DIR --out DIR [--budget epochs=E,images=N,size=WxH,crop=WxH,width=W,batch=B]:
// the paper's Table 2 (depth; + Fig. 4) and Table 3 (semantics) with the baselines trained under
// one budget (netexp/tables_2d.h, docs/baselines.md). Resumable: run the same command again.
#ifdef GEOSEM_HAVE_TORCH
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "geosem/core/error.h"
#include "geosem/netexp/tables_2d.h"

namespace {

using namespace geosem;

struct Exp2dArgs {
  netexp::ExperimentOptions o;
  std::string budget;
  std::string cams = "0,2,4,6,8";
  bool quiet = false;
};

int RunExp2d(Exp2dArgs& a, const std::string& table) {
  a.o.table = table;
  a.o.budget = netexp::Budget::Parse(a.budget);
  a.o.cams = cli::ParseCamList(a.cams, "");
  a.o.progress = !a.quiet;
  const netexp::ExperimentSummary s = netexp::RunExperiment(a.o);
  auto list = [](const std::vector<std::string>& v) {
    std::string l;
    for (const auto& x : v) l += (l.empty() ? "" : ", ") + x;
    return l.empty() ? std::string("none") : l;
  };
  std::printf("experiment %s: trained %s; resumed %s; already trained %s\n", table.c_str(), list(s.trained).c_str(),
              list(s.resumed).c_str(), list(s.skipped).c_str());
  if (!s.complete) {
    std::printf("experiment %s: not complete; run the same command again to resume\n", table.c_str());
    return 0;
  }
  std::printf("experiment %s: %s, %s (budget %s)\n", table.c_str(), s.json_path.c_str(), s.md_path.c_str(),
              a.o.budget.ToString().c_str());
  return 0;
}

geosem::cli::RunFn Setup(CLI::App& app, const std::string& table) {
  auto a = std::make_shared<Exp2dArgs>();
  netexp::ExperimentOptions& o = a->o;
  app.add_option("--train", o.train, "Training sequences or roots (e.g. DATA/train)")->required();
  app.add_option("--val", o.val, "Held-out sequences or roots (scene 0288 in all environments, e.g. DATA/val)")->required();
  app.add_option("--out", o.out, "Experiment folder (shared by table2 and table3; resumable)")->required();
  app.add_option("--budget", a->budget,
                 "Training budget of every model: epochs=E,images=N (0 = all),size=WxH,crop=WxH,width=W,batch=B")
      ->default_val(netexp::Budget().ToString());
  app.add_option("--cams", a->cams, "Left cameras used for training and evaluation")->default_val(a->cams);
  app.add_option("--seed", o.seed, "Seed of every training")->default_val(o.seed);
  app.add_option("--class-weights", o.class_weights, "none, sqrt or w1,...,wC (as geosem train)")->default_val(o.class_weights);
  app.add_option("--lr", o.lr, "Adam learning rate (cosine to --lr-min)")->default_val(o.lr);
  app.add_option("--lr-min", o.lr_min, "Learning rate at the last step")->default_val(o.lr_min);
  app.add_option("--checkpoint-minutes", o.checkpoint_minutes, "Minutes between checkpoints")->default_val(o.checkpoint_minutes);
  app.add_option("--threads", o.threads, "LibTorch threads (0 = all cores)")->default_val(0);
  app.add_option("--max-steps", o.max_steps, "Stop each model after this many steps, resumable (tests; 0 = off)")->default_val(0);
  app.add_flag("--quiet", a->quiet, "No progress lines");
  return [a, table] { return RunExp2d(*a, table); };
}

geosem::cli::Registrar r2({"experiment table2",
                           "Paper Table 2 + Fig. 4: depth of raw SGBM/ELAS, D3-Net, FuseNet-D and the multi-task variants (same budget)",
                           [](CLI::App& app) { return Setup(app, "table2"); }});
geosem::cli::Registrar r3({"experiment table3",
                           "Paper Table 3: semantics of U-Net, FuseNet and the multi-task variants (same budget)",
                           [](CLI::App& app) { return Setup(app, "table3"); }});

}  // namespace
#endif  // GEOSEM_HAVE_TORCH
