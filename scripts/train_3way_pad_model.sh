#!/usr/bin/env bash
# The 3WAY network (models/multitask_3way.pt) fine-tuned on SGBM_3WAY with the left border matched
# too (--sgbm-pad-left: docs/stereo.md, "The left border"), on the 90 training gardens of
# scripts/train_3way_b_model.sh, then its uncertainty head on the 20 gardens neither saw. A
# candidate for the default (models/README.md). Seeded; resumable.
#   scripts/train_3way_pad_model.sh [DATA_ROOT] [UNC_DATA_ROOT] [RUN_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
UNC=${2:-../geosem-unc-data}
RUN=${3:-../geosem-train-3way-pad}
mkdir -p "$RUN"
nice -n 10 build/geosem train --model multitask --depth-input sgbm --sgbm-pad-left \
  --init models/multitask_3way.pt --data "$DATA/train" "$DATA/train2" "$DATA/train3" --val "$DATA/val" \
  --epochs 2 --batch 8 --width 0.25 --work-size 240x180 --crop 192x144 \
  --lr 1e-4 --lr-min 1e-5 --alpha 0.5 --depth-scale 10 --class-weights sqrt --seed 6 --val-every 2 \
  --channels-last --checkpoint-minutes 4 --resume --out "$RUN/multitask_3way_pad_net.pt"
nice -n 10 build/geosem train --model multitask --depth-input sgbm --init "$RUN/multitask_3way_pad_net.pt" \
  --uncertainty --uncertainty-kernel 3 --freeze encoder,semantics,depth \
  --data "$UNC/calib" --epochs 10 --batch 8 --work-size 240x180 --crop 192x144 \
  --lr 2e-3 --lr-min 2e-5 --seed 3 --channels-last --checkpoint-minutes 4 --resume --out "$RUN/multitask_3way_pad.pt"
echo "train_3way_pad_model: done -> $RUN/multitask_3way_pad.pt"
