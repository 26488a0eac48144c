#!/usr/bin/env bash
# Sets everything up (scripts/setup.sh) and runs the whole test suite: in the g++ build, then
# in the clang build under ASan + UBSan with the fuzz targets briefly (scripts/check_clang.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
ctest --test-dir build --output-on-failure -j "$(nproc 2>/dev/null || echo 2)"
bash scripts/check_clang.sh
