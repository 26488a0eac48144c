#!/usr/bin/env bash
# The second compiler and the sanitizers, in one build: settle built with clang (14 on Debian
# 12) under AddressSanitizer and UndefinedBehaviorSanitizer, every report fatal
# (-fno-sanitize-recover=all, abort_on_error), in build-clang/. CI runs it after the g++ suite
# and must stay within its time limit on a 2-core machine, so by default it builds and runs a
# subset (docs/robustness.md): the library's unit tests (settle_tests, settle_streaming_tests),
# the CLI scripts that feed every command bad input or run it without the twin's long
# simulations (cli_contract, cli_pose_model, cli_shape, cli_identify, cli_calibrate, cli_twin,
# cli_robustness), and every libFuzzer target of tests/fuzz for SETTLE_FUZZ_SECONDS (default
# 5) on its seed corpus. Left to the g++ build: the twin/calibration/model-command GoogleTest
# binary, the robot drivers' real-time loopback tests (deadlines a 10x slower build misses),
# the determinism and physics-fit scripts, the demo and the Python tests (an ASan library
# cannot be loaded into an uninstrumented Python). SETTLE_SANITIZE_ALL=1 builds and runs the
# whole CTest suite but cli_demo instead (about 45 min on 2 cores).
# Run by scripts/test.sh; needs clang and libclang-rt-dev (scripts/setup.sh).
# Usage: check_clang.sh [build]   (build: configure and build only, as scripts/fuzz.sh does)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${SETTLE_CLANG_BUILD:-build-clang}
jobs=$(nproc 2>/dev/null || echo 2)
cxx=$(command -v clang++ || command -v clang++-14)
cc=$(command -v clang || command -v clang-14)
CC=$cc CXX=$cxx cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DSETTLE_SANITIZE=ON \
  -DSETTLE_BUILD_PYTHON=OFF -DSETTLE_BUILD_BENCH=OFF \
  -DSETTLE_FUZZ_SECONDS="${SETTLE_FUZZ_SECONDS:-5}" >/dev/null
fuzz_targets=(fuzz_trajectory_csv fuzz_identify fuzz_pose_model fuzz_robot_description
              fuzz_design fuzz_streaming fuzz_dobot fuzz_ur fuzz_feedback_log)
if [ "${SETTLE_SANITIZE_ALL:-0}" = 1 ]; then
  cmake --build "$build" -j "$jobs"
else
  cmake --build "$build" -j "$jobs" --target settle_cli settle_tests settle_streaming_tests \
    "${fuzz_targets[@]}"
fi
[ "${1:-}" = build ] && exit 0
symbolizer=$(command -v llvm-symbolizer || command -v llvm-symbolizer-14 || true)
export ASAN_OPTIONS=abort_on_error=1:detect_leaks=1:check_initialization_order=1:strict_init_order=1
export UBSAN_OPTIONS=abort_on_error=1:print_stacktrace=1:halt_on_error=1
[ -n "$symbolizer" ] && export ASAN_SYMBOLIZER_PATH=$symbolizer
# The sanitizers slow the code down ~10x: the robustness suite's no-hang bound scales with it.
export SETTLE_TEST_TIMEOUT=600
if [ "${SETTLE_SANITIZE_ALL:-0}" = 1 ]; then
  ctest --test-dir "$build" --output-on-failure -j "$jobs" -E '^cli_demo$'
  exit 0
fi
"$build/tests/settle_tests" --gtest_brief=1
"$build/tests/settle_streaming_tests" --gtest_brief=1
ctest --test-dir "$build" --output-on-failure -j "$jobs" \
  -R '^(cli_(contract|pose_model|shape|identify|calibrate|twin|robustness)|fuzz_.*)$'
