// The network's configuration and model files (LibTorch-free header).
//
// A geosem model file (.pt) is a LibTorch archive holding
//   "geosem_meta"  a JSON string: {"format": "geosem-model", "version": 1, "config": {...}, "info": {...}};
//                  config.arch names the architecture (model.h; files before the baselines are all
//                  "multitask"), and loading builds that network
//   "weights"      the parameters and BatchNorm buffers (float16 in shipped files, float32 in
//                  checkpoints)
// A training checkpoint (<out>.ckpt) is accepted wherever a model file is (its float32 weights).
// Loading checks the meta first, so a file of another architecture, width or class count is a
// one-line error naming the file and the mismatch, never a crash.
#pragma once

#include <cstdint>
#include <string>

namespace geosem::net {

struct ModelConfig {
  // multitask: two-branch FuseNet encoder, two U-Net decoders (RGB + depth -> semantics + depth);
  // baselines (docs/baselines.md): unet (RGB -> semantics), fusenet (RGB + depth -> semantics),
  // fusenet-d (RGB + depth -> depth), d3net (RGB -> depth, monocular; residual = false)
  std::string arch = "multitask";
  double width = 0.25;             // channel multiplier on the paper's 64-128-256-512-512
  int num_classes = 9;             // output channels = class ids 1..num_classes (9: Grass..Background)
  bool residual = true;            // depth head corrects the raw depth (false: predicts it outright)
  bool hole_prior = true;          // holes of the raw depth start from its KITTI background fill
                                   // (core/depth_fill.h) instead of a constant 3 m
  int work_width = 320;            // working resolution for inference (images are resized to it)
  int work_height = 240;
  std::string depth_input = "sgbm";  // what the raw depth input is: sgbm | elas | gt; none for the
                                     // archs without a depth input (unet, d3net)
  std::string stereo_config;         // the stereo settings the raw depth was computed with
  // multitask only: a depth-uncertainty head (docs/net.md, "How sure the network is"): per pixel,
  // the log of the Laplace scale b of the refined lambda (the expected |lambda error|), trained by
  // its negative log-likelihood. Files without the field have no head.
  bool uncertainty = false;
  int uncertainty_kernel = 3;  // the head's first convolution: 3 (3x3) or 1 (1x1, a tenth of the cost)

  // What the architecture takes and gives.
  bool UsesDepthInput() const { return arch == "multitask" || arch == "fusenet" || arch == "fusenet-d"; }
  bool HasSemantics() const { return arch == "multitask" || arch == "unet" || arch == "fusenet"; }
  bool HasDepth() const { return arch == "multitask" || arch == "fusenet-d" || arch == "d3net"; }
  bool HasUncertainty() const { return uncertainty; }
  static bool KnownArch(const std::string& a) {
    return a == "multitask" || a == "unet" || a == "fusenet" || a == "fusenet-d" || a == "d3net";
  }

  void Check() const;  // throws geosem::Error naming the bad field
  std::string ToJson() const;
  // Throws geosem::Error naming `where` on a malformed or invalid config.
  static ModelConfig FromJson(const std::string& json, const std::string& where);
  bool SameArchitecture(const ModelConfig& o) const {
    return arch == o.arch && width == o.width && num_classes == o.num_classes && residual == o.residual &&
           hole_prior == o.hole_prior;
  }
};

// The meta of a model file without loading the weights (throws geosem::Error naming the file
// if it is missing, not a LibTorch archive, truncated, or not a geosem model).
struct ModelFileInfo {
  ModelConfig config;
  std::string info_json;  // training summary ("{}" if none)
};
ModelFileInfo ReadModelFileInfo(const std::string& path);

// Writes a copy of the model file `in` (model or checkpoint) whose config has another inference
// working resolution; weights are unchanged (the network is fully convolutional). The training
// info is kept and the change is recorded in it.
void RewriteWorkingResolution(const std::string& in, int width, int height, const std::string& out);

// How far apart the weights of two model files (or checkpoints) of the same architecture are,
// over every parameter and BatchNorm buffer: the largest |a - b|, and the largest of that divided
// by the tensor's own largest |a| (per tensor, so small layers count as much as large ones).
// Throws geosem::Error (one line naming both files) when the architectures differ.
struct WeightDiff {
  double max_abs = 0;
  double max_rel = 0;
  int tensors = 0;
  double rel_rms = 0;  // ||a - b|| / ||a|| over every value of every tensor
  std::string worst;  // the tensor with the largest relative difference
};
WeightDiff DiffModelFiles(const std::string& a, const std::string& b);

// Multiply-accumulates of one forward pass of the model file's network at width x height
// (0 x 0: its working resolution). net/model.h CountMacs says what is counted.
int64_t NetworkMacs(const std::string& path, int width = 0, int height = 0);

// The shipped models (models/README.md): multitask_3way_unc.pt (the default: the network, fed by
// SGBM_3WAY, with its uncertainty head) and multitask_3way.pt (the same network without the head;
// what fine-tuning starts from). The earlier multitask_sgbm(_unc).pt (fed by MODE_SGBM) are kept
// in models/ for their documented numbers; --model selects them.
inline constexpr const char* kShippedModelName = "multitask_3way_unc.pt";
inline constexpr const char* kShippedBaseModelName = "multitask_3way.pt";
// The default model: $GEOSEM_MODEL if set, else the first of <exe dir>/../models/<name>,
// <source dir>/models/<name> that exists, for kShippedModelName then kShippedBaseModelName. Throws
// geosem::Error listing where it looked.
std::string DefaultModelPath();

}  // namespace geosem::net
