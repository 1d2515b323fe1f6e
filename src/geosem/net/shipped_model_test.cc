// Regression test of the shipped model (models/multitask_3way_unc.pt, the default): on a small garden rendered
// now from held-out scene 0288 (never trained on) at rig positions the validation set does not
// use, stereo + network must reach stated depth and semantic levels, and beat the raw SGBM
// depth it refines. Thresholds sit below the measured values (in comments) with margin.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/testing.h"
#include "geosem/eval/depth_metrics.h"
#include "geosem/eval/semantic_metrics.h"
#include "geosem/io/rdms.h"
#include "geosem/net/predictor.h"
#include "geosem/net/raw_depth.h"
#include "geosem/synth/synth.h"

namespace geosem::net {
namespace {

// Measured with the shipped model of 2026-12-18 (240x180: OA 0.9684, mIoU(1-8) 0.9039, refined rel
// 0.0234 / RMS 0.256 m against SGBM's 0.0741 / 1.000 m hole-filled; on SGBM's pixels 0.0166 /
// 0.231 m against 0.0489 / 0.697 m; the 160x120 model of 2026-12-17: 0.9618, 0.8935, 0.0257 /
// 0.271), minus margin.
constexpr double kMinOA = 0.95;
constexpr double kMinMiou = 0.86;
constexpr double kMaxRel = 0.029;

TEST(ShippedModel, HeldOutGardenReachesStatedLevels) {
  const std::string model = DefaultModelPath();
  const ModelFileInfo info = ReadModelFileInfo(model);
  EXPECT_EQ(info.config.depth_input, "sgbm");
  geosem::testing::TempDir dir("net_shipped");
  synth::SynthOptions s;
  s.scene = 288;
  s.env = "cloudy";
  s.frames = 2;
  s.frame_step_m = 2.3;  // validation uses 4.4 m: other positions
  s.first_frame = 1;
  s.write_gt_model = false;
  s.show_progress = false;
  synth::WriteSyntheticDataset(dir.path(), s);
  const io::Sequence seq = io::Sequence::Open(dir.path() + "/" + s.SequenceName());
  const DepthSemanticsPredictor pred = DepthSemanticsPredictor::Load(model);
  // The same network with its uncertainty outputs in the NCHW layout and channels-last (the
  // default): the layout changes nothing but float rounding, and the head's outputs ride along
  // without changing depth or labels.
  PredictorOptions nchw_o;
  nchw_o.channels_last = false;
  nchw_o.uncertainty = ReadModelFileInfo(model).config.HasUncertainty();
  PredictorOptions cl_o = nchw_o;
  cl_o.channels_last = true;
  const DepthSemanticsPredictor nchw = DepthSemanticsPredictor::Load(model, nchw_o);
  const DepthSemanticsPredictor cl = DepthSemanticsPredictor::Load(model, cl_o);
  size_t label_pixels = 0, label_diff = 0;
  double depth_rel_diff = 0, sigma_rel_diff = 0;
  RawDepthOptions raw;  // the settings the model was trained with: this build's, in its SGBM variant
  stereo::ReadSgbmVariant(info.config.stereo_config, &raw);
  ASSERT_EQ(raw.ToString(), info.config.stereo_config);
  eval::ConfusionMatrix cm;
  eval::DepthMetricsOptions fill;
  fill.fill_holes = true;
  eval::DepthEvaluator refined, raw_filled(fill), raw_sparse, refined_on_raw;
  for (int cam : {0, 2, 4, 6, 8}) {
    for (int frame : seq.frames(cam)) {
      const StereoFrame f = seq.LoadStereo(cam, frame);
      const DepthImage r = ComputeRawDepth(f, raw, "test");
      const Prediction p = pred.Predict(f.left.rgb, r);
      const Prediction pn = nchw.Predict(f.left.rgb, r), pc = cl.Predict(f.left.rgb, r);
      for (size_t i = 0; i < p.depth.size(); ++i) {
        label_pixels += 2;
        label_diff += (pn.labels.data()[i] != p.labels.data()[i]) + (pc.labels.data()[i] != p.labels.data()[i]);
        depth_rel_diff = std::max<double>(depth_rel_diff, std::abs(pn.depth.data()[i] - p.depth.data()[i]) / p.depth.data()[i]);
        depth_rel_diff = std::max<double>(depth_rel_diff, std::abs(pc.depth.data()[i] - p.depth.data()[i]) / p.depth.data()[i]);
        if (nchw_o.uncertainty)
          sigma_rel_diff = std::max<double>(sigma_rel_diff, std::abs(pn.depth_sigma.data()[i] - pc.depth_sigma.data()[i]) /
                                                                pc.depth_sigma.data()[i]);
      }
      cm.AddImages(f.left.labels, p.labels);
      DepthImage gt = f.left.depth;  // classes 1-8 only
      for (size_t i = 0; i < gt.size(); ++i) {
        const uint8_t id = f.left.labels.data()[i];
        if (id == ClassTable::kUnknown || id == ClassTable::kBackground) gt.data()[i] = 0;
      }
      refined.Add(p.depth, gt);
      raw_filled.Add(r, gt);
      raw_sparse.Add(r, gt);
      DepthImage on_raw = p.depth;
      for (size_t i = 0; i < on_raw.size(); ++i)
        if (!(r.data()[i] > 0)) on_raw.data()[i] = 0;
      refined_on_raw.Add(on_raw, gt);
    }
  }
  const auto sc = cm.Scores();
  double miou = 0;
  int n = 0;
  for (const auto& c : sc.per_class)
    if (c.id <= 8 && std::isfinite(c.iou)) miou += c.iou, ++n;
  miou /= n;
  const auto rf = refined.Result(), rw = raw_filled.Result(), rs = raw_sparse.Result(), ro = refined_on_raw.Result();
  std::printf("shipped model on 0288 cloudy (10 frames): OA %.4f mIoU(1-8) %.4f | refined rel %.4f RMS %.3f | "
              "SGBM filled rel %.4f RMS %.3f | on SGBM pixels: refined rel %.4f RMS %.3f, SGBM rel %.4f RMS %.3f\n",
              sc.overall_accuracy, miou, rf.abs_rel, rf.rms_m, rw.abs_rel, rw.rms_m, ro.abs_rel, ro.rms_m, rs.abs_rel,
              rs.rms_m);
  std::printf("layouts: %zu of %zu labels differ, depth max rel diff %.2e, sigma max rel diff %.2e\n", label_diff,
              label_pixels, depth_rel_diff, sigma_rel_diff);
  EXPECT_LE(label_diff, label_pixels / 10000);  // ties broken by float rounding only
  EXPECT_LT(depth_rel_diff, 1e-3);
  // The uncertainty outputs change nothing else: channels-last with them is the default without,
  // bit for bit.
  {
    const StereoFrame f = seq.LoadStereo(0, seq.frames(0).front());
    const DepthImage r = ComputeRawDepth(f, raw, "test");
    const Prediction a = pred.Predict(f.left.rgb, r), b = cl.Predict(f.left.rgb, r);
    EXPECT_EQ(a.depth.vec(), b.depth.vec());
    EXPECT_EQ(a.labels.vec(), b.labels.vec());
  }
  EXPECT_LT(sigma_rel_diff, 1e-3);
  EXPECT_DOUBLE_EQ(rf.density, 1.0);  // dense
  EXPECT_GT(sc.overall_accuracy, kMinOA);
  EXPECT_GT(miou, kMinMiou);
  // Refinement beats the raw SGBM it refines, hole-filled and on SGBM's own pixels.
  EXPECT_LT(rf.abs_rel, rw.abs_rel);
  EXPECT_LT(rf.rms_m, rw.rms_m);
  EXPECT_LT(ro.rms_m, rs.rms_m);
  EXPECT_LT(ro.abs_rel, rs.abs_rel);
  EXPECT_LT(rf.rms_m, 0.7 * rw.rms_m);
  EXPECT_LT(rf.abs_rel, kMaxRel);
  // The target: at least 2x better than hole-filled SGBM in both (measured 3.2x / 3.9x).
  EXPECT_LT(2 * rf.abs_rel, rw.abs_rel);
  EXPECT_LT(2 * rf.rms_m, rw.rms_m);
}

// The int8 version shipped beside the default model (scripts/quantize_model.py; PredictorOptions::
// int8): close to the float network on a held-out garden, and refused when it is missing, damaged
// or made from another model file.
TEST(ShippedModel, Int8VersionStaysCloseToTheFloatNetwork) {
  const std::string model = DefaultModelPath();
  if (!std::filesystem::exists(Int8ModelPath(model))) GTEST_SKIP() << "no " << Int8ModelPath(model);
  geosem::testing::TempDir dir("net_int8");
  synth::SynthOptions s;
  s.scene = 288;
  s.env = "overcast";
  s.frames = 1;
  s.first_frame = 2;
  s.write_gt_model = false;
  s.show_progress = false;
  synth::WriteSyntheticDataset(dir.path(), s);
  const io::Sequence seq = io::Sequence::Open(dir.path() + "/" + s.SequenceName());
  const ModelFileInfo info = ReadModelFileInfo(model);
  PredictorOptions fo;
  fo.uncertainty = info.config.HasUncertainty();
  PredictorOptions qo = fo;
  qo.int8 = true;
  const DepthSemanticsPredictor fp = DepthSemanticsPredictor::Load(model, fo), qp = DepthSemanticsPredictor::Load(model, qo);
  EXPECT_FALSE(fp.int8());
  EXPECT_TRUE(qp.int8());
  RawDepthOptions raw;
  stereo::ReadSgbmVariant(info.config.stereo_config, &raw);
  size_t pixels = 0, label_diff = 0;
  double sum_dlog = 0, sum_dsigma = 0;
  eval::DepthEvaluator ef, eq;
  for (int cam : {0, 2, 4, 6, 8}) {
    const StereoFrame f = seq.LoadStereo(cam, seq.frames(cam).front());
    const DepthImage r = ComputeRawDepth(f, raw, "test");
    const Prediction a = fp.Predict(f.left.rgb, r), b = qp.Predict(f.left.rgb, r);
    ASSERT_TRUE(b.depth.SameSize(a.depth));
    ASSERT_EQ(b.depth_sigma.empty(), a.depth_sigma.empty());
    for (size_t i = 0; i < a.depth.size(); ++i) {
      ++pixels;
      label_diff += a.labels.data()[i] != b.labels.data()[i];
      ASSERT_TRUE(b.depth.data()[i] > 0 && std::isfinite(b.depth.data()[i]));
      sum_dlog += std::abs(std::log(b.depth.data()[i] / a.depth.data()[i]));
      if (!a.depth_sigma.empty())
        sum_dsigma += std::abs(b.depth_sigma.data()[i] - a.depth_sigma.data()[i]) / a.depth_sigma.data()[i];
    }
    DepthImage gt = f.left.depth;  // classes 1-8 only
    for (size_t i = 0; i < gt.size(); ++i) {
      const uint8_t id = f.left.labels.data()[i];
      if (id == ClassTable::kUnknown || id == ClassTable::kBackground) gt.data()[i] = 0;
    }
    ef.Add(a.depth, gt);
    eq.Add(b.depth, gt);
  }
  const auto rf = ef.Result(), rq = eq.Result();
  std::printf("int8 against float (0288 overcast, 5 frames): %.3f %% labels differ, mean |ln(d_int8 / d_float)| %.4f, "
              "mean sigma rel diff %.3f; rel %.4f vs %.4f, RMS %.3f vs %.3f m\n",
              100.0 * label_diff / pixels, sum_dlog / pixels, sum_dsigma / pixels, rq.abs_rel, rf.abs_rel, rq.rms_m, rf.rms_m);
  // Measured when written: 0.1-0.2 % of labels, 0.5 % depth, depth rel +0.0002 on the 100
  // validation images (docs/net.md); the bounds leave margin.
  EXPECT_LT(label_diff, pixels / 100);
  EXPECT_LT(sum_dlog / pixels, 0.015);
  if (fo.uncertainty) EXPECT_LT(sum_dsigma / pixels, 0.1);
  EXPECT_LT(rq.abs_rel, rf.abs_rel + 0.002);
  EXPECT_LT(rq.rms_m, rf.rms_m + 0.03);

  // Refused: no int8 file beside the model; one made from another model file; a damaged one.
  const std::string base = std::filesystem::path(model).parent_path() / kShippedBaseModelName;
  if (!std::filesystem::exists(base) || base == model) return;
  const std::string other = dir.path() + "/other.pt";  // another model file (the network without its head)
  std::filesystem::copy_file(base, other);
  PredictorOptions eo;
  eo.int8 = true;
  auto expect_error = [&](const std::string& what) {
    try {
      DepthSemanticsPredictor::Load(other, eo);
      ADD_FAILURE() << "loaded " << Int8ModelPath(other) << "; expected: " << what;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect_error("no int8 version of this model");
  std::filesystem::copy_file(Int8ModelPath(model), Int8ModelPath(other));
  expect_error("made from another model file");
  std::filesystem::resize_file(Int8ModelPath(other), 1000);
  expect_error("not a readable int8 network");
}

}  // namespace
}  // namespace geosem::net
