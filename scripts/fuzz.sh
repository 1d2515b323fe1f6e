#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/: Debian clang, ASan + UBSan) in build-fuzz/ and runs each for
# SECONDS over a copy of its committed seed corpus (fuzz/corpus/<target>/; new inputs it finds go
# to build-fuzz/corpus/<target>/, crashes to build-fuzz/crashes/<target>/). Prints executions and
# findings per target; exits 1 if any target found a crash.
#   scripts/fuzz.sh [SECONDS] [TARGET ...]        (default 20 s each, every target; CI runs 20 s)
#   GEOSEM_FUZZ_TORCH=1 scripts/fuzz.sh ...       also the model-file target (fuzz/torch/)
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-20}
shift || true
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (scripts/install-deps.sh installs it)" >&2; exit 2; }
# GEOSEM_FUZZ_TORCH=1 also builds and runs fuzz_model (model files; compiles LibTorch headers: minutes).
TORCH=${GEOSEM_FUZZ_TORCH:-0}
CC=clang CXX=clang++ cmake -S fuzz -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DGEOSEM_FUZZ_TORCH=$([ "$TORCH" = 1 ] && echo ON || echo OFF) >/dev/null
cmake --build build-fuzz -j "$(nproc)" >/dev/null
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
  for s in fuzz/fuzz_*.cc; do TARGETS+=("$(basename "$s" .cc)"); done
  [ "$TORCH" = 1 ] && TARGETS+=(fuzz_model)
fi
found=0
for t in "${TARGETS[@]}"; do
  work=build-fuzz/corpus/$t
  crashes=build-fuzz/crashes/$t
  mkdir -p "$work" "$crashes"
  log=build-fuzz/$t.log
  seeds=fuzz/corpus/$t
  [ "$t" = fuzz_archive ] && seeds=fuzz/corpus/fuzz_model  # the same files: real model archives
  # -rss_limit_mb: 2 GB; -timeout: one input may take at most 30 s of wall time (generous: a
  # shared, loaded machine starves a niced fuzzer); -max_len covers the seeds.
  # The model-file target: LibTorch keeps static allocations alive (no leak check), and a corrupt
  # archive makes it request many GB, which geosem's normal build turns into std::bad_alloc and one
  # line: let ASan fail such allocations the same way instead of aborting.
  asan=detect_leaks=1
  extra=()
  if [ "$t" = fuzz_model ]; then asan=detect_leaks=0:allocator_may_return_null=1:max_allocation_size_mb=4096; extra=(-malloc_limit_mb=1000000 -rss_limit_mb=8192); fi
  ASAN_OPTIONS=$asan UBSAN_OPTIONS=print_stacktrace=1 \
    "build-fuzz/$t" "$work" "$seeds" -max_total_time="$SECONDS_EACH" -rss_limit_mb=2048 -timeout=30 \
    -max_len="$(case $t in fuzz_model|fuzz_archive) echo 300000;; *) echo 200000;; esac)" -artifact_prefix="$crashes/" -print_final_stats=1 "${extra[@]}" >"$log" 2>&1 && rc=0 || rc=$?
  execs=$(grep -m1 "stat::number_of_executed_units" "$log" | awk '{print $2}' || true)
  # A timeout that does not reproduce on its own (re-run: under 5 s) was the machine's load, not
  # the input: set aside in crashes/<target>/unreproducible/ and not counted.
  for f in "$crashes"/timeout-*; do
    [ -f "$f" ] || continue
    if timeout 5 "build-fuzz/$t" "$f" >/dev/null 2>&1; then
      mkdir -p "$crashes/unreproducible" && mv "$f" "$crashes/unreproducible/"
      echo "fuzz $t: $(basename "$f") does not reproduce (under 5 s alone): machine load, not counted"
    fi
  done
  n_crash=$(find "$crashes" -maxdepth 1 -type f | wc -l)
  printf 'fuzz %-16s %4ss  %10s execs  rc %d  %d crash file(s)\n' "$t" "$SECONDS_EACH" "${execs:-?}" "$rc" "$n_crash"
  if [ "$rc" -ne 0 ] || [ "$n_crash" -gt 0 ]; then
    found=1
    grep -E "ERROR|SUMMARY|runtime error|unexpected exception" "$log" | head -5 || true
  fi
done
exit $found
