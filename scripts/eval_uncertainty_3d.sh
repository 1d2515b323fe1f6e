#!/usr/bin/env bash
# Issue 20's 3D numbers: uncertainty-weighted fusion against today's default and raw ELAS + GT
# labels, swept over the evidence threshold (geosem experiment uncertainty), on held-out gardens
# 0288, 0301, 0302, 0303 (clear) and 0288 at twilight, 10 rig positions x 5 pairs each, the
# 3DRMS protocol (3 cm voxels, 0.5-5 m). Results: OUT/<garden>/uncertainty.{json,md}, copied to
# docs/results/uncertainty/. Resumable (finished settings are kept).
#   scripts/eval_uncertainty_3d.sh [MODEL] [OUT]     (~30 min on 2 cores)
# GEOSEM_EXTRA adds network flags to every run, e.g. GEOSEM_EXTRA=--sgbm-pad-left or --int8.
set -euo pipefail
cd "$(dirname "$0")/.."
MODEL=${1:-models/multitask_3way_unc.pt}
OUT=${2:-../geosem-unc-3d}
B=${GEOSEM_BIN:-build/geosem}
mkdir -p "$OUT" docs/results/uncertainty
for g in "288 clear" "301 clear" "302 clear" "303 clear" "288 twilight"; do
  set -- $g
  name=$(printf '%04d' "$1")_$2
  nice -n 5 $B experiment uncertainty --scene "$1" --env "$2" --frames 10 --model "$MODEL" ${GEOSEM_EXTRA:-} --quiet \
    --min-weights ${GEOSEM_MIN_WEIGHTS:-0.25,0.5,0.75,1,2,3,4,6} --out "$OUT/$name" > "$OUT/$name.log"
  cp "$OUT/$name/uncertainty.json" "docs/results/uncertainty/3d_$name.json"
  cp "$OUT/$name/uncertainty.md" "docs/results/uncertainty/3d_$name.md"
  echo "eval_uncertainty_3d: $name done"
done
