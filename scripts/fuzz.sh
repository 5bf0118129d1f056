#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for a
# bounded time on a copy of the seed corpus. Fails on any finding.
#   scripts/fuzz.sh [SECONDS_PER_TARGET [TARGET...]]   (default 30, all targets)
# FUZZ_TIMEOUT_S (default 10): the wall-clock time one input may take; raise
# it for a long run under nice -n 19 on a busy machine, where a large seed
# waits for the CPU longer than it computes.
# FUZZ_JOBS (default: the number of cores): how many targets run at once.
# FUZZ_BUILD_TESTS=ON keeps the test programs in the same sanitized build
# (CI builds them there once and runs ctest on them; see .ci/run).
# The corpus: the hand-written sessions and every bad case (tests/data), the
# sessions the simulator, the bench and the tests make and the results of
# every method on them, check reports and the sim driver's answers
# (fuzz/corpus/session, result, check, driver; made by
# scripts/make_fuzz_corpus.sh), and the inputs of past findings
# (fuzz/corpus/found). Every target gets all of it: a session is a bad
# result, a result a bad check report, a report a bad driver answer.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
seconds=${1:-30}
timeout=${FUZZ_TIMEOUT_S:-10}
build_tests=${FUZZ_BUILD_TESTS:-OFF}
jobs=${FUZZ_JOBS:-$(nproc)}
[[ $jobs =~ ^[1-9][0-9]*$ ]] || {
  echo "fuzz: FUZZ_JOBS must be a positive whole number, not '$jobs'" >&2
  exit 2
}
shift || true
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] ||
  targets=(session_reader_fuzzer estimate_fuzzer result_reader_fuzzer check_report_fuzzer
    driver_answers_fuzzer)
build="$root/build-fuzz"
cmake -S "$root" -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DBEAMCAL_FUZZ=ON -DBEAMCAL_BUILD_TESTS="$build_tests" -DBEAMCAL_BUILD_ACCURACY_TESTS=OFF \
  -DBEAMCAL_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" --target "${targets[@]}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# One target: a copy of the corpus, then libFuzzer for `seconds`. A crash,
# leak, timeout or out-of-memory (2 GiB) is a finding and makes libFuzzer
# exit non-zero; the exit status goes to $work/TARGET.status.
fuzz_one() {
  local target=$1 status=0
  mkdir -p "$work/$target" "$work/$target-artifacts"
  cp "$root"/tests/data/good/*.json "$root"/tests/data/bad/*.json "$root"/fuzz/corpus/*/* \
    "$work/$target/"
  "$build/fuzz/$target" -max_total_time="$seconds" -timeout="$timeout" -rss_limit_mb=2048 \
    -artifact_prefix="$work/$target-artifacts/" -print_final_stats=1 "$work/$target" \
    >"$work/$target.log" 2>&1 || status=$?
  echo "$status" >"$work/$target.status"
}

# The targets run FUZZ_JOBS at a time (default: one per core), each on a
# core of its own for its `seconds`: the same fuzzing as one after another,
# in a fraction of the wall time.
running=0
for target in "${targets[@]}"; do
  echo "fuzz: $target for ${seconds} s"
  fuzz_one "$target" &
  running=$((running + 1))
  if [[ $running -ge $jobs ]]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait

# Reports in the targets' order; every finding is kept, not only the first.
failed=0
for target in "${targets[@]}"; do
  echo "fuzz: $target"
  grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb|Done)|ERROR|SUMMARY" "$work/$target.log" || true
  status=$(cat "$work/$target.status" 2>/dev/null || echo 1)
  if [[ $status -ne 0 ]]; then
    tail -50 "$work/$target.log" >&2
    echo "fuzz: $target found a problem (exit $status); inputs:" >&2
    ls "$work/$target-artifacts" >&2
    cp -r "$work/$target-artifacts" "$root/fuzz-findings-$target" 2>/dev/null || true
    failed=1
  fi
done
exit $failed
