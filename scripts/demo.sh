#!/usr/bin/env bash
# The demo: installs dependencies, builds geosem and runs the online pipeline on a small garden:
#   render scene 0288 (held out from training; 8 rig positions x 10 cameras, GT cloud, overview,
#   contact sheet) unless already there
#   -> geosem run: per stereo pair SGBM stereo -> the shipped multi-task network
#      (models/multitask_3way_unc.pt: refined depth + class probabilities + depth uncertainty) -> Background and depth-
#      gradient filter -> semantic TSDF fusion (3 cm, 0.5-5 m) -> incremental mesh. No ground
#      truth anywhere in the chain. Evaluated against the GT cloud (Tables 4, 5, 3DRMS protocol,
#      heat maps), with 2D metrics of the network, per-stage timings and a top view of the mesh
#      beside the GT (demo-out/top_view.png).
#   -> for comparison, raw ELAS stereo depth fused with GT labels (demo-out/run_elas_gt_labels).
#   -> geosem report: demo-out/report/index.html, both runs side by side (3D viewer, tables, plots).
# Writes everything under demo-out/ (override with GEOSEM_DEMO_OUT). About 3 minutes after the build.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DGEOSEM_BUILD_TESTS=ON -DGEOSEM_WITH_TORCH=${GEOSEM_WITH_TORCH:-ON} >/dev/null
cmake --build build -j "$(nproc)" --target geosem
OUT=${GEOSEM_DEMO_OUT:-demo-out}
B=./build/geosem
FRAMES=${GEOSEM_DEMO_FRAMES:-8}
SEQ="$OUT/data/clear_0288"
GT="$OUT/data/model_10mm_0288.ply"
# Scene 0288 is held out: the shipped network never saw it in training.
if [ ! -f "$OUT/data/.demo-frames-$FRAMES" ]; then
  if [ -d "$OUT/data" ]; then
    # Only a garden this script rendered (it leaves a marker) is replaced.
    # (an earlier demo left its marker, or at least its contact sheet beside the data)
    if ! ls "$OUT"/data/.demo-frames-* >/dev/null 2>&1 && [ ! -f "$OUT/contact_sheet.png" ]; then
      echo "demo: $OUT/data exists and was not written by the demo; set GEOSEM_DEMO_OUT" >&2
      exit 2
    fi
    rm -rf "$OUT/data"
  fi
  $B demo --out "$OUT" --scene 288 --env clear --frames "$FRAMES"
  touch "$OUT/data/.demo-frames-$FRAMES"
fi
if [ -f build/CMakeCache.txt ] && grep -q "GEOSEM_WITH_TORCH:BOOL=ON" build/CMakeCache.txt; then
  # The paper's best setting (the defaults): network depth and labels, gradient filter, 3 cm, 0.5-5 m.
  $B run --sequence "$SEQ" --out "$OUT/run" --overwrite
else
  echo "[demo] built without LibTorch (GEOSEM_WITH_TORCH=OFF): the pipeline runs on ELAS depth and GT labels"
  $B run --sequence "$SEQ" --depth elas --labels gt --out "$OUT/run" --overwrite
fi
$B render --mesh "$OUT/run/mesh.ply" --gt "$GT" --out "$OUT/top_view.png"
# Comparison: raw ELAS stereo depth with GT labels, no filter.
$B run --sequence "$SEQ" --depth elas --labels gt --filter none --out "$OUT/run_elas_gt_labels" --overwrite --quiet --save-frames 0 \
  | grep -E "3DRMS|accuracy|^run:"
echo "[demo] pipeline output: $OUT/run/ (mesh.ply: class colours + vertex label; submission.ply; map.gstsdf;"
echo "       timings.json; metrics.json: 2D; submission.eval.json + heat/: 3D; frames/: sample depth + labels)"
echo "[demo] $OUT/top_view.png: the mesh from above beside the GT cloud"
echo "[demo] comparison (raw ELAS depth + GT labels): $OUT/run_elas_gt_labels/"
# The report: open demo-out/report/index.html in a browser (no server needed).
$B report --run "$OUT/run" --name pipeline --run "$OUT/run_elas_gt_labels" --name elas_gt_labels --out "$OUT/report" --overwrite
echo "[demo] report: $OUT/report/index.html (the network pipeline beside raw ELAS + GT labels)"
