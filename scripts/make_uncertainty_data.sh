#!/usr/bin/env bash
# Renders the data of the depth-uncertainty head (docs/net.md, "How sure the network is"):
#   calib/  20 gardens the shipped network never saw (0027-0046) x 2 lightings x 4 rig positions,
#           all 5 left cameras = 800 images: the head is trained here, on errors the frozen
#           network really makes on unseen gardens (its own training gardens would teach it to
#           be overconfident);
#   val/    four held-out gardens (0288, 0301, 0302, 0303) x all five lightings x 4 positions
#           4.4 m apart = 400 images: every calibration number.
#   scripts/make_uncertainty_data.sh [OUT_ROOT]     (default ../geosem-unc-data; ~6 GB, ~8 min on 2 cores)
# Deterministic: same command, same files; a finished sequence (its manifest) is kept.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-../geosem-unc-data}
B=${GEOSEM_BIN:-build/geosem}
. scripts/render_gardens.sh
mkdir -p "$OUT/calib" "$OUT/val"
render_pairs make_uncertainty_data "$OUT/calib" 2 $(seq -f '%04g' 27 46)
for s in 0288 0301 0302 0303; do
  for e in "${ENVS[@]}"; do
    [ -f "$OUT/val/${e}_$s/geosem-manifest.json" ] || $B synth --scene "$s" --env "$e" --frames 4 --step 4.4 --no-gt --quiet --out "$OUT/val"
  done
  echo "make_uncertainty_data: held-out garden $s done"
done
echo "make_uncertainty_data: done -> $OUT/calib (40 sequences), $OUT/val (20 sequences)"
