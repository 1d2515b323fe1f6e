// geosem experiment table4|table5|fig5|timings: the paper's 3D experiments on a held-out garden
// (docs/pipeline.md "Experiments").
//
//   geosem experiment table4 --out DIR [--sequence SEQ | --scene 288 --frames 10] [--model M]
//
// The experiments themselves are the library's (mapexp/mapexp.h); this file parses the flags,
// calls them and prints their tables.
#include <cstdio>
#include <memory>
#include <string>

#include "cli_util.h"
#include "command.h"
#include "geosem/mapexp/mapexp.h"

namespace {

using namespace geosem;
using mapexp::ExperimentOptions;
using mapexp::SweepOptions;

// The table printed; --net-work-size checked and parsed first.
int Print(const std::string& md) {
  std::fputs(md.c_str(), stdout);
  return 0;
}
ExperimentOptions& Parsed(ExperimentOptions& a) {
  if (!a.net_work_size.empty()) cli::ParseSize(a.net_work_size, "--net-work-size", &a.net_work_width, &a.net_work_height);
  return a;
}

void AddCommon(CLI::App& app, ExperimentOptions* a) {
  app.add_option("--out", a->out, "Experiment folder (data, runs/, tables)")->required();
  app.add_option("--sequence", a->sequence, "Sequence with GT (default: render --scene into OUT/data)");
  app.add_option("--scene", a->scene, "Garden scene to render (0288 is held out from training)")->capture_default_str();
  app.add_option("--env", a->env, "Lighting of the rendered garden")->capture_default_str();
  app.add_option("--frames", a->frames, "Rig positions to render / use")->capture_default_str();
  // The network's and the fusion's settings as declared in the library (run has the same flags).
  cli::AddFlags(app, pipeline::NetworkOptions(&a->net));
  cli::AddFlags(app, pipeline::FusionOptions(&a->fusion), {"--min-weight"});
  app.add_option("--pairs", a->pairs, "Stereo pairs of the rig")->delimiter(',')->default_str(cli::ListDefault(a->pairs));
  app.add_option("--gradient", a->gradient, "Gradient filter threshold (|grad d|/d)")->capture_default_str();
  app.add_option("--erosion-radius", a->erosion_radius, "Erosion radius (pixels)")->capture_default_str();
  app.add_flag("--stereo-support", a->stereo_support,
               "Network depth only where the raw stereo depth is valid (the stereo-support filter)");
  app.add_option("--net-work-size", a->net_work_size, "Network working resolution WxH (default: the model's)");
  app.add_flag("--quiet", a->quiet, "No progress lines");
}

geosem::cli::Registrar r4({"experiment table4", "Paper Table 4: geometry for filters x ranges (+ depth baselines)",
                           [](CLI::App& app) -> geosem::cli::RunFn {
                             auto a = std::make_shared<ExperimentOptions>();
                             AddCommon(app, a.get());
                             return [a] { return Print(mapexp::RunTable4(Parsed(*a))); };
                           }});
geosem::cli::Registrar r5({"experiment table5", "Paper Table 5: 3D semantics for the Table 4 settings",
                           [](CLI::App& app) -> geosem::cli::RunFn {
                             auto a = std::make_shared<ExperimentOptions>();
                             AddCommon(app, a.get());
                             return [a] { return Print(mapexp::RunTable5(Parsed(*a))); };
                           }});
geosem::cli::Registrar rf({"experiment fig5", "Paper Fig. 5: completeness vs accuracy over the clipping range",
                           [](CLI::App& app) -> geosem::cli::RunFn {
                             auto a = std::make_shared<ExperimentOptions>();
                             AddCommon(app, a.get());
                             return [a] { return Print(mapexp::RunFig5(Parsed(*a))); };
                           }});
geosem::cli::Registrar rs({"experiment sweep", "Ablation sweep: gradient threshold x erosion radius x min weight x range",
                           [](CLI::App& app) -> geosem::cli::RunFn {
                             auto a = std::make_shared<ExperimentOptions>();
                             auto sw = std::make_shared<SweepOptions>();
                             AddCommon(app, a.get());
                             app.add_option("--gradients", sw->gradients, "Gradient thresholds")->delimiter(',');
                             app.add_option("--radii", sw->radii, "Erosion radii (pixels)")->delimiter(',');
                             app.add_option("--min-weights", sw->min_weights, "Evidence-filter weights")->delimiter(',');
                             app.add_option("--ranges", sw->ranges, "Max ranges (m)")->delimiter(',');
                             app.add_option("--supports", sw->supports, "Stereo-support filter off/on: 0,1")
                                 ->delimiter(',');
                             app.add_option("--agreements", sw->agrees,
                                            "Stereo-agreement thresholds (relative; 0 = off)")
                                 ->delimiter(',');
                             app.add_option("--agreement-source", sw->agree_source,
                                            "Stereo the network depth is checked against: sgbm | elas")
                                 ->check(CLI::IsMember({"sgbm", "elas"}));
                             return [a, sw] { return Print(mapexp::RunSweep(Parsed(*a), *sw)); };
                           }});
geosem::cli::Registrar ru({"experiment uncertainty",
                           "Uncertainty-weighted fusion: accuracy against completeness over the evidence threshold, per weighting, beside raw ELAS + GT labels",
                           [](CLI::App& app) -> geosem::cli::RunFn {
                             auto a = std::make_shared<ExperimentOptions>();
                             auto sw = std::make_shared<mapexp::UncertaintySweepOptions>();
                             AddCommon(app, a.get());
                             app.add_option("--weightings", sw->weightings,
                                            "Weightings: none, uncertainty-depth, uncertainty-classes, uncertainty, stereo-distance")
                                 ->delimiter(',')->default_str(cli::ListDefault(sw->weightings));
                             app.add_option("--min-weights", sw->min_weights, "Evidence thresholds (accumulated weight)")
                                 ->delimiter(',')->default_str(cli::ListDefault(sw->min_weights));
                             app.add_option("--sigma-ref", sw->sigma_ref, "Expected error (m) that weighs 1")->capture_default_str();
                             return [a, sw] { return Print(mapexp::RunUncertainty(Parsed(*a), *sw)); };
                           }});
geosem::cli::Registrar rt({"experiment timings", "Per-stage timings at 3/5/10 cm and 5/10 m",
                           [](CLI::App& app) -> geosem::cli::RunFn {
                             auto a = std::make_shared<ExperimentOptions>();
                             auto tf = std::make_shared<int>(4);
                             AddCommon(app, a.get());
                             app.add_option("--timing-frames", *tf, "Rig positions timed per setting")
                                 ->capture_default_str();
                             return [a, tf] { return Print(mapexp::RunTimings(Parsed(*a), *tf)); };
                           }});

}  // namespace
