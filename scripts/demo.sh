#!/usr/bin/env bash
# The demo: installs dependencies, builds geosem and runs it on a small synthetic garden:
#   render (2 rig positions x 10 cameras, GT cloud, overview, contact sheet)
#   -> ELAS stereo depth -> semantic TSDF fusion (stereo depth + GT labels, 3 cm, 0.5-5 m)
#   -> the labelled mesh and the 3DRMS submission, evaluated against the GT cloud (Tables 4, 5,
#      the 3DRMS protocol, error heat-map clouds).
# Writes everything under demo-out/ (override with GEOSEM_DEMO_OUT). About 15 s after the build.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DGEOSEM_BUILD_TESTS=ON >/dev/null
cmake --build build -j "$(nproc)" --target geosem
OUT=${GEOSEM_DEMO_OUT:-demo-out}
B=./build/geosem
$B demo --out "$OUT"
SEQ="$OUT/data/clear_0001"
$B stereo --sequence "$SEQ" --method elas --out "$OUT/stereo" --quiet
$B fuse --sequence "$SEQ" --depth "$OUT/stereo" --labels gt --out "$OUT/fused" --quiet
$B eval mesh --mesh "$OUT/fused/submission.ply" --gt "$OUT/data/model_10mm_0001.ply" --heatmaps "$OUT/fused/heat"
echo "[demo] fused mesh: $OUT/fused/mesh.ply (class colours, vertex label), submission: $OUT/fused/submission.ply,"
echo "       evaluation: $OUT/fused/submission.eval.json, heat maps: $OUT/fused/heat/{gt_to_mesh,mesh_to_gt}.ply"
