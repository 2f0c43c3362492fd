#!/usr/bin/env bash
# Install the Debian packages Smart Taxi needs, only those that are missing.
# Runs `apt-get update` and `apt-get install -y` only when something is missing.
#   install-deps.sh        what the build and `make test` need
#   install-deps.sh fuzz   that and clang 14 with libFuzzer (`make fuzz`, fuzz/)
#   install-deps.sh asan   the same as fuzz (`make test-asan` builds with clang 14)
#   install-deps.sh cluster  that and Slurm with munge (`make test-cluster`, a single-node cluster)
#   install-deps.sh bench  that and hyperfine (timing whole commands, e.g. `train` at N and 4N episodes)
set -euo pipefail

packages=(
  cmake make g++ pkg-config
  libgtest-dev libgmock-dev libbenchmark-dev
  libfmt-dev libcli11-dev nlohmann-json3-dev libtomlplusplus-dev
  libsqlite3-dev libpng-dev libgif-dev zlib1g-dev
  libssl-dev
  gnuplot-nox
  # The Python package (python/): pybind11, Debian's Python with NumPy, pytest, and what
  # `pip install --no-build-isolation .` into a venv needs; pandas and matplotlib for its examples;
  # Optuna for smarttaxi.optuna and its example (python/tests/test_optuna.py runs it).
  python3-dev pybind11-dev python3-numpy python3-pytest python3-venv python3-pip python3-setuptools python3-wheel
  python3-pandas python3-matplotlib python3-optuna
  # The deep agents (smarttaxi::deep, src/deep/): libtorch 1.13, CPU (docs/deep.md).
  libtorch-dev
)
# The ThreadSanitizer build (make test-tsan) uses g++'s libtsan, which comes with g++. The
# ASan+UBSan build (make test-asan) and the fuzz targets need clang and its runtimes (libFuzzer).
if [ "${1:-}" = "fuzz" ] || [ "${1:-}" = "asan" ]; then
  packages+=(clang-14 libclang-rt-14-dev)
fi
if [ "${1:-}" = "bench" ]; then
  packages+=(hyperfine)
fi
# make test-cluster (scripts/test-cluster.sh): Slurm's controller, node daemon and commands, and munge.
if [ "${1:-}" = "cluster" ]; then
  packages+=(slurm-wlm munge)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing missing packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
