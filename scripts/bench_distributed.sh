#!/usr/bin/env bash
# Scaling of data-parallel `geosem train` on this machine (issue 23, docs/net.md): time per step
# and images per second for 1, 2 and 4 processes at one global batch (8 crops of 160x120, the
# shipped quarter-width network), threads per process = cores / processes (at least 1), and how
# much of a step is waiting for the other ranks; plus the Gloo all-reduce time of the network's
# 12.4 MB of gradients (bench/allreduce.py) and NumPy's SGEMM as the machine's reference figure.
#   scripts/bench_distributed.sh [build dir] [result json]
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-$REPO/build}
OUTJ=${2:-$REPO/docs/results/distributed/scaling.json}
B=$BUILD/geosem
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
export OMP_WAIT_POLICY=PASSIVE
CORES=$(nproc)
CPU=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
sgemm() { OPENBLAS_NUM_THREADS=$CORES /usr/bin/python3 -c "
import numpy as np, time
a=np.random.rand(2048,2048).astype(np.float32); b=a.copy(); a@b
t=[]
for _ in range(5):
    s=time.perf_counter(); a@b; t.append(time.perf_counter()-s)
t.sort(); print('%.1f' % (2*2048**3/t[2]/1e9))"; }
SG0=$(sgemm)
"$B" synth --scene 7 --frames 8 --width 320 --height 240 --no-gt --ao-samples 0 --step 1.0 --out "$T/data" --quiet > /dev/null
TR="train --data $T/data --epochs 6 --depth-input gt --cams 0,2 --quiet --seed 1 --checkpoint-minutes 100"
GLOBAL=8
rows=()
for N in 1 2 4; do
  LB=$((GLOBAL / N))
  TH=$((CORES / N)); [ "$TH" -ge 1 ] || TH=1
  if [ "$N" -eq 1 ]; then
    # shellcheck disable=SC2086
    "$B" $TR --batch $LB --threads $TH --out "$T/m1.pt" > "$T/r0_1.txt" 2>&1
  else
    for ((r = N - 1; r >= 1; r--)); do
      # shellcheck disable=SC2086
      "$B" $TR --batch $LB --threads $TH --world-size $N --rank $r --dist-init "file://$T/store$N" --out "$T/m$N.pt" > "$T/r${r}_$N.txt" 2>&1 &
    done
    # shellcheck disable=SC2086
    "$B" $TR --batch $LB --threads $TH --world-size $N --rank 0 --dist-init "file://$T/store$N" --out "$T/m$N.pt" > "$T/r0_$N.txt" 2>&1
    wait
  fi
  STEP=$(sed -n 's/.*median step \([0-9.]*\) s.*/\1/p' "$T/r0_$N.txt" | tail -1)
  COMM=$(sed -n 's/.*of which \([0-9.]*\) s waiting.*/\1/p' "$T/r0_$N.txt" | tail -1)
  rows+=("{\"processes\": $N, \"local_batch\": $LB, \"threads_per_process\": $TH, \"step_s\": $STEP, \"wait_s\": ${COMM:-0}, \"images_per_s\": $(python3 -c "print(round($GLOBAL/$STEP, 2))")}")
  echo "processes $N x batch $LB, $TH thread(s) each: median step $STEP s (waiting ${COMM:-0} s), $(python3 -c "print(round($GLOBAL/$STEP, 2))") img/s"
done
# The same 2 processes with per-rank BatchNorm (no per-layer all-reduces).
# shellcheck disable=SC2086
"$B" $TR --batch 4 --threads 1 --batchnorm local --world-size 2 --rank 1 --dist-init "file://$T/store_local" --out "$T/local.pt" > "$T/local1.txt" 2>&1 &
# shellcheck disable=SC2086
"$B" $TR --batch 4 --threads 1 --batchnorm local --world-size 2 --rank 0 --dist-init "file://$T/store_local" --out "$T/local.pt" > "$T/local0.txt" 2>&1
wait
LSTEP=$(sed -n 's/.*median step \([0-9.]*\) s.*/\1/p' "$T/local0.txt" | tail -1)
LWAIT=$(sed -n 's/.*of which \([0-9.]*\) s waiting.*/\1/p' "$T/local0.txt" | tail -1)
echo "processes 2 x batch 4, --batchnorm local: median step $LSTEP s (waiting $LWAIT s)"
# References: one process of batch 4 on 1 thread alone, and two such processes side by side
# (independent, no communication): what sharing the machine's cores and memory costs by itself.
# shellcheck disable=SC2086
"$B" $TR --batch 4 --threads 1 --out "$T/solo.pt" > "$T/solo.txt" 2>&1
SOLO=$(sed -n 's/.*median step \([0-9.]*\) s.*/\1/p' "$T/solo.txt" | tail -1)
# shellcheck disable=SC2086
"$B" $TR --batch 4 --threads 1 --out "$T/pair_a.pt" > "$T/pair_a.txt" 2>&1 &
# shellcheck disable=SC2086
"$B" $TR --batch 4 --threads 1 --out "$T/pair_b.pt" > "$T/pair_b.txt" 2>&1
wait
PAIR=$(sed -n 's/.*median step \([0-9.]*\) s.*/\1/p' "$T/pair_a.txt" "$T/pair_b.txt" | sort -n | tail -1)
echo "reference: 1 process of batch 4 on 1 thread: alone $SOLO s per step, beside a second one $PAIR s"
AR2=$(/usr/bin/python3 "$REPO/bench/allreduce.py" --world 2 --reps 20 --port $((29650 + RANDOM % 1000)))
AR4=$(/usr/bin/python3 "$REPO/bench/allreduce.py" --world 4 --reps 20 --port $((30650 + RANDOM % 1000)))
echo "all-reduce 12.4 MB: 2 ranks $AR2"
echo "all-reduce 12.4 MB: 4 ranks $AR4"
SG1=$(sgemm)
mkdir -p "$(dirname "$OUTJ")"
ROWS=$(IFS=,; echo "${rows[*]}")
cat > "$OUTJ" <<JSON
{"cpu": "$CPU", "cores": $CORES, "sgemm_gflops_before_after": [$SG0, $SG1], "global_batch": $GLOBAL,
 "crop": [160, 120], "width": 0.25, "date": "$(date -u +%F)",
 "runs": [$ROWS],
 "batchnorm_local_2_processes": {"step_s": $LSTEP, "wait_s": $LWAIT},
 "reference_batch4_1thread": {"alone_step_s": $SOLO, "beside_another_step_s": $PAIR},
 "allreduce_12MB": [$AR2, $AR4]}
JSON
echo "SGEMM $SG0 / $SG1 GFLOP/s; wrote $OUTJ"
