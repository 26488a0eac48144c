#!/usr/bin/env bash
# Sets everything up (scripts/setup.sh) and runs the demo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
./build/settle demo --out settle-demo
