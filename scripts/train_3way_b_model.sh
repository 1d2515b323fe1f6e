#!/usr/bin/env bash
# Stage 4 of the default network (models/README.md): the 3WAY network (models/multitask_3way.pt)
# trained further on 90 training gardens (the 60 it saw and 30 more: scripts/make_train3_data.sh,
# scenes 0077-0106), then its uncertainty head on the 20 gardens neither saw
# (scripts/make_uncertainty_data.sh), as scripts/train_3way_model.sh. Seeded; resumable: run it
# again after an interruption and it continues from its checkpoint.
#   scripts/train_3way_b_model.sh [DATA_ROOT] [UNC_DATA_ROOT] [RUN_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
UNC=${2:-../geosem-unc-data}
RUN=${3:-../geosem-train-3way-b}
mkdir -p "$RUN"
# Stage 4: from the 3WAY network (its SGBM variant, 3way colour, is inherited), 4 epochs over 90 gardens.
nice -n 10 build/geosem train --model multitask --depth-input sgbm \
  --init models/multitask_3way.pt --data "$DATA/train" "$DATA/train2" "$DATA/train3" --val "$DATA/val" \
  --epochs 4 --batch 8 --width 0.25 --work-size 240x180 --crop 192x144 \
  --lr 1.5e-4 --lr-min 1e-5 --alpha 0.5 --depth-scale 10 --class-weights sqrt --seed 5 --val-every 2 \
  --channels-last --checkpoint-minutes 4 --resume --out "$RUN/multitask_3way_b_net.pt"
# The uncertainty head on the frozen stage-4 network.
nice -n 10 build/geosem train --model multitask --depth-input sgbm --init "$RUN/multitask_3way_b_net.pt" \
  --uncertainty --uncertainty-kernel 3 --freeze encoder,semantics,depth \
  --data "$UNC/calib" --epochs 10 --batch 8 --work-size 240x180 --crop 192x144 \
  --lr 2e-3 --lr-min 2e-5 --seed 3 --channels-last --checkpoint-minutes 4 --resume --out "$RUN/multitask_3way_b.pt"
echo "train_3way_b_model: done -> $RUN/multitask_3way_b.pt (copy it and its .train.json to models/)"
