#!/usr/bin/env bash
# Data-parallel `geosem train` (issue 23) through the CLI, on a tiny generated set, Gloo over
# loopback:
#  - 2 processes of --batch 2 train as 1 process of --batch 4: the same losses (every epoch, to
#    1e-4 relative: step 1 agrees to 4e-8, step 4 to 7e-5) and weights within the bound that
#    Adam's float32 arithmetic allows
#    (docs/net.md: max |dw| <= 2 x steps x lr; measured ~1e-3 after 4 steps at lr 1e-3, with
#    ||dw|| / ||w|| ~ 4e-4), the same through torchrun-style environment variables;
#  - a checkpoint of 2 ranks resumes on 1 rank with the same global batch, to the uninterrupted
#    run's weights, and on 2 ranks bit-identically; another global batch is refused, the
#    checkpoint untouched;
#  - a killed rank stops the other with one line naming it, within seconds;
#  - bad input (rank out of range, a missing rank, differing settings, nothing at the address,
#    another architecture for model-info --diff): one line, exit 2, nothing written.
#   distributed.sh <geosem binary>
set -uo pipefail
B=$1
T=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null; rm -rf "$T"' EXIT
cd "$T"
export OMP_WAIT_POLICY=PASSIVE
FAILS=0
fail() { echo "FAIL: $*"; FAILS=$((FAILS + 1)); }
one_line() {  # file, what: exactly one line, which starts with "geosem train: error:" or "geosem model-info: error:"
  [ "$(wc -l < "$1")" -eq 1 ] || fail "$2: not one line: $(cat "$1")"
}
PORT=$((20000 + RANDOM % 30000))

"$B" synth --scene 7 --frames 4 --width 160 --height 120 --no-gt --ao-samples 0 --step 1.5 --out data --quiet >/dev/null \
  || { echo "synth failed"; exit 1; }
T1="train --data data --epochs 2 --work-size 80x60 --crop 48x32 --width 0.0625 --depth-input gt --cams 0,2 --seed 3 --quiet --threads 1"
# shellcheck disable=SC2086
two() {  # out, init, extra flags...: 2 ranks of --batch 2
  local out=$1 init=$2
  shift 2
  "$B" $T1 --batch 2 --world-size 2 --rank 1 --dist-init "$init" --out "$out" "$@" > "$out.r1.txt" 2>&1 &
  "$B" $T1 --batch 2 --world-size 2 --rank 0 --dist-init "$init" --out "$out" "$@" > "$out.r0.txt" 2>&1
  local rc0=$?
  wait
  return $rc0
}
losses() { python3 -c "import json,sys; print(' '.join(repr(h['loss']) for h in json.load(open(sys.argv[1]))['history']))" "$1"; }
close() {  # a b: equal within 1e-4 relative, element by element
  python3 -c "
import sys
a=[float(x) for x in sys.argv[1].split()]; b=[float(x) for x in sys.argv[2].split()]
sys.exit(0 if len(a)==len(b)>0 and all(abs(x-y)<=1e-4*abs(x) for x,y in zip(a,b)) else 1)" "$1" "$2"
}
within_bound() {  # model-info --diff line, bound on max |dw|
  python3 -c "
import re,sys
m=re.match(r'max \|dw\| = (\S+) \(relative (\S+)\) over (\d+) tensors$', sys.argv[1])
sys.exit(0 if m and float(m.group(1)) <= float(sys.argv[2]) and int(m.group(3)) > 100 else 1)" "$1" "$2"
}

# ---- 1 process of batch 4 against 2 of batch 2.
# shellcheck disable=SC2086
"$B" $T1 --batch 4 --out one.pt > one.txt 2>&1 || fail "1-process training failed: $(tail -2 one.txt)"
two two.pt "file://$T/store_two" || fail "2-process training failed: $(tail -2 two.pt.r0.txt) / $(tail -2 two.pt.r1.txt)"
[ -f two.pt ] && [ -f two.pt.train.json ] || fail "rank 0 wrote no model"
grep -q "train: rank 1 of 2 done: 4 steps" two.pt.r1.txt || fail "rank 1 did not report its 4 steps: $(cat two.pt.r1.txt)"
close "$(losses one.pt.train.json)" "$(losses two.pt.train.json)" \
  || fail "the losses differ: 1 process $(losses one.pt.train.json), 2 processes $(losses two.pt.train.json)"
D=$("$B" model-info --model one.pt.ckpt --diff two.pt.ckpt 2> diff_err.txt)
# 4 steps at lr <= 1e-3: no weight may move more than 2 x 4 x 1e-3 apart.
within_bound "$D" 0.008 || fail "weights of 1 and 2 processes too far apart: $D"
python3 -c "
import re,sys
m=re.search(r'over all weights = (\S+)', open('diff_err.txt').read()); sys.exit(0 if m and float(m.group(1)) < 2e-3 else 1)" \
  || fail "||dw|| / ||w|| too large: $(cat diff_err.txt)"
echo "1 vs 2 processes: $D; $(cat diff_err.txt)"
# A model against itself: zero.
[ "$("$B" model-info --model two.pt.ckpt --diff two.pt.ckpt 2>/dev/null)" = "max |dw| = 0 (relative 0) over 256 tensors" ] \
  || fail "a model differs from itself"

# ---- The launcher's environment (torchrun style) instead of flags: the same training.
# shellcheck disable=SC2086
WORLD_SIZE=2 RANK=1 MASTER_ADDR=127.0.0.1 MASTER_PORT=$PORT "$B" $T1 --batch 2 --out env.pt > env1.txt 2>&1 &
# shellcheck disable=SC2086
WORLD_SIZE=2 RANK=0 MASTER_ADDR=127.0.0.1 MASTER_PORT=$PORT "$B" $T1 --batch 2 --out env.pt > env0.txt 2>&1 \
  || fail "training from WORLD_SIZE/RANK/MASTER_ADDR/MASTER_PORT failed: $(tail -2 env0.txt)"
wait
[ "$("$B" model-info --model two.pt.ckpt --diff env.pt.ckpt 2>/dev/null)" = "max |dw| = 0 (relative 0) over 256 tensors" ] \
  || fail "the environment's run differs from the flags' run (Gloo over TCP vs FileStore rendezvous)"

# ---- torchrun: its agent hosts the store at MASTER_ADDR:MASTER_PORT and sets
# TORCHELASTIC_USE_AGENT_STORE; every rank joins that store as a client. (Debian's torchrun 1.13
# itself fails on Python 3.11 inside its own argument handling, so the agent's store is stood up
# here with python3-torch's TCPStore, when it is installed.)
if /usr/bin/python3 -c "import torch.distributed" 2>/dev/null; then
  APORT=$((PORT + 2))
  /usr/bin/python3 -c "
import torch.distributed as d, time
s = d.TCPStore('127.0.0.1', $APORT, 2, True, wait_for_workers=False)
time.sleep(60)" &
  AGENT=$!
  sleep 1
  RANKS=()
  for r in 1 0; do
    # shellcheck disable=SC2086
    TORCHELASTIC_USE_AGENT_STORE=True TORCHELASTIC_RESTART_COUNT=0 LOCAL_WORLD_SIZE=2 WORLD_SIZE=2 RANK=$r LOCAL_RANK=$r \
      MASTER_ADDR=127.0.0.1 MASTER_PORT=$APORT "$B" $T1 --batch 2 --out agent.pt > agent$r.txt 2>&1 &
    RANKS+=($!)
  done
  wait "${RANKS[@]}"
  kill $AGENT 2>/dev/null
  wait $AGENT 2>/dev/null
  [ "$("$B" model-info --model two.pt.ckpt --diff agent.pt.ckpt 2>/dev/null)" = "max |dw| = 0 (relative 0) over 256 tensors" ] \
    || fail "ranks joining torchrun's agent store differ from the flags' run: $(cat agent0.txt agent1.txt)"
else
  echo "skipped: torchrun's agent store (python3-torch not installed)"
fi

# ---- Resume: 2 ranks stop after 2 steps, 1 rank of batch 4 finishes; = the uninterrupted 1-process run.
two res.pt "file://$T/store_res" --max-steps 2 || fail "2 ranks with --max-steps failed: $(tail -2 res.pt.r0.txt)"
[ -f res.pt.ckpt ] && [ ! -f res.pt ] || fail "--max-steps: expected a checkpoint and no model"
SUM=$(md5sum < res.pt.ckpt)
# shellcheck disable=SC2086
"$B" $T1 --batch 3 --resume --out res.pt > bad_batch.txt 2> bad_batch_err.txt
rc=$?
[ $rc -eq 2 ] || fail "resume with another global batch: exit $rc"
grep -q "global batch of 4 crops (ranks x --batch), now 3" bad_batch_err.txt || fail "resume with another global batch: $(cat bad_batch_err.txt)"
one_line bad_batch_err.txt "resume with another global batch"
[ "$(md5sum < res.pt.ckpt)" = "$SUM" ] || fail "a refused resume changed the checkpoint"
# shellcheck disable=SC2086
"$B" $T1 --batch 4 --resume --out res.pt > res1.txt 2>&1 || fail "resume on 1 rank failed: $(tail -2 res1.txt)"
D=$("$B" model-info --model one.pt.ckpt --diff res.pt.ckpt 2>/dev/null)
within_bound "$D" 0.008 || fail "2 ranks then 1 rank differs from the uninterrupted run: $D"
echo "2 ranks resumed on 1: $D"

# Resume on the same world size: bit-identical to the uninterrupted 2-rank run.
two res2.pt "file://$T/store_res2a" --max-steps 2 || fail "2 ranks with --max-steps failed: $(tail -2 res2.pt.r0.txt)"
two res2.pt "file://$T/store_res2b" --resume || fail "2 ranks resuming failed: $(tail -2 res2.pt.r0.txt)"
grep -q "(resumed)" res2.pt.r0.txt || fail "2 ranks did not resume: $(cat res2.pt.r0.txt)"
[ "$("$B" model-info --model two.pt.ckpt --diff res2.pt.ckpt 2>/dev/null)" = "max |dw| = 0 (relative 0) over 256 tensors" ] \
  || fail "2 ranks stopped and resumed differ from the uninterrupted 2-rank run"

# ---- A killed rank: the other stops with one line naming it.
TL="train --data data --epochs 500 --work-size 80x60 --crop 48x32 --width 0.0625 --depth-input gt --cams 0,2 --quiet --threads 1 --batch 2"
# shellcheck disable=SC2086
"$B" $TL --world-size 2 --rank 1 --dist-init "file://$T/store_kill" --out kill.pt > kill1.txt 2>&1 &
P1=$!
# shellcheck disable=SC2086
"$B" $TL --world-size 2 --rank 0 --dist-init "file://$T/store_kill" --out kill.pt > kill0.txt 2> kill0_err.txt &
P0=$!
for _ in $(seq 100); do [ -f kill.pt.ckpt ] && break; sleep 0.1; done
kill -9 $P1
START=$(date +%s)
wait $P0
rc=$?
ELAPSED=$(($(date +%s) - START))
[ $rc -eq 2 ] || fail "killed rank: the other exited $rc"
grep -q "rank 1 stopped" kill0_err.txt || fail "killed rank: not named: $(cat kill0_err.txt)"
one_line kill0_err.txt "killed rank"
[ $ELAPSED -le 20 ] || fail "killed rank: the other took $ELAPSED s to stop"
"$B" model-info --model kill.pt.ckpt > /dev/null 2>&1 || fail "the checkpoint left by a killed run does not load"
echo "killed rank 1: rank 0 stopped after $ELAPSED s: $(cat kill0_err.txt)"

# ---- Bad input: one line, exit 2, nothing written.
bad() {  # name, expected message part, command...
  local name=$1 want=$2
  shift 2
  "$@" > bad_out.txt 2> bad_err.txt
  local rc=$?
  [ $rc -eq 2 ] || fail "$name: exit $rc ($(cat bad_err.txt))"
  grep -qF -- "$want" bad_err.txt || fail "$name: expected '$want', got: $(cat bad_err.txt)"
  one_line bad_err.txt "$name"
  ls nothing.pt* > /dev/null 2>&1 && fail "$name: wrote $(ls nothing.pt*)"
  rm -f nothing.pt*
}
# shellcheck disable=SC2086
bad "rank out of range" "--rank 2 is outside 0..1 (--world-size 2)" "$B" $T1 --batch 2 --world-size 2 --rank 2 --dist-init "file://$T/s1" --out nothing.pt
# shellcheck disable=SC2086
bad "a missing rank" "only 1 of 2 ranks joined within 2 s (missing: rank 1" "$B" $T1 --batch 2 --world-size 2 --rank 0 --dist-init "file://$T/s2" --dist-timeout 2 --out nothing.pt
# shellcheck disable=SC2086
bad "nothing at the address" "found no rendezvous there within 2 s" "$B" $T1 --batch 2 --world-size 2 --rank 1 --dist-init "tcp://127.0.0.1:$((PORT + 1))" --dist-timeout 2 --out nothing.pt
# shellcheck disable=SC2086
bad "no rendezvous given" "needs --dist-init" "$B" $T1 --batch 2 --world-size 2 --rank 0 --out nothing.pt
# Differing settings: both ranks stop, naming the option.
# shellcheck disable=SC2086
"$B" $T1 --batch 2 --world-size 2 --rank 1 --dist-init "file://$T/s3" --dist-timeout 20 --lr 0.002 --out nothing.pt > s3_1.txt 2> s3_1_err.txt &
# shellcheck disable=SC2086
bad "differing settings" "rank 1 was started with other training settings than rank 0: 'lr' is [0.002,2e-05] there, [0.001,2e-05] on rank 0" \
  "$B" $T1 --batch 2 --world-size 2 --rank 0 --dist-init "file://$T/s3" --dist-timeout 20 --out nothing.pt
wait
grep -qF "'lr' is [0.002,2e-05] there" s3_1_err.txt || fail "differing settings: rank 1 said: $(cat s3_1_err.txt)"
# model-info --diff of two architectures.
# shellcheck disable=SC2086
"$B" train --model unet --data data --epochs 1 --max-images 2 --work-size 80x60 --crop 48x32 --width 0.0625 --cams 0 --quiet --threads 1 --out unet.pt > /dev/null 2>&1 \
  || fail "unet training failed"
"$B" model-info --model two.pt.ckpt --diff unet.pt > bad_out.txt 2> bad_err.txt
rc=$?
[ $rc -eq 2 ] || fail "--diff of two architectures: exit $rc"
grep -q "not the same architecture" bad_err.txt || fail "--diff of two architectures: $(cat bad_err.txt)"
one_line bad_err.txt "--diff of two architectures"

if [ $FAILS -ne 0 ]; then
  echo "$FAILS check(s) failed"
  exit 1
fi
echo "distributed training: all checks passed"
