#!/usr/bin/env bash
# Transfer to a new domain (docs/baselines.md): fine-tune only the semantic decoder of the shipped
# multi-task model on labelled-only gardens in the real2017 style (no GT depth at all), keeping the
# encoder and the depth path frozen (bit-identical depth), then report mIoU before / after on the
# held-out scene 0288 in that style and in the original style (forgetting), and on the one real
# 2017 frame of ../shared/data (an anecdote: one frame, no stereo partner, see below).
#   scripts/transfer_real2017.sh [DATA_ROOT] [OUT]     (DATA_ROOT/val: scripts/make_training_data.sh)
# Resumable: finished sequences (their manifests) and the fine-tuned model are kept.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../geosem-data}
OUT=${2:-../geosem-transfer}
B=${GEOSEM_BIN:-build/geosem}
MODEL=models/multitask_sgbm.pt
SCENES=(0031 0032 0033 0034 0035 0036 0037 0038 0039 0040 0041 0042)  # 12 x 4 positions x 5 left cams = 240 frames
ENVS=(clear cloudy overcast sunset twilight)
mkdir -p "$OUT/r17/train" "$OUT/r17/val"
i=0
for s in "${SCENES[@]}"; do
  e=${ENVS[$(( i % 5 ))]}; i=$(( i + 1 ))
  seq="$OUT/r17/train/${e}_$s"
  if [ ! -f "$seq/geosem-manifest.json" ]; then
    # Labelled-only, like the real 2017 data: the depth maps are removed and the folder adopted
    # anew (geosem manifest) so that its manifest lists what it holds.
    $B synth --scene "$s" --env "$e" --style real2017 --frames 4 --step 4.1 --no-gt --quiet --overwrite --out "$OUT/r17/train"
    find "$seq" -name '*_dmap.bin' -delete
    rm "$seq/geosem-manifest.json"
    $B manifest --dir "$seq" >/dev/null
  fi
done
for e in clear overcast; do
  [ -f "$OUT/r17/val/${e}_0288/geosem-manifest.json" ] || $B synth --scene 0288 --env "$e" --style real2017 --frames 4 --step 4.4 --no-gt --quiet --out "$OUT/r17/val"
done
[ -f "$OUT/ft.pt" ] || nice -n 10 $B train --model multitask --init "$MODEL" --freeze encoder,depth \
  --data "$OUT/r17/train" --epochs 4 --batch 8 --width 0.25 --work-size 240x180 --crop 192x144 \
  --class-weights sqrt --seed 1 --checkpoint-minutes 4 --resume --threads 2 --out "$OUT/ft.pt"

# The real 2017 frame as a one-frame sequence: its image twice (vcam_0, vcam_1 3 cm to the right,
# the rig's baseline), so stereo finds no disparity and the network gets an all-hole raw depth (its
# hole prior): semantics from RGB alone. Intrinsics of cam0 (calibration/camchain-*.yaml).
R=$OUT/real2017/clear_0000
if [ ! -f "$OUT/real2017/.made" ]; then
  rm -rf "$OUT/real2017"
  mkdir -p "$R/vcam_0" "$R/vcam_1"
  S=../shared/data/3drms/real-2017-sample
  for k in 0 1; do
    cp "$S/uvc_camera_cam_0_f00140_undist.png" "$R/vcam_$k/vcam_${k}_f00140_undist.png"
    cp "$S/uvc_camera_cam_0_f00140_gtr.png" "$R/vcam_$k/vcam_${k}_f00140_gtr.png"
  done
  echo "543.67 537.54 380.02 234.37 1 0 0 0 0 0 0" > "$R/vcam_0/vcam_0_f00140_cam.txt"
  echo "543.67 537.54 380.02 234.37 1 0 0 0 -0.03 0 0" > "$R/vcam_1/vcam_1_f00140_cam.txt"
  touch "$OUT/real2017/.made"
fi

for m in before:"$MODEL" after:"$OUT/ft.pt"; do
  tag=${m%%:*}; file=${m#*:}
  for d in r17:"$OUT/r17/val" orig:"$DATA/val"; do
    name=${d%%:*}; dir=${d#*:}
    [ -f "$OUT/infer_${name}_$tag/geosem-manifest.json" ] || \
      $B infer --sequence "$dir" --model "$file" --out "$OUT/infer_${name}_$tag" --no-vis --threads 2 --quiet --overwrite
  done
  [ -f "$OUT/real_$tag/geosem-manifest.json" ] || \
    $B infer --sequence "$R" --model "$file" --cams 0 --out "$OUT/real_$tag" --no-vis --threads 2 --quiet --overwrite
  $B eval semantics --pred "$OUT/real_$tag" --sequence "$R" --classes 1-8 --json "$OUT/real_${tag}_semantics.json" --quiet
done
for f in "$OUT"/infer_*/metrics.json; do
  printf '%s: ' "$(basename "$(dirname "$f")")"; grep -o '"miou_1_8": [0-9.]*' "$f" | head -1
done
for t in before after; do
  printf 'real 2017 frame, %s: ' "$t"; grep -o '"mean_iou_1_8": [0-9.]*\|"overall_accuracy": [0-9.]*' "$OUT/real_${t}_semantics.json" | head -2 | tr '\n' ' '; echo
done
