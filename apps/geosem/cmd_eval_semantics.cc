// geosem eval semantics --pred DIR --sequence DIR [--cams 0,2,4,6,8] [--json OUT.json]: 2D semantic
// scores (overall accuracy, mean accuracy, mIoU over classes 1-8 and 1-9, per-class IoU, confusion
// matrix) of predicted _sem.png label images against the sequence's GT _gtr.png
// (eval::EvaluateSemanticsFolder, docs/eval.md). When the predictions have class confidences beside
// them (_sconf.bin, geosem infer --uncertainty), their reliability over every GT-labelled pixel is
// added: expected calibration error over 15 bins, printed and in the JSON's "reliability".
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "geosem/io/run_layout.h"
#include "geosem/core/output_guard.h"
#include "geosem/io/run_folder.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/eval/semantic_eval.h"
#include "geosem/eval/uncertainty_metrics.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"

namespace {

using namespace geosem;

struct EvalSemanticsArgs {
  std::string pred;      // prediction folder: <pred>/vcam_k/vcam_k_fNNNNN_sem.png
  std::string sequence;  // GT sequence folder (_gtr.png; _dmap.bin with a depth range)
  std::string cams;      // cameras to evaluate, "0,2" (default: every camera with predictions)
  double min_depth = 0;  // GT depth range (metres); default 0 / inf = off
  double max_depth = std::numeric_limits<double>::infinity();
  std::string classes;   // GT classes counted, "1-8" (default: all 1-9)
  std::string json;      // output JSON; default <pred>/eval_semantics.json
  bool allow_missing = false;  // skip GT frames without a prediction instead of failing
  bool quiet = false;

  void Check() const {
    GEOSEM_CHECK(!pred.empty(), "--pred is required");
    GEOSEM_CHECK(!sequence.empty(), "--sequence is required");
    GEOSEM_CHECK(FileExists(pred), pred, ": prediction folder does not exist (--pred)");
  }
};

int RunEvalSemantics(const EvalSemanticsArgs& a) {
  a.Check();
  cli::GuardPredictionEval(a.pred, a.sequence, a.json);
  eval::SemanticFolderOptions o;
  o.cams = cli::ParseCamList(a.cams, "");
  o.min_depth_m = a.min_depth;
  o.max_depth_m = a.max_depth;
  if (!a.classes.empty()) o.classes = eval::ParseClassList(a.classes);
  o.allow_missing = a.allow_missing;
  o.show_progress = !a.quiet;
  const eval::SemanticFolderResult r = eval::EvaluateSemanticsFolder(a.pred, a.sequence, o);
  nlohmann::json j = eval::SemanticFolderToJson(r, o);
  j["pred"] = a.pred;
  j["sequence"] = a.sequence;
  std::string rel_line;
  {
    const io::Sequence ps = io::Sequence::Open(a.pred), gs = io::Sequence::Open(a.sequence);
    eval::ReliabilityAccumulator acc(15);
    size_t frames = 0, with_conf = 0;
    for (int k : o.cams.empty() ? ps.cameras() : o.cams)
      for (int f : ps.frames(k)) {
        if (!ps.Has(k, f, io::kPredLabelSuffix) || !gs.Has(k, f, io::kLabelSuffix)) continue;
        ++frames;
        const std::string cp = ps.Path(k, f, io::kClassConfidenceSuffix);
        if (!FileExists(cp)) continue;
        ++with_conf;
        const LabelImage pred = io::ReadLabelPng(ps.Path(k, f, io::kPredLabelSuffix));
        const LabelImage gt = io::ReadLabelPng(gs.Path(k, f, io::kLabelSuffix));
        acc.Add(pred, io::ReadUncertaintyMap(cp, pred.width(), pred.height(), io::UncertaintyKind::kConfidence), gt, cp);
      }
    GEOSEM_CHECK(with_conf == 0 || with_conf == frames, a.pred, ": ", with_conf, " of ", frames,
                 " predictions have a _sconf.bin class confidence: give all or none");
    if (with_conf > 0) {
      const eval::Reliability r = acc.Result();
      j["reliability"] = r.Json();
      char buf[200];
      std::snprintf(buf, sizeof buf, "class confidence: ECE %.4f (15 bins), MCE %.4f, accuracy %.4f, mean confidence %.4f\n",
                    r.ece, r.mce, r.accuracy, r.mean_confidence);
      rel_line = buf;
    }
  }
  const std::string json = a.json.empty() ? io::run_layout::RunFile(a.pred, io::run_layout::kEvalSemantics) : a.json;
  if (a.json.empty())
    io::WriteRunFolderAnnex(a.pred, io::run_layout::kEvalSemantics, j.dump(2) + "\n");
  else {
    WriteFileAtomic(json, [&](std::ostream& os) { os << j.dump(2) << "\n"; });
    io::AnnexIfInsideRunFolder(json);
  }
  if (!a.quiet) {
    std::string range = "all depths";
    if (o.depth_range()) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "GT depth %.2f-%.2f m", a.min_depth, a.max_depth);
      range = buf;
    }
    std::printf("%s vs %s (%s, classes %s)\n%s-> %s\n", a.pred.c_str(), a.sequence.c_str(), range.c_str(),
                a.classes.empty() ? "1-9" : a.classes.c_str(), (eval::FormatSemanticFolder(r) + rel_line).c_str(),
                json.c_str());
  }
  return 0;
}

geosem::cli::Registrar reg({"eval semantics",
                            "2D semantic scores (OA, mean acc., mIoU 1-8 / 1-9, per class, confusion) of _sem.png against GT _gtr.png",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<EvalSemanticsArgs>();
                              app.add_option("--pred", a->pred, "Prediction folder (vcam_k/vcam_k_fNNNNN_sem.png)")->required();
                              app.add_option("--sequence", a->sequence, "GT sequence folder")->required();
                              app.add_option("--cams", a->cams, "Cameras to evaluate, e.g. 0,2,4 (default: all predicted)");
                              app.add_option("--min-depth", a->min_depth, "Count only pixels with GT depth >= this (m; default off)");
                              app.add_option("--max-depth", a->max_depth, "Count only pixels with GT depth <= this (m; default off)");
                              app.add_option("--classes", a->classes, "GT classes counted: ids, ranges or names, e.g. 1-8 (default: 1-9)");
                              app.add_option("--json", a->json, "Output JSON (default: <pred>/eval_semantics.json)");
                              app.add_flag("--allow-missing", a->allow_missing, "Skip GT frames that have no prediction");
                              app.add_flag("--quiet", a->quiet, "No progress line and no report");
                              return [a] { return RunEvalSemantics(*a); };
                            }});

}  // namespace
