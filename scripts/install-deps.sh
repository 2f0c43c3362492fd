#!/usr/bin/env bash
# Install the Debian packages Smart Taxi needs, only those that are missing.
# Runs `apt-get update` and `apt-get install -y` only when something is missing.
#   install-deps.sh        what the build and `make test` need
#   install-deps.sh fuzz   that and clang 14 with libFuzzer (`make fuzz`, fuzz/)
#   install-deps.sh asan   the same as fuzz (`make test-asan` builds with clang 14)
set -euo pipefail

packages=(
  cmake make g++ pkg-config
  libgtest-dev libgmock-dev libbenchmark-dev
  libfmt-dev libcli11-dev nlohmann-json3-dev libtomlplusplus-dev
  libsqlite3-dev libpng-dev libgif-dev zlib1g-dev
  libssl-dev
  gnuplot-nox
)
# The ThreadSanitizer build (make test-tsan) uses g++'s libtsan, which comes with g++. The
# ASan+UBSan build (make test-asan) and the fuzz targets need clang and its runtimes (libFuzzer).
if [ "${1:-}" = "fuzz" ] || [ "${1:-}" = "asan" ]; then
  packages+=(clang-14 libclang-rt-14-dev)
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
