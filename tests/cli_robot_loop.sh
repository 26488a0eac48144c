#!/usr/bin/env bash
# The whole loop on a real-arm interface, against the twin-backed mock controller on loopback:
# calibrate --list-poses -> trajectory --program (plan) -> run + record -> calibrate --log ->
# fit -> shape --model -> run, for one vendor. Checks that the recorded log identifies to the
# twin's own modes and that the shaped move, run through the robot interface, leaves less
# residual vibration on the twin than the unshaped one.
# Usage: cli_robot_loop.sh path/to/settle path/to/settle-mock-robot dobot|ur|ur-cb3
source "$(dirname "$0")/cli_lib.sh" "$1"
mock=$2
vendor=$3
payload=8
series=e
[ "$vendor" = ur-cb3 ] && { vendor=ur; series=cb3; }

start="0,0,-30,0,0,0"
"$mock" --vendor "$vendor" --ur-series $series --twin cr16 --payload-kg $payload --start-deg "$start" \
  --accel-csv "$tmp/acc.csv" --accel-rate-hz 1000 --ports-file "$tmp/ports.env" \
  --report "$tmp/mock.json" &
mock_pid=$!
trap 'kill $mock_pid 2>/dev/null; [ -n "${KEEP:-}" ] || rm -rf "$tmp"' EXIT
for _ in $(seq 100); do [ -s "$tmp/ports.env" ] && break; sleep 0.05; done
. "$tmp/ports.env"
if [ "$vendor" = dobot ]; then
  conn=(--vendor dobot --host 127.0.0.1 --dashboard-port "$DASHBOARD_PORT" --motion-port "$MOTION_PORT"
        --feedback-port "$FEEDBACK_PORT")
  rate=31.25
else
  conn=(--vendor ur --ur-series $series --host 127.0.0.1 --rtde-port "$RTDE_PORT"
        --script-port "$SCRIPT_PORT" --dashboard-port "$DASHBOARD_PORT")
  rate=$([ $series = e ] && echo 500 || echo 125)
fi

# 1. Plan: eight stops of the coarse grid (axes 4 and 5 at 0), each approached by its stroke.
expect_code 0 "list poses" -- calibrate --grid coarse --list-poses --payload-kg $payload -o "$tmp/grid.csv"
{ head -1 "$tmp/grid.csv"; awk -F, 'NR > 1 && $4 == 0 && $5 == 0' "$tmp/grid.csv" | head -8; } >"$tmp/program.csv"
# At half of the motors' speeds, as settle calibrate runs its grid on the twin.
expect_code 0 "plan the program" -- trajectory --program "$tmp/program.csv" --from-deg "$start" \
  --dwell-s 0.8 --sample-rate-hz 1000 --max-velocity-deg-s 60,60,90,90,90,90 \
  --max-acceleration-deg-s2 240,240,360,360,360,360 --max-jerk-deg-s3 4800,4800,7200,7200,7200,7200 \
  -o "$tmp/calib.csv"

# 2. Run it while settle record logs the feedback beside it.
"$settle" record "${conn[@]}" -o "$tmp/rec.csv" 2>"$tmp/rec.err" &
rec_pid=$!
sleep 0.3
# (A generous feedback timeout: this test is about the loop; the timeout has its own tests, and
# a shared test machine may pause both processes for tens of milliseconds.)
expect_code 0 "run the calibration program" -- run "${conn[@]}" "$tmp/calib.csv" --settle-s 1.0 \
  --log "$tmp/run.csv" --format json --feedback-timeout-ms 1000
cp "$tmp/out" "$tmp/run.json"
kill -INT $rec_pid
wait $rec_pid || { echo "FAIL: settle record exited $?"; cat "$tmp/rec.err"; fail=1; }
expect_in "$tmp/run.json" '"completed": true' "calibration run completed"
expect_in "$tmp/rec.csv" "time_s,unix_time_s,q1_cmd" "record writes the log columns"

# 3. The log the calibration reads: the external accelerometer aligned by time (Dobot: its tool
# accelerometer is only 125 Hz), or the controller's tool accelerometer (UR, 500 Hz).
if [ "$vendor" = dobot ]; then
  # The mock is still writing the accelerometer's file: leave out its last, perhaps partial, row.
  head -n -1 "$tmp/acc.csv" >"$tmp/acc_done.csv"
  expect_code 0 "align the accelerometer" -- record --from-log "$tmp/rec.csv" --accel "$tmp/acc_done.csv" \
    -o "$tmp/log.csv"
else
  cp "$tmp/rec.csv" "$tmp/log.csv"
fi
expect_code 0 "calibrate from the log" -- calibrate --log "$tmp/log.csv" --payload-kg $payload \
  -o "$tmp/dataset.csv"
expect_in "$tmp/err" "8 stops, 8 identified" "every stop identified"

# 4. The identified first mode matches the twin's modal truth (every other stop).
grep -v '^#' "$tmp/dataset.csv" | tail -n +2 | awk 'NR % 2' | while IFS=, read -r q1 q2 q3 q4 q5 q6 p f rest; do
  pose=$(awk -v a="$q1" -v b="$q2" -v c="$q3" -v d="$q4" -v e="$q5" -v g="$q6" 'BEGIN {
    r = 180 / 3.14159265358979; printf "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f", a*r, b*r, c*r, d*r, e*r, g*r }')
  "$settle" modes --robot cr16 --payload-kg $payload --pose-deg "$pose" --format json >"$tmp/modes.json"
  truth=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["modes"][0]["frequency_hz"])' "$tmp/modes.json")
  awk -v f="$f" -v t="$truth" 'BEGIN { e = (f - t) / t; if (e < 0) e = -e; exit e > 0.08 }' ||
    echo "FAIL: stop at $pose identified $f Hz, the twin's first mode is $truth Hz"
done | tee "$tmp/modes.out"
[ -s "$tmp/modes.out" ] && fail=1

# 5. Fit, then shape a move with the model and run it: less residual vibration than unshaped.
expect_code 0 "fit" -- fit "$tmp/dataset.csv" --model quadratic --folds 0 -o "$tmp/model.json"
last=$(tail -1 "$tmp/program.csv" | cut -d, -f1-6)
# A move inside the calibrated range (axis 2 in 0..30 deg, axis 3 in -30..90 deg).
expect_code 0 "plan a move" -- trajectory --from-deg "$last" --to-deg 0,10,70,0,0,0 -o "$tmp/move.csv"
expect_code 0 "shape it" -- shape "$tmp/move.csv" --model "$tmp/model.json" --payload-kg $payload \
  --sample-rate-hz $rate -o "$tmp/shaped.csv"
# Each comparison run is repeated (up to three times) when the sender missed a period: the
# twin's vibration then shows the machine's pause, not the shaper.
# Each comparison run is repeated (up to three times) when it was disturbed: the sender missed a
# period, or (UR) a control cycle of the mock found no new setpoint; the twin's vibration then
# shows the test machine's pauses, not the shaper. The least disturbed attempt is kept.
gaps() { /usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["stream_gaps"])' "$tmp/mock.json"; }
timed_run() {  # timed_run TRAJECTORY LOG
  local best=1000000 attempt before disturbed
  for attempt in 1 2 3; do
    # Back to the start, and wait there until the twin's vibration from before has died away
    # (zeta ~ 0.012 at 12 Hz: 2.5 s is 2.4 time constants).
    "$settle" run "${conn[@]}" --to-deg "$last" --settle-s 2.5 --feedback-timeout-ms 1000 >/dev/null 2>&1
    sleep 0.3
    before=$(gaps)
    if ! "$settle" run "${conn[@]}" "$1" --settle-s 1.2 --log "$tmp/attempt.csv" --format json \
      --feedback-timeout-ms 1000 >"$tmp/timing.json" 2>"$tmp/timing.err"; then
      echo "FAIL: run $1"; cat "$tmp/timing.err"; fail=1; return
    fi
    sleep 0.3
    disturbed=$(($(gaps) - before))
    grep -q '"missed": 0' "$tmp/timing.json" || disturbed=$((disturbed + 1000))
    [ $disturbed -lt $best ] && { best=$disturbed; cp "$tmp/attempt.csv" "$2"; }
    [ $disturbed = 0 ] && return
    echo "note: the run of $(basename "$1") was disturbed ($disturbed), attempt $attempt"
  done
}
timed_run "$tmp/move.csv" "$tmp/plain.csv"
timed_run "$tmp/shaped.csv" "$tmp/shaped_log.csv"
# The residual of the twin's first mode after each move: settle identify on the free decay
# (from the instant the commands come to rest), within 15 % of the twin's first mode at the
# target pose.
"$settle" modes --robot cr16 --payload-kg $payload --pose-deg 0,10,70,0,0,0 --format json >"$tmp/target.json"
band=$(/usr/bin/python3 -c 'import json, sys; f = json.load(open(sys.argv[1]))["modes"][0]["frequency_hz"]
print("%.3f:%.3f" % (0.85 * f, 1.15 * f))' "$tmp/target.json")
residual() {  # residual LOG -> amplitude of the twin's first mode (within 15 %) in the decay
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i; print "time_s,acc_x,acc_y,acc_z"; next }
    { t[NR] = $c["time_s"]; q[NR] = $c["q2_cmd"] " " $c["q3_cmd"]
      row[NR] = $c["time_s"] "," $c["acc_x"] "," $c["acc_y"] "," $c["acc_z"]; n = NR }
    END { for (i = n; i > 2 && q[i] == q[i - 1]; i--) ; for (j = i; j <= n; j++) print row[j] }' "$1" >"$tmp/decay.csv"
  # Exit 4 (no decaying mode in the band): the mode is below the noise, amplitude 0.
  "$settle" identify "$tmp/decay.csv" --signal acc_x,acc_y,acc_z --band-hz "$band" --modes 1 \
    --format json 2>/dev/null >"$tmp/decay.json"
  /usr/bin/python3 -c 'import json, sys
try: m = json.load(open(sys.argv[1]))["modes"]
except Exception: m = []
print(m[0]["amplitude"] if m else 0)' "$tmp/decay.json"
}
plain=$(residual "$tmp/plain.csv")
shaped=$(residual "$tmp/shaped_log.csv")
echo "first-mode amplitude after the move: unshaped $plain, shaped $shaped (m/s^2)"
# The unshaped move must excite the mode (measured 0.095-0.110 m/s^2 over runs, which vary with
# the real-time loop's timing; 0.05 is ten times the identification's noise floor here).
awk -v p="$plain" -v s="$shaped" 'BEGIN { exit !(p > 0.05 && s < 0.3 * p) }' ||
  { echo "FAIL: the shaped move leaves $shaped of the unshaped $plain in the first mode"; fail=1; }

kill -INT $mock_pid
wait $mock_pid
expect_in "$tmp/mock.json" '"motion_commands_after_fault": 0' "no fault in the mock"
exit $fail
