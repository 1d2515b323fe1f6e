#include "geosem/net/model.h"

#include <algorithm>
#include <cmath>

#include "geosem/core/error.h"

namespace geosem::net {

namespace F = torch::nn::functional;

ConvBnReluImpl::ConvBnReluImpl(int64_t in, int64_t out) {
  conv = register_module("conv", torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).padding(1).bias(false)));
  bn = register_module("bn", torch::nn::BatchNorm2d(out));
}

torch::Tensor ConvBnReluImpl::forward(const torch::Tensor& x) { return torch::relu(bn(conv(x))); }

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
    const auto& s = skips[i];
    x = F::interpolate(x, F::InterpolateFuncOptions()
                              .size(std::vector<int64_t>{s.size(2), s.size(3)})
                              .mode(torch::kBilinear)
                              .align_corners(false));
    x = stages[i](torch::cat({x, s}, 1));
  }
  return x;
}

std::vector<int64_t> MultiTaskNetImpl::LevelChannels(double width) {
  const int64_t base[5] = {64, 128, 256, 512, 512};
  std::vector<int64_t> out;
  for (int64_t b : base) out.push_back(std::max<int64_t>(4, int64_t(std::lround(b * width / 4.0)) * 4));
  return out;
}

MultiTaskNetImpl::MultiTaskNetImpl(const ModelConfig& config) : config_(config) {
  config_.Check();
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
  // Start from "trust stereo": zero correction, and an outright prediction of 3 m (p = 0).
  torch::NoGradGuard ng;
  depth_head_->weight.mul_(0.01);
  depth_head_->bias.zero_();
}

NetOutput MultiTaskNetImpl::forward(const torch::Tensor& rgb_in, const torch::Tensor& depth_in) {
  GEOSEM_CHECK(rgb_in.dim() == 4 && rgb_in.size(1) == 3, "MultiTaskNet: rgb must be [B,3,H,W]");
  GEOSEM_CHECK(depth_in.dim() == 4 && depth_in.size(1) == 2, "MultiTaskNet: depth must be [B,2,H,W]");
  GEOSEM_CHECK(rgb_in.size(2) == depth_in.size(2) && rgb_in.size(3) == depth_in.size(3),
               "MultiTaskNet: rgb and depth sizes differ");
  const int64_t h = rgb_in.size(2), w = rgb_in.size(3);
  GEOSEM_CHECK(h >= 1 && w >= 1, "MultiTaskNet: empty input");
  // Pad to a multiple of 16 (four poolings), replicate borders; crop the outputs back.
  const int64_t ph = (16 - h % 16) % 16, pw = (16 - w % 16) % 16;
  torch::Tensor rgb = rgb_in, depth = depth_in;
  if (ph || pw) {
    // Replicate padding needs the padded size <= 2x the input in LibTorch; small images use zeros.
    const bool replicate = ph < h && pw < w;
    auto opt = F::PadFuncOptions({0, pw, 0, ph});
    if (replicate) opt.mode(torch::kReplicate);
    rgb = F::pad(rgb, opt);
    depth = F::pad(depth, opt);
  }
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
  out.logits = sem_head_(sem_decoder_(skips));
  out.depth_head = depth_head_(depth_decoder_(skips));
  if (ph || pw) {
    out.logits = out.logits.slice(2, 0, h).slice(3, 0, w);
    out.depth_head = out.depth_head.slice(2, 0, h).slice(3, 0, w);
  }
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
