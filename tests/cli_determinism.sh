#!/usr/bin/env bash
# The multi-threaded commands give bit-identical results for any thread count: settle
# calibrate (the dataset CSV), settle evaluate (the JSON report) and settle fit --model physics
# (the model file and its cross-validation) at --threads 1, 2 and 7, byte for byte.
# Usage: cli_determinism.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"
source "$(dirname "$0")/cli_data.sh"

same() {  # same DESCRIPTION FILE…: every file is byte-identical to the first
  local what=$1 first=$2; shift 2
  for f in "$@"; do
    if ! cmp -s "$first" "$f"; then
      echo "FAIL: $what: $(basename "$f") differs from $(basename "$first")"
      diff "$first" "$f" | head -5; fail=1
    fi
  done
  [ -s "$first" ] || { echo "FAIL: $what: empty result"; fail=1; }
}

# calibrate: five poses on the twin, two payloads (10 stops), fast sensor settings.
printf 'q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg\n0,0,90,0,90,0\n0,-30,60,0,60,0\n0,-60,120,0,90,0\n0,-15,45,0,120,0\n0,-45,100,0,45,0\n' >"$tmp/poses.csv"
for t in 1 2 7; do
  expect_code 0 "calibrate --threads $t" -- calibrate --poses "$tmp/poses.csv" --payload-kg 0,16 \
    --accel-rate-hz 2000 --settle-s 1 --threads $t --seed 3 -o "$tmp/cal$t.csv"
done
same "calibrate" "$tmp/cal1.csv" "$tmp/cal2.csv" "$tmp/cal7.csv"

# fit --model physics, with a 2-fold cross-validation (both parallel), on the twin's modal
# truth at 24 stops (settle modes, as tests/cli_physics.sh): ten stops are too few to fit.
modal_truth_dataset "$settle" "$tmp/truth.csv" "0 16" "0 -45 -90" "30 120" "60 120"
for t in 1 2 7; do
  expect_code 0 "fit physics --threads $t" -- fit "$tmp/truth.csv" --model physics --robot cr16 \
    --folds 2 --threads $t -o "$tmp/phys$t.json" --format json
  cp "$tmp/out" "$tmp/fit$t.json"
done
same "fit physics model" "$tmp/phys1.json" "$tmp/phys2.json" "$tmp/phys7.json"
same "fit physics summary" "$tmp/fit1.json" "$tmp/fit2.json" "$tmp/fit7.json"

# evaluate: three random moves with that model.
for t in 1 2 7; do
  expect_code 0 "evaluate --threads $t" -- evaluate --model "$tmp/phys1.json" --poses 3 \
    --record-s 1 --seed 5 --threads $t --format json
  cp "$tmp/out" "$tmp/eval$t.json"
done
same "evaluate" "$tmp/eval1.json" "$tmp/eval2.json" "$tmp/eval7.json"

exit $fail
