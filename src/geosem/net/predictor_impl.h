// Internal: the predictor's LibTorch state (net/ only).
#pragma once

#include <torch/torch.h>

#include "geosem/net/model.h"
#include "geosem/net/predictor.h"

namespace torch::jit {
struct Module;
}  // namespace torch::jit

namespace geosem::net {

struct DepthSemanticsPredictor::Impl {
  Net net;
  PredictorOptions options;
  torch::Device device{torch::kCPU};
  int work_width = 0, work_height = 0;
  std::shared_ptr<torch::jit::Module> int8;  // PredictorOptions::int8: the quantised forward
};

// A predictor over an in-memory network (training's validation). The network is switched to
// eval mode by each Predict call and left there.
// `fold`: fold BatchNorm into the convolutions (only for a network the predictor owns: never a
// network still being trained, whose validation goes through here too).
DepthSemanticsPredictor MakePredictor(Net net, const PredictorOptions& options, bool fold = false);
template <class T>
DepthSemanticsPredictor MakePredictor(torch::nn::ModuleHolder<T> net, const PredictorOptions& options) {
  return MakePredictor(Net(net.ptr()), options);
}

torch::Device ParseDevice(const std::string& name);

}  // namespace geosem::net
