#!/usr/bin/env bash
# Trains the depth-uncertainty head of models/multitask_sgbm_unc.pt on top of the shipped network,
# which stays frozen (docs/net.md, "How sure the network is"): the head alone learns, from gardens
# the network never saw (scripts/make_uncertainty_data.sh), how far off the network's depth is.
# Seeded and resumable: run it again after an interruption and it continues from its checkpoint.
#   scripts/train_uncertainty_head.sh [DATA_ROOT] [RUN_DIR]     (~20 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-unc-data}
RUN=${2:-../geosem-unc-train}
mkdir -p "$RUN"
nice -n 10 build/geosem train --model multitask --depth-input sgbm --init models/multitask_sgbm.pt \
  --uncertainty --uncertainty-kernel ${GEOSEM_UNC_KERNEL:-3} --freeze encoder,semantics,depth \
  --data "$DATA/calib" --epochs 10 --batch 8 --work-size 240x180 --crop 192x144 \
  --lr 2e-3 --lr-min 2e-5 --seed 3 --checkpoint-minutes 4 --resume --out "$RUN/multitask_sgbm_unc.pt"
