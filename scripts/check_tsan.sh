#!/usr/bin/env bash
# The multi-threaded commands under ThreadSanitizer (clang), once, not in CI (a third full
# build): builds the settle executable with -fsanitize=thread in build-tsan/ and runs
# tests/cli_determinism.sh with it — calibrate, fit --model physics and evaluate at 1, 2 and 7
# threads. Any data race report fails the run (halt_on_error). docs/robustness.md has the result.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${SETTLE_TSAN_BUILD:-build-tsan}
cxx=$(command -v clang++ || command -v clang++-14)
cc=$(command -v clang || command -v clang-14)
CC=$cc CXX=$cxx cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_FLAGS="-fsanitize=thread -fno-omit-frame-pointer -g1" \
  -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread -DSETTLE_BUILD_TESTS=OFF \
  -DSETTLE_BUILD_PYTHON=OFF -DSETTLE_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "$(nproc 2>/dev/null || echo 2)" --target settle_cli
export TSAN_OPTIONS=halt_on_error=1:abort_on_error=1:second_deadlock_stack=1
bash tests/cli_determinism.sh "$build/settle"
echo "check_tsan: no data race reported"
