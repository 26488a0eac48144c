#!/usr/bin/env bash
# Sets everything up (scripts/setup.sh) and runs the whole test suite: in the g++ build (the
# GoogleTest suites a second time with a random seed), then in the clang build under ASan +
# UBSan with the fuzz targets briefly (scripts/check_clang.sh). SETTLE_REQUIRE_DATA=1 (set by
# .ci/run) makes the tests of the measured recordings fail, not skip, when they are absent.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
ctest --test-dir build --output-on-failure -j "$(nproc 2>/dev/null || echo 2)"
# The randomized tests hold for any seed, not only the default one: the GoogleTest binaries once
# more with a random seed, printed so a failure can be replayed (SETTLE_TEST_SEED=… ctest …).
seed=${SETTLE_TEST_SEED:-$(od -An -N4 -tu4 /dev/urandom | tr -d ' ')}
echo "settle: the GoogleTest suites again with SETTLE_TEST_SEED=$seed"
for t in settle_tests settle_streaming_tests settle_twin_tests; do
  SETTLE_TEST_SEED=$seed "build/tests/$t" --gtest_brief=1
done
bash scripts/check_clang.sh
