#!/usr/bin/env bash
# The multi-threaded commands give bit-identical results for any thread count: settle
# calibrate (the dataset CSV), settle evaluate (the JSON report) and settle fit --model physics
# (the model file and its cross-validation) at --threads 1, 2 and 7, byte for byte; and settle
# evaluate's journal: a run killed part way and resumed writes the uninterrupted report.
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

# Nothing lost: with -o each finished move is journaled in OUTPUT.partial; a run killed after
# its first move and resumed (on another thread count) writes the uninterrupted report byte for
# byte, whatever --threads and wherever it stopped.
ev_base=(evaluate --model "$tmp/phys1.json" --poses 3 --format json)
ev=("${ev_base[@]}" --record-s 1 --seed 5)
expect_code 0 "evaluate -o" -- "${ev[@]}" --threads 2 -o "$tmp/whole.json"
same "evaluate -o" "$tmp/eval1.json" "$tmp/whole.json"
[ ! -e "$tmp/whole.json.partial" ] || { echo "FAIL: journal left after a finished evaluate"; fail=1; }
"$settle" "${ev[@]}" --threads 1 -o "$tmp/cut.json" 2>/dev/null &
pid=$!
for _ in $(seq 1200); do
  [ "$(cat "$tmp/cut.json.partial" 2>/dev/null | wc -l)" -ge 2 ] && break
  sleep 0.1
done
kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
[ ! -e "$tmp/cut.json" ] || { echo "FAIL: the evaluate run finished before it was killed"; fail=1; }
# The settings line and the first move, then a line cut as a kill during a write would leave it.
head -2 "$tmp/cut.json.partial" >"$tmp/j"
[ "$(wc -l <"$tmp/j")" = 2 ] || { echo "FAIL: no finished move in the killed run's journal"; fail=1; }
printf '{"case":2,"from_rad":[0.1' >>"$tmp/j"
cp "$tmp/j" "$tmp/cut.json.partial"
expect_error 2 "cut.json.partial holds an interrupted run" "evaluate journal not overwritten without --resume" \
  -- "${ev[@]}" -o "$tmp/cut.json"
expect_error 2 "seed 5 there, 9 here" "evaluate resume with other settings refused" \
  -- "${ev_base[@]}" --record-s 1 --seed 9 -o "$tmp/cut.json" --resume
expect_error 2 "give -o" "evaluate resume without an output file" -- "${ev[@]}" --resume
cmp -s "$tmp/j" "$tmp/cut.json.partial" || { echo "FAIL: a refused resume changed the journal"; fail=1; }
# A corrupted journal, a file that is no journal: bad input, the line named.
{ head -1 "$tmp/j"; echo '{"case":1,"from_rad":[0.1,'; } >"$tmp/bad.json.partial"
expect_error 3 "bad.json.partial line 2 is not a finished case" "evaluate corrupted journal" \
  -- "${ev[@]}" -o "$tmp/bad.json" --resume
{ head -1 "$tmp/j"; sed -n 2p "$tmp/j" | sed 's/"case":1/"case":4/'; } >"$tmp/bad.json.partial"
expect_error 3 "holds case 4 where case 1 belongs" "evaluate journal out of order" \
  -- "${ev[@]}" -o "$tmp/bad.json" --resume
echo "not a journal" >"$tmp/bad.json.partial"
expect_error 3 "is not a settle evaluate journal" "evaluate resume of another file" \
  -- "${ev[@]}" -o "$tmp/bad.json" --resume
expect_code 0 "evaluate --resume" -- "${ev[@]}" --threads 2 -o "$tmp/cut.json" --resume
expect_in "$tmp/err" "resuming $tmp/cut.json.partial: 1 of 3 moves done" "evaluate resume reported"
same "resumed evaluate" "$tmp/whole.json" "$tmp/cut.json"
[ ! -e "$tmp/cut.json.partial" ] || { echo "FAIL: journal left after the resumed evaluate"; fail=1; }
# A run refused before its first move leaves no journal behind.
expect_error 2 "record" "evaluate refused" -- "${ev_base[@]}" --record-s 100 -o "$tmp/none.json"
[ ! -e "$tmp/none.json.partial" ] || { echo "FAIL: a refused evaluate left its journal"; fail=1; }

exit $fail
