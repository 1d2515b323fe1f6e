#!/usr/bin/env bash
# The GPU run, in one go (issue 23; docs/net.md "Training on a GPU"): on a machine with an NVIDIA
# GPU, geosem's Debian build dependencies (scripts/install-deps.sh) and the PyTorch wheel's CUDA
# LibTorch, it
#   1. builds geosem against that LibTorch (GEOSEM_TORCH_DIR) in build-gpu/,
#   2. runs the network's tests,
#   3. renders the training gardens and held-out 0288 (scripts/make_training_data.sh),
#   4. times a few training steps of the full-width network (--width 1, 320x240, --device cuda)
#      and sizes the epochs to the time left in the budget,
#   5. trains, then evaluates the model on held-out 0288 (all five lightings) with `geosem infer
#      --device cuda`, and times inference,
# and writes everything (logs, the model, metrics, timings, summary.json) to one folder.
#
#   scripts/gpu_train.sh [--out DIR] [--minutes M] [--data DIR]   (defaults: ../geosem-gpu, 14, ../geosem-gpu-data)
#   scripts/gpu_train.sh --dry-run [--out DIR]
# --dry-run: the same steps on the CPU with tiny sizes (2 small gardens, width 1/16, 64x48, a
# one-minute budget), against the existing build/ (no second build): CI runs it (ctest
# cli/gpu_train_dry_run) so the script is known to work before GPU time is spent on it.
# Budget (--minutes, wall time of the whole script): building takes 3-5 min on 16 cores, the data
# about 1.5 min, evaluation under a minute; the training gets what is left, less a 1.5 min margin.
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
DRY=0
OUT=
MINUTES=14
DATA=
while [ $# -gt 0 ]; do
  case "$1" in
    --dry-run) DRY=1 ;;
    --out) OUT=$2; shift ;;
    --minutes) MINUTES=$2; shift ;;
    --data) DATA=$2; shift ;;
    *) echo "gpu_train.sh: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
  esac
  shift
done
START=$(date +%s)
elapsed() { echo $(($(date +%s) - START)); }
say() { echo "gpu_train [$(elapsed) s]: $*" | tee -a "$OUT/log.txt"; }
export OMP_WAIT_POLICY=PASSIVE

if [ $DRY -eq 1 ]; then
  if [ -z "$OUT" ]; then  # a temporary folder, removed at the end
    TMP_ROOT=$(mktemp -d)
    trap 'rm -rf "$TMP_ROOT"' EXIT
    OUT=$TMP_ROOT/gpu-dry
  fi
  MINUTES=1
  DEVICE=cpu
  BUILD=${GEOSEM_BUILD_DIR:-$REPO/build}
  WIDTH=0.0625 WORK=64x48 CROP=48x32 BATCH=2 TIME_STEPS=3
else
  OUT=${OUT:-$REPO/../geosem-gpu}
  DEVICE=cuda
  BUILD=$REPO/build-gpu
  WIDTH=1 WORK=320x240 CROP=320x240 BATCH=8 TIME_STEPS=30
fi
# The data lives beside the output folder, not in it (geosem never writes into its inputs, and the
# raw-depth cache is written inside the data).
DATA=${DATA:-${OUT%/}-data}
mkdir -p "$OUT"
: > "$OUT/log.txt"
B=$BUILD/geosem
CORES=$(nproc)

# ---- 1. Build against the CUDA LibTorch.
if [ $DRY -eq 0 ]; then
  command -v nvidia-smi > /dev/null || { echo "gpu_train.sh: no nvidia-smi: not a GPU machine (try --dry-run)" >&2; exit 2; }
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
  TORCH_DIR=${GEOSEM_TORCH_DIR:-$(python3 -c "import torch, os; print(os.path.join(torch.utils.cmake_prefix_path, 'Torch'))")}
  python3 -c "import torch; assert torch.cuda.is_available(), 'PyTorch sees no GPU'; print('torch', torch.__version__, 'cuda', torch.version.cuda)" | tee -a "$OUT/log.txt"
  say "building against $TORCH_DIR"
  cmake -S "$REPO" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DGEOSEM_TORCH_DIR="$TORCH_DIR" \
    -DGEOSEM_BUILD_TESTS=ON -DGEOSEM_BUILD_BENCHMARKS=OFF -DGEOSEM_PYTHON=OFF -DGEOSEM_WEB=OFF > "$OUT/cmake.txt" 2>&1 \
    || { tail -20 "$OUT/cmake.txt"; exit 1; }
  ninja -C "$BUILD" -j "$CORES" geosem test_net_model test_net_train test_net_distributed > "$OUT/build.txt" 2>&1 \
    || { tail -30 "$OUT/build.txt"; exit 1; }
  say "built"
fi
[ -x "$B" ] || { echo "gpu_train.sh: no geosem binary at $B (build first)" >&2; exit 2; }

# ---- 2. Tests of the network (CPU tensors; the CUDA build's own LibTorch).
say "tests"
(cd "$BUILD" && ctest -R "^net/(model|train|distributed)$" --output-on-failure) > "$OUT/tests.txt" 2>&1 \
  || { tail -30 "$OUT/tests.txt"; say "tests FAILED"; exit 1; }
say "tests passed"

# ---- 3. Data.
if [ $DRY -eq 1 ]; then
  for s in 0003 0007; do
    [ -f "$DATA/train/clear_$s/geosem-manifest.json" ] || "$B" synth --scene $s --frames 2 --width 128 --height 96 --no-gt --ao-samples 0 --step 3 --quiet --out "$DATA/train" > /dev/null
  done
  [ -f "$DATA/val/clear_0288/geosem-manifest.json" ] || "$B" synth --scene 0288 --frames 2 --width 128 --height 96 --no-gt --ao-samples 0 --step 3 --quiet --out "$DATA/val" > /dev/null
else
  GEOSEM_BIN=$B "$REPO/scripts/make_training_data.sh" "$DATA" > "$OUT/data.txt" 2>&1 || { tail -5 "$OUT/data.txt"; exit 1; }
fi
say "data ready in $DATA"

# ---- 4. Time a few steps, size the epochs to the budget.
TRAIN="train --model multitask --depth-input sgbm --data $DATA/train --width $WIDTH --work-size $WORK --crop $CROP
       --batch $BATCH --lr 1e-3 --lr-min 2e-5 --alpha 0.5 --depth-scale 10 --class-weights sqrt --seed 1 --device $DEVICE"
# shellcheck disable=SC2086
"$B" $TRAIN --epochs 1000 --max-steps $TIME_STEPS --quiet --out "$OUT/timing.pt" > "$OUT/timing.txt" 2>&1 \
  || { tail -5 "$OUT/timing.txt"; exit 1; }
# "train: stopped at --max-steps N (epoch 1 of 1000), IMAGES images, median step S s; ..."
STEP_S=$(sed -n 's/.*median step \([0-9.]*\) s.*/\1/p' "$OUT/timing.txt" | tail -1)
IMAGES=$(sed -n 's/.*), \([0-9]*\) images,.*/\1/p' "$OUT/timing.txt" | tail -1)
[ -n "$STEP_S" ] && [ -n "$IMAGES" ] || { echo "gpu_train.sh: the timing run printed no step time: $(cat "$OUT/timing.txt")" >&2; exit 1; }
rm -f "$OUT/timing.pt.ckpt"
LEFT=$((MINUTES * 60 - $(elapsed) - 90))
[ $DRY -eq 1 ] && LEFT=20
EPOCHS=$(python3 -c "
import math; step=$STEP_S; left=$LEFT; n=$IMAGES; b=$BATCH
per_epoch=max(1, n//b)*step
print(max(1, int(left/per_epoch)))")
say "one step (batch $BATCH of $CROP, width $WIDTH) takes $STEP_S s; $IMAGES images; $LEFT s left -> $EPOCHS epochs"

# ---- 5. Train, evaluate, time inference.
# shellcheck disable=SC2086
"$B" $TRAIN --val "$DATA/val" --epochs "$EPOCHS" --val-every "$EPOCHS" --checkpoint-minutes 3 --resume --out "$OUT/model.pt" \
  > "$OUT/train.txt" 2> "$OUT/train_log.txt" || { tail -5 "$OUT/train_log.txt"; exit 1; }
say "$(grep "train: [0-9]* epochs" "$OUT/train.txt")"
"$B" infer --sequence "$DATA/val" --model "$OUT/model.pt" --device $DEVICE --out "$OUT/infer_val" --no-vis --threads "$CORES" \
  > "$OUT/infer.txt" 2>&1 || { tail -5 "$OUT/infer.txt"; exit 1; }
cp "$OUT/infer_val/metrics.json" "$OUT/metrics_val.json"
say "evaluated on held-out 0288"
python3 - "$OUT" "$DEVICE" "$STEP_S" "$BATCH" "$EPOCHS" "$(elapsed)" <<'EOF'
import json, os, sys
out, device, step_s, batch, epochs, wall = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6])
info = json.load(open(os.path.join(out, "model.pt.train.json")))
m = json.load(open(os.path.join(out, "metrics_val.json")))
timings = {}
for name in ("timings.json",):
    p = os.path.join(out, "infer_val", name)
    if os.path.exists(p):
        timings = json.load(open(p))
summary = {
    "device": device,
    "train": {"epochs": epochs, "steps": info.get("steps"), "seconds": info.get("train_seconds_last_run"),
              "step_seconds_median": info.get("step_seconds_median", step_s), "images_per_second": batch / step_s if step_s else None,
              "width": info["settings"]["model"]["width"], "crop": info["settings"]["crop"]},
    "validation_last_epoch": info["history"][-1].get("val") if info.get("history") else None,
    "held_out_0288": m,
    "infer_timings": timings,
    "script_wall_seconds": wall,
}
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=1)
print("gpu_train: summary.json written")
EOF
say "done: $OUT/summary.json"
