// The baselines behind ModelConfig::arch (unet, fusenet, fusenet-d, d3net) and transfer
// (--init / --freeze): shapes, loss decrease, model files, the predictor's outputs per arch,
// frozen parts bit-identical, and the bad-input errors (tiny widths; seconds).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/io/rdms.h"
#include "geosem/net/model.h"
#include "geosem/net/model_io.h"
#include "geosem/net/predictor.h"
#include "geosem/net/predictor_impl.h"
#include "geosem/net/train.h"
#include "geosem/synth/synth.h"

namespace geosem::net {
namespace {

namespace fs = std::filesystem;

ModelConfig Config(const std::string& arch, double width = 0.0625, int classes = 9) {
  ModelConfig c;
  c.arch = arch;
  c.width = width;
  c.num_classes = classes;
  c.work_width = 48;
  c.work_height = 32;
  if (!c.UsesDepthInput()) {
    c.depth_input = "none";
    c.hole_prior = false;
  }
  if (arch == "d3net") c.residual = false;
  return c;
}

const std::vector<std::string> kArchs = {"multitask", "unet", "fusenet", "fusenet-d", "d3net"};

using ::geosem::testing::ErrorOf;

TEST(Baselines, ForwardShapesOfEveryArch) {
  torch::NoGradGuard ng;
  for (const auto& arch : kArchs) {
    torch::manual_seed(0);
    const ModelConfig c = Config(arch);
    Net net = MakeNet(c);
    net->eval();
    for (auto [h, w] : std::vector<std::pair<int, int>>{{32, 48}, {37, 45}, {17, 16}, {1, 1}, {75, 100}}) {
      const torch::Tensor depth = c.UsesDepthInput() ? torch::randn({2, 2, h, w}) : torch::Tensor();
      const NetOutput out = net->forward(torch::randn({2, 3, h, w}), depth);
      EXPECT_EQ(out.logits.defined(), c.HasSemantics()) << arch;
      EXPECT_EQ(out.depth_head.defined(), c.HasDepth()) << arch;
      if (out.logits.defined()) {
        EXPECT_EQ(out.logits.sizes(), (std::vector<int64_t>{2, 9, h, w})) << arch << " " << h << "x" << w;
        EXPECT_TRUE(torch::isfinite(out.logits).all().item<bool>()) << arch;
      }
      if (out.depth_head.defined()) {
        EXPECT_EQ(out.depth_head.sizes(), (std::vector<int64_t>{2, 2, h, w})) << arch << " " << h << "x" << w;
        EXPECT_TRUE(torch::isfinite(out.depth_head).all().item<bool>()) << arch;
      }
    }
  }
  // Archs with a depth input refuse a call without it.
  EXPECT_THROW(MakeNet(Config("fusenet"))->forward(torch::randn({1, 3, 32, 32}), torch::Tensor()), Error);
}

TEST(Baselines, ParameterCountsAtTheBudgetWidth) {
  // Quarter width: the sizes docs/baselines.md lists.
  for (const auto& arch : kArchs) {
    ModelConfig c = Config(arch, 0.25);
    Net net = MakeNet(c);
    const int64_t n = CountParameters(*net);
    EXPECT_GT(n, 100000) << arch;
    EXPECT_LT(n, 12000000) << arch;
    std::printf("%s width 0.25: %lld parameters\n", arch.c_str(), (long long)n);
  }
}

TEST(Baselines, ConfigChecksArchAndInputs) {
  ModelConfig c = Config("unet");
  c.depth_input = "sgbm";
  EXPECT_NE(ErrorOf([&] { c.Check(); }).find("takes no depth input"), std::string::npos);
  ModelConfig d = Config("d3net");
  d.residual = true;
  EXPECT_NE(ErrorOf([&] { d.Check(); }).find("monocular"), std::string::npos);
  ModelConfig f = Config("fusenet");
  f.depth_input = "none";
  EXPECT_NE(ErrorOf([&] { f.Check(); }).find("sgbm, elas or gt"), std::string::npos);
  ModelConfig g = Config("multitask");
  g.arch = "segnet";
  EXPECT_NE(ErrorOf([&] { g.Check(); }).find("segnet"), std::string::npos);
}

// A fixed batch, a few Adam steps: each arch's own loss falls.
TEST(Baselines, AFewStepsLowerEachLoss) {
  torch::manual_seed(3);
  const int B = 2, H = 32, W = 48;
  const torch::Tensor rgb = torch::randn({B, 3, H, W});
  const torch::Tensor raw = torch::randn({B, 1, H, W}) * 0.3 - 1.0;
  const torch::Tensor mask = (torch::rand({B, 1, H, W}) > 0.3).to(torch::kFloat32);
  const torch::Tensor depth_in = torch::cat({(raw + 1.1) * mask, mask}, 1);
  // Learnable targets: depth and class follow the image.
  const torch::Tensor gt = raw + 0.2 * rgb.slice(1, 1, 2);
  const torch::Tensor target = (rgb.select(1, 0) > 0).to(torch::kInt64) + 2 * (rgb.select(1, 2) > 0).to(torch::kInt64);
  for (const auto& arch : kArchs) {
    const ModelConfig c = Config(arch);
    Net net = MakeNet(c);
    net->train();
    torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(3e-3));
    auto loss_of = [&](const NetOutput& out) {
      torch::Tensor l = torch::zeros({});
      if (out.logits.defined()) l = l + torch::nn::functional::cross_entropy(out.logits, target);
      if (out.depth_head.defined()) l = l + 10 * (ComposeLambda(raw, mask, out.depth_head, c.residual) - gt).abs().mean();
      return l;
    };
    double first = 0, last = 0;
    for (int step = 0; step < 20; ++step) {
      const torch::Tensor loss = loss_of(net->forward(rgb, c.UsesDepthInput() ? depth_in : torch::Tensor()));
      if (step == 0) first = loss.item<double>();
      last = loss.item<double>();
      opt.zero_grad();
      loss.backward();
      opt.step();
    }
    EXPECT_LT(last, 0.95 * first) << arch << ": first " << first << " last " << last;
  }
}

TEST(Baselines, ModelFilesRecordTheArchAndThePredictorReturnsItsOutputs) {
  geosem::testing::TempDir dir("net_baselines_files");
  ImageRgb rgb(61, 45, Rgb8{80, 140, 40});
  DepthImage raw(61, 45, 2.0f);
  for (const auto& arch : kArchs) {
    torch::manual_seed(5);
    const ModelConfig c = Config(arch);
    Net net = MakeNet(c);
    const std::string path = dir.path() + "/" + arch + ".pt";
    SaveModelFile(path, net, "{}", false);
    EXPECT_EQ(ReadModelFileInfo(path).config.arch, arch);
    Net back = LoadModelFile(path);
    auto a = net->named_parameters();
    for (const auto& p : back->named_parameters()) ASSERT_TRUE(torch::equal(p.value(), a[p.key()])) << arch << " " << p.key();
    PredictorOptions po;
    po.scores = true;
    po.threads = 1;
    const DepthSemanticsPredictor pred = DepthSemanticsPredictor::Load(path, po);
    // RGB-only archs run without any raw depth too.
    const Prediction r = pred.Predict(rgb, c.UsesDepthInput() || c.residual ? raw : DepthImage());
    EXPECT_EQ(!r.labels.empty(), c.HasSemantics()) << arch;
    EXPECT_EQ(!r.scores.data.empty(), c.HasSemantics()) << arch;
    EXPECT_EQ(!r.depth.empty(), c.HasDepth()) << arch;
    if (!r.labels.empty()) EXPECT_TRUE(r.labels.SameSize(rgb));
    if (!r.depth.empty()) {
      EXPECT_TRUE(r.depth.SameSize(rgb));
      for (float z : r.depth.vec()) ASSERT_TRUE(std::isfinite(z) && z > 0) << arch;
    }
  }
}

// ---- Training through Train(): every arch's loss falls; transfer with frozen parts.

std::string MakeSet(const std::string& root, int scene = 7) {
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

TrainOptions TinyOptions(const std::string& arch, const std::string& data, const std::string& out) {
  TrainOptions o;
  o.model = Config(arch);
  o.model.work_width = 80;
  o.model.work_height = 60;
  if (o.model.UsesDepthInput()) o.model.depth_input = "gt";
  o.raw.method = "gt";
  o.data = {data};
  o.cams = {0};
  o.epochs = 12;
  o.batch = 1;
  o.crop_width = 48;
  o.crop_height = 32;
  o.lr = 3e-3;
  o.out = out;
  o.progress = false;
  o.threads = 1;
  o.scale_min = o.scale_max = 1.0;
  o.jitter = 0;
  o.flip = false;
  return o;
}

class BaselinesTrain : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new geosem::testing::TempDir("net_baselines_train");
    seq_ = MakeSet(dir_->path());
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static geosem::testing::TempDir* dir_;
  static std::string seq_;
};
geosem::testing::TempDir* BaselinesTrain::dir_ = nullptr;
std::string BaselinesTrain::seq_;

TEST_F(BaselinesTrain, TrainLowersTheLossOfEveryBaseline) {
  for (const std::string arch : {"unet", "fusenet", "fusenet-d", "d3net"}) {
    TrainOptions o = TinyOptions(arch, seq_, dir_->path() + "/" + arch + ".pt");
    o.epochs = 8;
    // SGBM input: with GT as the raw depth a residual head starts at (almost) zero loss.
    if (o.model.UsesDepthInput()) o.model.depth_input = o.raw.method = "sgbm";
    const TrainResult r = Train(o);
    const auto h = nlohmann::json::parse(r.history_json);
    ASSERT_EQ(h.size(), size_t(o.epochs));
    const double first = (h[0]["loss"].get<double>() + h[1]["loss"].get<double>()) / 2;
    const double last = (h[o.epochs - 2]["loss"].get<double>() + h[o.epochs - 1]["loss"].get<double>()) / 2;
    EXPECT_LT(last, 0.97 * first) << arch << ": first " << first << " last " << last;
    EXPECT_EQ(ReadModelFileInfo(o.out).config.arch, arch);
  }
}

TEST_F(BaselinesTrain, FreezeKeepsFrozenPartsBitIdenticalOnALabelledOnlySet) {
  // Base model: multitask, both tasks.
  // SGBM input: the labelled-only set has no GT depth to hand through.
  auto sgbm = [](TrainOptions o) {
    o.model.depth_input = o.raw.method = "sgbm";
    return o;
  };
  TrainOptions base = sgbm(TinyOptions("multitask", seq_, dir_->path() + "/base.pt"));
  base.epochs = 2;
  Train(base);
  // A labelled-only copy of the data (other scene, no GT depth files at all).
  const std::string lab = MakeSet(dir_->path() + "/labelled", 9);
  for (const auto& e : fs::recursive_directory_iterator(lab))
    if (e.path().string().size() > 9 && e.path().string().find(io::kDepthSuffix) != std::string::npos) fs::remove(e.path());
  TrainOptions ft = sgbm(TinyOptions("multitask", lab, dir_->path() + "/ft.pt"));
  ft.epochs = 2;
  ft.init = base.out;
  ft.freeze = {"encoder", "depth"};
  // Without the freeze the missing GT depth is named before training.
  {
    TrainOptions nofreeze = ft;
    nofreeze.freeze.clear();
    nofreeze.out = dir_->path() + "/nofreeze.pt";
    EXPECT_NE(ErrorOf([&] { Train(nofreeze); }).find("GT depth"), std::string::npos);
  }
  Train(ft);
  // The fine-tuning started from base.out's (float16) weights; ft.out is float16 too.
  Net a = LoadModelFile(base.out), b = LoadModelFile(ft.out);
  const auto parts = a->Parts();
  auto in_part = [&](const std::string& key, const std::string& part) {
    for (const auto& p : parts)
      if (p.first == part)
        for (const auto& child : p.second)
          if (key.rfind(child + ".", 0) == 0) return true;
    return false;
  };
  auto pb = b->named_parameters();
  int frozen = 0, changed = 0;
  for (const auto& p : a->named_parameters()) {
    const bool fz = in_part(p.key(), "encoder") || in_part(p.key(), "depth");
    if (fz) {
      ASSERT_TRUE(torch::equal(p.value(), pb[p.key()])) << p.key();
      ++frozen;
    } else if (!torch::equal(p.value(), pb[p.key()])) {
      ++changed;
    }
  }
  auto bb = b->named_buffers();
  int buffers = 0;
  for (const auto& q : a->named_buffers())
    if (in_part(q.key(), "encoder") || in_part(q.key(), "depth")) {
      ASSERT_TRUE(torch::equal(q.value(), bb[q.key()])) << q.key() << " (BatchNorm statistics of a frozen part)";
      ++buffers;
    }
  EXPECT_GT(frozen, 20);
  EXPECT_GT(buffers, 20);
  EXPECT_GT(changed, 4);  // the semantic decoder did train
  // The frozen depth path gives bit-identical depth.
  PredictorOptions po;
  po.threads = 1;
  const DepthSemanticsPredictor pa = MakePredictor(a, po), pbp = MakePredictor(b, po);
  const View v = io::Sequence::Open(seq_).LoadView(0, io::Sequence::Open(seq_).frames(0)[0]);
  const Prediction ra = pa.Predict(v.rgb, v.depth), rb = pbp.Predict(v.rgb, v.depth);
  ASSERT_EQ(ra.depth.vec().size(), rb.depth.vec().size());
  EXPECT_EQ(0, std::memcmp(ra.depth.data(), rb.depth.data(), ra.depth.size() * sizeof(float)));
}

TEST_F(BaselinesTrain, BadTransferInputsAreOneLineErrors) {
  TrainOptions base = TinyOptions("unet", seq_, dir_->path() + "/unet_base.pt");
  base.epochs = 1;
  Train(base);
  // A part the model does not have.
  TrainOptions o = TinyOptions("unet", seq_, dir_->path() + "/bad1.pt");
  o.init = base.out;
  o.freeze = {"depth"};
  EXPECT_NE(ErrorOf([&] { Train(o); }).find("has no part 'depth'"), std::string::npos);
  o.freeze = {"decoder"};
  EXPECT_NE(ErrorOf([&] { Train(o); }).find("unknown part 'decoder'"), std::string::npos);
  // Another architecture.
  TrainOptions f = TinyOptions("fusenet", seq_, dir_->path() + "/bad2.pt");
  f.init = base.out;
  EXPECT_NE(ErrorOf([&] { Train(f); }).find("--init model is a unet"), std::string::npos);
  // Another class count.
  TrainOptions k = TinyOptions("unet", seq_, dir_->path() + "/bad3.pt");
  k.model.num_classes = 5;
  k.init = base.out;
  EXPECT_NE(ErrorOf([&] { Train(k); }).find("with 9 classes"), std::string::npos);
  // Everything frozen.
  TrainOptions all = TinyOptions("unet", seq_, dir_->path() + "/bad4.pt");
  all.freeze = {"semantics"};
  EXPECT_NE(ErrorOf([&] { Train(all); }).find("nothing left to train"), std::string::npos);
}

}  // namespace
}  // namespace geosem::net
