#!/usr/bin/env bash
# The shipped network on the held-out validation scene 0288 (all five lightings, 100 left images;
# scripts/make_training_data.sh renders it): 2D semantics and depth against GT, and the raw SGBM it
# refines (on its own pixels and hole-filled). Also the ablation that adds the upsampled
# correction to the full-resolution raw depth instead of composing at the working resolution.
#   scripts/eval_net.sh [DATA_ROOT] [MODEL]     -> docs/results/net_val.json, net_val_full_res_raw.json
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
MODEL=${2:-models/multitask_3way.pt}
OUT=${GEOSEM_EVAL_OUT:-../geosem-eval}
mkdir -p "$OUT" docs/results
build/geosem infer --sequence "$DATA/val" --model "$MODEL" --out "$OUT/net_val" --no-vis --threads 2
cp "$OUT/net_val/metrics.json" docs/results/net_val.json
build/geosem infer --sequence "$DATA/val" --model "$MODEL" --out "$OUT/net_val_wr" --no-vis --threads 2 --full-res-raw
cp "$OUT/net_val_wr/metrics.json" docs/results/net_val_full_res_raw.json
echo "eval_net: docs/results/net_val.json, docs/results/net_val_full_res_raw.json"
