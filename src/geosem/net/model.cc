#include "geosem/net/model.h"

#include <algorithm>
#include <cmath>
#include <tuple>

#include "geosem/core/error.h"
#include "geosem/net/distributed_impl.h"

namespace geosem::net {

namespace F = torch::nn::functional;

namespace {
// Multiply-accumulates of the convolutions run on this thread while a counter is set (CountMacs).
thread_local int64_t* tl_macs = nullptr;

// What every network calls instead of conv(x): the convolution, counted when asked.
torch::Tensor Conv(torch::nn::Conv2dImpl& c, const torch::Tensor& x) {
  torch::Tensor y = c.forward(x);
  if (tl_macs) {
    const auto& w = c.weight;  // [out, in / groups, kh, kw]
    *tl_macs += y.numel() * w.size(1) * w.size(2) * w.size(3);
  }
  return y;
}
// Bilinear (align_corners = false) upsampling of x to the spatial size of `like` (a decoder's skip).
torch::Tensor UpsampleLike(const torch::Tensor& x, const torch::Tensor& like) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{like.size(2), like.size(3)})
                               .mode(torch::kBilinear)
                               .align_corners(false));
}
}  // namespace

int64_t CountMacs(const Net& net, int width, int height) {
  torch::NoGradGuard ng;
  const bool was_training = net->is_training();
  net->eval();
  int64_t macs = 0;
  tl_macs = &macs;
  try {
    const torch::Tensor rgb = torch::zeros({1, 3, height, width});
    const torch::Tensor depth = net->config().UsesDepthInput() ? torch::zeros({1, 2, height, width}) : torch::Tensor();
    net->forward(rgb, depth);
  } catch (...) {
    tl_macs = nullptr;
    throw;
  }
  tl_macs = nullptr;
  if (was_training) net->train();
  return macs;
}

ConvBnReluImpl::ConvBnReluImpl(int64_t in, int64_t out) {
  conv = register_module("conv", torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).padding(1).bias(false)));
  bn = register_module("bn", torch::nn::BatchNorm2d(out));
}

torch::Tensor ConvBnReluImpl::forward(const torch::Tensor& x) {
  if (folded_weight.defined() && !is_training()) {
    torch::Tensor y = torch::conv2d(x, folded_weight, folded_bias, /*stride=*/1, /*padding=*/1);
    if (tl_macs) *tl_macs += y.numel() * folded_weight.size(1) * folded_weight.size(2) * folded_weight.size(3);
    return torch::relu_(y);
  }
  return torch::relu(ApplyBatchNorm(*bn, Conv(*conv, x)));
}

void ConvBnReluImpl::FoldBatchNorm() {
  torch::NoGradGuard ng;
  const torch::Tensor scale = bn->weight / (bn->running_var + bn->options.eps()).sqrt();
  folded_weight = (conv->weight * scale.view({-1, 1, 1, 1})).contiguous();
  folded_bias = (bn->bias - bn->running_mean * scale).contiguous();
}

int FoldBatchNorm(const Net& net) {
  int n = 0;
  for (const auto& m : net->modules(/*include_self=*/false))
    if (auto* c = m->as<ConvBnReluImpl>()) {
      c->FoldBatchNorm();
      ++n;
    }
  net->PrepareFolded();
  return n;
}

VggBlockImpl::VggBlockImpl(int64_t in, int64_t out, int n) {
  for (int i = 0; i < n; ++i) layers.push_back(register_module("c" + std::to_string(i), ConvBnRelu(i == 0 ? in : out, out)));
}

torch::Tensor VggBlockImpl::forward(torch::Tensor x) {
  for (auto& l : layers) x = l(x);
  return x;
}

DecoderImpl::DecoderImpl(const std::vector<int64_t>& ch) {
  // Level i (0..3) takes the upsampled level i+1 output (ch[i+1] channels, or ch[4] for the
  // bottleneck) concatenated with the skip of level i (ch[i]).
  stages.resize(4, nullptr);
  for (int i = 3; i >= 0; --i)
    stages[i] = register_module("up" + std::to_string(i), VggBlock(ch[i + 1] + ch[i], ch[i], 2));
}

torch::Tensor DecoderImpl::forward(const std::vector<torch::Tensor>& skips) {
  torch::Tensor x = skips[4];
  for (int i = 3; i >= 0; --i) {
    x = stages[i](torch::cat({UpsampleLike(x, skips[i]), skips[i]}, 1));
  }
  return x;
}

std::vector<int64_t> MultiTaskNetImpl::LevelChannels(double width) {
  const int64_t base[5] = {64, 128, 256, 512, 512};
  std::vector<int64_t> out;
  for (int64_t b : base) out.push_back(std::max<int64_t>(4, int64_t(std::lround(b * width / 4.0)) * 4));
  return out;
}

NetImpl::NetImpl(const ModelConfig& config) : config_(config) { config_.Check(); }

std::pair<int64_t, int64_t> NetImpl::PadInputs(torch::Tensor* rgb, torch::Tensor* depth, int64_t m,
                                               bool needs_depth) const {
  const std::string& a = config_.arch;
  GEOSEM_CHECK(rgb->defined() && rgb->dim() == 4 && rgb->size(1) == 3, a, ": rgb must be [B,3,H,W]");
  const int64_t h = rgb->size(2), w = rgb->size(3);
  GEOSEM_CHECK(h >= 1 && w >= 1, a, ": empty input");
  if (needs_depth) {
    GEOSEM_CHECK(depth->defined() && depth->dim() == 4 && depth->size(1) == 2, a, ": depth must be [B,2,H,W]");
    GEOSEM_CHECK(depth->size(2) == h && depth->size(3) == w, a, ": rgb and depth sizes differ");
  }
  *rgb = PadToMultiple(*rgb, m);
  if (needs_depth) *depth = PadToMultiple(*depth, m);
  return {h, w};
}

torch::Tensor PadToMultiple(const torch::Tensor& t, int64_t m) {
  const int64_t h = t.size(2), w = t.size(3), ph = (m - h % m) % m, pw = (m - w % m) % m;
  if (!ph && !pw) return t;
  // Replicate padding needs the padded size <= 2x the input in LibTorch; small images use zeros.
  auto opt = F::PadFuncOptions({0, pw, 0, ph});
  if (ph < h && pw < w) opt.mode(torch::kReplicate);
  return F::pad(t, opt);
}

void NetImpl::CropOutputs(NetOutput* out, int64_t h, int64_t w) {
  if (out->logits.defined() && (out->logits.size(2) != h || out->logits.size(3) != w))
    out->logits = out->logits.slice(2, 0, h).slice(3, 0, w);
  if (out->depth_head.defined() && (out->depth_head.size(2) != h || out->depth_head.size(3) != w))
    out->depth_head = out->depth_head.slice(2, 0, h).slice(3, 0, w);
  if (out->log_b.defined() && (out->log_b.size(2) != h || out->log_b.size(3) != w))
    out->log_b = out->log_b.slice(2, 0, h).slice(3, 0, w);
}

Net MakeNet(const ModelConfig& config) {
  config.Check();
  if (config.arch == "multitask") return std::make_shared<MultiTaskNetImpl>(config);
  if (config.arch == "unet") return std::make_shared<UNetImpl>(config);
  if (config.arch == "fusenet") return std::make_shared<FuseNetImpl>(config, false);
  if (config.arch == "fusenet-d") return std::make_shared<FuseNetImpl>(config, true);
  if (config.arch == "d3net") return std::make_shared<D3NetImpl>(config);
  Fail("model arch '", config.arch, "' is not built by this geosem");
}

namespace {
std::vector<std::string> Names(const std::string& prefix, int n) {
  std::vector<std::string> v;
  for (int i = 0; i < n; ++i) v.push_back(prefix + std::to_string(i));
  return v;
}
std::vector<std::string> Cat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}
// "Trust the input" start of a depth head: zero correction, outright prediction of 3 m.
void InitDepthHead(torch::nn::Conv2d& head) {
  torch::NoGradGuard ng;
  head->weight.mul_(0.01);
  head->bias.zero_();
}
}  // namespace

MultiTaskNetImpl::MultiTaskNetImpl(const ModelConfig& config) : NetImpl(config) {
  GEOSEM_CHECK(config_.arch == "multitask", "model architecture '", config_.arch, "' is not built by MultiTaskNet");
  const auto ch = LevelChannels(config_.width);
  const int reps[5] = {2, 2, 3, 3, 3};
  for (int i = 0; i < 5; ++i) {
    rgb_blocks_.push_back(register_module("rgb" + std::to_string(i), VggBlock(i == 0 ? 3 : ch[i - 1], ch[i], reps[i])));
    depth_blocks_.push_back(register_module("dep" + std::to_string(i), VggBlock(i == 0 ? 2 : ch[i - 1], ch[i], reps[i])));
  }
  sem_decoder_ = register_module("sem_dec", Decoder(ch));
  depth_decoder_ = register_module("depth_dec", Decoder(ch));
  sem_head_ = register_module("sem_head", torch::nn::Conv2d(torch::nn::Conv2dOptions(ch[0], config_.num_classes, 1)));
  depth_head_ = register_module("depth_head", torch::nn::Conv2d(torch::nn::Conv2dOptions(ch[0], 2, 1)));
  InitDepthHead(depth_head_);
  if (config_.uncertainty) {
    const int k = config_.uncertainty_kernel;
    unc_conv_ = register_module("unc_conv", torch::nn::Conv2d(torch::nn::Conv2dOptions(2 * ch[0] + 4, ch[0], k).padding(k / 2)));
    unc_out_ = register_module("unc_out", torch::nn::Conv2d(torch::nn::Conv2dOptions(ch[0], 1, 1)));
    // Start near a 2 % depth error everywhere (log 0.02), so the first steps fit the scale.
    torch::NoGradGuard ng;
    unc_out_->weight.mul_(0.01);
    unc_out_->bias.fill_(std::log(0.02));
  }
}

std::vector<std::pair<std::string, std::vector<std::string>>> MultiTaskNetImpl::Parts() const {
  std::vector<std::pair<std::string, std::vector<std::string>>> parts = {
      {"encoder", Cat(Names("rgb", 5), Names("dep", 5))},
      {"semantics", {"sem_dec", "sem_head"}},
      {"depth", {"depth_dec", "depth_head"}}};
  if (config_.uncertainty) parts.push_back({"uncertainty", {"unc_conv", "unc_out"}});
  return parts;
}

NetOutput MultiTaskNetImpl::forward(const torch::Tensor& rgb_in, const torch::Tensor& depth_in) {
  torch::Tensor rgb = rgb_in, depth = depth_in;
  const auto [h, w] = PadInputs(&rgb, &depth, 16, true);  // four poolings
  const bool channels_last = is_training() ? channels_last_training_ : channels_last_;  // one switch per mode
  if (channels_last) {  // the layout propagates through every layer, the concatenations included
    rgb = rgb.contiguous(at::MemoryFormat::ChannelsLast);
    depth = depth.contiguous(at::MemoryFormat::ChannelsLast);
  }
  const torch::Tensor depth_padded = depth;                // the uncertainty head sees the input too
  std::vector<torch::Tensor> skips;
  for (int i = 0; i < 5; ++i) {
    rgb = rgb_blocks_[i](rgb);
    depth = depth_blocks_[i](depth);
    rgb = rgb + depth;  // FuseNet: depth features are added into the RGB branch
    skips.push_back(rgb);
    if (i < 4) {
      rgb = F::max_pool2d(rgb, F::MaxPool2dFuncOptions(2));
      depth = F::max_pool2d(depth, F::MaxPool2dFuncOptions(2));
    }
  }
  NetOutput out;
  torch::Tensor sem_features, depth_features;
  if (paired_.ready && paired_on_ && !is_training() && !tl_macs) {
    std::tie(sem_features, depth_features) = ForwardPairedDecoders(skips);
  } else {
    sem_features = sem_decoder_(skips);
    depth_features = depth_decoder_(skips);
  }
  out.logits = Conv(*sem_head_, sem_features);
  out.depth_head = Conv(*depth_head_, depth_features);
  if (uncertainty_outputs())
    out.log_b = UncertaintyHead(depth_features, sem_features, depth_padded, out.depth_head, channels_last);
  if (channels_last) {
    out.logits = out.logits.contiguous();
    out.depth_head = out.depth_head.contiguous();
    if (out.log_b.defined()) out.log_b = out.log_b.contiguous();
  }
  CropOutputs(&out, h, w);
  return out;
}

torch::Tensor MultiTaskNetImpl::UncertaintyHead(const torch::Tensor& depth_features, const torch::Tensor& sem_features,
                                               const torch::Tensor& depth_padded, const torch::Tensor& depth_head,
                                               bool channels_last) {
  GEOSEM_CHECK(config_.HasUncertainty(), config_.arch, ": the model has no uncertainty head");
  torch::Tensor hidden;
  if (is_training() || tl_macs || channels_last) {
    const torch::Tensor x = torch::cat({depth_features, sem_features, depth_padded, depth_head}, 1);
    hidden = Conv(*unc_conv_, x);
  } else {
    // Inference: the convolution over the concatenation as the sum of one per part (the same
    // sum of products), which skips copying the 36-channel full-resolution concatenation and
    // runs oneDNN's faster 16-channel kernels: 2.2 instead of 3.4 ms here (docs/net.md).
    const torch::Tensor& wt = unc_conv_->weight;
    const int64_t c0 = depth_features.size(1), k = wt.size(3);
    auto part = [&](const torch::Tensor& in, int64_t from, int64_t n, bool bias) {
      return torch::conv2d(in, wt.slice(1, from, from + n).contiguous(), bias ? unc_conv_->bias : torch::Tensor(),
                           /*stride=*/1, /*padding=*/k / 2);
    };
    hidden = part(depth_features, 0, c0, true);
    hidden.add_(part(sem_features, c0, c0, false));
    hidden.add_(part(torch::cat({depth_padded, depth_head}, 1), 2 * c0, 4, false));
  }
  return Conv(*unc_out_, torch::relu_(hidden)).clamp(kLogBMin, kLogBMax);
}

void MultiTaskNetImpl::PrepareFolded() {
  torch::NoGradGuard ng;
  paired_ = PairedDecoders();
  const auto first = [](Decoder& d, int i) -> ConvBnReluImpl& { return *d->stages[i]->layers[0]; };
  for (int i = 0; i < 4; ++i)
    if (!first(sem_decoder_, i).folded_weight.defined() || !first(depth_decoder_, i).folded_weight.defined()) return;
  ConvBnReluImpl &s3 = first(sem_decoder_, 3), &d3 = first(depth_decoder_, 3);
  paired_.w3 = torch::cat({s3.folded_weight, d3.folded_weight}, 0).contiguous();
  paired_.b3 = torch::cat({s3.folded_bias, d3.folded_bias}, 0).contiguous();
  for (int i = 0; i < 3; ++i) {
    ConvBnReluImpl &a = first(sem_decoder_, i), &b = first(depth_decoder_, i);
    const int64_t c_up = a.folded_weight.size(1) - a.folded_weight.size(0);  // inputs: up (c[i+1]), then skip (c[i])
    paired_.wx_sem[i] = a.folded_weight.slice(1, 0, c_up).contiguous();
    paired_.wx_dep[i] = b.folded_weight.slice(1, 0, c_up).contiguous();
    paired_.ws[i] = torch::cat({a.folded_weight.slice(1, c_up), b.folded_weight.slice(1, c_up)}, 0).contiguous();
    paired_.bs[i] = torch::cat({a.folded_bias, b.folded_bias}, 0).contiguous();
  }
  paired_.ready = true;
}

std::pair<torch::Tensor, torch::Tensor> MultiTaskNetImpl::ForwardPairedDecoders(const std::vector<torch::Tensor>& skips) {
  const auto second = [](Decoder& d, int i, const torch::Tensor& x) { return d->stages[i]->layers[1](x); };
  // Stage 3: both decoders upsample the bottleneck and read skip 3: one convolution for both.
  torch::Tensor h = torch::conv2d(torch::cat({UpsampleLike(skips[4], skips[3]), skips[3]}, 1), paired_.w3, paired_.b3,
                                  /*stride=*/1, /*padding=*/1);
  h.relu_();
  const int64_t c3 = h.size(1) / 2;
  torch::Tensor xs = second(sem_decoder_, 3, h.slice(1, 0, c3)), xd = second(depth_decoder_, 3, h.slice(1, c3));
  for (int i = 2; i >= 0; --i) {
    const torch::Tensor sk = torch::conv2d(skips[i], paired_.ws[i], paired_.bs[i], /*stride=*/1, /*padding=*/1);
    const int64_t c = sk.size(1) / 2;
    torch::Tensor a = torch::conv2d(UpsampleLike(xs, skips[i]), paired_.wx_sem[i], {}, /*stride=*/1, /*padding=*/1);
    torch::Tensor b = torch::conv2d(UpsampleLike(xd, skips[i]), paired_.wx_dep[i], {}, /*stride=*/1, /*padding=*/1);
    xs = second(sem_decoder_, i, a.add_(sk.slice(1, 0, c)).relu_());
    xd = second(depth_decoder_, i, b.add_(sk.slice(1, c)).relu_());
  }
  return {xs, xd};
}

// ---- U-Net

std::vector<int64_t> UNetImpl::LevelChannels(double width) {
  const int64_t base[5] = {64, 128, 256, 512, 1024};
  std::vector<int64_t> out;
  for (int64_t b : base) out.push_back(std::max<int64_t>(4, int64_t(std::lround(b * width / 4.0)) * 4));
  return out;
}

UNetImpl::UNetImpl(const ModelConfig& config) : NetImpl(config) {
  GEOSEM_CHECK(config_.arch == "unet", "model architecture '", config_.arch, "' is not built by UNet");
  const auto ch = LevelChannels(config_.width);
  for (int i = 0; i < 5; ++i) enc_.push_back(register_module("enc" + std::to_string(i), VggBlock(i == 0 ? 3 : ch[i - 1], ch[i], 2)));
  dec_ = register_module("dec", Decoder(ch));
  head_ = register_module("sem_head", torch::nn::Conv2d(torch::nn::Conv2dOptions(ch[0], config_.num_classes, 1)));
}

std::vector<std::pair<std::string, std::vector<std::string>>> UNetImpl::Parts() const {
  return {{"encoder", Names("enc", 5)}, {"semantics", {"dec", "sem_head"}}};
}

NetOutput UNetImpl::forward(const torch::Tensor& rgb_in, const torch::Tensor& depth_in) {
  torch::Tensor rgb = rgb_in, depth;
  const auto [h, w] = PadInputs(&rgb, &depth, 16, false);
  std::vector<torch::Tensor> skips;
  for (int i = 0; i < 5; ++i) {
    rgb = enc_[i](rgb);
    skips.push_back(rgb);
    if (i < 4) rgb = F::max_pool2d(rgb, F::MaxPool2dFuncOptions(2));
  }
  NetOutput out;
  out.logits = Conv(*head_, dec_(skips));
  CropOutputs(&out, h, w);
  return out;
}

// ---- FuseNet (SegNet decoder)

SegNetStageImpl::SegNetStageImpl(int64_t in, int64_t out, int n) {
  for (int i = 0; i < n; ++i)
    layers.push_back(register_module("c" + std::to_string(i), ConvBnRelu(in, i + 1 == n ? out : in)));
}

torch::Tensor SegNetStageImpl::forward(torch::Tensor x) {
  for (auto& l : layers) x = l(x);
  return x;
}

FuseNetImpl::FuseNetImpl(const ModelConfig& config, bool depth_output) : NetImpl(config), depth_output_(depth_output) {
  GEOSEM_CHECK(config_.arch == (depth_output ? "fusenet-d" : "fusenet"), "model architecture '", config_.arch,
               "' is not built by FuseNet", depth_output ? "-D" : "");
  const auto ch = MultiTaskNetImpl::LevelChannels(config_.width);
  const int reps[5] = {2, 2, 3, 3, 3};
  for (int i = 0; i < 5; ++i) {
    rgb_blocks_.push_back(register_module("rgb" + std::to_string(i), VggBlock(i == 0 ? 3 : ch[i - 1], ch[i], reps[i])));
    depth_blocks_.push_back(register_module("dep" + std::to_string(i), VggBlock(i == 0 ? 2 : ch[i - 1], ch[i], reps[i])));
  }
  // Mirrored: level i's stage works at ch[i] and ends at the channels of level i - 1.
  dec_.resize(5, nullptr);
  for (int i = 4; i >= 0; --i)
    dec_[i] = register_module("dec" + std::to_string(i), SegNetStage(ch[i], i > 0 ? ch[i - 1] : ch[0], reps[i]));
  head_ = register_module(depth_output ? "depth_head" : "sem_head",
                          torch::nn::Conv2d(torch::nn::Conv2dOptions(ch[0], depth_output ? 2 : config_.num_classes, 1)));
  if (depth_output) InitDepthHead(head_);
}

std::vector<std::pair<std::string, std::vector<std::string>>> FuseNetImpl::Parts() const {
  std::vector<std::string> dec = Names("dec", 5);
  dec.push_back(depth_output_ ? "depth_head" : "sem_head");
  return {{"encoder", Cat(Names("rgb", 5), Names("dep", 5))}, {depth_output_ ? "depth" : "semantics", dec}};
}

NetOutput FuseNetImpl::forward(const torch::Tensor& rgb_in, const torch::Tensor& depth_in) {
  torch::Tensor rgb = rgb_in, depth = depth_in;
  const auto [h, w] = PadInputs(&rgb, &depth, 32, true);  // five poolings
  std::vector<torch::Tensor> indices;
  for (int i = 0; i < 5; ++i) {
    rgb = rgb_blocks_[i](rgb);
    depth = depth_blocks_[i](depth);
    rgb = rgb + depth;
    auto [pooled, idx] = F::max_pool2d_with_indices(rgb, F::MaxPool2dFuncOptions(2));
    rgb = pooled;
    indices.push_back(idx);
    if (i < 4) depth = F::max_pool2d(depth, F::MaxPool2dFuncOptions(2));
  }
  torch::Tensor x = rgb;
  for (int i = 4; i >= 0; --i) {
    x = F::max_unpool2d(x, indices[i], F::MaxUnpool2dFuncOptions(2));  // sizes are even: padded to 32
    x = dec_[i](x);
  }
  NetOutput out;
  if (depth_output_) out.depth_head = Conv(*head_, x);
  else out.logits = Conv(*head_, x);
  CropOutputs(&out, h, w);
  return out;
}

// ---- D3-Net (DenseNet encoder, U-Net decoder)

DenseLayerImpl::DenseLayerImpl(int64_t in, int64_t k) {
  bn1 = register_module("bn1", torch::nn::BatchNorm2d(in));
  conv1 = register_module("conv1", torch::nn::Conv2d(torch::nn::Conv2dOptions(in, 4 * k, 1).bias(false)));
  bn2 = register_module("bn2", torch::nn::BatchNorm2d(4 * k));
  conv2 = register_module("conv2", torch::nn::Conv2d(torch::nn::Conv2dOptions(4 * k, k, 3).padding(1).bias(false)));
}

torch::Tensor DenseLayerImpl::forward(const torch::Tensor& x) {
  const torch::Tensor y = Conv(*conv2, torch::relu(ApplyBatchNorm(*bn2, Conv(*conv1, torch::relu(ApplyBatchNorm(*bn1, x))))));
  return torch::cat({x, y}, 1);
}

D3NetImpl::D3NetImpl(const ModelConfig& config) : NetImpl(config) {
  GEOSEM_CHECK(config_.arch == "d3net", "model architecture '", config_.arch, "' is not built by D3Net");
  const int64_t k = std::max<int64_t>(4, std::lround(32 * config_.width));
  const int64_t c0 = 2 * k;
  stem_conv_ = register_module("stem_conv", torch::nn::Conv2d(torch::nn::Conv2dOptions(3, c0, 7).stride(2).padding(3).bias(false)));
  stem_bn_ = register_module("stem_bn", torch::nn::BatchNorm2d(c0));
  const int layers[4] = {6, 12, 24, 16};
  std::vector<int64_t> skip_ch = {c0};  // 1/2, 1/4, 1/8, 1/16; then the 1/32 bottleneck
  int64_t c = c0;
  for (int b = 0; b < 4; ++b) {
    std::vector<DenseLayer> block;
    for (int l = 0; l < layers[b]; ++l) {
      block.push_back(register_module("block" + std::to_string(b) + "_" + std::to_string(l), DenseLayer(c, k)));
      c += k;
    }
    blocks_.push_back(block);
    skip_ch.push_back(c);
    if (b < 3) {
      const int64_t t = c / 2;
      trans_.push_back(register_module(
          "trans" + std::to_string(b),
          torch::nn::Sequential(torch::nn::BatchNorm2d(c), torch::nn::ReLU(),
                                torch::nn::Conv2d(torch::nn::Conv2dOptions(c, t, 1).bias(false)),
                                torch::nn::AvgPool2d(torch::nn::AvgPool2dOptions(2)))));
      c = t;
    }
  }
  final_bn_ = register_module("final_bn", torch::nn::BatchNorm2d(c));
  // Decoder: level i (0 = 1/2 .. 3 = 1/16) from the level above (or the 1/32 bottleneck) + skip i.
  // skip_ch = {c0 (1/2), block0 (1/4), block1 (1/8), block2 (1/16), block3 (1/32)}.
  const std::vector<int64_t> dch = {c0, std::max<int64_t>(c0, skip_ch[1] / 2), skip_ch[2] / 2, skip_ch[3] / 2};
  up_.resize(4, nullptr);
  for (int i = 3; i >= 0; --i) {
    const int64_t in = i == 3 ? skip_ch[4] : dch[i + 1];
    up_[i] = register_module("up" + std::to_string(i), VggBlock(in + skip_ch[i], dch[i], 2));
  }
  full_ = register_module("up_full", VggBlock(dch[0], dch[0], 1));
  head_ = register_module("depth_head", torch::nn::Conv2d(torch::nn::Conv2dOptions(dch[0], 2, 1)));
  InitDepthHead(head_);
}

std::vector<std::pair<std::string, std::vector<std::string>>> D3NetImpl::Parts() const {
  std::vector<std::string> enc = {"stem_conv", "stem_bn", "final_bn"};
  const int layers[4] = {6, 12, 24, 16};
  for (int b = 0; b < 4; ++b)
    for (int l = 0; l < layers[b]; ++l) enc.push_back("block" + std::to_string(b) + "_" + std::to_string(l));
  enc = Cat(enc, Names("trans", 3));
  return {{"encoder", enc}, {"depth", Cat(Names("up", 4), {"up_full", "depth_head"})}};
}

NetOutput D3NetImpl::forward(const torch::Tensor& rgb_in, const torch::Tensor& depth_in) {
  torch::Tensor x = rgb_in, depth;
  const auto [h, w] = PadInputs(&x, &depth, 32, false);
  std::vector<torch::Tensor> skips;
  x = torch::relu(ApplyBatchNorm(*stem_bn_, Conv(*stem_conv_, x)));  // 1/2
  skips.push_back(x);
  x = F::max_pool2d(x, F::MaxPool2dFuncOptions(3).stride(2).padding(1));  // 1/4
  for (int b = 0; b < 4; ++b) {
    for (auto& l : blocks_[b]) x = l(x);
    if (b < 3) {
      skips.push_back(x);
      // trans = BatchNorm, ReLU, 1x1 conv, 2x2 average pool (a Sequential: its parameter names)
      auto& t = trans_[b];
      x = ApplyBatchNorm(*t->ptr(0)->as<torch::nn::BatchNorm2dImpl>(), x);
      for (auto it = t->begin() + 1; it != t->end(); ++it) {
        auto* conv = it->ptr()->as<torch::nn::Conv2dImpl>();
        x = conv ? Conv(*conv, x) : it->forward(x);
      }
    }
  }
  x = torch::relu(ApplyBatchNorm(*final_bn_, x));  // 1/32
  for (int i = 3; i >= 0; --i) {
    x = up_[i](torch::cat({UpsampleLike(x, skips[i]), skips[i]}, 1));
  }
  x = F::interpolate(x, F::InterpolateFuncOptions()
                            .size(std::vector<int64_t>{x.size(2) * 2, x.size(3) * 2})
                            .mode(torch::kBilinear)
                            .align_corners(false));
  NetOutput out;
  out.depth_head = Conv(*head_, full_(x));
  CropOutputs(&out, h, w);
  return out;
}

torch::Tensor ComposeLambda(const torch::Tensor& raw_lambda, const torch::Tensor& mask, const torch::Tensor& head,
                            bool residual, const torch::Tensor& fill_lambda) {
  const torch::Tensor c = head.slice(1, 0, 1);
  const torch::Tensor p = head.slice(1, 1, 2);
  if (!residual) return p + kLambdaCenter;
  const torch::Tensor hole = fill_lambda.defined() ? fill_lambda + p : p + kLambdaCenter;
  return torch::where(mask > 0.5f, raw_lambda + c, hole);
}

torch::Tensor RgbToTensor(const uint8_t* rgb, int width, int height) {
  torch::Tensor t = torch::from_blob(const_cast<uint8_t*>(rgb), {height, width, 3}, torch::kUInt8)
                        .permute({2, 0, 1})
                        .to(torch::kFloat32)
                        .div_(255.0f);
  static const float mean[3] = {0.485f, 0.456f, 0.406f}, stdv[3] = {0.229f, 0.224f, 0.225f};
  for (int c = 0; c < 3; ++c) t[c].sub_(mean[c]).div_(stdv[c]);
  return t.contiguous();
}

torch::Tensor EncodeDepthInput(const torch::Tensor& raw_lambda, const torch::Tensor& mask,
                               const torch::Tensor& fill_lambda) {
  if (fill_lambda.defined()) return torch::cat({fill_lambda - kLambdaCenter, mask}, 0);
  return torch::cat({(raw_lambda - kLambdaCenter) * mask, mask}, 0);
}

int64_t CountParameters(torch::nn::Module& m) {
  int64_t n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

}  // namespace geosem::net
