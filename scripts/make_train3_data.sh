#!/usr/bin/env bash
# Renders 30 more training gardens for the 3WAY model (models/README.md, "multitask_3way.pt"):
# scenes 0077-0106, which neither the first training set (0001-0026, 0128, 0160, 0224, 0256), the
# uncertainty head's gardens (0027-0046) nor the held-out ones (0288, 0301-0303) use; 2 lightings
# each (all five equally often), 4 rig positions, all 5 left cameras: 1200 images in OUT/train3.
#   scripts/make_more_training_data.sh [OUT_ROOT]   (default ../geosem-data; ~5 GB, ~8 min on 2 cores)
# Deterministic: same command, same files; a finished sequence (its manifest) is kept.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-../geosem-data}
B=${GEOSEM_BIN:-build/geosem}
. scripts/render_gardens.sh
render_pairs make_train3_data "$OUT/train3" 2 $(seq -f '%04g' 77 106)
echo "make_train3_data: done -> $OUT/train3 (60 sequences)"
