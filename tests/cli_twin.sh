#!/usr/bin/env bash
# The contract of `settle modes` and `settle simulate`, run against the real executable: JSON
# fields, the log's columns and length, exit codes and messages for bad input.
# Usage: cli_twin.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"
# Debian's interpreter starts in milliseconds; a pyenv shim takes most of a second.
py=/usr/bin/python3
[ -x "$py" ] || py=python3

check_json() {  # check_json FILE PYTHON-EXPRESSION DESCRIPTION (j is the document)
  if ! "$py" -c "import json,sys; j=json.load(open('$1')); sys.exit(0 if ($2) else 1)"; then
    echo "FAIL: $3: $2"; cat "$1"; fail=1
  fi
}

# ---- settle modes
expect_code 0 "modes help" -- modes --help
expect_code 0 "modes cr16 json" -- modes --robot cr16 --payload-kg 16 --pose-deg 0,-30,90,0,120,0 --format json
for key in '"modes"' '"frequency_hz"' '"damping_ratio"' '"tcp_direction"'; do
  expect_in "$tmp/out" "$key" "modes JSON field"
done
cp "$tmp/out" "$tmp/loaded.json"
check_json "$tmp/loaded.json" "7 <= j['modes'][0]['frequency_hz'] <= 13" "16 kg first mode in the paper's 7-13 Hz"
check_json "$tmp/loaded.json" "all(a['frequency_hz'] <= b['frequency_hz'] for a, b in zip(j['modes'], j['modes'][1:]))" "modes ascending"
check_json "$tmp/loaded.json" "abs(sum(c*c for c in j['modes'][0]['tcp_direction']) - 1) < 1e-9" "unit TCP direction"
expect_code 0 "modes cr16 unloaded" -- modes --robot cr16 --payload-kg 0 --pose-deg 0,-30,90,0,120,0 --format json
"$py" -c "import json; a=json.load(open('$tmp/loaded.json')); b=json.load(open('$tmp/out')); exit(0 if b['modes'][0]['frequency_hz'] > 1.3*a['modes'][0]['frequency_hz'] else 1)" \
  || { echo "FAIL: unloaded first mode not clearly higher"; fail=1; }
expect_code 0 "modes rig" -- modes --robot rig --format json
check_json "$tmp/out" "abs(j['modes'][0]['omega_rad_s'] - 17.872) < 0.005 * 17.872" "rig first mode 17.872 rad/s"
check_json "$tmp/out" "abs(j['modes'][0]['damping_ratio'] - 0.0089) < 1e-5" "rig damping 0.0089"
expect_code 0 "modes text, home pose" -- modes --robot cr16 --payload-kg 8
expect_in "$tmp/out" "omega [rad/s]" "modes text table"
expect_in "$tmp/out" "pose     0.000, 0.000, 90.000" "home pose is the default"
expect_code 0 "modes robot by path" -- modes --robot "$(dirname "$0")/../data/robots/rig.json"

expect_code 2 "unknown robot" -- modes --robot cr17
expect_in "$tmp/err" "unknown robot 'cr17'" "unknown robot message"
expect_code 2 "payload too heavy" -- modes --robot cr16 --payload-kg 17
expect_in "$tmp/err" "payload 17 kg of robot 'cr16' must be in [0, 16] kg" "payload message"
expect_code 2 "negative payload" -- modes --robot cr16 --payload-kg -1
expect_code 2 "pose outside limits" -- modes --robot cr16 --pose-deg 0,0,170,0,0,0
expect_in "$tmp/err" "J3 = 170 deg is outside its limits [-160, 160] deg" "limit message"
expect_code 2 "pose joint count" -- modes --robot cr16 --pose-deg 0,0,90
expect_in "$tmp/err" "has 3 angles, robot 'cr16' has 6 motors" "joint count message"
expect_code 2 "bad number" -- modes --robot cr16 --pose-deg 0,x,0,0,0,0
SETTLE_DATA_DIR="$tmp/nowhere" "$settle" modes --robot cr16 >/dev/null 2>"$tmp/err"
[ $? = 2 ] || { echo "FAIL: SETTLE_DATA_DIR is not honoured"; fail=1; }
expect_in "$tmp/err" "$tmp/nowhere/robots" "data dir in message"

# ---- settle simulate
printf 'time_s,motor\n0,0\n0.1,0.05\n0.2,0.15\n0.3,0.2\n' >"$tmp/swing.csv"
expect_code 0 "simulate help" -- simulate --help
expect_code 0 "simulate rig" -- simulate --robot rig --trajectory "$tmp/swing.csv" -o "$tmp/log.csv" \
  --accel-rate-hz 2000 --command-rate-hz 125 --settle-s 0.5 --seed 7
head -1 "$tmp/log.csv" >"$tmp/header"
expect_in "$tmp/header" "time_s,motor_cmd,motor,acc_x,acc_y,acc_z" "log columns"
rows=$(($(wc -l <"$tmp/log.csv") - 1))
[ "$rows" -ge 1600 ] && [ "$rows" -le 1620 ] || { echo "FAIL: log has $rows rows, expected ~1600 (0.8 s at 2 kHz)"; fail=1; }
last=$(tail -1 "$tmp/log.csv" | cut -d, -f1)
"$py" -c "exit(0 if 0.8 <= $last < 0.81 else 1)" || { echo "FAIL: log ends at $last s, expected 0.8 (0.3 s + --settle-s 0.5)"; fail=1; }
"$settle" simulate --robot rig --trajectory "$tmp/swing.csv" -o "$tmp/log2.csv" --accel-rate-hz 2000 --command-rate-hz 125 --settle-s 0.5 --seed 7
cmp -s "$tmp/log.csv" "$tmp/log2.csv" || { echo "FAIL: same seed, different logs"; fail=1; }
"$settle" simulate --robot rig --trajectory "$tmp/swing.csv" -o "$tmp/log3.csv" --accel-rate-hz 2000 --command-rate-hz 125 --settle-s 0.5 --seed 8
cmp -s "$tmp/log.csv" "$tmp/log3.csv" && { echo "FAIL: another seed, same logs"; fail=1; }
expect_code 0 "simulate cr16 at 33 Hz to stdout" -- simulate --robot cr16 --payload-kg 16 --trajectory /dev/stdin --accel-rate-hz 1000 --command-rate-hz 33 --settle-s 0.1 \
  < <(printf 'time_s,q1,q2,q3,q4,q5,q6\n0,0,0,1.5708,0,1.5708,0\n0.2,0.1,0,1.5708,0,1.5708,0\n')
expect_in "$tmp/out" "time_s,q1_cmd,q2_cmd,q3_cmd,q4_cmd,q5_cmd,q6_cmd,q1,q2,q3,q4,q5,q6,acc_x,acc_y,acc_z" "cr16 log columns"

# The pipeline of the acceptance: simulate a swing of the rig, identify its free decay.
printf 'time_s,motor\n0,0\n0.1,0.05\n0.2,0.25\n0.3,0.3\n' >"$tmp/swing30.csv"
expect_code 0 "simulate rig decay" -- simulate --robot rig --trajectory "$tmp/swing30.csv" -o "$tmp/decay.csv" \
  --accel-rate-hz 2000 --settle-s 4 --seed 3
expect_code 0 "identify the decay" -- identify "$tmp/decay.csv" --signal acc_x,acc_y,acc_z --start-s 0.8 --format json
check_json "$tmp/out" "abs(j['modes'][0]['frequency_hz'] - 2.8444) < 0.02 * 2.8444" "identified rig frequency within 2 %"
check_json "$tmp/out" "abs(j['modes'][0]['damping_ratio'] - 0.0089) < 0.25 * 0.0089" "identified rig damping within 25 %"

printf 'time_s,q1,q2,q3,q4,q5\n0,0,0,0,0,0\n' >"$tmp/five.csv"
expect_code 3 "trajectory joint count" -- simulate --robot cr16 --trajectory "$tmp/five.csv" -o "$tmp/x.csv"
expect_in "$tmp/err" "has 5 joint columns, robot 'cr16' has 6 motors" "joint count message"
printf 'time_s,motor\n0,0\n0.1,4\n' >"$tmp/far.csv"
expect_code 3 "trajectory outside limits" -- simulate --robot rig --trajectory "$tmp/far.csv" -o "$tmp/x.csv"
expect_in "$tmp/err" "outside its limits" "limit message"
printf 'time_s,motor\n0,0\n0,0.1\n' >"$tmp/stuck.csv"
expect_code 3 "time not increasing" -- simulate --robot rig --trajectory "$tmp/stuck.csv" -o "$tmp/x.csv"
printf 't,motor\n0,0\n' >"$tmp/notime.csv"
expect_code 3 "no time_s column" -- simulate --robot rig --trajectory "$tmp/notime.csv" -o "$tmp/x.csv"
expect_code 3 "missing trajectory" -- simulate --robot rig --trajectory "$tmp/missing.csv" -o "$tmp/x.csv"
expect_code 2 "negative settle time" -- simulate --robot rig --trajectory "$tmp/swing.csv" --settle-s -1
expect_code 2 "bad command rate" -- simulate --robot rig --trajectory "$tmp/swing.csv" --command-rate-hz 0
expect_code 2 "bad interpolation" -- simulate --robot rig --trajectory "$tmp/swing.csv" --interpolation cubic
expect_code 2 "payload on the rig" -- simulate --robot rig --payload-kg 5 --trajectory "$tmp/swing.csv"
[ -e "$tmp/x.csv" ] && { echo "FAIL: a failed run left an output file"; fail=1; }

exit $fail
