#!/usr/bin/env bash
# Trains models/multitask_3way.pt (models/README.md): the shipped network fine-tuned on SGBM_3WAY
# raw depth (2x faster stereo than MODE_SGBM; issue 25, item 3), on 60 training gardens (the
# shipped 30 and 30 more: scripts/make_more_training_data.sh), then its uncertainty head on the
# 20 gardens neither saw (scripts/make_uncertainty_data.sh). Seeded; resumable: run it again
# after an interruption and it continues from its checkpoint.
#   scripts/train_3way_model.sh [DATA_ROOT] [UNC_DATA_ROOT] [RUN_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
UNC=${2:-../geosem-unc-data}
RUN=${3:-../geosem-train-3way}
mkdir -p "$RUN"
# Stage 3: from the shipped network (stages 1-2), its raw depth now SGBM_3WAY, colour.
nice -n 10 build/geosem train --model multitask --depth-input sgbm --sgbm-mode 3way \
  --init models/multitask_sgbm.pt --data "$DATA/train" "$DATA/train2" --val "$DATA/val" \
  --epochs 7 --batch 8 --width 0.25 --work-size 240x180 --crop 192x144 \
  --lr 3e-4 --lr-min 1e-5 --alpha 0.5 --depth-scale 10 --class-weights sqrt --seed 4 --val-every 2 \
  --channels-last --checkpoint-minutes 4 --resume --out "$RUN/multitask_3way_net.pt"
# The uncertainty head on the frozen stage-3 network (as scripts/train_uncertainty_head.sh).
nice -n 10 build/geosem train --model multitask --depth-input sgbm --init "$RUN/multitask_3way_net.pt" \
  --uncertainty --uncertainty-kernel 3 --freeze encoder,semantics,depth \
  --data "$UNC/calib" --epochs 10 --batch 8 --work-size 240x180 --crop 192x144 \
  --lr 2e-3 --lr-min 2e-5 --seed 3 --channels-last --checkpoint-minutes 4 --resume --out "$RUN/multitask_3way.pt"
echo "train_3way_model: done -> $RUN/multitask_3way.pt (copy it and its .train.json to models/)"
