// geosem eval disparity --pred D.pfm --gt GT.pfm|GT.png [--mask M.png] [--json OUT.json]:
// bad-1/2/4 (over all GT-valid pixels with missing predictions counted as errors, and over
// predicted pixels only), missing fraction, average error, KITTI D1, density (docs/stereo.md).
#include <cstdio>
#include <memory>
#include <string>

#include "command.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/eval/disparity_metrics.h"
#include "geosem/io/png.h"

namespace {

using namespace geosem;

struct EvalDisparityArgs {
  std::string pred;  // predicted left disparity (PFM, inf = none; or KITTI 16-bit PNG)
  std::string gt;    // GT disparity: PFM (inf = unknown) or KITTI 16-bit PNG (value/256, 0 = unknown)
  std::string mask;  // optional 8-bit mask PNG (Middlebury mask0nocc: 255 = non-occluded)
  int mask_value = 255;  // pixels whose mask equals this are evaluated
  std::string json;  // output JSON; default: the prediction path with its extension replaced by .eval.json
  bool quiet = false;  // no table

  void Check() const {
    GEOSEM_CHECK(!pred.empty(), "--pred is required");
    GEOSEM_CHECK(!gt.empty(), "--gt is required");
    GEOSEM_CHECK(FileExists(pred), pred, ": prediction file does not exist (--pred)");
    GEOSEM_CHECK(FileExists(gt), gt, ": ground-truth file does not exist (--gt)");
    GEOSEM_CHECK(mask.empty() || FileExists(mask), mask, ": mask file does not exist (--mask)");
    GEOSEM_CHECK(mask_value >= 0 && mask_value <= 255, "--mask-value must be 0..255, got ", mask_value);
  }
};

std::string DefaultJson(const std::string& pred) {
  const size_t slash = pred.find_last_of('/');
  const size_t dot = pred.find_last_of('.');
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) return pred.substr(0, dot) + ".eval.json";
  return pred + ".eval.json";
}

int RunEvalDisparity(const EvalDisparityArgs& a) {
  a.Check();
  const DisparityImage pred = eval::ReadDisparityFile(a.pred);
  const DisparityImage gt = eval::ReadDisparityFile(a.gt);
  GEOSEM_CHECK(pred.SameSize(gt), a.pred, ": prediction is ", pred.width(), "x", pred.height(), " but ", a.gt, " is ",
               gt.width(), "x", gt.height());
  ImageGray mask;
  if (!a.mask.empty()) {
    mask = io::ReadPngGray8(a.mask);
    GEOSEM_CHECK(mask.SameSize(gt), a.mask, ": mask is ", mask.width(), "x", mask.height(), " but ", a.gt, " is ",
                 gt.width(), "x", gt.height());
  }
  eval::DisparityMetricsOptions o;
  o.mask_value = a.mask_value;
  const eval::DisparityMetrics m = eval::EvaluateDisparity(pred, gt, mask, o);
  nlohmann::json j = m.ToJson();
  j["pred"] = a.pred;
  j["gt"] = a.gt;
  if (!a.mask.empty()) j["mask"] = a.mask;
  const std::string json = a.json.empty() ? DefaultJson(a.pred) : a.json;
  WriteFileAtomic(json, [&](std::ostream& os) { os << j.dump(2) << "\n"; });
  if (!a.quiet) std::printf("%s vs %s\n%s-> %s\n", a.pred.c_str(), a.gt.c_str(), m.ToTable().c_str(), json.c_str());
  return 0;
}

geosem::cli::Registrar reg({"eval disparity", "Disparity metrics (bad-X, D1, density) of a disparity map against GT",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<EvalDisparityArgs>();
                              app.add_option("--pred", a->pred, "Predicted left disparity (.pfm, inf = none)")->required();
                              app.add_option("--gt", a->gt, "GT disparity: .pfm (inf = unknown) or KITTI 16-bit .png")->required();
                              app.add_option("--mask", a->mask, "Optional mask PNG (Middlebury mask0nocc: 255 = non-occluded)");
                              app.add_option("--mask-value", a->mask_value, "Mask value of the evaluated pixels")->default_val(255);
                              app.add_option("--json", a->json, "Output JSON (default: <pred>.eval.json beside the prediction)");
                              app.add_flag("--quiet", a->quiet, "Do not print the table");
                              return [a] { return RunEvalDisparity(*a); };
                            }});

}  // namespace
