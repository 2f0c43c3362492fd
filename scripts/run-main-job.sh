#!/usr/bin/env bash
# The main job of `make run`: `smart-taxi train` with its defaults (Taxi-v3, the tuned SARSA,
# 1000 episodes). It prints the summary and the paths of what it wrote.
set -euo pipefail
cli="$1"
"$cli" train
