#!/usr/bin/env bash
# The second compiler and the sanitizers, in one build: settle built with clang (14 on Debian
# 12) under AddressSanitizer and UndefinedBehaviorSanitizer, every report fatal
# (-fno-sanitize-recover=all, abort_on_error), in build-clang/. Runs the CTest suite there —
# the GoogleTest binaries, the CLI scripts and the examples; the Python tests and cli_demo run
# in the g++ build only (an ASan library cannot be loaded into an uninstrumented Python; the
# demo takes 7 minutes under the sanitizers and runs commands tested here on their own) — and
# every libFuzzer target of tests/fuzz for SETTLE_FUZZ_SECONDS (default 5) on its seed corpus.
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
cmake --build "$build" -j "$jobs"
[ "${1:-}" = build ] && exit 0
symbolizer=$(command -v llvm-symbolizer || command -v llvm-symbolizer-14 || true)
export ASAN_OPTIONS=abort_on_error=1:detect_leaks=1:check_initialization_order=1:strict_init_order=1
export UBSAN_OPTIONS=abort_on_error=1:print_stacktrace=1:halt_on_error=1
[ -n "$symbolizer" ] && export ASAN_SYMBOLIZER_PATH=$symbolizer
# The sanitizers slow the code down ~10x: the robustness suite's no-hang bound scales with it.
export SETTLE_TEST_TIMEOUT=600
ctest --test-dir "$build" --output-on-failure -j "$jobs" -E '^cli_demo$'
