#!/usr/bin/env bash
# Runs killed (SIGKILL) at random moments leave a folder that is either complete and correct (its
# manifest, written last, lists every file with size and CRC-32, and the folder verifies) or
# clearly unfinished (no manifest: readers refuse it); a rerun always finishes it and removes the
# dead run's temporaries. Covers geosem run, stereo and synth. Usage: run_killed.sh <geosem binary>
set -euo pipefail
B=$1
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
"$B" synth --scene 3 --frames 2 --width 320 --height 240 --out "$T/data" >/dev/null 2>&1
SEQ="$T/data/clear_0003"
RANDOM=7
check_folder() {  # folder, reader command...
  local dir=$1
  shift
  if [ -f "$dir/geosem-manifest.json" ]; then
    [ ! -f "$dir/.geosem-incomplete" ] || { echo "FAIL: $dir has both a manifest and a journal"; exit 1; }
    "$@" >/dev/null 2>&1 || { echo "FAIL: $dir has a manifest but does not verify / read"; exit 1; }
    echo "complete"
  else
    if "$@" >/dev/null 2>&1; then echo "FAIL: $dir is unfinished but a reader accepted it"; exit 1; fi
    echo "unfinished"
  fi
}
kill_at_random() {  # max seconds, command...
  local max=$1
  shift
  "$@" >/dev/null 2>&1 &
  local pid=$!
  sleep "$((RANDOM % max)).$((RANDOM % 10))"
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
}
RUN=(run --sequence "$SEQ" --depth gt --labels gt --filter none --min-weight 2 --no-eval --quiet --overwrite --out "$T/run")
STEREO=(stereo --sequence "$SEQ" --quiet --overwrite --out "$T/st")
SYNTH=(synth --scene 4 --frames 1 --width 320 --height 240 --quiet --no-gt --overwrite --out "$T/data2")
for i in 1 2 3 4 5 6; do
  kill_at_random 6 "$B" "${RUN[@]}"
  echo "run kill $i: $(check_folder "$T/run" "$B" report --run "$T/run" --out "$T/rep_$i" --no-viewer --quiet)"
  kill_at_random 2 "$B" "${STEREO[@]}"
  echo "stereo kill $i: $(check_folder "$T/st" "$B" eval depth --pred "$T/st" --sequence "$SEQ" --json "$T/e.json" --quiet)"
  kill_at_random 2 "$B" "${SYNTH[@]}"
  echo "synth kill $i: $(check_folder "$T/data2/clear_0004" "$B" fuse --sequence "$T/data2/clear_0004" --min-weight 1 --quiet --out "$T/fu_$i")"
done
"$B" "${RUN[@]}" >/dev/null
"$B" "${STEREO[@]}" >/dev/null
"$B" "${SYNTH[@]}" >/dev/null
grep -q '"complete": true' "$T/run/run.json"
"$B" eval mesh --mesh "$T/run/submission.ply" --gt "$T/data/model_10mm_0003.ply" --json "$T/sub.eval.json" --no-protocol --quiet >/dev/null
"$B" eval depth --pred "$T/st" --sequence "$SEQ" --json "$T/e.json" --quiet >/dev/null
"$B" check --dataset "$T/data2/clear_0004" --quiet >/dev/null
left=$(find "$T" -name '*.tmp-*' | wc -l)
[ "$left" -eq 0 ] || { echo "FAIL: $left temporaries left after the reruns"; exit 1; }
echo "reruns finished every run; no temporaries left"
