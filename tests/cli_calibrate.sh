#!/usr/bin/env bash
# The contract of `settle calibrate` and `settle shape --model`, run against the real
# executable: exit codes, the dataset columns, the summary, failed stops kept.
# Usage: cli_calibrate.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"

expect_code 0 "calibrate help" -- calibrate --help
expect_code 2 "unknown grid" -- calibrate --payload-kg 0 --grid fine -o "$tmp/d.csv"
expect_in "$tmp/err" "fine" "unknown grid names the value"
expect_code 2 "payload out of range" -- calibrate --payload-kg 0,20 -o "$tmp/d.csv"
expect_in "$tmp/err" "20" "payload out of range names the value"
expect_code 2 "payload missing" -- calibrate -o "$tmp/d.csv"
expect_code 3 "missing log" -- calibrate --log "$tmp/nope.csv" --payload-kg 0
expect_code 2 "two payloads with a log" -- calibrate --log "$tmp/nope.csv" --payload-kg 0,8

# The grid: axes 1 and 6 fixed, 7 positions of axis 2.
expect_code 0 "list poses" -- calibrate --grid paper --list-poses --payload-kg 0 -o "$tmp/grid.csv"
rows=$(($(wc -l <"$tmp/grid.csv") - 1))
[ "$rows" -gt 1800 ] && [ "$rows" -lt 2800 ] || { echo "FAIL: paper grid has $rows poses"; fail=1; }
n2=$(tail -n +2 "$tmp/grid.csv" | cut -d, -f2 | sort -u | wc -l)
[ "$n2" = 7 ] || { echo "FAIL: axis 2 takes $n2 values, not 7"; fail=1; }
n16=$(tail -n +2 "$tmp/grid.csv" | cut -d, -f1,6 | sort -u | wc -l)
[ "$n16" = 1 ] || { echo "FAIL: axes 1 and 6 are not fixed"; fail=1; }
expect_in "$tmp/grid.csv" "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,pre_q1_deg" "pre-pose columns"
# Grid angles print as whole degrees, and every pre-pose differs from its pose on axes 1-3 only.
! cut -d, -f1-6 "$tmp/grid.csv" | grep -q '9999' || { echo "FAIL: grid angles not rounded"; fail=1; }
awk -F, 'NR > 1 { if ($4 != $10 || $5 != $11 || $6 != $12) bad = 1; if ($1 != $7 || $2 != $8 || $3 != $9) moved++ }
  END { exit bad || moved < (NR - 1) * 0.9 }' "$tmp/grid.csv" ||
  { echo "FAIL: pre-poses must move axes 1-3 (almost always) and nothing else"; fail=1; }

# Three poses of the coarse grid on the twin (low accelerometer rate to keep it quick).
expect_code 0 "list coarse" -- calibrate --grid coarse --list-poses --payload-kg 0 -o "$tmp/coarse.csv"
head -4 "$tmp/coarse.csv" >"$tmp/three.csv"
expect_code 0 "calibrate on the twin" -- calibrate --poses "$tmp/three.csv" --payload-kg 8 \
  --accel-rate-hz 2000 --settle-s 1 --threads 2 -o "$tmp/d.csv"
expect_in "$tmp/err" "3 stops, 3 identified, 0 failed" "twin summary"
expect_in "$tmp/d.csv" "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz" "dataset header"
[ "$(grep -vc "^#" "$tmp/d.csv")" = 4 ] || { echo "FAIL: dataset rows"; cat "$tmp/d.csv"; fail=1; }
[ -s "$tmp/err" ] && ! grep -q $'\r' "$tmp/err" || { echo "FAIL: progress bar drawn on a pipe"; fail=1; }

# Nothing lost: a run is journaled in OUTPUT.partial chunk by chunk; killed and resumed (on
# another thread count) it writes the uninterrupted run's file byte for byte.
run=(calibrate --poses "$tmp/three.csv" --payload-kg 8,0 --accel-rate-hz 2000 --settle-s 1
  --chunk-poses 1)
expect_code 0 "calibrate, uninterrupted" -- "${run[@]}" --threads 2 -o "$tmp/whole.csv"
[ ! -e "$tmp/whole.csv.partial" ] || { echo "FAIL: journal left after a finished run"; fail=1; }
"$settle" "${run[@]}" --threads 1 -o "$tmp/cut.csv" 2>/dev/null &
pid=$!
for _ in $(seq 600); do grep -q "^# settle chunk done: 2/" "$tmp/cut.csv.partial" 2>/dev/null && break; sleep 0.1; done
kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
if [ -e "$tmp/cut.csv" ]; then
  echo "NOTE: the run finished before it was killed; resuming a copy cut after two chunks"
  rm -f "$tmp/cut.csv"
fi
[ -s "$tmp/cut.csv.partial" ] || { echo "FAIL: no journal of the killed run"; fail=1; }
# Cut inside the third chunk too, as a kill during a write would: the cut lines are dropped.
awk '/^# settle chunk done: 2\// { print; exit } { print }' "$tmp/cut.csv.partial" >"$tmp/j"
grep -v '^#' "$tmp/whole.csv" | sed -n 6p | cut -c1-20 >>"$tmp/j"
printf '0,0,-0.52' >>"$tmp/j"
cp "$tmp/j" "$tmp/cut.csv.partial"
expect_error 2 "cut.csv.partial holds an interrupted run" "journal not overwritten without --resume" \
  -- "${run[@]}" -o "$tmp/cut.csv"
expect_error 2 "seed 1 there, 9 here" "resume with other settings refused" \
  -- "${run[@]}" --seed 9 -o "$tmp/cut.csv" --resume
expect_code 0 "calibrate --resume" -- "${run[@]}" --threads 2 -o "$tmp/cut.csv" --resume
expect_in "$tmp/err" "resuming" "resume reported"
expect_in "$tmp/err" "2 of 6 chunks (2 stops) done" "resume counts the finished chunks"
cmp -s "$tmp/whole.csv" "$tmp/cut.csv" || { echo "FAIL: resumed run differs"; diff "$tmp/whole.csv" "$tmp/cut.csv" | head; fail=1; }
[ ! -e "$tmp/cut.csv.partial" ] || { echo "FAIL: journal left after the resumed run"; fail=1; }
expect_error 2 "give -o" "resume without an output file" -- "${run[@]}" --resume
expect_error 2 "--resume" "resume of a log" -- calibrate --log "$tmp/whole.csv" --payload-kg 0 --resume
for o in "--resume" "--chunk-poses 5"; do
  expect_error 2 "${o% *} applies to a run on the twin" "list poses with $o" \
    -- calibrate --list-poses $o --grid coarse --payload-kg 0 -o "$tmp/list.csv"
done
# A run refused before its first chunk leaves no journal behind.
expect_error 2 "command_rate_hz 1e+06" "calibrate refused" -- "${run[@]}" --command-rate-hz 1e6 -o "$tmp/none.csv"
[ ! -e "$tmp/none.csv.partial" ] || { echo "FAIL: a refused calibrate left its journal"; fail=1; }

# A recorded log: two stops, a 10 Hz decay after the first, nothing after the second.
awk 'BEGIN {
  pi = 3.14159265358979; w = 2 * pi * 10; srand(5)
  print "time_s,q1_cmd,q2_cmd,q3_cmd,q4_cmd,q5_cmd,q6_cmd,acc_x,acc_y,acc_z"
  for (i = 0; i < 2600; i++) {
    t = i / 1000; q = 0; a = 0
    if (t < 0.2) q = 0.5 * t
    else if (t < 1.2) { q = 0.1; s = t - 0.2; a = exp(-0.02 * w * s) * cos(w * s) }
    else if (t < 1.4) q = 0.1 - 0.5 * (t - 1.2)
    n = (t < 1.4) ? 0.001 * (rand() - 0.5) : 0
    printf "%.4f,0,%.6f,0,0,0,0,%.6f,%.6f,9.8\n", t, q, 0.6 * a + n, 0.8 * a + n
  }
}' >"$tmp/log.csv"
expect_code 0 "calibrate a log" -- calibrate --log "$tmp/log.csv" --payload-kg 4 -o "$tmp/l.csv"
expect_in "$tmp/err" "2 stops, 1 identified, 1 failed" "log summary keeps the failed stop"
expect_in "$tmp/err" "failed: 1 x" "failure reason counted"
cut -d, -f1-7 "$tmp/log.csv" >"$tmp/noacc.csv"
expect_code 3 "log without acc" -- calibrate --log "$tmp/noacc.csv" --payload-kg 4
expect_in "$tmp/err" "acc_x" "missing column named"

# shape --model: a model fitted to a smooth synthetic dataset, a path with two moves.
source "$(dirname "$0")/cli_data.sh"
synthetic_dataset "$tmp/data.csv"
expect_code 0 "fit" -- fit "$tmp/data.csv" --model quadratic -o "$tmp/m.json"
expect_code 0 "plan a path" -- trajectory --from-deg 0,0,30,-60,0,0 --via-deg 0,45,60,-60,0,0 \
  --to-deg 0,90,120,-30,60,0 --dwell-s 0.5 -o "$tmp/path.csv"
expect_code 0 "shape --model" -- shape "$tmp/path.csv" --model "$tmp/m.json" --payload-kg 8 -o "$tmp/s.csv"
expect_in "$tmp/err" "segment 2" "one shaper per move"
expect_in "$tmp/err" "zvd" "zvd by default"
expect_code 2 "shape --model without payload" -- shape "$tmp/path.csv" --model "$tmp/m.json"
expect_code 2 "shape --model with a frequency" -- shape "$tmp/path.csv" --model "$tmp/m.json" \
  --payload-kg 8 --frequency-hz 10
expect_code 3 "shape --model missing file" -- shape "$tmp/path.csv" --model "$tmp/no.json" --payload-kg 8

exit $fail
