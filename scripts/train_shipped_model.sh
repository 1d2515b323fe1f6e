#!/usr/bin/env bash
# Trains the shipped model models/multitask_sgbm.pt exactly as models/README.md states
# (seeded; resumable: run it again after an interruption and it continues from its checkpoint).
#   scripts/train_shipped_model.sh [DATA_ROOT] [RUN_DIR]
# DATA_ROOT comes from scripts/make_training_data.sh (default ../geosem-data).
# Two stages: 30 epochs at a 160x120 working scale (70 min on 2 cores), then 8 epochs of
# fine-tuning at 240x180 (35 min), which is the shipped model's working resolution.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
RUN=${2:-../geosem-train}
mkdir -p "$RUN"
# Stage 1: from scratch at 160x120 (128x96 crops).
nice -n 10 build/geosem train --model multitask --depth-input sgbm \
  --data "$DATA/train" --val "$DATA/val" \
  --epochs 30 --batch 8 --width 0.25 --work-size 160x120 --crop 128x96 \
  --lr 1e-3 --lr-min 2e-5 --alpha 0.5 --depth-scale 10 --class-weights sqrt --seed 1 \
  --checkpoint-minutes 4 --resume --out "$RUN/multitask_sgbm_160.pt"
# Stage 2: fine-tuned at 240x180 (192x144 crops), from stage 1's weights.
nice -n 10 build/geosem train --model multitask --depth-input sgbm --init "$RUN/multitask_sgbm_160.pt" \
  --data "$DATA/train" --val "$DATA/val" \
  --epochs 8 --batch 8 --width 0.25 --work-size 240x180 --crop 192x144 \
  --lr 3e-4 --lr-min 1e-5 --alpha 0.5 --depth-scale 10 --class-weights sqrt --seed 2 --val-every 2 \
  --checkpoint-minutes 4 --resume --out "$RUN/multitask_sgbm.pt"
