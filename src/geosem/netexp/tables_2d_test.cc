// Tables 2 and 3: the writers on hand-computed tiny cases, the budget parser, and the runner end to
// end on a tiny garden (tiny models, one step each): a stopped table resumes without retraining
// finished models, a finished one retrains nothing, another budget in the same folder is refused.
#include "geosem/netexp/tables_2d.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "geosem/core/depth_fill.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/synth/synth.h"

namespace geosem::netexp {
namespace {

namespace fs = std::filesystem;

using ::geosem::testing::ErrorOf;

TEST(Tables2d, BudgetParsesAndNamesBadKeys) {
  const Budget b = Budget::Parse("epochs=3,images=10,size=64x48,crop=48x32,width=0.125,batch=2");
  EXPECT_EQ(b.epochs, 3);
  EXPECT_EQ(b.images, 10);
  EXPECT_EQ(b.work_width, 64);
  EXPECT_EQ(b.crop_height, 32);
  EXPECT_EQ(Budget::Parse(b.ToString()).ToString(), b.ToString());
  EXPECT_NE(ErrorOf([] { Budget::Parse("epoch=3"); }).find("unknown key 'epoch'"), std::string::npos);
  EXPECT_NE(ErrorOf([] { Budget::Parse("size=64"); }).find("expected WxH"), std::string::npos);
  EXPECT_NE(ErrorOf([] { Budget::Parse("size=64x48,crop=80x32"); }).find("must be at least 16x16 and fit"), std::string::npos);
}

// 3x2 frame: GT depth / labels / prediction
//   GT   1.0  2.0  4.0        labels 1 1 1      pred 1.1  0 (hole)  4.0
//        8.0 12.0  3.0               1 1 0           6.0  12.0      3.0
// Evaluated: the four pixels of class 1-8 with GT in 0.5-10 m (12 m is out of range, 3.0 is Unknown).
TEST(Tables2d, Table2ReproducesHandComputedDepthMetrics) {
  DepthImage gt(3, 2), pred(3, 2);
  LabelImage lab(3, 2, 1);
  const float g[6] = {1, 2, 4, 8, 12, 3}, p[6] = {1.1f, 0, 4, 6, 12, 3};
  for (int i = 0; i < 6; ++i) gt.data()[i] = g[i], pred.data()[i] = p[i];
  lab(2, 1) = 0;
  ASSERT_FLOAT_EQ(FillHolesBackground(pred)(1, 0), 4.0f);  // the hole: the larger (background) of its row neighbours
  MethodResult r;
  r.spec = Table2Methods()[0];
  r.has_depth = true;
  r.frames = 1;
  AddDepthFrame(pred, gt, lab, &r.own, &r.filled);
  const eval::DepthMetrics own = r.own.Result(), filled = r.filled.Result();
  // Own pixels: errors 0.1, 0, 2 over GT 1, 4, 8.
  EXPECT_EQ(own.evaluated, 4u);
  EXPECT_EQ(own.predicted, 3u);
  EXPECT_NEAR(own.abs_rel, (0.1 + 0 + 0.25) / 3, 1e-6);
  EXPECT_NEAR(own.rms_m, std::sqrt((0.01 + 0 + 4) / 3), 1e-6);
  EXPECT_NEAR(own.delta_1_25, 2.0 / 3, 1e-9);  // 8 / 6 = 1.33 fails
  EXPECT_NEAR(own.density, 0.75, 1e-9);
  // Filled: the hole is 4.0 against GT 2 (error 2).
  EXPECT_NEAR(filled.abs_rel, (0.1 + 1.0 + 0 + 0.25) / 4, 1e-6);
  EXPECT_NEAR(filled.rms_m, std::sqrt((0.01 + 4 + 0 + 4) / 4), 1e-6);
  EXPECT_NEAR(filled.delta_1_25, 0.5, 1e-9);
  EXPECT_NEAR(filled.density, 1.0, 1e-9);
  // Fig. 4: fraction under 0.5 m (0.1 and 0 of 4), RMS per GT bin (GT 1 m -> bin [1, 2)).
  EXPECT_NEAR(filled.FractionUnder(0.5), 0.5, 1e-9);
  EXPECT_NEAR(filled.FractionUnder(1.0), 0.5, 1e-9);
  EXPECT_NEAR(filled.FractionUnder(3.0), 1.0, 1e-9);
  EXPECT_NEAR(own.FractionUnder(3.0), 0.75, 1e-9);  // the hole counts as over every threshold
  EXPECT_NEAR(own.bin_rms_m[1], 0.1, 1e-6);
  EXPECT_NEAR(own.bin_rms_m[8], 2.0, 1e-6);
  EXPECT_TRUE(std::isnan(own.bin_rms_m[2]));  // the hole
  // The state's JSON round trip resumes exactly, and the writers.
  eval::DepthEvaluator back = eval::DepthEvaluator::FromStateJson(r.own.StateJson(), DepthProtocol(false), "test");
  EXPECT_DOUBLE_EQ(back.Result().rms_m, own.rms_m);
  back.Add(pred, gt, "again", &lab);
  eval::DepthEvaluator twice(DepthProtocol(false)), unused(DepthProtocol(true));
  AddDepthFrame(pred, gt, lab, &twice, &unused);
  twice.Add(pred, gt, "again", &lab);
  EXPECT_EQ(back.StateJson(), twice.StateJson());
  EXPECT_NE(ErrorOf([&] { eval::DepthEvaluator::FromStateJson(r.own.StateJson(), eval::DepthMetricsOptions{}, "c.json"); })
                .find("c.json: depth evaluation state of another shape"),
            std::string::npos);
  const nlohmann::json t = Table2Json({r}, {{"budget_text", "epochs=1"}});
  ASSERT_EQ(t["rows"].size(), 1u);
  EXPECT_NEAR(t["rows"][0]["own_pixels"]["rel"].get<double>(), 0.35 / 3, 1e-6);
  EXPECT_NEAR(t["rows"][0]["hole_filled"]["rms_m"].get<double>(), std::sqrt(8.01 / 4), 1e-6);
  const std::string md = Table2Markdown(t);
  EXPECT_NE(md.find("| SGBM (raw) | RGBx2 | D | 0.1167 | 1.156 | 0.6667 | 0.750 | 0.3375 | 1.415 | 0.5000 |"),
            std::string::npos)
      << md;
  geosem::testing::TempDir dir("netexp_fig4");
  WriteFig4({r}, dir.path());
  EXPECT_TRUE(FileExists(dir.path() + "/fig4_error_cdf.dat"));
  EXPECT_TRUE(FileExists(dir.path() + "/fig4.gp"));
  const std::string dat = ReadFileText(dir.path() + "/fig4_error_cdf.dat");
  EXPECT_NE(dat.find("\n0.5 0.5\n"), std::string::npos) << dat;
}

// GT 1 1 2 2 3, predicted 1 2 2 2 1: OA 3/5; IoU 1/3, 2/3, 0; accuracies 1/2, 1, 0.
TEST(Tables2d, Table3ReproducesHandComputedSemanticMetrics) {
  MethodResult a, b;
  a.spec = Table3Methods()[0];
  b.spec = Table3Methods()[1];
  a.has_semantics = b.has_semantics = true;
  const uint8_t gt[5] = {1, 1, 2, 2, 3}, pa[5] = {1, 2, 2, 2, 1};
  for (int i = 0; i < 5; ++i) {
    a.confusion.Add(gt[i], pa[i]);
    b.confusion.Add(gt[i], gt[i]);  // perfect
  }
  const nlohmann::json t = Table3Json({a, b}, nlohmann::json::object());
  ASSERT_EQ(t["rows"].size(), 2u);
  const auto& r = t["rows"][0];
  EXPECT_NEAR(r["overall_accuracy"].get<double>(), 0.6, 1e-12);
  EXPECT_NEAR(r["mean_accuracy"].get<double>(), 0.5, 1e-12);
  EXPECT_NEAR(r["miou_1_8"].get<double>(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(r["iou"]["Grass"].get<double>(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(t["rows"][1]["miou_1_8"].get<double>(), 1.0, 1e-12);
  EXPECT_EQ(t["best_confusion"]["name"], "fusenet");
  EXPECT_EQ(t["best_confusion"]["counts"][0][1].get<uint64_t>(), 2u);  // GT 1 predicted 1, twice (perfect model)
  const std::string md = Table3Markdown(t);
  EXPECT_NE(md.find("| U-Net | RGB | S | 0.6000 | 0.5000 | 0.3333 |"), std::string::npos) << md;
  EXPECT_NE(md.find("Confusion matrix of the best model"), std::string::npos);
}

std::string MakeSet(const std::string& root, int scene) {
  synth::SynthOptions s;
  s.scene = scene;
  s.frames = 2;
  s.width = 160;
  s.height = 120;
  s.write_gt_model = false;
  s.show_progress = false;
  s.frame_step_m = 3.0;
  s.ao_samples = 0;
  synth::WriteSyntheticDataset(root, s);
  return root + "/" + s.SequenceName();
}

TEST(Tables2d, RunnerResumesAndNeverRetrainsFinishedModels) {
  geosem::testing::TempDir dir("netexp_runner");
  ExperimentOptions o;
  o.table = "table3";
  o.train = {MakeSet(dir.path() + "/train", 7)};
  o.val = {MakeSet(dir.path() + "/val", 9)};
  o.out = dir.path() + "/exp";
  o.budget = Budget::Parse("epochs=1,size=64x48,crop=48x32,width=0.0625,batch=2");
  o.cams = {0};
  o.threads = 1;
  o.progress = false;
  // A run stopped in its first model (as if killed): unet has a checkpoint, no model file.
  o.budget.epochs = 2;  // 2 images, batch 2: one step per epoch
  ExperimentOptions stopped = o;
  stopped.max_steps = 1;
  const ExperimentSummary s0 = RunExperiment(stopped);
  EXPECT_FALSE(s0.complete);
  EXPECT_TRUE(FileExists(o.out + "/models/unet.pt.ckpt"));
  EXPECT_FALSE(FileExists(o.out + "/models/unet.pt"));
  EXPECT_NE(ReadFileText(o.out + "/models/unet.state.json").find("training"), std::string::npos);
  // Resumed: unet continues from its checkpoint, the rest train, the table is written.
  const ExperimentSummary s1 = RunExperiment(o);
  ASSERT_TRUE(s1.complete);
  EXPECT_EQ(s1.resumed, std::vector<std::string>{"unet"});
  EXPECT_EQ(s1.trained, (std::vector<std::string>{"fusenet", "multitask_sgbm", "multitask_elas"}));
  const nlohmann::json t3 = nlohmann::json::parse(ReadFileText(o.out + "/table3.json"));
  ASSERT_EQ(t3["rows"].size(), 4u);
  for (const auto& r : t3["rows"]) EXPECT_GE(r["overall_accuracy"].get<double>(), 0.0) << r["name"];  // one step: any value
  EXPECT_TRUE(FileExists(o.out + "/table3.md"));
  const auto mtime = fs::last_write_time(o.out + "/models/fusenet.pt");
  // Again: nothing retrained.
  const ExperimentSummary s2 = RunExperiment(o);
  EXPECT_TRUE(s2.trained.empty());
  EXPECT_TRUE(s2.resumed.empty());
  EXPECT_EQ(s2.skipped.size(), 4u);
  EXPECT_EQ(fs::last_write_time(o.out + "/models/fusenet.pt"), mtime);
  // Table 2 in the same folder shares the multi-task models.
  ExperimentOptions o2 = o;
  o2.table = "table2";
  const ExperimentSummary s3 = RunExperiment(o2);
  ASSERT_TRUE(s3.complete);
  EXPECT_EQ(s3.trained, (std::vector<std::string>{"d3net", "fusenet_d", "multitask_sgbm_nonres"}));
  EXPECT_EQ(s3.skipped, (std::vector<std::string>{"multitask_sgbm", "multitask_elas"}));
  const nlohmann::json t2 = nlohmann::json::parse(ReadFileText(o.out + "/table2.json"));
  ASSERT_EQ(t2["rows"].size(), 7u);
  for (const auto& r : t2["rows"]) {
    EXPECT_GT(r["hole_filled"]["evaluated_pixels"].get<uint64_t>(), 0u) << r["name"];
    if (r["name"] != "sgbm" && r["name"] != "elas") EXPECT_NEAR(r["own_pixels"]["density"].get<double>(), 1.0, 1e-12);
  }
  EXPECT_TRUE(FileExists(o.out + "/fig4_rms_by_distance.dat"));
  // Another budget in the same folder: one clear error, nothing retrained.
  ExperimentOptions other = o;
  other.budget.epochs = 3;
  EXPECT_NE(ErrorOf([&] { RunExperiment(other); }).find("holds results of other settings ('budget'"), std::string::npos);
  // A model file that is not the spec's (e.g. copied in by hand) is named, not overwritten.
  fs::copy_file(o.out + "/models/unet.pt", o.out + "/models/fusenet.pt", fs::copy_options::overwrite_existing);
  EXPECT_NE(ErrorOf([&] { RunExperiment(o); }).find("is not the fusenet model of this budget"), std::string::npos);
}

}  // namespace
}  // namespace geosem::netexp
