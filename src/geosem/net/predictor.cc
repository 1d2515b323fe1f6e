#include "geosem/net/predictor.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>
#include <opencv2/imgproc.hpp>
#include <torch/script.h>

#include <nlohmann/json.hpp>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/io/run_folder.h"
#include "geosem/core/parallel.h"
#include "geosem/core/timing.h"
#include "geosem/net/model_io.h"
#include "geosem/net/predictor_impl.h"
#include "geosem/net/resample.h"

namespace geosem::net {

namespace F = torch::nn::functional;

void PredictorOptions::Check() const {
  GEOSEM_CHECK(device == "cpu" || device == "cuda" || device.rfind("cuda:", 0) == 0,
               "device must be cpu or cuda, got '", device, "'");
  GEOSEM_CHECK(threads >= 0, "threads must be >= 0, got ", threads);
  GEOSEM_CHECK((work_width == 0) == (work_height == 0), "give both working width and height or neither");
  GEOSEM_CHECK(work_width == 0 || (work_width >= 16 && work_height >= 16), "working resolution must be >= 16x16, got ",
               work_width, "x", work_height);
}

torch::Device ParseDevice(const std::string& name) {
  if (name == "cpu") return torch::kCPU;
  GEOSEM_CHECK(torch::cuda::is_available(), "device '", name,
               "': this LibTorch has no CUDA device (build against a CUDA LibTorch with -DGEOSEM_TORCH_DIR)");
  return torch::Device(name);
}

DepthSemanticsPredictor MakePredictor(Net net, const PredictorOptions& options, bool fold) {
  options.Check();
  GEOSEM_CHECK(!options.uncertainty || net->config().HasUncertainty(),
               "this model has no uncertainty head (train one with geosem train --uncertainty; docs/net.md)");
  // Denormal floats make CPU convolutions many times slower; flush them to zero. First, before
  // any parallel LibTorch work: the flag is per thread, and OpenMP's workers take the calling
  // thread's floating-point mode only when they are created.
  at::globalContext().setFlushDenormal(true);
  auto impl = std::make_shared<DepthSemanticsPredictor::Impl>();
  impl->options = options;
  impl->device = ParseDevice(options.device);
  impl->net = net;
  impl->net->to(impl->device);
  impl->net->set_uncertainty_outputs(options.uncertainty);  // the head runs only when its outputs are wanted
  impl->net->set_channels_last(options.channels_last && impl->device.is_cpu());
  if (fold && options.fold_batchnorm) FoldBatchNorm(impl->net);
  if (auto* mt = dynamic_cast<MultiTaskNetImpl*>(impl->net.get())) mt->set_paired_decoders(options.paired_decoders);
  impl->work_width = options.work_width ? options.work_width : net->config().work_width;
  impl->work_height = options.work_height ? options.work_height : net->config().work_height;
  // LibTorch's own default thread count is not the core count here (measured 2.4x slower on 2
  // cores), so 0 means all cores.
  torch::set_num_threads(ResolveThreads(options.threads));
  return DepthSemanticsPredictor(impl);
}

std::string Int8ModelPath(const std::string& model_path) {
  const bool pt = model_path.size() > 3 && model_path.compare(model_path.size() - 3, 3, ".pt") == 0;
  return (pt ? model_path.substr(0, model_path.size() - 3) : model_path) + ".int8.pt";
}

namespace {
// The int8 forward beside a model file (scripts/quantize_model.py): a frozen TorchScript module
// whose "geosem_int8.json" records the float model file it was made from (its CRC-32), checked here.
std::shared_ptr<torch::jit::Module> LoadInt8(const std::string& model_path, const torch::Device& device) {
  const std::string path = Int8ModelPath(model_path);
  GEOSEM_CHECK(device.is_cpu(), path, ": the int8 network runs on the CPU only (drop --int8 for --device ",
               device.str(), ")");
  GEOSEM_CHECK(FileExists(path), model_path, ": no int8 version of this model beside it (", path,
               "); make it with: python3 scripts/quantize_model.py --model ", model_path);
  const auto engines = at::globalContext().supportedQEngines();
  GEOSEM_CHECK(std::find(engines.begin(), engines.end(), at::QEngine::ONEDNN) != engines.end(), path,
               ": this LibTorch has no oneDNN quantised engine, which the int8 network needs");
  at::globalContext().setQEngine(at::QEngine::ONEDNN);
  std::unordered_map<std::string, std::string> extra{{"geosem_int8.json", ""}};
  auto m = std::make_shared<torch::jit::Module>();
  try {
    *m = torch::jit::load(path, torch::kCPU, extra);
  } catch (const c10::Error& e) {
    const std::string what = e.what_without_backtrace();
    Fail(path, ": not a readable int8 network (", what.substr(0, what.find('\n')), ")");
  }
  nlohmann::json info;
  try {
    info = nlohmann::json::parse(extra["geosem_int8.json"]);
  } catch (const std::exception&) {
    Fail(path, ": no geosem_int8.json record inside (not made by scripts/quantize_model.py)");
  }
  GEOSEM_CHECK(info.is_object() && info.contains("source_crc32") && info["source_crc32"].is_string(), path,
               ": its geosem_int8.json names no source model (source_crc32)");
  char crc[16];
  std::snprintf(crc, sizeof crc, "%08x", io::FileCrc32(model_path));
  GEOSEM_CHECK(info["source_crc32"].get<std::string>() == crc, path, ": made from another model file (CRC-32 ",
               info["source_crc32"].get<std::string>(), ", ", model_path, " has ", crc,
               "); remake it with: python3 scripts/quantize_model.py --model ", model_path);
  m->eval();
  return m;
}

}  // namespace

bool DepthSemanticsPredictor::int8() const { return impl_->int8 != nullptr; }

DepthSemanticsPredictor DepthSemanticsPredictor::Load(const std::string& model_path, const PredictorOptions& options) {
  options.Check();
  Net net = LoadModelFile(model_path);
  GEOSEM_CHECK(!options.uncertainty || net->config().HasUncertainty(), model_path,
               ": this model has no uncertainty head (uncertainty outputs and --weighting uncertainty need one: "
               "geosem train --uncertainty, docs/net.md)");
  DepthSemanticsPredictor p = MakePredictor(net, options, /*fold=*/true);
  if (options.int8) {
    GEOSEM_CHECK(net->config().arch == "multitask" && net->config().UsesDepthInput(), model_path, ": a '",
                 net->config().arch, "' model; int8 versions exist for multitask models with a depth input");
    p.impl_->int8 = LoadInt8(model_path, p.impl_->device);
  }
  return p;
}

DepthSemanticsPredictor::DepthSemanticsPredictor(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}
DepthSemanticsPredictor::~DepthSemanticsPredictor() = default;

const ModelConfig& DepthSemanticsPredictor::config() const { return impl_->net->config(); }
int64_t DepthSemanticsPredictor::num_parameters() const { return CountParameters(*impl_->net); }

namespace {
// The network's input tensors at the working resolution ([1,3,h,w], [1,2,h,w] or undefined) and
// the raw depth's lambda, mask and fill there ([1,h,w]; fill undefined without the hole prior).
struct Encoded {
  torch::Tensor rgb, depth, lam, mask, fill;
};

Encoded Encode(const ModelConfig& cfg, int w, int h, const ImageRgb& rgb, const DepthImage& raw) {
  GEOSEM_CHECK(!rgb.empty(), "Predict: empty image");
  GEOSEM_CHECK(raw.empty() || raw.SameSize(rgb), "Predict: raw depth is ", raw.width(), "x", raw.height(),
               " but the image is ", rgb.width(), "x", rgb.height());
  const int W = rgb.width(), H = rgb.height();
  Encoded e;
  const cv::Mat rgb_w = ResizeRgb(rgb, w, h);
  e.rgb = RgbToTensor(rgb_w.ptr<uint8_t>(), w, h).unsqueeze(0);
  // The raw depth matters to archs that take it (input) or refine it (residual depth head).
  const bool needs_raw = cfg.UsesDepthInput() || (cfg.HasDepth() && cfg.residual);
  DepthImage no_depth;  // only allocated when there is no raw depth at all
  if (raw.empty()) no_depth = DepthImage(W, H, 0.f);
  const DepthImage& raw_full = raw.empty() ? no_depth : raw;
  if (needs_raw) {
    cv::Mat lam_w, mask_w;
    RawDepthToLambda(raw_full, w, h, &lam_w, &mask_w);
    e.lam = torch::from_blob(lam_w.ptr<float>(), {1, h, w}, torch::kFloat32).clone();
    e.mask = torch::from_blob(mask_w.ptr<float>(), {1, h, w}, torch::kFloat32).clone();
    if (cfg.hole_prior) {
      cv::Mat fill_w = FillLambda(lam_w, mask_w, float(kLambdaCenter));
      e.fill = torch::from_blob(fill_w.ptr<float>(), {1, h, w}, torch::kFloat32).clone();
      e.depth = EncodeDepthInput(e.lam, e.mask, e.fill).unsqueeze(0);
    } else {
      e.depth = EncodeDepthInput(e.lam, e.mask).unsqueeze(0);
    }
  } else {
    e.lam = torch::zeros({1, h, w});
    e.mask = torch::zeros({1, h, w});
  }
  if (!cfg.UsesDepthInput()) e.depth = torch::Tensor();
  return e;
}
}  // namespace

NetworkInputs DepthSemanticsPredictor::EncodeInputs(const ImageRgb& rgb, const DepthImage& raw) const {
  c10::InferenceMode guard;
  const Encoded e = Encode(impl_->net->config(), impl_->work_width, impl_->work_height, rgb, raw);
  NetworkInputs in;
  in.width = impl_->work_width;
  in.height = impl_->work_height;
  const torch::Tensor r = e.rgb.contiguous();
  in.rgb.assign(r.data_ptr<float>(), r.data_ptr<float>() + r.numel());
  if (e.depth.defined()) {
    const torch::Tensor d = e.depth.contiguous();
    in.depth.assign(d.data_ptr<float>(), d.data_ptr<float>() + d.numel());
  }
  return in;
}

Prediction DepthSemanticsPredictor::Predict(const ImageRgb& rgb, const DepthImage& raw) const {
  Stopwatch watch;
  c10::InferenceMode guard;
  auto& net = impl_->net;
  net->eval();
  const int W = rgb.width(), H = rgb.height();
  const int w = impl_->work_width, h = impl_->work_height;
  const ModelConfig& cfg = net->config();
  const Encoded e = Encode(cfg, w, h, rgb, raw);
  const torch::Tensor& rgb_t = e.rgb;
  const torch::Tensor &lam_t = e.lam, &mask_t = e.mask, &fill_t = e.fill, &depth_t = e.depth;
  const DepthImage no_depth = raw.empty() && impl_->options.full_res_raw ? DepthImage(W, H, 0.f) : DepthImage();
  const DepthImage& raw_full = raw.empty() ? no_depth : raw;
  auto dev = [&](const torch::Tensor& t) { return t.defined() ? t.to(impl_->device) : t; };
  // The float network, or its int8 version (padded here, cropped after, as the network does itself).
  auto forward = [&](const torch::Tensor& r, const torch::Tensor& d) {
    if (!impl_->int8) return net->forward(r, d);
    const torch::Tensor rp = PadToMultiple(r, 16), dp = PadToMultiple(d, 16);  // four poolings
    const auto t = impl_->int8->forward({rp, dp}).toTuple();
    const auto& el = t->elements();
    NetOutput o;
    o.logits = el[0].toTensor();
    o.depth_head = el[1].toTensor();
    // Its last two outputs are the decoders' features (float): the uncertainty head runs here.
    if (impl_->options.uncertainty && el.size() == 4) {
      auto* mt = dynamic_cast<MultiTaskNetImpl*>(net.get());
      GEOSEM_CHECK(mt != nullptr, "int8: not a multitask network");
      o.log_b = mt->UncertaintyHead(el[2].toTensor(), el[3].toTensor(), dp, o.depth_head, /*channels_last=*/false);
    }
    o.logits = o.logits.slice(2, 0, h).slice(3, 0, w);
    o.depth_head = o.depth_head.slice(2, 0, h).slice(3, 0, w);
    if (o.log_b.defined()) o.log_b = o.log_b.slice(2, 0, h).slice(3, 0, w).contiguous();
    return o;
  };
  const double pre_ms = watch.ElapsedMs();
  NetOutput out = forward(dev(rgb_t), dev(depth_t));
  if (impl_->options.flip_average) {  // test-time augmentation: average with the mirrored input
    const NetOutput f = forward(dev(rgb_t.flip({3})), depth_t.defined() ? dev(depth_t.flip({3})) : depth_t);
    if (out.logits.defined()) out.logits = (out.logits + f.logits.flip({3})) * 0.5f;
    if (out.depth_head.defined()) out.depth_head = (out.depth_head + f.depth_head.flip({3})) * 0.5f;
    if (out.log_b.defined()) out.log_b = (out.log_b + f.log_b.flip({3})) * 0.5f;
  }
  if (!impl_->device.is_cpu()) (out.logits.defined() ? out.logits : out.depth_head).to(torch::kCPU);  // wait for the device
  const double forward_ms = watch.ElapsedMs() - pre_ms;

  auto up = [&](const torch::Tensor& t) {
    if (t.size(2) == H && t.size(3) == W) return t;
    return F::interpolate(t, F::InterpolateFuncOptions()
                                 .size(std::vector<int64_t>{H, W})
                                 .mode(torch::kBilinear)
                                 .align_corners(false));
  };
  Prediction pred;
  pred.pre_ms = pre_ms;
  pred.forward_ms = forward_ms;
  // Semantics (a depth-only model returns no labels and no scores).
  if (out.logits.defined()) {
    const torch::Tensor logits = up(out.logits).squeeze(0).to(torch::kCPU).contiguous();  // [C,H,W]
    pred.labels = LabelImage(W, H);
    {
      // Argmax over the channel planes (first maximum wins, as torch's argmax), in row bands on
      // all cores; with the confidence, when asked for and no probabilities are computed, as the
      // maximum softmax probability 1 / sum_c exp(L_c - max) in the same pass.
      const float* L = logits.data_ptr<float>();
      const size_t plane = size_t(W) * H;
      const int C = int(logits.size(0));
      const bool conf = (impl_->options.uncertainty || impl_->options.class_confidence) && !impl_->options.scores;
      if (conf) pred.class_confidence = ImageF(W, H);
      uint8_t* lab = pred.labels.data();
      float* cf = conf ? pred.class_confidence.data() : nullptr;
      ParallelFor(plane, 0, 8192, [&](size_t a, size_t b) {
        for (size_t i = a; i < b; ++i) {
          float best = L[i];
          int arg = 0;
          for (int c = 1; c < C; ++c) {
            const float v = L[c * plane + i];
            if (v > best) best = v, arg = c;
          }
          lab[i] = uint8_t(arg + 1);
          if (cf) {
            float sum = 0.f;
            for (int c = 0; c < C; ++c) sum += std::exp(L[c * plane + i] - best);
            cf[i] = 1.f / sum;
          }
        }
      });
    }
    if (impl_->options.scores) {
      const torch::Tensor prob = torch::softmax(logits, 0).permute({1, 2, 0}).contiguous();
      pred.scores = ClassScores(W, H, cfg.num_classes);
      // One pass on all cores: the copy out of the tensor and, when asked for, the confidence as
      // the largest probability of each pixel.
      const bool conf = impl_->options.uncertainty || impl_->options.class_confidence;
      if (conf) pred.class_confidence = ImageF(W, H);
      const int C = cfg.num_classes;
      const float* q = prob.data_ptr<float>();
      float* dst = pred.scores.data.data();
      float* cf = conf ? pred.class_confidence.data() : nullptr;
      ParallelFor(size_t(W) * H, 0, 8192, [&](size_t a, size_t b) {
        std::memcpy(dst + a * C, q + a * C, (b - a) * C * sizeof(float));
        if (cf)
          for (size_t i = a; i < b; ++i) cf[i] = *std::max_element(dst + i * C, dst + (i + 1) * C);
      });
    }
  }
  if (!out.depth_head.defined()) {  // a semantics-only model returns no depth
    pred.net_ms = watch.ElapsedMs();
    pred.post_ms = pred.net_ms - pre_ms - forward_ms;
    return pred;
  }
  // With the uncertainty, b = exp(log b) (b, not log b: the exponentials stay at the working
  // resolution) is interpolated per pixel in the depth's pass below (BilinearPlane: no upsampling
  // call or tensor of its own, and the depth bit for bit the same with and without it), and
  // sigma = z b there.
  const bool sigma = impl_->options.uncertainty;
  const torch::Tensor b_work =
      sigma ? out.log_b.to(torch::kCPU).clamp(kLogBMin, kLogBMax).exp().squeeze(0).squeeze(0).contiguous()
            : torch::Tensor();
  const std::optional<BilinearPlane> bp =
      sigma ? std::optional<BilinearPlane>(std::in_place, b_work.data_ptr<float>(), int(b_work.size(1)),
                                           int(b_work.size(0)), W, H)
            : std::nullopt;
  if (sigma) pred.depth_sigma = DepthImage(W, H);
  const float lo = -std::log(200.f), hi = -std::log(0.05f);  // lambda's clamp: 0.05 .. 200 m
  if (!impl_->options.full_res_raw) {  // ablation: compose at the working resolution, upsample lambda
    const torch::Tensor lam = ComposeLambda(lam_t.unsqueeze(0), mask_t.unsqueeze(0), out.depth_head.to(torch::kCPU),
                                            cfg.residual, fill_t.defined() ? fill_t.unsqueeze(0) : torch::Tensor());
    const torch::Tensor lf = up(lam).squeeze(0).squeeze(0).contiguous();
    pred.depth = DepthImage(W, H);
    const float* l = lf.data_ptr<float>();
    ParallelFor(size_t(H), 0, 8, [&](size_t y0, size_t y1) {
      for (size_t y = y0; y < y1; ++y)
        for (int x = 0; x < W; ++x) {
          const size_t i = y * W + x;
          const float d = std::exp(-std::min(hi, std::max(lo, l[i])));
          pred.depth.data()[i] = d;
          if (bp) pred.depth_sigma.data()[i] = d * bp->At(x, int(y));  // d > 0 always (lambda is clamped)
        }
    });
    pred.net_ms = watch.ElapsedMs();
    pred.post_ms = pred.net_ms - pre_ms - forward_ms;
    return pred;
  }
  // Depth: correction and outright prediction at full resolution, composed with the full raw.
  const torch::Tensor head = up(out.depth_head).squeeze(0).to(torch::kCPU).contiguous();  // [2,H,W]
  const float* c = head.data_ptr<float>();
  const float* p = c + static_cast<size_t>(H) * W;
  pred.depth = DepthImage(W, H);
  std::vector<float> fill_full;
  if (cfg.residual && cfg.hole_prior) fill_full = FillLambdaFromDepth(raw_full, float(kLambdaCenter));
  ParallelFor(size_t(H), 0, 8, [&](size_t y0, size_t y1) {
    for (size_t y = y0; y < y1; ++y)
      for (int x = 0; x < W; ++x) {
        const size_t i = y * W + x;
        const float z = raw_full.data()[i];
        float lam;
        if (!cfg.residual) lam = p[i] + float(kLambdaCenter);
        else if (ValidDepth(z)) lam = -std::log(z) + c[i];
        else lam = p[i] + (fill_full.empty() ? float(kLambdaCenter) : fill_full[i]);
        lam = std::min(hi, std::max(lo, lam));
        const float d = std::exp(-lam);
        pred.depth.data()[i] = d;
        if (bp) pred.depth_sigma.data()[i] = d * bp->At(x, int(y));  // d > 0 always (lambda is clamped)
      }
  });
  pred.net_ms = watch.ElapsedMs();
  pred.post_ms = pred.net_ms - pre_ms - forward_ms;
  return pred;
}

}  // namespace geosem::net
