#!/usr/bin/env bash
# The paper's Table 2 (depth, + Fig. 4) and Table 3 (semantics) on geosem's own data, every
# network trained under the same budget (docs/baselines.md). Resumable: run it again after an
# interruption; finished models are never retrained, a model with a checkpoint continues from it.
#   scripts/run_tables_2_3.sh [DATA_ROOT] [OUT]        (data: scripts/make_training_data.sh)
#   GEOSEM_BUDGET="epochs=5,..." scripts/run_tables_2_3.sh ...   another budget (same for every model)
# Budget: all 1200 training images (60 sequences), 10 epochs, 160x120 working resolution,
# 128x96 crops, width 0.25, batch 8: 1500 steps per model, 7 models (U-Net, FuseNet, FuseNet-D,
# D3-Net, multi-task SGBM / ELAS / non-residual). Measured on this 2-core machine: 1.3 h of
# training on an idle machine (0.61 s per multi-task step), 3.6 h at a load average of 4 (the
# load when it was measured); + ELAS for the training images (~5 min, cached) and evaluation.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
OUT=${2:-../geosem-tables23}
BUDGET=${GEOSEM_BUDGET:-"epochs=10,images=0,size=160x120,crop=128x96,width=0.25,batch=8"}
for t in table3 table2; do
  nice -n 10 "${GEOSEM_BIN:-build/geosem}" experiment "$t" --train "$DATA/train" --val "$DATA/val" --out "$OUT" \
    --budget "$BUDGET" --seed 1 --class-weights sqrt --checkpoint-minutes 4 --threads 2
done
echo "run_tables_2_3: $OUT/table2.md, $OUT/table3.md, $OUT/fig4_*.png"
