// The multi-task network's inference speed on one 640x480 frame (network only: resizing to the
// working resolution, forward pass, upsampling of logits and depth correction to 640x480, argmax;
// stereo excluded), with the shipped model (models/multitask_3way.pt or $GEOSEM_MODEL), at
// several working resolutions and thread counts, with the forward pass's GFLOP/s and its fraction
// of this machine's OpenBLAS SGEMM rate on all cores (sgemm_reference.h, 2048^2). Real time; report medians:
//   bench_net_infer --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "geosem/core/timing.h"
#include "geosem/io/png.h"
#include "geosem/io/rdms.h"
#include "geosem/net/model_file.h"
#include "geosem/net/predictor.h"
#include "bench_main.h"
#include "sgemm_reference.h"

namespace {

using namespace geosem;

struct Frame {
  ImageRgb rgb;
  DepthImage raw;
};

const Frame& TestFrame() {
  static const Frame f = [] {
    Frame fr;
    // The real 3DRMS 2017 frame (RGB) with a synthetic raw depth of the right size and density.
    const std::string dir = std::string(GEOSEM_SHARED_DATA) + "/3drms/real-2017-sample";
    fr.rgb = ImageRgb(640, 480, Rgb8{90, 120, 60});
    fr.raw = DepthImage(640, 480);
    for (int y = 0; y < 480; ++y)
      for (int x = 0; x < 640; ++x) {
        fr.rgb(x, y) = Rgb8{uint8_t(x % 256), uint8_t(y % 256), uint8_t((x + y) % 256)};
        fr.raw(x, y) = (x * 7 + y * 3) % 10 == 0 ? 0.f : 0.6f + 8.f * float(480 - y) / 480.f;
      }
    return fr;
  }();
  return f;
}

void BM_Predict(benchmark::State& state) {
  const int w = int(state.range(0)), h = int(state.range(1)), threads = int(state.range(2));
  const bool scores = state.range(3) != 0;
  net::PredictorOptions po;
  po.fold_batchnorm = state.range(4) != 0;
  po.threads = threads;
  po.work_width = w;
  po.work_height = h;
  po.scores = scores;
  const auto pred = net::DepthSemanticsPredictor::Load(net::DefaultModelPath(), po);
  const Frame& f = TestFrame();
  pred.Predict(f.rgb, f.raw);  // warm-up
  double pre = 0, fwd = 0, post = 0;
  for (auto _ : state) {
    net::Prediction r = pred.Predict(f.rgb, f.raw);
    benchmark::DoNotOptimize(r.labels.data());
    pre += r.pre_ms, fwd += r.forward_ms, post += r.post_ms;
  }
  const double n = double(state.iterations());
  state.counters["pre_ms"] = pre / n;
  state.counters["forward_ms"] = fwd / n;
  state.counters["post_ms"] = post / n;
  // The network near the machine's limit: GFLOP/s of the forward pass (2 x the convolutions'
  // MACs) against this machine's OpenBLAS SGEMM on all cores (2048^2), measured in this benchmark.
  static const double sgemm = bench::SgemmGflops(2048, 5);
  const double gflop = 2.0 * double(net::NetworkMacs(net::DefaultModelPath(), w, h)) / 1e9;
  state.counters["gflop"] = gflop;
  state.counters["gflops"] = gflop / (fwd / n / 1000.0);
  state.counters["sgemm_gflops"] = sgemm;
  state.counters["of_sgemm"] = gflop / (fwd / n / 1000.0) / sgemm;
  state.SetLabel(std::to_string(w) + "x" + std::to_string(h) + " work, " + std::to_string(threads) + " threads" +
                 (scores ? ", +scores" : "") + (po.fold_batchnorm ? "" : ", BatchNorm not folded"));
}
// Arguments: work width, height, threads, scores, BatchNorm folded.
BENCHMARK(BM_Predict)
    ->Args({320, 240, 2, 0, 1})
    ->Args({320, 240, 1, 0, 1})
    ->Args({320, 240, 2, 1, 1})
    ->Args({256, 192, 2, 0, 1})
    ->Args({240, 180, 2, 0, 1})
    ->Args({240, 180, 2, 0, 0})
    ->Args({240, 180, 1, 0, 1})
    ->Args({240, 180, 1, 0, 0})
    ->Args({240, 180, 2, 1, 1})
    ->Args({160, 120, 2, 0, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The uncertainty head's cost (issue 20: at most 10 % more network time per frame): the shipped
// model against models/multitask_3way_unc.pt (the same weights plus the head) returning
// depth_sigma and class_confidence, both with the class probabilities as the pipeline fuses them.
// Arguments: 0 = shipped model, 1 = with the uncertainty head and its outputs.
void BM_PredictUncertainty(benchmark::State& state) {
  const bool unc = state.range(0) != 0;
  std::string path = net::DefaultModelPath();
  path = path.substr(0, path.find_last_of('/') + 1) + (unc ? net::kShippedModelName : net::kShippedBaseModelName);
  net::PredictorOptions po;
  po.threads = 2;
  po.scores = true;
  po.uncertainty = unc;
  const auto pred = net::DepthSemanticsPredictor::Load(path, po);
  const Frame& f = TestFrame();
  pred.Predict(f.rgb, f.raw);
  double fwd = 0, total = 0;
  for (auto _ : state) {
    net::Prediction r = pred.Predict(f.rgb, f.raw);
    benchmark::DoNotOptimize(r.depth.data());
    fwd += r.forward_ms, total += r.net_ms;
  }
  const double n = double(state.iterations());
  state.counters["forward_ms"] = fwd / n;
  state.counters["net_ms"] = total / n;
  state.counters["macs_g"] = double(net::NetworkMacs(path)) / 1e9;
  static const double sgemm = bench::SgemmGflops(2048, 5);
  state.counters["sgemm_gflops"] = sgemm;
  state.SetLabel(unc ? "uncertainty head + outputs" : "shipped model");
}
BENCHMARK(BM_PredictUncertainty)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// The channels-last layout (PredictorOptions::channels_last) against NCHW, the shipped model with
// probabilities on, on the calling thread or on a thread of its own as geosem run's pipeline
// calls it. Arguments: channels-last, own thread.
void BM_Layout(benchmark::State& state) {
  const bool cl = state.range(0) != 0, own = state.range(1) != 0;
  net::PredictorOptions po;
  po.threads = 2;
  po.scores = true;
  po.channels_last = cl;
  const Frame& f = TestFrame();
  double fwd = 0, total = 0;
  auto body = [&] {
    const auto pred = net::DepthSemanticsPredictor::Load(net::DefaultModelPath(), po);
    pred.Predict(f.rgb, f.raw);
    for (auto _ : state) {
      net::Prediction r = pred.Predict(f.rgb, f.raw);
      benchmark::DoNotOptimize(r.depth.data());
      fwd += r.forward_ms, total += r.net_ms;
    }
  };
  if (own) std::thread(body).join();
  else body();
  const double n = double(state.iterations());
  state.counters["forward_ms"] = fwd / n;
  state.counters["net_ms"] = total / n;
  state.SetLabel(std::string(cl ? "channels-last" : "NCHW") + (own ? ", own thread" : ""));
}
BENCHMARK(BM_Layout)->Args({0, 0})->Args({1, 0})->Args({0, 1})->Args({1, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

// The paired decoders (PredictorOptions::paired_decoders, MultiTaskNetImpl::PrepareFolded) against
// the plain decoders, the default model with probabilities on, alternating frame by frame.
void BM_PairedDecoders(benchmark::State& state) {
  net::PredictorOptions po;
  po.threads = 2;
  po.scores = true;
  const auto paired = net::DepthSemanticsPredictor::Load(net::DefaultModelPath(), po);
  po.paired_decoders = false;
  const auto plain = net::DepthSemanticsPredictor::Load(net::DefaultModelPath(), po);
  const Frame& f = TestFrame();
  paired.Predict(f.rgb, f.raw), plain.Predict(f.rgb, f.raw);
  std::vector<double> pf, qf, pn, qn, ratio;
  for (auto _ : state) {
    const net::Prediction a = paired.Predict(f.rgb, f.raw);
    const net::Prediction b = plain.Predict(f.rgb, f.raw);
    pf.push_back(a.forward_ms), pn.push_back(a.net_ms), qf.push_back(b.forward_ms), qn.push_back(b.net_ms);
    ratio.push_back(b.forward_ms / a.forward_ms);
  }
  state.counters["paired_forward_ms"] = Median(pf);
  state.counters["plain_forward_ms"] = Median(qf);
  state.counters["paired_net_ms"] = Median(pn);
  state.counters["plain_net_ms"] = Median(qn);
  state.counters["plain_over_paired_forward"] = Median(ratio);
  static const double sgemm = bench::SgemmGflops(2048, 5);
  state.counters["sgemm_gflops"] = sgemm;
  state.SetLabel("paired vs plain decoders, alternating; 640x480 frame, 2 threads, channels-last, probabilities on");
}
BENCHMARK(BM_PairedDecoders)->Iterations(40)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same comparison with the two predictors alternating frame by frame in one loop, so that the
// machine's drift (a shared VM's neighbours) falls on both alike: medians of each, and their
// ratio, for the forward pass, the post-processing and the whole network time. A third predictor,
// the head's model asked for no uncertainty outputs, shows what the head alone costs
// (unc_model_plain_*: the forward skips the head when its outputs are not wanted).
void BM_UncertaintyOverhead(benchmark::State& state) {
  std::string dir = net::DefaultModelPath();
  dir = dir.substr(0, dir.find_last_of('/') + 1);
  net::PredictorOptions po;
  po.threads = 2;
  po.scores = true;
  const auto base = net::DepthSemanticsPredictor::Load(dir + net::kShippedBaseModelName, po);
  const auto plain = net::DepthSemanticsPredictor::Load(dir + net::kShippedModelName, po);
  po.uncertainty = true;
  const auto unc = net::DepthSemanticsPredictor::Load(dir + net::kShippedModelName, po);
  const Frame& f = TestFrame();
  for (const auto* p : {&base, &plain, &unc}) p->Predict(f.rgb, f.raw);
  std::vector<double> bf, bp, bn, uf, up, un, pn;
  for (auto _ : state) {
    const net::Prediction a = base.Predict(f.rgb, f.raw);
    const net::Prediction b = unc.Predict(f.rgb, f.raw);
    const net::Prediction c = plain.Predict(f.rgb, f.raw);
    benchmark::DoNotOptimize(b.depth_sigma.data());
    bf.push_back(a.forward_ms), bp.push_back(a.post_ms), bn.push_back(a.net_ms);
    uf.push_back(b.forward_ms), up.push_back(b.post_ms), un.push_back(b.net_ms);
    pn.push_back(c.net_ms);
  }
  state.counters["base_forward_ms"] = Median(bf);
  state.counters["base_post_ms"] = Median(bp);
  state.counters["base_net_ms"] = Median(bn);
  state.counters["unc_forward_ms"] = Median(uf);
  state.counters["unc_post_ms"] = Median(up);
  state.counters["unc_net_ms"] = Median(un);
  state.counters["unc_model_plain_net_ms"] = Median(pn);
  std::vector<double> ratio;
  for (size_t i = 0; i < bn.size(); ++i) ratio.push_back(un[i] / bn[i]);
  state.counters["net_ratio_median"] = Median(ratio);
  state.counters["net_ratio_of_medians"] = Median(un) / Median(bn);
  static const double sgemm = bench::SgemmGflops(2048, 5);
  state.counters["sgemm_gflops"] = sgemm;
  state.SetLabel("shipped vs uncertainty head + outputs, alternating; 640x480 frame, 2 threads, probabilities on");
}
BENCHMARK(BM_UncertaintyOverhead)->Iterations(40)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

GEOSEM_BENCHMARK_MAIN()
