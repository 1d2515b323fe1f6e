// geosem model-info --model FILE [--last-val]: what a model file (or training checkpoint) holds:
// its configuration and training summary as JSON; --last-val prints only the last epoch's
// validation metrics; --diff B prints one line, how far B's weights are from FILE's.
#ifdef GEOSEM_HAVE_TORCH
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_util.h"
#include "command.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/error.h"
#include "geosem/net/model_file.h"

namespace {

using namespace geosem;

struct ModelInfoArgs {
  std::string model;
  bool last_val = false;
  std::string set_work_size;  // rewrite the working resolution into --out
  std::string out;
  std::string diff;  // compare the weights with this model file
};

int RunModelInfo(const ModelInfoArgs& a) {
  const std::string path = a.model.empty() ? net::DefaultModelPath() : a.model;
  if (!a.set_work_size.empty()) {
    GEOSEM_CHECK(!a.out.empty(), "--set-work-size needs --out FILE");
    OutputGuard guard;
    guard.InputFile(path, "--model");
    guard.OutputFile(a.out, "--out");
    guard.Check();
    int w = 0, h = 0;
    cli::ParseSize(a.set_work_size, "--set-work-size", &w, &h);
    net::RewriteWorkingResolution(path, w, h, a.out);
    std::printf("model-info: %s -> %s with working resolution %dx%d (weights unchanged)\n", path.c_str(), a.out.c_str(), w, h);
    return 0;
  }
  if (!a.diff.empty()) {
    const net::WeightDiff d = net::DiffModelFiles(path, a.diff);
    std::printf("max |dw| = %.6g (relative %.6g) over %d tensors\n", d.max_abs, d.max_rel, d.tensors);
    if (d.max_rel > 0)
      std::fprintf(stderr, "model-info: largest relative difference in '%s'; ||a - b|| / ||a|| over all weights = %.3g\n",
                   d.worst.c_str(), d.rel_rms);
    return 0;
  }
  const net::ModelFileInfo info = net::ReadModelFileInfo(path);
  const nlohmann::json extra = nlohmann::json::parse(info.info_json);
  if (a.last_val) {
    nlohmann::json v;
    if (extra.contains("history"))
      for (const auto& h : extra["history"])
        if (h.contains("val")) v = h;
    GEOSEM_CHECK(!v.is_null(), path, ": holds no validation record");
    std::printf("%s\n", v.dump(2).c_str());
    return 0;
  }
  nlohmann::json j;
  j["file"] = path;
  j["config"] = nlohmann::json::parse(info.config.ToJson());
  {
    // The cost of one frame at the working resolution (convolutions; docs/net.md).
    const int64_t macs = net::NetworkMacs(path);
    j["cost"] = {{"work_size", {info.config.work_width, info.config.work_height}},
                 {"macs", macs},
                 {"gflop", 2.0 * double(macs) / 1e9}};
  }
  j["info"] = extra;
  std::printf("%s\n", j.dump(2).c_str());
  return 0;
}

geosem::cli::Registrar reg({"model-info", "Print a model file's configuration and training summary",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<ModelInfoArgs>();
                              app.add_option("--model", a->model, "Model file or checkpoint (default: the shipped model)");
                              app.add_flag("--last-val", a->last_val, "Only the last epoch with validation metrics");
                              app.add_option("--set-work-size", a->set_work_size, "Write a copy with this inference working resolution WxH (needs --out)");
                              app.add_option("--out", a->out, "Output model file for --set-work-size");
                              app.add_option("--diff", a->diff, "Print one line: max |dw| (and relative to each tensor's largest |w|) between --model and this file (same architecture)");
                              return [a] { return RunModelInfo(*a); };
                            }});

}  // namespace
#endif  // GEOSEM_HAVE_TORCH
