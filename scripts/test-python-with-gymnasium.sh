#!/usr/bin/env bash
# The Python suite (python/tests) with Gymnasium importable, from a Gymnasium source folder: a
# local differential run (Gymnasium is not packaged in Debian, so `make test` and CI skip the
# tests that need it). Gymnasium's code is only put on PYTHONPATH; nothing is installed and
# nothing is written into the project.
#
#   scripts/test-python-with-gymnasium.sh SRC_DIR [PYTEST ARGS...]
#
# SRC_DIR: a Gymnasium source tree (the folder holding the `gymnasium` package), e.g.
#   git --git-dir=/path/to/Gymnasium.git archive v1.2.3 gymnasium | tar -x -C /tmp/gym123
# Environment: BUILD_DIR (default: build, with build/python and build/bin/smart-taxi from
# `make build`), PYTHON (default: /usr/bin/python3, Debian's, with numpy and pytest).
# Gymnasium needs numpy, cloudpickle and typing_extensions (Debian: python3-numpy,
# python3-cloudpickle, python3-typing-extensions) and farama_notifications, which Debian does not
# package: if it is missing, an empty stand-in module is made in a temporary folder for this run.
set -euo pipefail

if [[ $# -lt 1 || ! -d "$1/gymnasium" ]]; then
  echo "usage: $0 SRC_DIR [PYTEST ARGS...]  (SRC_DIR must hold Gymnasium's 'gymnasium' package folder)" >&2
  exit 2
fi
SRC_DIR=$(cd "$1" && pwd)
shift
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD_DIR=$(cd "${BUILD_DIR:-$ROOT/build}" 2>/dev/null && pwd) || { echo "no build folder: run 'make build' first (or set BUILD_DIR)" >&2; exit 2; }
PYTHON=${PYTHON:-/usr/bin/python3}
if [[ ! -d "$BUILD_DIR/python/smarttaxi" || ! -x "$BUILD_DIR/bin/smart-taxi" ]]; then
  echo "$BUILD_DIR has no python/smarttaxi or bin/smart-taxi: run 'make build' first" >&2
  exit 2
fi
for mod in numpy pytest cloudpickle typing_extensions; do
  if ! "$PYTHON" -c "import $mod" 2>/dev/null; then
    echo "$PYTHON cannot import $mod (Debian: apt-get install python3-${mod//_/-})" >&2
    exit 2
  fi
done

STUB=""
trap '[[ -n "$STUB" ]] && rm -rf "$STUB"' EXIT
EXTRA=""
if ! PYTHONPATH="$SRC_DIR" "$PYTHON" -c "import farama_notifications" 2>/dev/null; then
  STUB=$(mktemp -d /tmp/farama-notifications-stub.XXXXXX)
  mkdir "$STUB/farama_notifications"
  echo 'notifications = {}  # stand-in for the PyPI package (not in Debian): no notifications' >"$STUB/farama_notifications/__init__.py"
  EXTRA=":$STUB"
fi

export PYTHONPATH="$BUILD_DIR/python:$SRC_DIR$EXTRA"
export SMARTTAXI_TEST_DATA="$ROOT/tests/data" SMARTTAXI_CLI="$BUILD_DIR/bin/smart-taxi"
export SMARTTAXI_SOURCE_DIR="$ROOT" SMARTTAXI_BUILD_DIR="$BUILD_DIR"
version=$("$PYTHON" -c "import gymnasium, smarttaxi; assert smarttaxi.HAVE_GYMNASIUM; print(gymnasium.__version__, gymnasium.__file__)")
echo "Gymnasium $version"
# -rs lists skipped tests: with Gymnasium importable, none of test_gymnasium.py may be skipped.
"$PYTHON" -m pytest -q -p no:cacheprovider -rs "$ROOT/python/tests" "$@"
