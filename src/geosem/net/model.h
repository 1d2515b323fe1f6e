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

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "geosem/net/model_file.h"

namespace geosem::net {

// lambda of 3 m: the depth input is centred there.
inline constexpr double kLambdaCenter = -1.0986122886681098;  // ln(1/3)

struct ConvBnReluImpl : torch::nn::Module {
  ConvBnReluImpl(int64_t in, int64_t out);
  torch::Tensor forward(const torch::Tensor& x);
  // Inference only: BatchNorm's running statistics folded into a copy of the convolution
  // (w' = w * gamma / sqrt(var + eps), b' = beta - mean * gamma / sqrt(var + eps)), used while the
  // layer is in eval mode. The registered weights stay as they are, so a saved model is unchanged.
  void FoldBatchNorm();
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
  torch::Tensor folded_weight, folded_bias;  // undefined until FoldBatchNorm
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
  torch::Tensor logits;      // [B, num_classes, H, W]; channel c = class id c + 1 (undefined: no semantics)
  torch::Tensor depth_head;  // [B, 2, H, W]: correction c, outright p (see the header comment; undefined: no depth)
  torch::Tensor log_b;       // [B, 1, H, W]: log of the Laplace scale of lambda, i.e. of the expected
                             // |lambda error| (ModelConfig::uncertainty; undefined without the head)
};

// Bounds of log_b (a 0.0001 .. 2.7 expected |lambda error|): the head's output is clamped there so
// that the likelihood cannot run away on a pixel it fits exactly.
inline constexpr double kLogBMin = -9.2, kLogBMax = 1.0;

// Every architecture behind ModelConfig::arch (docs/baselines.md). One interface, so training,
// model files and the predictor handle all of them the same way:
//   multitask  RGB + depth -> semantics + depth (the paper's network, MultiTaskNet)
//   unet       RGB -> semantics (U-Net: 5 levels of 2 conv, skips into a bilinear-upsampling decoder)
//   fusenet    RGB + depth -> semantics (FuseNet: the two-branch VGG encoder with depth added into
//              RGB after each block, 5 poolings, SegNet decoder: max-unpooling with the RGB
//              branch's pooling indices, no skip connections)
//   fusenet-d  the same network with the 2-channel depth head instead of the class logits
//   d3net      RGB -> depth (D3-Net: DenseNet-121-style encoder, U-Net decoder; monocular, the
//              depth head predicts lambda outright: residual must be false)
// forward(rgb, depth) takes both tensors for every arch; RGB-only archs ignore `depth` (it may be
// undefined).
class NetImpl : public torch::nn::Module {
 public:
  explicit NetImpl(const ModelConfig& config);
  ~NetImpl() override = default;
  // rgb: [B,3,H,W] normalised (RgbToTensor); depth: [B,2,H,W] (EncodeDepthInput) or undefined
  // for archs that take no depth. Any H, W: inputs are padded and outputs cropped.
  virtual NetOutput forward(const torch::Tensor& rgb, const torch::Tensor& depth) = 0;
  const ModelConfig& config() const { return config_; }
  // The parts `geosem train --freeze` can name, each with the names of its direct child modules:
  // "encoder", "semantics" (decoder + head) and / or "depth" (decoder + head).
  virtual std::vector<std::pair<std::string, std::vector<std::string>>> Parts() const = 0;
  // Whether forward() runs the uncertainty head (a model that has one; NetOutput::log_b). On by
  // default (CountMacs counts it) and always in training mode; a predictor asked for no
  // uncertainty outputs turns it off, so the head costs nothing there.
  void set_uncertainty_outputs(bool on) { uncertainty_outputs_ = on; }
  bool uncertainty_outputs() const { return config_.HasUncertainty() && (uncertainty_outputs_ || is_training()); }
  // Whether forward() runs its convolutions on channels-last (NHWC) tensors: oneDNN's fast path
  // for this network's narrow full-resolution layers (docs/net.md, "Speed"; the multitask arch;
  // outputs come back in the standard layout either way). Off by default and never in training
  // mode; the predictor turns it on (PredictorOptions::channels_last).
  void set_channels_last(bool on) { channels_last_ = on; }
  bool channels_last() const { return channels_last_; }
  // The same in training mode (TrainOptions::channels_last; off by default): each switch holds
  // for its mode, so validating with a shared predictor changes nothing of training's.
  void set_channels_last_training(bool on) { channels_last_training_ = on; }
  // Called by FoldBatchNorm(net) once every layer is folded: an architecture may precompute
  // inference-only forms of its layers from the folded weights (the multitask network's paired
  // decoders). The registered weights are never changed.
  virtual void PrepareFolded() {}

 protected:
  // Checks the inputs, pads them to a multiple of `multiple` (replicate borders; zeros for tiny
  // images). Returns the original H, W.
  std::pair<int64_t, int64_t> PadInputs(torch::Tensor* rgb, torch::Tensor* depth, int64_t multiple,
                                        bool needs_depth) const;
  static void CropOutputs(NetOutput* out, int64_t h, int64_t w);
  ModelConfig config_;
  bool uncertainty_outputs_ = true;
  bool channels_last_ = false;
  bool channels_last_training_ = false;
};
using Net = std::shared_ptr<NetImpl>;

// The network of `config.arch` (config is checked; throws geosem::Error).
Net MakeNet(const ModelConfig& config);
// Multiply-accumulates of the network's convolutions on one width x height input (one forward
// pass of zeros; padding to the network's multiple included). The standard count: every output
// value of a convolution costs in/groups x kh x kw MACs; BatchNorm, ReLU, pooling, upsampling and
// additions are not counted (they are a few per value, against hundreds for a 3x3 convolution).
int64_t CountMacs(const Net& net, int width, int height);
// Folds every Conv-BatchNorm-ReLU layer of an inference network (ConvBnReluImpl::FoldBatchNorm;
// multitask, unet, fusenet; D3-Net's BatchNorm comes before its convolutions and stays). Returns
// the number of layers folded. Call after moving the network to its device; never on a network
// that is still being trained.
int FoldBatchNorm(const Net& net);

class MultiTaskNetImpl : public NetImpl {
 public:
  explicit MultiTaskNetImpl(const ModelConfig& config);
  NetOutput forward(const torch::Tensor& rgb, const torch::Tensor& depth) override;
  std::vector<std::pair<std::string, std::vector<std::string>>> Parts() const override;
  // Channels of the five encoder levels for this width.
  static std::vector<int64_t> LevelChannels(double width);
  // The two decoders read the same skips. At inference with folded BatchNorm they run paired
  // (docs/net.md, "Speed"): the deepest stage's first convolution of both as one (same input),
  // and every other stage's first convolution split by input, conv(cat(up(x), skip)) =
  // conv_x(up(x)) + conv_skip(skip), with both decoders' skip parts as one convolution and no
  // concatenation copied. The same sums of products, in another order.
  void PrepareFolded() override;
  void set_paired_decoders(bool on) { paired_on_ = on; }  // default on; off: the plain path (tests)
  // The uncertainty head alone (config.uncertainty): log b from the two decoders' features, the
  // padded depth input and the depth head, as forward() computes it (the int8 network's forward
  // returns the features and geosem runs this head in float: PredictorOptions::int8).
  torch::Tensor UncertaintyHead(const torch::Tensor& depth_features, const torch::Tensor& sem_features,
                                const torch::Tensor& depth_input, const torch::Tensor& depth_head, bool channels_last);

 private:
  struct PairedDecoders {
    torch::Tensor w3, b3;                 // stage 3, first layer: [2 c3, c4 + c3] (semantics, then depth)
    torch::Tensor wx_sem[3], wx_dep[3];   // stages 0-2, first layer: the upsampled part of each decoder
    torch::Tensor ws[3], bs[3];           // stages 0-2, first layer: both decoders' skip parts and biases
    bool ready = false;
  };
  std::pair<torch::Tensor, torch::Tensor> ForwardPairedDecoders(const std::vector<torch::Tensor>& skips);
  PairedDecoders paired_;
  bool paired_on_ = true;
  std::vector<VggBlock> rgb_blocks_, depth_blocks_;
  Decoder sem_decoder_{nullptr}, depth_decoder_{nullptr};
  torch::nn::Conv2d sem_head_{nullptr}, depth_head_{nullptr};
  // The uncertainty head (config.uncertainty): conv3x3 over [depth decoder features, semantic
  // decoder features, depth input, depth head] -> ReLU -> conv1x1 -> log_b.
  torch::nn::Conv2d unc_conv_{nullptr}, unc_out_{nullptr};
};
TORCH_MODULE(MultiTaskNet);

// [B,C,H,W] padded at the bottom and right to a multiple of m: replicated edges, or zeros where
// the image is too small for LibTorch's replicate mode (NetImpl::PadInputs; the int8 forward).
torch::Tensor PadToMultiple(const torch::Tensor& t, int64_t m);

// U-Net (Ronneberger et al. 2015) for RGB -> semantics: levels of 2 ConvBnRelu with
// 64-128-256-512-1024 x width channels, 4 max-poolings, the same decoder as the multi-task
// network's (bilinear x2 + concatenation with the skip + 2 ConvBnRelu).
class UNetImpl : public NetImpl {
 public:
  explicit UNetImpl(const ModelConfig& config);
  NetOutput forward(const torch::Tensor& rgb, const torch::Tensor& depth) override;
  std::vector<std::pair<std::string, std::vector<std::string>>> Parts() const override;
  static std::vector<int64_t> LevelChannels(double width);

 private:
  std::vector<VggBlock> enc_;
  Decoder dec_{nullptr};
  torch::nn::Conv2d head_{nullptr};
};

// SegNet decoder stage: max-unpooling (indices of the encoder's pooling), then `n` ConvBnRelu,
// the last one going to `out` channels.
struct SegNetStageImpl : torch::nn::Module {
  SegNetStageImpl(int64_t in, int64_t out, int n);
  torch::Tensor forward(torch::Tensor x);
  std::vector<ConvBnRelu> layers;
};
TORCH_MODULE(SegNetStage);

// FuseNet (Hazirbas et al. 2016): RGB and depth VGG-16 encoders (blocks of 2, 2, 3, 3, 3 convs),
// depth features added into the RGB branch after each block, 5 max-poolings; SegNet decoder
// without skip connections (mirrored blocks of 3, 3, 3, 2, 2 convs after unpooling with the RGB
// branch's indices). `depth_output` false: class logits (fusenet); true: the depth head
// (fusenet-d).
class FuseNetImpl : public NetImpl {
 public:
  FuseNetImpl(const ModelConfig& config, bool depth_output);
  NetOutput forward(const torch::Tensor& rgb, const torch::Tensor& depth) override;
  std::vector<std::pair<std::string, std::vector<std::string>>> Parts() const override;

 private:
  bool depth_output_;
  std::vector<VggBlock> rgb_blocks_, depth_blocks_;
  std::vector<SegNetStage> dec_;  // dec_[i] unpools to level i
  torch::nn::Conv2d head_{nullptr};
};

// DenseNet layer: BN-ReLU-conv1x1 (4k) - BN-ReLU-conv3x3 (k); its output is concatenated to its input.
struct DenseLayerImpl : torch::nn::Module {
  DenseLayerImpl(int64_t in, int64_t growth);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
};
TORCH_MODULE(DenseLayer);

// D3-Net (Carvalho et al. 2018) for RGB -> depth: DenseNet-121 encoder (stem conv7x7/2 + max-pool,
// dense blocks of 6, 12, 24, 16 layers with growth k = 32 x width, transitions BN-ReLU-conv1x1
// halving the channels + 2x2 average pooling) and a U-Net decoder over its 1/2 .. 1/32 features,
// then x2 to full resolution. Monocular: the depth input is ignored; the head predicts lambda
// outright (ModelConfig::residual = false).
class D3NetImpl : public NetImpl {
 public:
  explicit D3NetImpl(const ModelConfig& config);
  NetOutput forward(const torch::Tensor& rgb, const torch::Tensor& depth) override;
  std::vector<std::pair<std::string, std::vector<std::string>>> Parts() const override;

 private:
  torch::nn::Conv2d stem_conv_{nullptr};
  torch::nn::BatchNorm2d stem_bn_{nullptr}, final_bn_{nullptr};
  std::vector<std::vector<DenseLayer>> blocks_;
  std::vector<torch::nn::Sequential> trans_;
  std::vector<VggBlock> up_;  // up_[i]: level i (0 = 1/2) from the upsampled level i+1 + skip i
  VggBlock full_{nullptr};    // full resolution
  torch::nn::Conv2d head_{nullptr};
};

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
