#!/usr/bin/env bash
# The demo: installs dependencies, builds geosem and runs it on a small synthetic garden:
#   render (2 rig positions x 10 cameras, GT cloud, overview, contact sheet)
#   -> SGBM stereo + the shipped multi-task network (models/multitask_sgbm.pt): refined depth and
#      class maps for the 10 left images, with their 2D metrics (demo-out/net/metrics.json)
#   -> semantic TSDF fusion of the network's depth and labels (3 cm, 0.5-5 m) -> labelled mesh
#      and 3DRMS submission, evaluated against the GT cloud (Tables 4, 5, the 3DRMS protocol,
#      error heat-map clouds)
#   -> for comparison, the same fusion from ELAS stereo depth with GT labels.
# Writes everything under demo-out/ (override with GEOSEM_DEMO_OUT). About 30 s after the build.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DGEOSEM_BUILD_TESTS=ON -DGEOSEM_WITH_TORCH=${GEOSEM_WITH_TORCH:-ON} >/dev/null
cmake --build build -j "$(nproc)" --target geosem
OUT=${GEOSEM_DEMO_OUT:-demo-out}
B=./build/geosem
# Scene 0288 is held out: the shipped network never saw it in training.
$B demo --out "$OUT" --scene 288 --env clear
SEQ="$OUT/data/clear_0288"
if [ -f build/CMakeCache.txt ] && grep -q "GEOSEM_WITH_TORCH:BOOL=ON" build/CMakeCache.txt; then
  # Stereo + network -> fusion of the network's depth and labels: no ground truth in the map.
  $B infer --sequence "$SEQ" --out "$OUT/net" --quiet
  $B fuse --sequence "$SEQ" --depth "$OUT/net" --labels "$OUT/net" --out "$OUT/fused" --quiet
  $B eval mesh --mesh "$OUT/fused/submission.ply" --gt "$OUT/data/model_10mm_0288.ply" --heatmaps "$OUT/fused/heat"
  echo "[demo] network: $OUT/net/vcam_k/*_sem.png (classes), *_dmap.bin/.png (refined depth), metrics.json, timings.json"
  echo "[demo] fused mesh (network depth + labels): $OUT/fused/mesh.ply (class colours, vertex label),"
  echo "       submission: $OUT/fused/submission.ply, evaluation: $OUT/fused/submission.eval.json,"
  echo "       heat maps: $OUT/fused/heat/{gt_to_mesh,mesh_to_gt}.ply"
else
  echo "[demo] built without LibTorch (GEOSEM_WITH_TORCH=OFF): skipping the network"
fi
# Comparison: ELAS stereo depth with GT labels.
$B stereo --sequence "$SEQ" --method elas --out "$OUT/stereo" --quiet
$B fuse --sequence "$SEQ" --depth "$OUT/stereo" --labels gt --out "$OUT/fused_gt_labels" --quiet
$B eval mesh --mesh "$OUT/fused_gt_labels/submission.ply" --gt "$OUT/data/model_10mm_0288.ply"
echo "[demo] comparison (ELAS depth + GT labels): $OUT/fused_gt_labels/"
