#!/usr/bin/env bash
# The long fuzzing run of docs/robustness.md: every libFuzzer target of tests/fuzz, one after
# the other, for SECONDS each (default 3600), on scratch copies of their seed corpora, in the
# sanitizer build of scripts/check_clang.sh (brought up to date first). Prints the executions
# of each target; a finding leaves its input in build-clang/ and fails the run.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET…]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-3600}
shift || true
build=${SETTLE_CLANG_BUILD:-build-clang}
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(fuzz_trajectory_csv fuzz_identify fuzz_pose_model
                                      fuzz_robot_description fuzz_design fuzz_streaming
                                      fuzz_dobot fuzz_ur fuzz_feedback_log)
bash scripts/check_clang.sh build >/dev/null
export ASAN_OPTIONS=abort_on_error=1:detect_leaks=1
export UBSAN_OPTIONS=abort_on_error=1:print_stacktrace=1:halt_on_error=1
status=0
for t in "${targets[@]}"; do
  bash tests/fuzz/run_fuzzer.sh "$build/tests/fuzz/$t" "tests/fuzz/corpus/$t" "$seconds" || status=1
done
exit $status
