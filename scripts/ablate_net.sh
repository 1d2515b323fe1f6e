#!/usr/bin/env bash
# Depth-head ablations of the multi-task network under one small, equal budget: 2 epochs over the
# shipped model's training set, the shipped settings and seed otherwise, validated on held-out
# 0288 at the 320x240 training scale:
#   full            residual head + hole prior (the shipped design)
#   no_hole_prior   holes of the raw depth start from 3 m instead of its background fill
#   no_residual     the depth head predicts depth outright (no correction of the raw input)
#   scripts/ablate_net.sh [DATA_ROOT] [RUN_DIR]   -> docs/results/net_ablation.json
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
RUN=${2:-../geosem-ablate}
mkdir -p "$RUN" docs/results
COMMON=(--model multitask --depth-input sgbm --data "$DATA/train" --val "$DATA/val" --epochs 2 --val-every 2
        --batch 8 --width 0.25 --work-size 320x240 --crop 160x120 --lr 1e-3 --lr-min 2e-5 --alpha 0.5
        --depth-scale 10 --class-weights sqrt --seed 1 --checkpoint-minutes 4 --resume)
VARIANTS=(full no_hole_prior no_residual)
for v in "${VARIANTS[@]}"; do
  extra=()
  [ "$v" = no_hole_prior ] && extra=(--no-hole-prior)
  [ "$v" = no_residual ] && extra=(--no-residual)
  [ -f "$RUN/$v.pt" ] || nice -n 10 build/geosem train "${COMMON[@]}" "${extra[@]}" --out "$RUN/$v.pt"
  echo "ablate_net: $v done"
done
{
  echo "{"
  sep=""
  for v in "${VARIANTS[@]}"; do
    printf '%s"%s": ' "$sep" "$v"
    build/geosem model-info --model "$RUN/$v.pt" --last-val
    sep=","
  done
  echo "}"
} > docs/results/net_ablation.json
echo "ablate_net: docs/results/net_ablation.json"
