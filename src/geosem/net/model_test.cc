// The network's shapes, depth head, model files and bad-input handling (tiny widths; seconds).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <tuple>

#include "geosem/core/depth_fill.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/net/archive_check.h"
#include "geosem/net/model.h"
#include "geosem/net/model_io.h"
#include "geosem/net/predictor.h"
#include "geosem/net/predictor_impl.h"
#include "geosem/net/resample.h"

namespace geosem::net {
namespace {

ModelConfig Tiny(double width = 0.0625, int classes = 9) {
  ModelConfig c;
  c.width = width;
  c.num_classes = classes;
  c.work_width = 48;
  c.work_height = 32;
  return c;
}

using ::geosem::testing::ErrorOf;

TEST(Model, ForwardShapesIncludingSizesNotDivisibleBy16) {
  torch::manual_seed(0);
  MultiTaskNet net(Tiny());
  net->eval();
  torch::NoGradGuard ng;
  for (auto [h, w] : std::vector<std::pair<int, int>>{{32, 48}, {37, 45}, {17, 16}, {1, 1}, {75, 100}, {240, 20}}) {
    const auto out = net->forward(torch::randn({2, 3, h, w}), torch::randn({2, 2, h, w}));
    EXPECT_EQ(out.logits.sizes(), (std::vector<int64_t>{2, 9, h, w})) << h << "x" << w;
    EXPECT_EQ(out.depth_head.sizes(), (std::vector<int64_t>{2, 2, h, w})) << h << "x" << w;
    EXPECT_TRUE(torch::isfinite(out.logits).all().item<bool>());
  }
  EXPECT_THROW(net->forward(torch::randn({1, 4, 8, 8}), torch::randn({1, 2, 8, 8})), Error);
}

TEST(Model, ChannelsFollowThePaperTimesWidth) {
  EXPECT_EQ(MultiTaskNetImpl::LevelChannels(1.0), (std::vector<int64_t>{64, 128, 256, 512, 512}));
  EXPECT_EQ(MultiTaskNetImpl::LevelChannels(0.25), (std::vector<int64_t>{16, 32, 64, 128, 128}));
  // Quarter width is the 3.1 M-parameter network the issue measured.
  MultiTaskNet net(Tiny(0.25));
  EXPECT_NEAR(double(CountParameters(*net)), 3.1e6, 0.1e6);
}

// The forward pass's MAC count against the architecture written out by hand: two VGG branches
// (2, 2, 3, 3, 3 convolutions 3x3 per level, resolution halved per level), two decoders (2
// convolutions per level on the upsampled level above + the skip), two 1x1 heads.
TEST(Model, MacsOfTheMultiTaskNetworkAreItsConvolutionsCountedByHand) {
  const ModelConfig c = Tiny(0.25);
  Net net = MakeNet(c);
  const int W = 64, H = 48;  // multiples of 16: no padding
  const auto ch = MultiTaskNetImpl::LevelChannels(c.width);
  const int reps[5] = {2, 2, 3, 3, 3};
  int64_t want = 0;
  for (int i = 0; i < 5; ++i) {
    const int64_t px = int64_t(W >> i) * (H >> i);
    for (const int64_t in0 : {int64_t(3), int64_t(2)})  // RGB branch, depth branch
      for (int r = 0; r < reps[i]; ++r) want += px * ch[i] * (r == 0 ? (i == 0 ? in0 : ch[i - 1]) : ch[i]) * 9;
  }
  for (int dec = 0; dec < 2; ++dec)
    for (int i = 3; i >= 0; --i) {
      const int64_t px = int64_t(W >> i) * (H >> i);
      want += px * ch[i] * (ch[i + 1] + ch[i]) * 9 + px * ch[i] * ch[i] * 9;
    }
  want += int64_t(W) * H * ch[0] * (c.num_classes + 2);
  EXPECT_EQ(CountMacs(net, W, H), want);
  // Proportional to the area, and the shipped size's count is what model-info prints (~5 GMAC).
  EXPECT_EQ(CountMacs(net, 2 * W, 2 * H), 4 * want);
  EXPECT_NEAR(double(CountMacs(net, 240, 180)), 4.98e9, 0.01e9);
}

// The uncertainty head: its MACs are its two convolutions counted by hand (both kernels), its
// output is clamped log b at the input's size, the rest of the network's outputs do not depend on
// whether it is there (same weights: the head only reads them), and a model file keeps it.
TEST(Model, UncertaintyHeadCostsItsConvolutionsAndLeavesTheOtherOutputs) {
  geosem::testing::TempDir dir("net_unc");
  const int W = 64, H = 48;
  for (int k : {3, 1}) {
    ModelConfig c = Tiny(0.25);
    Net plain = MakeNet(c);
    c.uncertainty = true;
    c.uncertainty_kernel = k;
    Net unc = MakeNet(c);
    const int64_t c0 = MultiTaskNetImpl::LevelChannels(c.width)[0];
    EXPECT_EQ(CountMacs(unc, W, H) - CountMacs(plain, W, H), int64_t(W) * H * (c0 * (2 * c0 + 4) * k * k + c0))
        << "kernel " << k;
    // The same weights in both (the head's are extra): the same logits and depth head.
    {
      torch::NoGradGuard ng;
      auto dst = unc->named_parameters();
      for (auto& q : plain->named_parameters()) dst[q.key()].copy_(q.value());
      auto db = unc->named_buffers();
      for (auto& q : plain->named_buffers()) db[q.key()].copy_(q.value());
    }
    plain->eval();
    unc->eval();
    torch::NoGradGuard ng;
    const auto rgb = torch::randn({2, 3, 37, 50}), dep = torch::randn({2, 2, 37, 50});
    const NetOutput a = plain->forward(rgb, dep), b = unc->forward(rgb, dep);
    EXPECT_FALSE(a.log_b.defined());
    ASSERT_TRUE(b.log_b.defined());
    EXPECT_EQ(b.log_b.sizes(), (std::vector<int64_t>{2, 1, 37, 50}));
    EXPECT_TRUE(torch::equal(a.logits, b.logits));
    EXPECT_TRUE(torch::equal(a.depth_head, b.depth_head));
    EXPECT_GE(b.log_b.min().item<float>(), float(kLogBMin));
    EXPECT_LE(b.log_b.max().item<float>(), float(kLogBMax));
    // Saved and loaded, with its kernel.
    const std::string path = dir.path() + "/unc" + std::to_string(k) + ".pt";
    SaveModelFile(path, unc, "{}", false);
    const ModelFileInfo info = ReadModelFileInfo(path);
    EXPECT_TRUE(info.config.uncertainty);
    EXPECT_EQ(info.config.uncertainty_kernel, k);
    Net back = LoadModelFile(path);
    back->eval();
    EXPECT_TRUE(torch::equal(back->forward(rgb, dep).log_b, b.log_b));
  }
  // Only the multitask model has the head.
  ModelConfig u = Tiny(0.25);
  u.arch = "unet";
  u.depth_input = "none";
  u.hole_prior = false;
  u.uncertainty = true;
  EXPECT_NE(ErrorOf([&] { u.Check(); }).find("multitask model only"), std::string::npos);
}

// The predictor's layout and head switches: channels-last gives NCHW's outputs to float rounding
// (contiguous, the standard layout), and a network told to skip its uncertainty head returns no
// log b in eval mode but still runs it in training mode (a predictor shares the training network
// for validation).
TEST(Model, ChannelsLastAndHeadSwitchKeepTheOutputs) {
  torch::manual_seed(5);
  ModelConfig c = Tiny(0.25);
  c.uncertainty = true;
  Net net = MakeNet(c);
  net->eval();
  torch::NoGradGuard ng;
  const auto rgb = torch::randn({1, 3, 37, 50}), dep = torch::randn({1, 2, 37, 50});
  const NetOutput a = net->forward(rgb, dep);
  net->set_channels_last(true);
  const NetOutput b = net->forward(rgb, dep);
  for (const auto& [x, y] : {std::pair{a.logits, b.logits}, {a.depth_head, b.depth_head}, {a.log_b, b.log_b}}) {
    ASSERT_EQ(x.sizes(), y.sizes());
    EXPECT_EQ(y.suggest_memory_format(), at::MemoryFormat::Contiguous);  // the standard layout (cropped: a view)
    EXPECT_LT(((x - y).abs().max() / (x.abs().max() + 1e-12)).item<double>(), 1e-5);
  }
  net->set_uncertainty_outputs(false);
  const NetOutput d = net->forward(rgb, dep);
  EXPECT_FALSE(d.log_b.defined());
  EXPECT_TRUE(torch::allclose(d.depth_head, b.depth_head));
  net->train();
  EXPECT_TRUE(net->forward(rgb, dep).log_b.defined());
}

// Training on channels-last tensors (TrainOptions::channels_last): the same outputs and gradients
// as NCHW to float rounding, and the inference switch stays what it was.
TEST(Model, ChannelsLastTrainingGivesTheSameGradients) {
  torch::manual_seed(9);
  ModelConfig c = Tiny(0.25);
  c.uncertainty = true;
  Net a = MakeNet(c), b = MakeNet(c);
  CopyWeights(a, b);
  b->set_channels_last_training(true);
  a->train();
  b->train();
  const auto rgb = torch::randn({2, 3, 32, 48}), dep = torch::randn({2, 2, 32, 48});
  const NetOutput oa = a->forward(rgb, dep), ob = b->forward(rgb, dep);
  EXPECT_LT(((oa.logits - ob.logits).abs().max() / oa.logits.abs().max()).item<double>(), 1e-5);
  EXPECT_LT(((oa.depth_head - ob.depth_head).abs().max() / oa.depth_head.abs().max()).item<double>(), 1e-5);
  (oa.logits.square().mean() + oa.depth_head.square().mean() + oa.log_b.mean()).backward();
  (ob.logits.square().mean() + ob.depth_head.square().mean() + ob.log_b.mean()).backward();
  const auto pa = a->named_parameters(), pb = b->named_parameters();
  size_t compared = 0;
  for (const auto& kv : pa) {
    const torch::Tensor& ga = kv.value().grad();
    const torch::Tensor& gb = pb[kv.key()].grad();
    ASSERT_TRUE(ga.defined() && gb.defined()) << kv.key();
    const double scale = ga.abs().max().item<double>() + 1e-12;
    EXPECT_LT((ga - gb).abs().max().item<double>() / scale, 1e-3) << kv.key();
    ++compared;
  }
  EXPECT_GT(compared, 40u);
  EXPECT_FALSE(b->channels_last());  // inference stays NCHW unless asked
}

// The predictor's per-pixel bilinear upsampling against torch's interpolate (bilinear,
// align_corners = false), up by non-integer factors and down, edges included.
TEST(Resample, BilinearPlaneIsTorchsInterpolate) {
  torch::manual_seed(9);
  for (const auto& [sw, sh, dw, dh] : {std::tuple{24, 18, 64, 48}, {240, 180, 640, 480}, {7, 5, 7, 5}, {31, 17, 20, 9}}) {
    const torch::Tensor src = torch::rand({1, 1, sh, sw});
    const torch::Tensor ref = torch::nn::functional::interpolate(
                                  src, torch::nn::functional::InterpolateFuncOptions()
                                           .size(std::vector<int64_t>{dh, dw})
                                           .mode(torch::kBilinear)
                                           .align_corners(false))
                                  .contiguous();
    const BilinearPlane bp(src.data_ptr<float>(), sw, sh, dw, dh);
    double worst = 0;
    for (int y = 0; y < dh; ++y)
      for (int x = 0; x < dw; ++x)
        worst = std::max<double>(worst, std::abs(bp.At(x, y) - ref.data_ptr<float>()[y * dw + x]));
    EXPECT_LT(worst, 1e-5) << sw << "x" << sh << " -> " << dw << "x" << dh;
  }
}

// BatchNorm folded into the convolutions: the same outputs in eval mode, the registered weights
// (what a model file saves) untouched, and training mode still uses BatchNorm.
TEST(Model, FoldedBatchNormGivesTheSameOutputsAndLeavesTheWeights) {
  torch::manual_seed(3);
  Net net = MakeNet(Tiny(0.125));
  {
    // Non-trivial running statistics and affine parameters.
    torch::NoGradGuard ng;
    for (auto& kv : net->named_buffers())
      if (kv.key().find("running_mean") != std::string::npos) kv.value().normal_(0, 0.3);
      else if (kv.key().find("running_var") != std::string::npos) kv.value().uniform_(0.5, 2.0);
    for (auto& kv : net->named_parameters())
      if (kv.key().find(".bn.") != std::string::npos) kv.value().uniform_(0.5, 1.5);
  }
  net->eval();
  torch::NoGradGuard ng;
  const torch::Tensor rgb = torch::randn({1, 3, 48, 64}), depth = torch::randn({1, 2, 48, 64});
  const NetOutput before = net->forward(rgb, depth);
  std::map<std::string, torch::Tensor> weights;
  for (auto& kv : net->named_parameters()) weights[kv.key()] = kv.value().clone();
  EXPECT_EQ(FoldBatchNorm(net), 26 + 16);  // 2 x 13 encoder layers, 2 x 8 decoder layers
  const NetOutput after = net->forward(rgb, depth);
  const double rel = ((after.logits - before.logits).abs().max() / before.logits.abs().max()).item<double>();
  EXPECT_LT(rel, 1e-5);
  EXPECT_LT(((after.depth_head - before.depth_head).abs().max() / before.depth_head.abs().max()).item<double>(), 1e-5);
  for (auto& kv : net->named_parameters()) EXPECT_TRUE(torch::equal(weights[kv.key()], kv.value())) << kv.key();
  // Folded, the two decoders run paired (one convolution for both over the shared skips, no
  // concatenation): the same outputs to float rounding as the plain path, in both layouts.
  auto* mt = dynamic_cast<MultiTaskNetImpl*>(net.get());
  ASSERT_NE(mt, nullptr);
  for (bool cl : {false, true}) {
    net->set_channels_last(cl);
    mt->set_paired_decoders(false);
    const NetOutput plain = net->forward(rgb, depth);
    mt->set_paired_decoders(true);
    const NetOutput paired = net->forward(rgb, depth);
    EXPECT_FALSE(torch::equal(plain.logits, paired.logits)) << "the paired path did not run";
    EXPECT_LT(((paired.logits - plain.logits).abs().max() / plain.logits.abs().max()).item<double>(), 1e-5) << cl;
    EXPECT_LT(((paired.depth_head - plain.depth_head).abs().max() / plain.depth_head.abs().max()).item<double>(), 1e-5)
        << cl;
  }
  net->set_channels_last(false);
  // Folded layers are used in eval mode only: in training mode the output is BatchNorm's again.
  net->train();
  const NetOutput train_folded = net->forward(rgb, depth);
  Net fresh = MakeNet(Tiny(0.125));
  CopyWeights(net, fresh);
  fresh->train();
  const NetOutput train_plain = fresh->forward(rgb, depth);
  EXPECT_TRUE(torch::allclose(train_folded.logits, train_plain.logits));
}

TEST(Model, ResidualHeadReturnsRawDepthWhenCorrectionIsZero) {
  const auto raw = torch::tensor({-1.f, 0.5f, 0.f, -2.f}).reshape({1, 1, 2, 2});
  const auto mask = torch::tensor({1.f, 1.f, 0.f, 1.f}).reshape({1, 1, 2, 2});
  auto head = torch::zeros({1, 2, 2, 2});
  head.index_put_({0, 1}, 0.25f);  // outright prediction p
  const auto lam = ComposeLambda(raw, mask, head, true);
  EXPECT_FLOAT_EQ(lam[0][0][0][0].item<float>(), -1.f);
  EXPECT_FLOAT_EQ(lam[0][0][0][1].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(lam[0][0][1][0].item<float>(), float(0.25 + kLambdaCenter));  // invalid raw: predicted outright
  EXPECT_FLOAT_EQ(lam[0][0][1][1].item<float>(), -2.f);
  // With the hole prior, holes start from the filled lambda.
  const auto fill = torch::full({1, 1, 2, 2}, -0.75f);
  EXPECT_FLOAT_EQ(ComposeLambda(raw, mask, head, true, fill)[0][0][1][0].item<float>(), -0.5f);
  EXPECT_FLOAT_EQ(ComposeLambda(raw, mask, head, true, fill)[0][0][0][1].item<float>(), 0.5f);
  // Non-residual ablation ignores the raw depth.
  const auto lam2 = ComposeLambda(raw, mask, head, false);
  EXPECT_FLOAT_EQ(lam2[0][0][0][0].item<float>(), float(0.25 + kLambdaCenter));
}

TEST(Model, PredictorWithZeroCorrectionKeepsFullResolutionRawDepth) {
  torch::manual_seed(1);
  MultiTaskNet net(Tiny());
  {
    torch::NoGradGuard ng;
    for (auto& p : net->named_parameters())
      if (p.key().rfind("depth_head.", 0) == 0) p.value().zero_();
  }
  PredictorOptions full;
  full.full_res_raw = true;
  const DepthSemanticsPredictor pred = MakePredictor(net, full);
  // Working-resolution composition: at an image of exactly the working size nothing is resampled,
  // so a zero head returns the raw depth where valid and its background fill elsewhere.
  {
    const DepthSemanticsPredictor pw = MakePredictor(net, {});
    ImageRgb rgb(48, 32, Rgb8{60, 120, 30});
    DepthImage raw(48, 32);
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 48; ++x) raw(x, y) = (x * y) % 5 == 1 ? 0.f : 0.7f + 0.1f * x;
    const Prediction r = pw.Predict(rgb, raw);
    const DepthImage filled = FillHolesBackground(raw);
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 48; ++x) ASSERT_NEAR(r.depth(x, y), filled(x, y), 2e-6f * filled(x, y)) << x << "," << y;
  }
  ImageRgb rgb(97, 61);
  DepthImage raw(97, 61);
  for (int y = 0; y < 61; ++y)
    for (int x = 0; x < 97; ++x) {
      rgb(x, y) = {uint8_t(x * 2), uint8_t(y * 3), 90};
      raw(x, y) = (x + y) % 7 == 0 ? 0.f : 0.5f + 0.07f * x + 0.01f * y;  // sharp, with holes
    }
  raw(3, 3) = NAN;
  raw(4, 3) = INFINITY;
  const Prediction r = pred.Predict(rgb, raw);
  const DepthImage filled = FillHolesBackground(raw);  // the hole prior
  ASSERT_TRUE(r.depth.SameSize(rgb));
  ASSERT_TRUE(r.labels.SameSize(rgb));
  for (int y = 0; y < 61; ++y)
    for (int x = 0; x < 97; ++x) {
      const float z = raw(x, y);
      ASSERT_TRUE(std::isfinite(r.depth(x, y)) && r.depth(x, y) > 0) << x << "," << y;
      if (z > 0 && std::isfinite(z)) {
        ASSERT_NEAR(r.depth(x, y), z, 1e-6f * z) << x << "," << y;
      } else {
        // p = 0: the background-filled raw depth (never NaN).
        ASSERT_NEAR(r.depth(x, y), filled(x, y), 1e-5f * filled(x, y)) << x << "," << y;
      }
      ASSERT_GE(r.labels(x, y), 1);
      ASSERT_LE(r.labels(x, y), 9);
    }
}

TEST(Model, NanAndInfRawDepthNeverReachTheOutput) {
  torch::manual_seed(2);
  MultiTaskNet net(Tiny());
  PredictorOptions po;
  po.scores = true;
  const DepthSemanticsPredictor pred = MakePredictor(net, po);
  ImageRgb rgb(40, 30, Rgb8{100, 150, 50});
  DepthImage raw(40, 30, NAN);
  for (int i = 0; i < 300; ++i) raw.data()[i] = (i % 2) ? INFINITY : -INFINITY;
  const Prediction r = pred.Predict(rgb, raw);
  for (float z : r.depth.vec()) ASSERT_TRUE(std::isfinite(z) && z > 0);
  ASSERT_EQ(r.scores.num_classes, 9);
  for (int p = 0; p < 40 * 30; ++p) {
    double s = 0;
    for (int c = 0; c < 9; ++c) s += r.scores.data[p * 9 + c];
    ASSERT_NEAR(s, 1.0, 1e-4);
  }
  // An empty raw depth means "no stereo": still dense output.
  const Prediction r2 = pred.Predict(rgb, DepthImage());
  for (float z : r2.depth.vec()) ASSERT_TRUE(std::isfinite(z) && z > 0);
}

TEST(Model, FlipAverageIsMirrorEquivariant) {
  torch::manual_seed(5);
  MultiTaskNet net(Tiny());
  PredictorOptions po;
  po.flip_average = true;
  const DepthSemanticsPredictor pred = MakePredictor(net, po);
  ImageRgb rgb(48, 32), rgb_m(48, 32);
  DepthImage raw(48, 32), raw_m(48, 32);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 48; ++x) {
      rgb(x, y) = {uint8_t(x * 5), uint8_t(y * 7), uint8_t((x * y) % 251)};
      raw(x, y) = (x + 2 * y) % 9 == 0 ? 0.f : 0.6f + 0.05f * x + 0.02f * y;
    }
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 48; ++x) rgb_m(x, y) = rgb(47 - x, y), raw_m(x, y) = raw(47 - x, y);
  const Prediction a = pred.Predict(rgb, raw), b = pred.Predict(rgb_m, raw_m);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 48; ++x) ASSERT_NEAR(a.depth(x, y), b.depth(47 - x, y), 1e-5f * a.depth(x, y)) << x << "," << y;
  // Without averaging the network itself is not mirror-symmetric (this is what the option buys).
  const DepthSemanticsPredictor plain = MakePredictor(net, {});
  const Prediction c = plain.Predict(rgb, raw), d = plain.Predict(rgb_m, raw_m);
  double diff = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 48; ++x) diff += std::fabs(c.depth(x, y) - d.depth(47 - x, y));
  EXPECT_GT(diff, 0.0);
}

TEST(ModelFile, SaveLoadGivesBitIdenticalOutputs) {
  geosem::testing::TempDir dir("net_model");
  torch::manual_seed(3);
  MultiTaskNet net(Tiny());
  net->eval();
  const auto rgb = torch::randn({1, 3, 32, 48}), dep = torch::randn({1, 2, 32, 48});
  torch::NoGradGuard ng;
  // float32 file: identical outputs.
  SaveModelFile(dir.path() + "/f32.pt", net, "{\"note\":1}", false);
  ModelFileInfo info;
  Net a = LoadModelFile(dir.path() + "/f32.pt", &info);
  a->eval();
  EXPECT_TRUE(torch::equal(net->forward(rgb, dep).logits, a->forward(rgb, dep).logits));
  EXPECT_TRUE(torch::equal(net->forward(rgb, dep).depth_head, a->forward(rgb, dep).depth_head));
  EXPECT_NE(info.info_json.find("note"), std::string::npos);
  // float16 file: loading it twice (or re-saving it) gives identical outputs.
  SaveModelFile(dir.path() + "/f16.pt", net, "{}", true);
  Net b = LoadModelFile(dir.path() + "/f16.pt");
  SaveModelFile(dir.path() + "/f16b.pt", b, "{}", true);
  Net c = LoadModelFile(dir.path() + "/f16b.pt");
  b->eval();
  c->eval();
  EXPECT_TRUE(torch::equal(b->forward(rgb, dep).logits, c->forward(rgb, dep).logits));
  // ... and close to the float32 network.
  EXPECT_LT((b->forward(rgb, dep).logits - net->forward(rgb, dep).logits).abs().max().item<float>(), 0.05f);
  EXPECT_LT(std::filesystem::file_size(dir.path() + "/f16.pt"), std::filesystem::file_size(dir.path() + "/f32.pt"));
  EXPECT_EQ(ReadModelFileInfo(dir.path() + "/f16.pt").config.width, 0.0625);
}

// A tiny multi-task model saved as <dir>/good.pt (float16, like shipped files); returns its path.
std::string SaveTinyModel(const std::string& dir, int seed) {
  torch::manual_seed(seed);
  MultiTaskNet net(Tiny());
  const std::string path = dir + "/good.pt";
  SaveModelFile(path, net, "{}", true);
  return path;
}

TEST(ModelFile, BadFilesAreOneLineErrorsNamingTheFile) {
  geosem::testing::TempDir dir("net_model_bad");
  const std::string good = SaveTinyModel(dir.path(), 4);
  auto expect_named = [&](const std::string& path, const std::string& what) {
    const std::string msg = ErrorOf([&] { DepthSemanticsPredictor::Load(path); });
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  };
  expect_named(dir.path() + "/missing.pt", "does not exist");
  // Garbage bytes.
  const std::string junk = dir.path() + "/junk.pt";
  WriteFileAtomic(junk, [](std::ostream& os) { os << "this is not a model\n"; });
  expect_named(junk, "not a readable model file");
  // Truncated: the first half of a real file.
  const auto bytes = ReadFileBytes(good);
  const std::string cut = dir.path() + "/cut.pt";
  WriteFileAtomic(cut, bytes.data(), bytes.size() / 2);
  expect_named(cut, "not a readable model file");
  // A LibTorch archive that is not a geosem model.
  {
    torch::serialize::OutputArchive ar;
    ar.write("x", torch::ones({3}));
    SaveArchiveAtomic(ar, dir.path() + "/other.pt");
  }
  expect_named(dir.path() + "/other.pt", "not a geosem model file");
  // A checkpoint-like archive whose "model" record is not a model.
  {
    torch::serialize::OutputArchive ar, inner;
    inner.write("x", torch::ones({2}));
    ar.write("model", inner);
    SaveArchiveAtomic(ar, dir.path() + "/ckpt_bad.pt");
  }
  expect_named(dir.path() + "/ckpt_bad.pt", "not a geosem model file");
  // Meta of one width with the weights of another: the weight is named with both shapes.
  // The weights of `stored` under the meta of `declared`.
  auto write_mismatched = [&](const ModelConfig& stored, const ModelConfig& declared, const std::string& path) {
    torch::serialize::OutputArchive ar;
    MultiTaskNet net_stored(stored);
    WriteModel(ar, net_stored.ptr(), "{}", true);
    ar.write("geosem_meta", c10::IValue("{\"format\":\"geosem-model\",\"version\":1,\"config\":" + declared.ToJson() + "}"));
    SaveArchiveAtomic(ar, path);
  };
  write_mismatched(Tiny(0.125), Tiny(0.0625), dir.path() + "/mixed.pt");
  expect_named(dir.path() + "/mixed.pt", "has shape");
  // Another class count declared than stored.
  write_mismatched(Tiny(0.0625, 5), Tiny(0.0625, 9), dir.path() + "/classes.pt");
  expect_named(dir.path() + "/classes.pt", "9 classes");
  // Another architecture.
  {
    torch::serialize::OutputArchive ar;
    std::string cfg = Tiny().ToJson();
    cfg.replace(cfg.find("multitask"), 9, "segnet");
    ar.write("geosem_meta", c10::IValue("{\"format\":\"geosem-model\",\"version\":1,\"config\":" + cfg + "}"));
    SaveArchiveAtomic(ar, dir.path() + "/arch.pt");
  }
  expect_named(dir.path() + "/arch.pt", "segnet");
}

// LibTorch trusts the sizes and memo indices an archive declares (fuzz_model found archives that
// make it allocate 28-68 GB at once): CheckTorchArchive refuses them before LibTorch reads them.
TEST(ModelFile, ArchivesDeclaringHugeSizesAreRefusedBeforeLibTorchReadsThem) {
  geosem::testing::TempDir dir("net_model_archive");
  const std::string good = SaveTinyModel(dir.path(), 5);
  EXPECT_NO_THROW(CheckTorchArchive(good));
  EXPECT_NO_THROW(CheckTorchArchive(DefaultModelPath()));
  const auto raw = ReadFileBytes(good);
  const std::string bytes(raw.begin(), raw.end());
  auto expect_refused = [&](std::string b, const std::string& what, bool fix_crcs = true) {
    if (fix_crcs) RecomputeTorchArchiveCrcs(&b);  // reach the checks after the checksums
    const std::string path = dir.path() + "/bad.pt";
    WriteFileAtomic(path, b.data(), b.size());
    const std::string msg = ErrorOf([&] { CheckTorchArchive(path); });
    EXPECT_NE(msg.find(path + ": not a readable model file"), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
    // Loading gives the same one line.
    EXPECT_EQ(ErrorOf([&] { DepthSemanticsPredictor::Load(path); }), msg);
  };
  // data.pkl: the meta key is memoised as object 1 ("geosem_meta" then BINPUT 1).
  const std::string key = std::string("X\x0b\0\0\0geosem_metaq\x01", 18);
  const size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos);
  {
    std::string b = bytes;
    b[at + 17] = '\x7f';  // BINPUT 127 where 1 is next: the memo would skip ahead
    expect_refused(b, "memo index 127 skips ahead");
  }
  {
    std::string b = bytes;
    b[at + 16] = 'r';  // LONG_BINPUT: a 4-byte id, 0xff and the next three bytes (millions)
    b[at + 17] = '\xff';
    expect_refused(b, "memo index");
  }
  {
    std::string b = bytes;
    b[at + 4] = '\x7f';  // the key's length: 2 GB
    expect_refused(b, "runs past its end");
  }
  // The zip directory: its offset beyond the file; an entry count beyond its size; cut short.
  const size_t eocd = bytes.rfind(std::string("PK\x05\x06", 4));
  ASSERT_NE(eocd, std::string::npos);
  {
    std::string b = bytes;
    b[eocd + 19] = '\x7f';
    expect_refused(b, "outside the file");
  }
  {
    std::string b = bytes;
    b[eocd + 10] = '\xfe';
    b[eocd + 11] = '\xff';
    expect_refused(b, "entries in");
  }
  expect_refused(bytes.substr(0, bytes.size() - 10), "no end-of-directory record");
  {
    std::string b = bytes;
    b[at + 6] ^= 1;  // one flipped bit in the meta key: damage, as a disk or a copy makes it
    expect_refused(b, "fails its CRC-32 check (the file is damaged)", false);
    // With the checksum made to match, LibTorch and the meta check see the changed key.
    RecomputeTorchArchiveCrcs(&b);
    EXPECT_NO_THROW(CheckTorchArchiveBytes(b, "edited.pt"));
  }
  expect_refused("PK", "too short for a zip archive");
  // The fuzz_model findings themselves (fuzz/regressions/fuzz_model/).
  for (const auto& f : std::filesystem::directory_iterator(std::string(GEOSEM_SOURCE_DIR) + "/fuzz/regressions/fuzz_model")) {
    const std::string msg = ErrorOf([&] { DepthSemanticsPredictor::Load(f.path().string()); });
    EXPECT_NE(msg.find("fails its CRC-32 check"), std::string::npos) << f.path() << ": " << msg;
    // damaged_code_record_segv: a changed code/ record crashed LibTorch's TorchScript parser; with
    // its checksum made to match it would still (LibTorch's parser, not geosem's to fix).
    if (f.path().filename().string().find("huge") == std::string::npos) continue;
    // The same bytes with matching checksums: the pickle walk refuses them (memo index, length).
    const auto r = ReadFileBytes(f.path().string());
    std::string b(r.begin(), r.end());
    ASSERT_TRUE(RecomputeTorchArchiveCrcs(&b));
    const std::string walk = ErrorOf([&] { CheckTorchArchiveBytes(b, "x.pt"); });
    EXPECT_TRUE(walk.find("memo index") != std::string::npos || walk.find("runs past its end") != std::string::npos)
        << f.path() << ": " << walk;
  }
}

}  // namespace
}  // namespace geosem::net
