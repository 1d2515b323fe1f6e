// End-to-end speed of the online pipeline per stereo pair (stereo -> network -> filters ->
// fusion -> incremental mesh), with the per-stage breakdown as counters, on a rendered 640x480
// garden (scene 0288, 3 rig positions x 5 pairs; rendered once into a temp folder). The paper's
// best setting: network depth and labels, gradient filter, 3 cm, 0.5-5 m. Without LibTorch the
// network stage is replaced by SGBM depth + GT labels. Real time; report medians:
//   bench_pipeline_frame --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// elas_agreement:1 adds the stereo-agreement filter against ELAS (run beside SGBM, 0.1).
// GEOSEM_BENCH_SEQUENCE=DIR benchmarks that sequence instead of the rendered one.
// Counters: pair_ms (wall time per pair over the stream = throughput), frame_ms (median latency
// of one pair), stereo_ms, net_ms, filter_ms, integrate_ms, mesh_ms (medians), rig_ms (5 pairs).
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_main.h"
#include "geosem/core/timing.h"
#include "geosem/io/rdms.h"
#include "geosem/pipeline/mapper.h"
#include "geosem/pipeline/sequence_source.h"
#include "geosem/synth/synth.h"

namespace {

using namespace geosem;

const std::string& SequenceDir() {
  static const std::string dir = []() -> std::string {
    if (const char* env = std::getenv("GEOSEM_BENCH_SEQUENCE"); env && *env) return env;  // another sequence
    const std::string root = (std::filesystem::temp_directory_path() / ("geosem_bench_pipeline_" + std::to_string(getpid()))).string();
    synth::SynthOptions so;
    so.scene = 288;
    so.frames = 3;
    so.write_gt_model = false;
    so.show_progress = false;
    synth::WriteSyntheticDataset(root, so);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(std::filesystem::temp_directory_path() /
                                      ("geosem_bench_pipeline_" + std::to_string(getpid())),
                                  ec);
    });
    return root + "/" + so.SequenceName();
  }();
  return dir;
}

void BM_PipelinePerPair(benchmark::State& state) {
  const bool overlap = state.range(0) != 0;
  const io::Sequence seq = io::Sequence::Open(SequenceDir());
  pipeline::MapperOptions o;
#ifndef GEOSEM_HAVE_TORCH
  o.depth = pipeline::DepthSource::kSgbm;
  o.labels = pipeline::LabelSource::kGt;
#endif
  o.overlap = overlap;
  if (state.range(1) != 0) {  // stereo agreement with an ELAS run beside the network's SGBM input
    o.check_stereo = "elas";
    o.filter.max_stereo_disagreement = 0.1;
  }
  std::vector<double> stereo, net, filt, integ, mesh, frame, pair;
  for (auto _ : state) {
    state.PauseTiming();
    pipeline::Mapper m(o);  // model loading is not timed
    pipeline::SequenceSource src(seq, pipeline::SequenceSourceOptions{});
    // Warm-up pair (first network call allocates), not timed.
    {
      pipeline::FrameInput in;
      src.Next(&in);
      m.Process(std::move(in));
    }
    state.ResumeTiming();
    Stopwatch w;
    size_t n = 0;
    m.ProcessStream([&](pipeline::FrameInput* in) { return src.Next(in); },
                    [&](pipeline::FrameReport& r) {
                      stereo.push_back(r.times.stereo_ms);
                      net.push_back(r.times.net_ms);
                      filt.push_back(r.times.filter_ms);
                      integ.push_back(r.times.integrate_ms);
                      mesh.push_back(r.times.mesh_ms);
                      frame.push_back(r.times.frame_ms);
                      ++n;
                    });
    pair.push_back(w.ElapsedMs() / n);
  }
  state.counters["pair_ms"] = Median(pair);
  state.counters["rig_ms"] = 5 * Median(pair);
  state.counters["frame_ms"] = Median(frame);
  state.counters["stereo_ms"] = Median(stereo);
  state.counters["net_ms"] = Median(net);
  state.counters["filter_ms"] = Median(filt);
  state.counters["integrate_ms"] = Median(integ);
  state.counters["mesh_ms"] = Median(mesh);
}
BENCHMARK(BM_PipelinePerPair)
    ->ArgNames({"overlap", "elas_agreement"})
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();

}  // namespace

GEOSEM_BENCHMARK_MAIN()
