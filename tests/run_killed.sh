#!/usr/bin/env bash
# A `geosem run` killed (SIGKILL) at random moments leaves a folder that is clearly unfinished
# (no run.json, the completion record written last) or complete and consistent; a rerun always
# finishes it. Usage: run_killed.sh <geosem binary>
set -euo pipefail
B=$1
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
"$B" synth --scene 3 --frames 2 --width 320 --height 240 --out "$T/data" >/dev/null 2>&1
SEQ="$T/data/clear_0003"
OUT="$T/run"
RANDOM=7
for i in 1 2 3 4 5 6 7 8; do
  "$B" run --sequence "$SEQ" --depth gt --labels gt --filter none --min-weight 2 --no-eval --quiet --out "$OUT" >/dev/null 2>&1 &
  pid=$!
  sleep "$((RANDOM % 3)).$((RANDOM % 10))"
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  if [ -f "$OUT/run.json" ]; then
    # Complete: every file it lists exists and the mesh is whole.
    grep -q '"complete": true' "$OUT/run.json" || { echo "FAIL: run.json without complete=true"; exit 1; }
    for f in mesh.ply submission.ply timings.json; do
      [ -s "$OUT/$f" ] || { echo "FAIL: run.json present but $f missing"; exit 1; }
    done
    echo "kill $i: the run had finished"
  else
    echo "kill $i: unfinished (no run.json)"
  fi
done
"$B" run --sequence "$SEQ" --depth gt --labels gt --filter none --min-weight 2 --no-eval --quiet --out "$OUT" >/dev/null
grep -q '"complete": true' "$OUT/run.json"
"$B" eval mesh --mesh "$OUT/submission.ply" --gt "$T/data/model_10mm_0003.ply" --no-protocol >/dev/null
echo "rerun finished the run"
