// Internal: the predictor's LibTorch state (net/ only).
#pragma once

#include <torch/torch.h>

#include "geosem/net/model.h"
#include "geosem/net/predictor.h"

namespace geosem::net {

struct DepthSemanticsPredictor::Impl {
  MultiTaskNet net{nullptr};
  PredictorOptions options;
  torch::Device device{torch::kCPU};
  int work_width = 0, work_height = 0;
};

// A predictor over an in-memory network (training's validation). The network is switched to
// eval mode by each Predict call and left there.
DepthSemanticsPredictor MakePredictor(MultiTaskNet net, const PredictorOptions& options);

torch::Device ParseDevice(const std::string& name);

}  // namespace geosem::net
