#!/usr/bin/env bash
# Renders the training and validation gardens of the shipped model (models/README.md).
#   scripts/make_training_data.sh [OUT_ROOT]      (default: ../geosem-data next to the repository)
# Training: 30 scene numbers x 2 lightings (all five used equally) x 4 rig positions spread along
# each garden's loop (4.1 / 4.7 m apart), i.e. 1200 left images. Validation and every reported
# number: scene 0288 (never trained on) in all five lightings, 4 positions 4.4 m apart (100 left
# images). About 5 GB, ~8 minutes on 2 cores. Deterministic: same command, same files.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-../geosem-data}
B=${GEOSEM_BIN:-build/geosem}
. scripts/render_gardens.sh
mkdir -p "$OUT/train" "$OUT/val"
render_pairs make_training_data "$OUT/train" 2 0001 0002 0003 0004 0005 0006 0007 0008 0009 0010 0011 0012 0013 \
  0014 0015 0016 0017 0018 0019 0020 0021 0022 0023 0024 0025 0026 0128 0160 0224 0256
for e in "${ENVS[@]}"; do
  [ -f "$OUT/val/${e}_0288/geosem-manifest.json" ] || $B synth --scene 0288 --env "$e" --frames 4 --step 4.4 --no-gt --quiet --out "$OUT/val"
done
echo "make_training_data: done -> $OUT/train (60 sequences), $OUT/val (5 sequences)"
