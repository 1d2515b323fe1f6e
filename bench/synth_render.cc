// Rendering speed of the garden renderer: images of 640x480 per second (RGB + GT labels + GT
// depth, full shading: sun with shadows, ambient occlusion, textures, noise, blur), with the
// thread count given as the benchmark argument (target: >= 5 images/s on 2 threads).
// The garden and its Embree scene are built once, outside the timed loop.
#include <benchmark/benchmark.h>

#include <memory>

#include "geosem/core/parallel.h"
#include "geosem/synth/garden.h"
#include "geosem/synth/render.h"
#include "geosem/synth/rig.h"
#include "geosem/synth/synth.h"

namespace {

using namespace geosem;
using namespace geosem::synth;

struct Fixture {
  Garden garden = BuildGarden(1);
  GardenRenderer renderer{garden};
  std::vector<RigPose> traj = RigTrajectory(garden, 4, 1.0);
};
Fixture& F() {
  static Fixture f;
  return f;
}

void BM_RenderView(benchmark::State& state, const std::string& env_name) {
  const int threads = static_cast<int>(state.range(0));
  Fixture& f = F();
  const Environment env = MakeEnvironment(env_name, 1);
  const PinholeCamera camera = PinholeCamera::FromHorizontalFov(70 * M_PI / 180, 640, 480);
  const ThreadLimit limit(threads);
  size_t i = 0;
  for (auto _ : state) {
    const auto poses = RigCameraPoses(f.traj[(i / 10) % f.traj.size()], RigOptions{});
    limit.Run([&] {
      RenderedView v = f.renderer.Render(camera, poses[i % 10], env, NoiseSeed(1, static_cast<int>(i % 10), 1));
      benchmark::DoNotOptimize(v.rgb.data());
    });
    ++i;
  }
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_RenderGtOnly(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  Fixture& f = F();
  const PinholeCamera camera = PinholeCamera::FromHorizontalFov(70 * M_PI / 180, 640, 480);
  const ThreadLimit limit(threads);
  size_t i = 0;
  for (auto _ : state) {
    const auto poses = RigCameraPoses(f.traj[0], RigOptions{});
    LabelImage labels;
    DepthImage depth;
    limit.Run([&] { f.renderer.RenderGt(camera, poses[i % 10], &labels, &depth); });
    ++i;
  }
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_BuildGarden(benchmark::State& state) {
  for (auto _ : state) {
    Garden g = BuildGarden(1);
    GardenRenderer r(g);
    benchmark::DoNotOptimize(&r);
  }
}

BENCHMARK_CAPTURE(BM_RenderView, clear, std::string("clear"))->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderView, overcast, std::string("overcast"))->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderGtOnly)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BuildGarden)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
