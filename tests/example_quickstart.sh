#!/usr/bin/env bash
# The README's C++ quick start (examples/00_quickstart.cpp) run on a model file as a user
# makes one: a dataset from the twin's modal truth, `settle fit`, then the example; its
# predicted frequency must be the one `settle predict` gives at the same pose and payload.
# Usage: example_quickstart.sh path/to/settle path/to/example_00_quickstart
set -euo pipefail
settle=$1 example=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
source "$(dirname "$0")/cli_data.sh"
modal_truth_dataset "$settle" "$tmp/data.csv" "0 8 16" "0 30 60" "0 30 60" "0 30"
"$settle" fit "$tmp/data.csv" --model quadratic -o "$tmp/model.json" >/dev/null
out=$("$example" "$tmp/model.json")
echo "$out"
# 0.52 rad = 29.79 deg, the example's target.
want=$("$settle" predict --model "$tmp/model.json" --pose-deg 0,29.7938053,29.7938053,0,0,0 \
  --payload-kg 8 --format json | sed -n 's/.*"frequency_hz": *\([-0-9.eE+]*\).*/\1/p' | head -1)
got=$(echo "$out" | sed -n 's/^\([0-9.]*\) Hz predicted.*/\1/p')
awk -v g="$got" -v w="$want" 'BEGIN { if (g == "" || (g - w) ^ 2 > 1e-6) { print "FAIL: quick start " g " Hz, settle predict " w " Hz"; exit 1 } }'
"$example" >/dev/null 2>&1 && { echo "FAIL: the quick start ran without a model file"; exit 1; }
echo "example_quickstart: ok"
