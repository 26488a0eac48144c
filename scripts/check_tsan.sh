#!/usr/bin/env bash
# The thread sanitizer over settle's multi-threaded paths: settle built with clang under
# ThreadSanitizer in build-tsan/, then the tests that run worker pools (calibration chunks,
# evaluation cases, the physics fit's modal analyses, the robot drivers' I/O threads) and the
# determinism script (calibrate, fit and evaluate at 1, 2 and 7 threads). Every report is
# fatal (halt_on_error). Not part of scripts/test.sh (about 15 min on 2 cores); run it after
# changing anything that runs on more than one thread. MuJoCo is not instrumented: races inside
# it would not be seen (settle gives every thread its own mjData and shares only the
# read-only mjModel).
# Usage: check_tsan.sh
set -euo pipefail
cd "$(dirname "$0")/.."
build=${SETTLE_TSAN_BUILD:-build-tsan}
jobs=$(nproc 2>/dev/null || echo 2)
cxx=$(command -v clang++ || command -v clang++-14)
cc=$(command -v clang || command -v clang-14)
CC=$cc CXX=$cxx cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DSETTLE_SANITIZE_THREAD=ON \
  -DSETTLE_BUILD_PYTHON=OFF -DSETTLE_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "$jobs" --target settle_cli settle_twin_tests settle_robot_io_tests
export TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1
export SETTLE_TEST_TIMEOUT=600
"$build/tests/settle_twin_tests" --gtest_brief=1 \
  --gtest_filter='Calibration.*:Evaluation.*:PhysicsModel*:TwinSimulate.*'
"$build/tests/settle_robot_io_tests" --gtest_brief=1
bash tests/cli_determinism.sh "$build/settle"
echo "check_tsan: no data race reported"
