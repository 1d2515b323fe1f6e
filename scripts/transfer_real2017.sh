#!/usr/bin/env bash
# Transfer to a new domain (docs/baselines.md): fine-tune only the semantic decoder of the shipped
# multi-task model on labelled-only gardens in the real2017 style (no GT depth at all), keeping the
# encoder and the depth path frozen (bit-identical depth), then report mIoU before / after on the
# held-out scene 0288 in that style and in the original style (forgetting).
#   scripts/transfer_real2017.sh [DATA_ROOT] [OUT]     (DATA_ROOT/val: scripts/make_training_data.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
OUT=${2:-../geosem-transfer}
B=build/geosem
MODEL=models/multitask_sgbm.pt
mkdir -p "$OUT/r17/train" "$OUT/r17/val"
for s in 0031 0032 0033 0034 0035 0036; do
  [ -f "$OUT/r17/train/clear_$s/.done" ] || { $B synth --scene "$s" --env clear --style real2017 --frames 4 --step 4.1 --no-gt --quiet --out "$OUT/r17/train" \
    && find "$OUT/r17/train/clear_$s" -name '*_dmap.bin' -delete && touch "$OUT/r17/train/clear_$s/.done"; }  # labelled-only
done
for e in clear overcast; do
  [ -f "$OUT/r17/val/${e}_0288/.done" ] || { $B synth --scene 0288 --env "$e" --style real2017 --frames 4 --step 4.4 --no-gt --quiet --out "$OUT/r17/val" && touch "$OUT/r17/val/${e}_0288/.done"; }
done
[ -f "$OUT/ft.pt" ] || nice -n 10 $B train --model multitask --init "$MODEL" --freeze encoder,depth \
  --data "$OUT/r17/train" --epochs 4 --batch 8 --width 0.25 --work-size 320x240 --crop 160x120 \
  --class-weights sqrt --seed 1 --checkpoint-minutes 4 --resume --threads 2 --out "$OUT/ft.pt"
for m in before:"$MODEL" after:"$OUT/ft.pt"; do
  tag=${m%%:*}; file=${m#*:}
  $B infer --sequence "$OUT/r17/val" --model "$file" --out "$OUT/infer_r17_$tag" --no-vis --threads 2 --quiet
  $B infer --sequence "$DATA/val" --model "$file" --out "$OUT/infer_orig_$tag" --no-vis --threads 2 --quiet
done
for f in "$OUT"/infer_*/metrics.json; do
  printf '%s: ' "$(basename "$(dirname "$f")")"; grep -o '"miou_1_8": [0-9.]*' "$f" | head -1
done
