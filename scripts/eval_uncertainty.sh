#!/usr/bin/env bash
# Calibration of the network's uncertainty on the held-out gardens (docs/net.md, "How sure the
# network is"): for every garden x lighting of scripts/make_uncertainty_data.sh's val/ (0288,
# 0301, 0302, 0303 x 5 lightings, 20 images each), geosem infer --uncertainty
# --uncertainty-baselines, i.e. depth sparsification curves and AUSE of the learned sigma and of
# the two baselines (distance to the nearest stereo pixel, the mirrored pass's disagreement), the
# stereo-supported vs hole split, and the class confidence's reliability (ECE, 15 bins); then
# one pooled run. Summary: docs/results/uncertainty/calibration.json (+ per-sequence lines).
#   scripts/eval_uncertainty.sh [DATA_ROOT] [MODEL] [OUT]   (~6 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-unc-data}
MODEL=${2:-models/multitask_3way_unc.pt}
OUT=${3:-../geosem-unc-eval}
B=${GEOSEM_BIN:-build/geosem}
mkdir -p "$OUT" docs/results/uncertainty
for d in "$DATA"/val/*/; do
  s=$(basename "$d")
  [ -f "$OUT/$s/metrics.json" ] || nice -n 5 $B infer --sequence "$d" --model "$MODEL" --uncertainty --uncertainty-baselines \
      --out "$OUT/$s" --no-vis --quiet --threads 2 --overwrite > "$OUT/$s.log"
  echo "eval_uncertainty: $s done"
done
python3 scripts/summarise_uncertainty.py "$OUT" docs/results/uncertainty clear_0288 twilight_0288 twilight_0301 > docs/results/uncertainty/calibration.json
echo "eval_uncertainty: docs/results/uncertainty/calibration.json"
