#!/usr/bin/env bash
# Installs dependencies, builds geosem (Release, tests on) in build/ and runs the whole test suite.
#   scripts/test.sh                 normal build in build/
#   GEOSEM_SANITIZE=1 scripts/test.sh   ASan + UBSan build in build-asan/
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
BUILD=build
EXTRA=()
if [ "${GEOSEM_SANITIZE:-0}" = "1" ]; then
  BUILD=build-asan
  EXTRA=(-DGEOSEM_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo)
fi
cmake -S . -B "$BUILD" -G Ninja -DGEOSEM_BUILD_TESTS=ON -DGEOSEM_BUILD_BENCHMARKS=ON -DGEOSEM_WITH_TORCH=${GEOSEM_WITH_TORCH:-ON} "${EXTRA[@]}"
cmake --build "$BUILD" -j "$(nproc)"
ctest --test-dir "$BUILD" --output-on-failure -j "$(nproc)"
# Every parser's libFuzzer target for 20 s over its committed corpus (ASan + UBSan; docs/reliability.md).
if [ "${GEOSEM_SANITIZE:-0}" != "1" ]; then scripts/fuzz.sh "${GEOSEM_FUZZ_SECONDS:-20}"; fi
