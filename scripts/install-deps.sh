#!/usr/bin/env bash
# Installs every Debian 12 package that geosem's build, tests, benchmarks and demo need.
# LibTorch (libtorch-dev 1.13, CPU) runs on OpenBLAS (libopenblas0-pthread): with Debian's default
# reference BLAS it is several times slower. libgloo-dev: the Gloo headers that LibTorch's c10d
# ProcessGroupGloo needs (data-parallel `geosem train --world-size N`; without them training runs
# on one process only).
# nodejs + npm build the report's 3D viewer (web/: `npm ci` from web/package-lock.json runs in the
# build); chromium runs the report's browser test (ctest report/browser). Without them geosem still
# builds, reports fall back to tables and PNGs, and the browser test is skipped.
# gnuplot-nox draws the PNG plots of the experiments (Fig. 4, Fig. 5).
# pybind11-dev + python3-dev build the Python module (python/); python3-numpy, python3-pytest and
# python3-open3d run its tests and examples (Open3D interop). python3-torch (the same 1.13 build
# as libtorch-dev): the PyTorch side of the benchmarks (bench/allreduce.py) and the torchrun-style
# agent store in tests/distributed.sh.
# clang + libclang-rt-14-dev build the libFuzzer targets (fuzz/, scripts/fuzz.sh; ASan + UBSan).
# Idempotent: packages already installed are skipped without touching apt.
#   scripts/install-deps.sh            build + tests + demo
#   scripts/install-deps.sh --bench    also Open3D, NumPy and SciPy (side-by-side benchmarks)
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libtbb-dev libpng-dev libopencv-dev libembree-dev libnanoflann-dev
  libcli11-dev libspdlog-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
  libtorch-dev libopenblas0-pthread libgloo-dev
  nodejs chromium
  clang libclang-rt-14-dev
  gnuplot-nox
  pybind11-dev python3-dev python3-numpy python3-pytest python3-open3d
  python3-torch
)
# Debian's npm package; a NodeSource nodejs ships npm itself and conflicts with it.
command -v npm >/dev/null 2>&1 || PACKAGES+=(npm)
for arg in "$@"; do
  case "$arg" in
    --bench) PACKAGES+=(libopen3d-dev python3-scipy) ;;
    *) echo "install-deps.sh: unknown option $arg" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
