#!/usr/bin/env bash
# Fusion benchmarks against Open3D 0.16 (same frames, same process): integration at 3/5/10 cm and
# 5/10 m on 640x480 garden frames and at 1/2/4 cm on the 50 real 7-Scenes frames, whole-map mesh
# extraction, incremental meshing, hash lookups and peak memory of a whole garden sequence.
# Installs Open3D (scripts/install-deps.sh --bench), builds build-bench/ (Release) and writes
# Google Benchmark JSON files:
#   docs/results/fusion_bench_1thread.json   OMP_NUM_THREADS=1 GEOSEM_BENCH_THREADS=1 (CPU time)
#   docs/results/fusion_bench_2threads.json  2 threads each (wall clock; the issue's setting)
#   docs/results/fusion_bench_misc.json      bench_fusion (meshing, hash, bytes/voxel), 2 threads
#   docs/results/fusion_bench_peak.json      bench_fusion peak RSS, alone
#
#   scripts/bench_fusion.sh                 # everything (about 15 minutes on 2 cores)
#   FILTER='BM_(Geosem|Open3dVoxelBlockGrid)/0/30/' REPS=5 scripts/bench_fusion.sh
# Run it on a quiet machine: Open3D's OpenMP loops slow down much more than geosem's TBB tasks
# when the cores are shared, which would flatter geosem.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build-bench}
OUT=${OUT:-docs/results}
REPS=${REPS:-3}
FILTER=${FILTER:-.}
MIN_TIME=${MIN_TIME:-1}

scripts/install-deps.sh --bench
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DGEOSEM_BUILD_TESTS=OFF \
  -DGEOSEM_BUILD_BENCHMARKS=ON -DGEOSEM_BENCH_OPEN3D=ON >/dev/null
ninja -C "$BUILD" bench_fusion_open3d bench_fusion
mkdir -p "$OUT"

args=(--benchmark_filter="$FILTER" --benchmark_min_time="$MIN_TIME" --benchmark_repetitions="$REPS"
      --benchmark_report_aggregates_only=true --benchmark_out_format=json)
echo "== integration and mesh extraction, 1 thread each (compare CPU time)"
OMP_NUM_THREADS=1 GEOSEM_BENCH_THREADS=1 "$BUILD/bench/bench_fusion_open3d" "${args[@]}" \
  --benchmark_out="$OUT/fusion_bench_1thread.json"
echo "== integration and mesh extraction, 2 threads each (compare wall time)"
OMP_NUM_THREADS=2 GEOSEM_BENCH_THREADS=2 "$BUILD/bench/bench_fusion_open3d" "${args[@]}" \
  --benchmark_out="$OUT/fusion_bench_2threads.json"
echo "== geosem meshing, hash, memory (2 threads)"
GEOSEM_BENCH_THREADS=2 "$BUILD/bench/bench_fusion" --benchmark_filter='BM_(HashLookup|Integrate|Mesh)' \
  --benchmark_min_time="$MIN_TIME" --benchmark_repetitions="$REPS" --benchmark_report_aggregates_only=true \
  --benchmark_out_format=json --benchmark_out="$OUT/fusion_bench_misc.json"
echo "== peak memory of a whole garden sequence (alone)"
"$BUILD/bench/bench_fusion" --benchmark_filter=Peak --benchmark_out_format=json \
  --benchmark_out="$OUT/fusion_bench_peak.json"
echo "wrote $OUT/fusion_bench_{1thread,2threads,misc,peak}.json"
