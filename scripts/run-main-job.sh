#!/usr/bin/env bash
# The main job of `make run`: for now, a few rollouts of Taxi-v3 shown as CSV and a render.
set -euo pipefail
cli="$1"
echo "== smart-taxi rollout (Taxi-v3, seed 42): reset, then North, North, West, Pickup"
printf 'reset 42\n1\n1\n3\n4\n' | "$cli" rollout
echo
echo "== smart-taxi render of the last state"
"$cli" render --state 328 --last-action 4 --color auto
