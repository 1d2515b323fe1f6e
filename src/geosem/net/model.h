// The multi-task network (LibTorch; internal to net/ — include it only from net/ sources and
// tests). See docs/net.md for the architecture, the depth coding and the measured numbers.
//
//   RGB [B,3,H,W] --VGG blocks (2,2,3,3,3 convs, BN, ReLU)--+--> fused skips --> semantic decoder -> logits [B,C,H,W]
//   depth [B,2,H,W] --same blocks, added into RGB each block--+               \-> depth decoder    -> [B,2,H,W]
//
// Depth is coded as log inverse depth  lambda = ln(1 m / z)  (so a fixed scale of 1 m, and an
// error of 0.01 in lambda is a 1 % relative depth error). lambda_fill is the raw depth with its
// holes filled by the KITTI background interpolation (core/depth_fill.h; kLambdaCenter = 3 m
// where the raw depth is empty). The depth input is two channels: lambda_fill - kLambdaCenter
// (hole_prior; else mask * (lambda_raw - kLambdaCenter)) and the validity mask. The depth decoder
// returns two channels, a correction c and a hole prediction p; the refined depth is
//   lambda = lambda_raw + c                      where the raw depth is valid   (residual head)
//   lambda = lambda_fill + p                     in its holes (hole_prior; else kLambdaCenter + p)
//   lambda = kLambdaCenter + p                   everywhere in the non-residual ablation
// so where stereo is valid the network only corrects it, a zero correction returns the raw depth
// exactly, and a zero head returns the background-filled raw depth. H and W need not be multiples of 16: inputs are padded (replicate) and outputs
// cropped.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "geosem/net/model_file.h"

namespace geosem::net {

// lambda of 3 m: the depth input is centred there.
inline constexpr double kLambdaCenter = -1.0986122886681098;  // ln(1/3)

struct ConvBnReluImpl : torch::nn::Module {
  ConvBnReluImpl(int64_t in, int64_t out);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
};
TORCH_MODULE(ConvBnRelu);

// `n` ConvBnRelu layers in -> out -> out ...
struct VggBlockImpl : torch::nn::Module {
  VggBlockImpl(int64_t in, int64_t out, int n);
  torch::Tensor forward(torch::Tensor x);
  std::vector<ConvBnRelu> layers;
};
TORCH_MODULE(VggBlock);

// U-Net decoder over the 5 encoder levels: from the deepest (1/16) up to full resolution, each
// stage = bilinear x2 upsampling, concatenation with the skip, two ConvBnRelu.
struct DecoderImpl : torch::nn::Module {
  explicit DecoderImpl(const std::vector<int64_t>& channels);
  torch::Tensor forward(const std::vector<torch::Tensor>& skips);
  std::vector<VggBlock> stages;  // stages[i] produces level i (0 = full resolution)
};
TORCH_MODULE(Decoder);

struct NetOutput {
  torch::Tensor logits;      // [B, num_classes, H, W]; channel c = class id c + 1
  torch::Tensor depth_head;  // [B, 2, H, W]: correction c, outright p (see the header comment)
};

class MultiTaskNetImpl : public torch::nn::Module {
 public:
  explicit MultiTaskNetImpl(const ModelConfig& config);
  // rgb: [B,3,H,W] normalised (NormalizeRgb); depth: [B,2,H,W] (EncodeDepthInput).
  NetOutput forward(const torch::Tensor& rgb, const torch::Tensor& depth);
  const ModelConfig& config() const { return config_; }
  // Channels of the five encoder levels for this width.
  static std::vector<int64_t> LevelChannels(double width);

 private:
  ModelConfig config_;
  std::vector<VggBlock> rgb_blocks_, depth_blocks_;
  Decoder sem_decoder_{nullptr}, depth_decoder_{nullptr};
  torch::nn::Conv2d sem_head_{nullptr}, depth_head_{nullptr};
};
TORCH_MODULE(MultiTaskNet);

// Refined lambda [B,1,H,W] from the raw lambda and mask [B,1,H,W] and the head [B,2,H,W].
// `fill_lambda` [B,1,H,W] is the hole prior (undefined: kLambdaCenter).
torch::Tensor ComposeLambda(const torch::Tensor& raw_lambda, const torch::Tensor& mask, const torch::Tensor& head,
                            bool residual, const torch::Tensor& fill_lambda = {});

// Tensor helpers shared by training and inference.
// RGB bytes (HWC) -> [3,H,W] float, ImageNet mean/std normalised.
torch::Tensor RgbToTensor(const uint8_t* rgb, int width, int height);
// Raw lambda, mask and filled lambda [1,H,W] -> the network's depth input [2,H,W] (`fill_lambda`
// undefined: the no-hole-prior coding).
torch::Tensor EncodeDepthInput(const torch::Tensor& raw_lambda, const torch::Tensor& mask,
                               const torch::Tensor& fill_lambda = {});

// Parameter + buffer count / bytes.
int64_t CountParameters(torch::nn::Module& m);

}  // namespace geosem::net
