#!/usr/bin/env bash
# Runs each fuzz target for SECONDS seconds on its seed corpus (fuzz/corpus/<target>/) and prints
# the executions per target (libFuzzer's final stats). Fails if any target reports a crash, a
# leak, a timeout or a sanitizer error; the input that did it is saved in BUILD/artifacts/.
# New inputs the fuzzer finds go to BUILD/corpus/<target>/, never to the committed corpus.
#   fuzz/run.sh [BUILD [SECONDS [TARGET...]]]     (defaults: build-fuzz, 60, every target)
set -uo pipefail
build=${1:-build-fuzz}
seconds=${2:-60}
shift $(( $# < 2 ? $# : 2 ))
src=$(cd "$(dirname "$0")" && pwd)
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(run_config fare_config qtable_csv qtable_binary checkpoint rollout store map)
fi

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"
mkdir -p "$build/artifacts" "$build/logs"
failed=()
printf '%-14s %10s %12s %8s %s\n' target seconds executions exec/s result
for t in "${targets[@]}"; do
  exe="$build/fuzz_$t"
  if [ ! -x "$exe" ]; then
    echo "fuzz: $exe is missing (build with: cmake -S fuzz -B $build -DCMAKE_CXX_COMPILER=clang++-14)" >&2
    exit 2
  fi
  mkdir -p "$build/corpus/$t"
  log="$build/logs/$t.log"
  "$exe" -max_total_time="$seconds" -print_final_stats=1 -timeout=20 -rss_limit_mb=2048 \
    -artifact_prefix="$build/artifacts/$t-" "$build/corpus/$t" "$src/corpus/$t" >"$log" 2>&1
  rc=$?
  execs=$(awk '/stat::number_of_executed_units/ {print $2}' "$log" | tail -1)
  rate=$(awk '/stat::average_exec_per_sec/ {print $2}' "$log" | tail -1)
  result=ok
  if [ $rc -ne 0 ] || grep -qE 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|SUMMARY: ' "$log"; then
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
