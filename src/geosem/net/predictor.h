// DepthSemanticsPredictor: the network behind a LibTorch-free interface, for `geosem infer`,
// training's validation and the online pipeline.
//
//   auto p = net::DepthSemanticsPredictor::Load(net::DefaultModelPath());
//   net::Prediction r = p.Predict(left_rgb, raw_sgbm_depth);   // refined depth + class ids
//
// It runs in inference mode (no autograd) at the model's working resolution and returns outputs
// at the input image's resolution: class logits are upsampled bilinearly; the refined depth is
// composed at the working resolution (model.h: raw + correction where the raw depth is valid,
// background fill + hole value elsewhere) and upsampled in log inverse depth. NaN / inf / <= 0 raw depth counts as invalid. Any image size
// works (the network pads to a multiple of 16 internally).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "geosem/core/image.h"
#include "geosem/net/model_file.h"

namespace geosem::net {

struct PredictorOptions {
  std::string device = "cpu";  // cpu | cuda (needs a CUDA LibTorch build)
  int threads = 0;             // LibTorch intra-op threads (0 = all cores)
  bool scores = false;         // also return the per-pixel class probabilities
  bool full_res_raw = false;   // false: compose refined depth at the working resolution (raw depth
                               // area-averaged as in training) and upsample it bilinearly; true:
                               // add the upsampled correction to the full-resolution raw depth
                               // (measured worse: docs/net.md)
  bool flip_average = false;   // also run the mirrored image and average (2x the forward time)
  bool uncertainty = false;    // also return depth_sigma (needs a model with the uncertainty head)
                               // and class_confidence (any model with semantics)
  bool class_confidence = false;  // return class_confidence alone (no head needed)
  int work_width = 0;          // working resolution (0 = the model's)
  int work_height = 0;
  bool fold_batchnorm = true;  // fold BatchNorm into the convolutions when loading a model file
                               // (the file is never changed; docs/net.md has the speed and the
                               // differences it makes)
  bool channels_last = true;   // CPU: run the convolutions on channels-last (NHWC) tensors,
                               // oneDNN's fast path for the narrow full-resolution layers: the
                               // same outputs to float rounding, 10-20 % faster per pair in
                               // geosem run (docs/net.md, "Speed"); inference only
  bool paired_decoders = true; // with folded BatchNorm, run the multitask network's two decoders
                               // paired (MultiTaskNetImpl::PrepareFolded; float rounding only)
  bool int8 = false;           // CPU: run the network's int8 version, the file Int8ModelPath(model)
                               // beside the model (scripts/quantize_model.py makes it: post-training
                               // static quantisation, oneDNN; docs/net.md has its speed and what it
                               // changes). The float model file still gives the configuration.

  void Check() const;  // throws geosem::Error naming the bad field
};

struct Prediction {
  DepthImage depth;    // refined z-depth (m), dense, at the input resolution
  LabelImage labels;   // class ids 1..num_classes (ClassTable ids)
  ClassScores scores;  // softmax probabilities, channel c = class id c + 1 (only if options.scores)
  // options.uncertainty: the expected absolute error of `depth` (m) per pixel: z * b, b the
  // predicted Laplace scale of lambda = ln(1 m / z) (to first order |dz| = z |dlambda|); > 0 and
  // finite wherever depth is. Empty without the option.
  DepthImage depth_sigma;
  // options.uncertainty: the semantic head's confidence, the largest softmax probability (in
  // [1 / num_classes, 1]) of each pixel. Empty without the option or for a depth-only model.
  ImageF class_confidence;
  double net_ms = 0;   // network forward + input/output resampling, excluding stereo
  double pre_ms = 0, forward_ms = 0, post_ms = 0;  // its parts: resizing inputs, forward pass, outputs
};

// The network's inputs at the working resolution, as Predict builds them: rgb 3 x h x w (ImageNet
// normalised), depth 2 x h x w (the encoded raw depth and its validity; empty when the model takes
// none), planes row-major. For tools that run the same network elsewhere (scripts/quantize_model.py
// calibrates the int8 network on them).
struct NetworkInputs {
  int width = 0, height = 0;
  std::vector<float> rgb, depth;
};

// The int8 version of a model file: "<model without .pt>.int8.pt" (PredictorOptions::int8).
std::string Int8ModelPath(const std::string& model_path);

class DepthSemanticsPredictor {
 public:
  struct Impl;
  // Throws geosem::Error naming the file if it is missing, corrupt, truncated or not a geosem
  // model.
  static DepthSemanticsPredictor Load(const std::string& model_path, const PredictorOptions& options = {});
  explicit DepthSemanticsPredictor(std::shared_ptr<Impl> impl);
  ~DepthSemanticsPredictor();

  // `raw_depth` must have the size of `rgb` (or be empty: no raw depth at all). Thread safe for
  // concurrent calls is NOT guaranteed; use one predictor per thread.
  Prediction Predict(const ImageRgb& rgb, const DepthImage& raw_depth) const;
  // The inputs Predict gives the network for this image and raw depth (same checks).
  NetworkInputs EncodeInputs(const ImageRgb& rgb, const DepthImage& raw_depth) const;
  const ModelConfig& config() const;
  bool int8() const;  // running the int8 version
  int64_t num_parameters() const;

 private:
  std::shared_ptr<Impl> impl_;
};

}  // namespace geosem::net
