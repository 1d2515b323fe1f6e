// Side-by-side integration benchmark against Open3D 0.16 (Debian libopen3d-dev), on the SAME
// frames in the SAME process:
//   geosem geometry only | geosem + 9-class semantics (probabilities) |
//   Open3D t::geometry::VoxelBlockGrid (CPU:0; tsdf+weight float32) |
//   Open3D legacy pipelines::integration::ScalableTSDFVolume (no colour)
// with the same voxel size, truncation (3 voxels) and depth range (geosem's min range 0.5 m is
// applied to Open3D's input before timing: depths below it are zeroed), at 3/5/10 cm voxels and
// 5/10 m range on 640x480 analytic garden frames, and at 1/2/4 cm / 4 m on the 50 real 7-Scenes
// frames; plus whole-map mesh extraction of the fused garden. One iteration = one frame into a
// map holding the previous frames of the loop (the map restarts every loop, outside the timing).
//
//   scripts/install-deps.sh --bench     (Open3D)
//   cmake -S . -B build-bench -G Ninja -DCMAKE_BUILD_TYPE=Release -DGEOSEM_BUILD_BENCHMARKS=ON
//         -DGEOSEM_BENCH_OPEN3D=ON
//   ninja -C build-bench bench_fusion_open3d
//   OMP_NUM_THREADS=2 GEOSEM_BENCH_THREADS=2 build-bench/bench/bench_fusion_open3d
//         --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
// GEOSEM_BENCH_THREADS sets geosem's threads (default 2), OMP_NUM_THREADS Open3D's; GEOSEM_BENCH_SCALAR=1
// forces geosem's scalar voxel update (IntegratorOptions::vectorize = false).
#include <benchmark/benchmark.h>

#include <open3d/Open3D.h>

#include <algorithm>
#include <cstdlib>
#include <memory>

#include "fusion_frames.h"
#include "geosem/integrate/integrator.h"
#include "geosem/mesh/mesher.h"

namespace geosem::bench {
namespace {

namespace o3c = open3d::core;
namespace o3t = open3d::t::geometry;

int Threads() {
  const char* s = std::getenv("GEOSEM_BENCH_THREADS");
  return s ? std::max(1, std::atoi(s)) : 2;
}

constexpr double kMinRange = 0.5;

// Frames with the Open3D inputs prepared once (outside any timing).
struct FrameSet {
  std::vector<BenchFrame> frames;
  std::vector<o3t::Image> o3d_depth;                               // float32 metres, < min range zeroed
  std::vector<o3c::Tensor> o3d_extrinsic;                          // 4x4 float64 cam_from_world
  std::vector<std::shared_ptr<open3d::geometry::RGBDImage>> rgbd;  // legacy
  std::vector<Eigen::Matrix4d> extrinsic;
  o3c::Tensor o3d_intrinsic;
  open3d::camera::PinholeCameraIntrinsic legacy_intrinsic;
  double min_range = kMinRange;
};

FrameSet Prepare(std::vector<BenchFrame> frames, double max_depth_for_legacy) {
  FrameSet s;
  s.frames = std::move(frames);
  if (s.frames.empty()) return s;
  const PinholeCamera& c = s.frames.front().camera;
  s.o3d_intrinsic = o3c::Tensor(std::vector<double>{c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1}, {3, 3}, o3c::Float64);
  s.legacy_intrinsic = open3d::camera::PinholeCameraIntrinsic(c.width, c.height, c.fx, c.fy, c.cx, c.cy);
  for (const BenchFrame& f : s.frames) {
    std::vector<float> d(f.depth.vec());
    for (float& v : d)
      if (!(v >= s.min_range)) v = 0.0f;
    o3c::Tensor t(d, {f.depth.height(), f.depth.width(), 1}, o3c::Float32);
    s.o3d_depth.emplace_back(t);
    const Eigen::Matrix4d E = f.cam_from_world.Matrix4();
    std::vector<double> e(16);
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 4; ++k) e[r * 4 + k] = E(r, k);
    s.o3d_extrinsic.emplace_back(e, o3c::SizeVector{4, 4}, o3c::Float64);
    s.extrinsic.push_back(E);
    open3d::geometry::Image depth_img, color_img;
    depth_img.Prepare(f.depth.width(), f.depth.height(), 1, 4);
    std::memcpy(depth_img.data_.data(), d.data(), d.size() * 4);
    color_img.Prepare(f.depth.width(), f.depth.height(), 3, 1);
    s.rgbd.push_back(open3d::geometry::RGBDImage::CreateFromColorAndDepth(color_img, depth_img, 1.0,
                                                                           max_depth_for_legacy, false));
  }
  return s;
}

const FrameSet& Garden() {
  static const FrameSet s = Prepare(GardenFrames(24), 10.0);
  return s;
}
const FrameSet& SevenScenes() {
  static const FrameSet s = Prepare(SevenScenesFrames(), 4.0);
  return s;
}
const FrameSet& Set(int id) { return id == 0 ? Garden() : SevenScenes(); }

// Args: dataset (0 garden, 1 7-Scenes), voxel mm, range m, semantics (0/1).
void BM_Geosem(benchmark::State& state) {
  const FrameSet& set = Set(static_cast<int>(state.range(0)));
  if (set.frames.empty()) {
    state.SkipWithError("7-Scenes frames not found");
    return;
  }
  const double voxel = state.range(1) * 1e-3;
  const bool sem = state.range(3) != 0 && state.range(0) == 0;
  TsdfMapOptions mo;
  mo.voxel_size = voxel;
  if (!sem) mo.class_ids.clear();
  IntegratorOptions io;
  io.min_range = set.min_range;
  io.max_range = static_cast<double>(state.range(2));
  io.truncation = 3 * voxel;
  io.threads = Threads();
  io.vectorize = std::getenv("GEOSEM_BENCH_SCALAR") == nullptr;
  TsdfIntegrator integ(io);
  // Like Open3D's VoxelBlockGrid, whose constructor allocates and zero-fills its whole block
  // capacity (RSS +160 MB for 40000 blocks, outside the timing), geosem's map reserves and
  // touches its storage outside the timing. Without it, the first touch of new memory is timed:
  // on this VM that costs ~14 us per 4 KB page.
  constexpr size_t kReserveBlocks = 10240;  // > the 7.5k blocks of 24 garden frames at 3 cm / 10 m
  auto map = std::make_unique<TsdfMap>(mo);
  map->Reserve(kReserveBlocks);
  size_t i = 0;
  double alloc_ms = 0, update_ms = 0, total_ms = 0;
  for (auto _ : state) {
    const BenchFrame& f = set.frames[i % set.frames.size()];
    SemanticFrame s;
    if (sem) s.scores = &f.scores;
    const IntegrateStats st = integ.Integrate(map.get(), f.depth, f.camera, f.cam_from_world, s);
    alloc_ms += st.alloc_ms;
    update_ms += st.update_ms;
    total_ms += st.total_ms;
    if (++i % set.frames.size() == 0) {
      state.PauseTiming();
      map = std::make_unique<TsdfMap>(mo);
      map->Reserve(kReserveBlocks);
      state.ResumeTiming();
    }
  }
  state.counters["blocks"] = map->num_blocks();
  // Wall-clock phases per frame (the rest of total_ms is the per-pixel pre-pass and checks).
  const double n = std::max<double>(1, static_cast<double>(i));
  state.counters["alloc_ms"] = alloc_ms / n;
  state.counters["update_ms"] = update_ms / n;
  state.counters["other_ms"] = (total_ms - alloc_ms - update_ms) / n;
}

// Args: dataset, voxel mm, range m, block resolution.
void BM_Open3dVoxelBlockGrid(benchmark::State& state) {
  const FrameSet& set = Set(static_cast<int>(state.range(0)));
  if (set.frames.empty()) {
    state.SkipWithError("7-Scenes frames not found");
    return;
  }
  const float voxel = state.range(1) * 1e-3f, depth_max = static_cast<float>(state.range(2));
  const int64_t res = state.range(3);
  auto make = [&] {
    return std::make_unique<o3t::VoxelBlockGrid>(std::vector<std::string>{"tsdf", "weight"},
                                                 std::vector<o3c::Dtype>{o3c::Float32, o3c::Float32},
                                                 std::vector<o3c::SizeVector>{{1}, {1}}, voxel, res, 40000,
                                                 o3c::Device("CPU:0"));
  };
  auto vbg = make();
  size_t i = 0;
  for (auto _ : state) {
    const size_t k = i % set.frames.size();
    o3c::Tensor coords =
        vbg->GetUniqueBlockCoordinates(set.o3d_depth[k], set.o3d_intrinsic, set.o3d_extrinsic[k], 1.0f, depth_max, 3.0f);
    vbg->Integrate(coords, set.o3d_depth[k], set.o3d_intrinsic, set.o3d_extrinsic[k], 1.0f, depth_max, 3.0f);
    if (++i % set.frames.size() == 0) {
      state.PauseTiming();
      vbg = make();
      state.ResumeTiming();
    }
  }
}

// Args: dataset, voxel mm, range m. (The legacy volume truncates depth at the RGBD image's
// depth_trunc: the frames are prepared with 10 m (garden) / 4 m; a 5 m run re-truncates.)
void BM_Open3dLegacyScalable(benchmark::State& state) {
  const FrameSet& set0 = Set(static_cast<int>(state.range(0)));
  if (set0.frames.empty()) {
    state.SkipWithError("7-Scenes frames not found");
    return;
  }
  const double voxel = state.range(1) * 1e-3, depth_max = static_cast<double>(state.range(2));
  std::vector<std::shared_ptr<open3d::geometry::RGBDImage>> rgbd;
  for (const auto& r : set0.rgbd) {
    auto c = std::make_shared<open3d::geometry::RGBDImage>(*r);
    float* d = reinterpret_cast<float*>(c->depth_.data_.data());
    for (int p = 0; p < c->depth_.width_ * c->depth_.height_; ++p)
      if (d[p] > depth_max) d[p] = 0;
    rgbd.push_back(c);
  }
  auto make = [&] {
    return std::make_unique<open3d::pipelines::integration::ScalableTSDFVolume>(
        voxel, 3 * voxel, open3d::pipelines::integration::TSDFVolumeColorType::NoColor);
  };
  auto vol = make();
  size_t i = 0;
  for (auto _ : state) {
    const size_t k = i % rgbd.size();
    vol->Integrate(*rgbd[k], set0.legacy_intrinsic, set0.extrinsic[k]);
    if (++i % rgbd.size() == 0) {
      state.PauseTiming();
      vol = make();
      state.ResumeTiming();
    }
  }
}

void Integration(benchmark::internal::Benchmark* b, bool vbg) {
  for (int voxel : {30, 50, 100})
    for (int range : {5, 10}) b->Args({0, voxel, range, vbg ? 8 : 0});
  for (int voxel : {10, 20, 40}) b->Args({1, voxel, 4, vbg ? 8 : 0});
  b->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK(BM_Geosem)->Apply([](benchmark::internal::Benchmark* b) {
  for (int sem : {0, 1})
    for (int voxel : {30, 50, 100})
      for (int range : {5, 10}) b->Args({0, voxel, range, sem});
  for (int voxel : {10, 20, 40}) b->Args({1, voxel, 4, 0});
  b->Unit(benchmark::kMillisecond)->UseRealTime();
});
BENCHMARK(BM_Open3dVoxelBlockGrid)->Apply([](benchmark::internal::Benchmark* b) {
  Integration(b, true);
  b->Args({0, 30, 5, 16})->Args({1, 20, 4, 16});  // Open3D's usual 16^3 blocks
});
BENCHMARK(BM_Open3dLegacyScalable)->Apply([](benchmark::internal::Benchmark* b) { Integration(b, false); });

// Whole-map mesh extraction of the 24 fused garden frames at 3 cm / 5 m.
void BM_MeshGeosem(benchmark::State& state) {
  const FrameSet& set = Garden();
  TsdfMapOptions mo;
  mo.voxel_size = 0.03;
  if (state.range(0) == 0) mo.class_ids.clear();
  TsdfMap map(mo);
  IntegratorOptions io;
  io.threads = Threads();
  TsdfIntegrator integ(io);
  for (const BenchFrame& f : set.frames)
    integ.Integrate(&map, f.depth, f.camera, f.cam_from_world, {state.range(0) ? &f.scores : nullptr, nullptr});
  MeshOptions m;
  m.threads = Threads();
  size_t faces = 0;
  for (auto _ : state) faces = ExtractMesh(map, m).num_faces();
  state.counters["faces"] = static_cast<double>(faces);
}
BENCHMARK(BM_MeshGeosem)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MeshOpen3dVoxelBlockGrid(benchmark::State& state) {
  const FrameSet& set = Garden();
  o3t::VoxelBlockGrid vbg({"tsdf", "weight"}, {o3c::Float32, o3c::Float32}, {{1}, {1}}, 0.03f, state.range(0), 40000,
                          o3c::Device("CPU:0"));
  for (size_t k = 0; k < set.frames.size(); ++k) {
    o3c::Tensor coords =
        vbg.GetUniqueBlockCoordinates(set.o3d_depth[k], set.o3d_intrinsic, set.o3d_extrinsic[k], 1.0f, 5.0f, 3.0f);
    vbg.Integrate(coords, set.o3d_depth[k], set.o3d_intrinsic, set.o3d_extrinsic[k], 1.0f, 5.0f, 3.0f);
  }
  size_t faces = 0;
  for (auto _ : state) faces = vbg.ExtractTriangleMesh(0.0f).GetTriangleIndices().GetLength();
  state.counters["faces"] = static_cast<double>(faces);
}
BENCHMARK(BM_MeshOpen3dVoxelBlockGrid)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MeshOpen3dLegacyScalable(benchmark::State& state) {
  const FrameSet& set = Garden();
  open3d::pipelines::integration::ScalableTSDFVolume vol(0.03, 0.09,
                                                         open3d::pipelines::integration::TSDFVolumeColorType::NoColor);
  for (size_t k = 0; k < set.frames.size(); ++k) {
    auto c = std::make_shared<open3d::geometry::RGBDImage>(*set.rgbd[k]);
    float* d = reinterpret_cast<float*>(c->depth_.data_.data());
    for (int p = 0; p < c->depth_.width_ * c->depth_.height_; ++p)
      if (d[p] > 5.0f) d[p] = 0;
    vol.Integrate(*c, set.legacy_intrinsic, set.extrinsic[k]);
  }
  size_t faces = 0;
  for (auto _ : state) faces = vol.ExtractTriangleMesh()->triangles_.size();
  state.counters["faces"] = static_cast<double>(faces);
}
BENCHMARK(BM_MeshOpen3dLegacyScalable)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace geosem::bench

BENCHMARK_MAIN();
