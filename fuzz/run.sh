#!/usr/bin/env bash
# Runs each fuzz target for SECONDS seconds on its seed corpus (fuzz/corpus/<target>/) and prints
# the executions per target (libFuzzer's final stats). Fails if any target reports a crash, a
# leak, a timeout or a sanitizer error; the input that did it is saved in BUILD/artifacts/.
# New inputs the fuzzer finds go to BUILD/corpus/<target>/, never to the committed corpus.
#   fuzz/run.sh [BUILD [SECONDS [TARGET...]]]     (defaults: build-fuzz, 60, every target)
# FUZZ_JOBS=N runs N targets at a time (default 1; each target is one process on one core, so
# N = the number of cores gives every target the same SECONDS in less wall time).
# SECONDS = ci: the CI gate instead. Each target runs a fixed number of inputs (the table below,
# about 15 s each on the 2-core VM) from a fixed seed, so a run's result depends on the code and
# the committed corpus only, never on the machine's speed or luck: exploring for new findings is
# what the timed runs are for (random seeds), and what they find is fixed and kept in the corpus.
set -uo pipefail
build=${1:-build-fuzz}
seconds=${2:-60}
declare -A ci_runs=([run_config]=60000 [fare_config]=30000 [qtable_csv]=60000 [qtable_binary]=120000
  [checkpoint]=1200 [rollout]=4000 [store]=6000 [store_roundtrip]=300 [map]=200000
  [report_run]=1000 [stored_summary]=20000 [value_list]=40000 [replay_state]=400000)
shift $(( $# < 2 ? $# : 2 ))
src=$(cd "$(dirname "$0")" && pwd)
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(run_config fare_config qtable_csv qtable_binary checkpoint rollout store store_roundtrip map report_run
    stored_summary value_list replay_state)
fi

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"
mkdir -p "$build/artifacts" "$build/logs"
jobs=${FUZZ_JOBS:-1}
run_one() {
  local t=$1 exe="$build/fuzz_$1" log="$build/logs/$1.log"
  local budget=(-max_total_time="$seconds") corpus=("$build/corpus/$t" "$src/corpus/$t") launch=(env) wrap=()
  local work="$build/work/$t"
  if [ "$seconds" = ci ]; then
    # From the committed corpus alone, into a fresh folder; without address randomization and
    # with the same environment and relative paths (the process's stack then starts at the same
    # address: the comparison tracing feeds compared addresses to the mutator); without
    # rereading the folder on a timer. So the same inputs run on every machine of a kind.
    rm -rf "$build/corpus-ci/$t" && mkdir -p "$build/corpus-ci/$t"
    budget=(-runs="${ci_runs[$t]}" -seed=1 -reload=0)
    corpus=("$build/corpus-ci/$t" "$(realpath --relative-to=. "$src")/corpus/$t")
    launch=(env -i PATH=/usr/bin:/bin ASAN_OPTIONS="$ASAN_OPTIONS" UBSAN_OPTIONS="$UBSAN_OPTIONS")
    # Files a target writes go to one fixed absolute folder (SQLite makes a relative path
    # absolute, and the checkout's path would reach the comparisons), one run at a time.
    work="/tmp/smarttaxi-fuzz-ci/$t"
    wrap=(flock "/tmp/smarttaxi-fuzz-ci/$t.lock" "${no_aslr[@]}")
  fi
  "${launch[@]}" SMARTTAXI_FUZZ_WORK="$work" "${wrap[@]}" "$exe" "${budget[@]}" -print_final_stats=1 -timeout=20 \
    -rss_limit_mb=2048 -artifact_prefix="$build/artifacts/$t-" "${corpus[@]}" >"$log" 2>&1
  echo $? >"$build/logs/$t.rc"
}
no_aslr=()
if [ "$seconds" = ci ]; then
  mkdir -p /tmp/smarttaxi-fuzz-ci
  if setarch "$(uname -m)" -R true 2>/dev/null; then
    no_aslr=(setarch "$(uname -m)" -R)
  else
    echo "fuzz: setarch -R is not allowed here: inputs may differ from run to run" >&2
  fi
fi
for t in "${targets[@]}"; do
  if [ ! -x "$build/fuzz_$t" ]; then
    echo "fuzz: $build/fuzz_$t is missing (build with: cmake -S fuzz -B $build -DCMAKE_CXX_COMPILER=clang++-14)" >&2
    exit 2
  fi
  mkdir -p "$build/corpus/$t"
  rm -f "$build/logs/$t.rc"
done
running=0
for t in "${targets[@]}"; do
  if [ "$running" -ge "$jobs" ]; then
    wait -n
    running=$((running - 1))
  fi
  run_one "$t" &
  running=$((running + 1))
done
wait
failed=()
printf '%-14s %10s %12s %8s %s\n' target budget executions exec/s result
for t in "${targets[@]}"; do
  log="$build/logs/$t.log"
  rc=$(cat "$build/logs/$t.rc" 2>/dev/null || echo "?")
  execs=$(awk '/stat::number_of_executed_units/ {print $2}' "$log" | tail -1)
  rate=$(awk '/stat::average_exec_per_sec/ {print $2}' "$log" | tail -1)
  result=ok
  if [ "$rc" != 0 ] || grep -qE 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|SUMMARY: ' "$log"; then
    result="FAILED (exit $rc, see $log)"
    failed+=("$t")
  fi
  printf '%-14s %10s %12s %8s %s\n' "$t" "$seconds" "${execs:-?}" "${rate:-?}" "$result"
done
if [ ${#failed[@]} -ne 0 ]; then
  echo "fuzz: findings in: ${failed[*]}" >&2
  for t in "${failed[@]}"; do
    echo "---- $t ----" >&2
    grep -E -A25 'ERROR|runtime error|property violated|not one line|deadly signal' "$build/logs/$t.log" | head -60 >&2
  done
  exit 1
fi
