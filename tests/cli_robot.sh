#!/usr/bin/env bash
# The contract of `settle run` and `settle record` against the mock controllers (no twin): the
# exit code and message of every fault of docs/robots.md, and, from the mock's own count, that
# no motion was sent before motion (exit 5, 3) or that the motion was stopped (exit 6).
# Usage: cli_robot.sh path/to/settle path/to/settle-mock-robot
source "$(dirname "$0")/cli_lib.sh" "$1"
mock=$2
mock_pid=
trap '[ -n "$mock_pid" ] && kill $mock_pid 2>/dev/null; rm -rf "$tmp"' EXIT

start_mock() {  # start_mock VENDOR ARGS...: a mock on free ports; sets conn
  local vendor=$1
  shift
  local options=" $* "
  rm -f "$tmp/ports.env" "$tmp/mock.json"
  "$mock" --vendor "$vendor" --ports-file "$tmp/ports.env" --report "$tmp/mock.json" "$@" &
  mock_pid=$!
  for _ in $(seq 200); do [ -s "$tmp/ports.env" ] && break; sleep 0.02; done
  . "$tmp/ports.env"
  if [ "$vendor" = dobot ]; then
    conn=(--vendor dobot --host 127.0.0.1 --dashboard-port "$DASHBOARD_PORT" --feedback-port "$FEEDBACK_PORT")
    [ "$MOTION_PORT" != 0 ] && conn+=(--motion-port "$MOTION_PORT")
    [ "$options" != "${options/ --firmware v4 / }" ] && conn+=(--firmware v4)
  else
    conn=(--vendor ur --host 127.0.0.1 --rtde-port "$RTDE_PORT" --script-port "$SCRIPT_PORT"
          --dashboard-port "$DASHBOARD_PORT")
  fi
}
stop_mock() {
  kill -INT $mock_pid
  wait $mock_pid
  mock_pid=
}
report() {  # report KEY: a number from the mock's report
  /usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$tmp/mock.json" "$1"
}
expect_report() {  # expect_report KEY OP VALUE DESCRIPTION (OP: -eq, -le, -ge)
  local got
  got=$(report "$1")
  [ "$got" "$2" "$3" ] || { echo "FAIL: $4: mock $1 = $got, expected $2 $3"; fail=1; }
}

expect_code 0 "run help" -- run --help
expect_code 0 "record help" -- record --help
expect_code 0 "a move" -- trajectory --from-deg 0,0,90,0,90,0 --to-deg 0,40,90,0,90,0 -o "$tmp/move.csv"
expect_code 0 "a long move" -- trajectory --from-deg 0,0,90,0,90,0 --to-deg 0,100,90,0,90,0 \
  --max-velocity-deg-s 30 -o "$tmp/long.csv"
expect_code 0 "a move away from the start" -- trajectory --from-deg 10,0,90,0,90,0 --to-deg 0,40,90,0,90,0 \
  -o "$tmp/away.csv"

# Bad usage: exit 2, nothing connected.
expect_code 2 "no trajectory" -- run --vendor dobot --host 127.0.0.1
expect_code 2 "trajectory and --to-deg" -- run --vendor dobot --host 127.0.0.1 "$tmp/move.csv" --to-deg 0,0,0,0,0,0
expect_code 2 "unknown vendor" -- run --vendor kuka --host 127.0.0.1 "$tmp/move.csv"
expect_code 2 "unknown firmware" -- run --vendor dobot --firmware v5 --host 127.0.0.1 "$tmp/move.csv"
expect_in "$tmp/err" "v5" "firmware named"
expect_code 2 "V3 ServoJ t below 20 ms" -- run --vendor dobot --rate-hz 125 --host 127.0.0.1 "$tmp/move.csv"
expect_in "$tmp/err" "[0.02, 3600]" "t range named"

# Wrong host or port: exit 5, the address named.
start_mock dobot --exit-after-s 0.01
wait $mock_pid; mock_pid=
expect_code 5 "nothing listening" -- run "${conn[@]}" "$tmp/move.csv" --connect-timeout-s 0.5
expect_in "$tmp/err" "connect_failed" "fault kind"
expect_in "$tmp/err" "127.0.0.1:$FEEDBACK_PORT" "address named"
expect_code 5 "unknown host" -- run --vendor ur --host no-such-host.invalid "$tmp/move.csv" --connect-timeout-s 0.5
expect_in "$tmp/err" "unknown host" "unknown host named"

# A controller that accepts but never answers.
start_mock ur --silent
expect_code 5 "silent controller" -- run "${conn[@]}" "$tmp/move.csv" --connect-timeout-s 0.3
expect_in "$tmp/err" "no_answer" "no answer"
stop_mock

# Protocol version mismatch; TestValue mismatch: exit 5, no motion.
start_mock ur --refuse-version
expect_code 5 "RTDE version refused" -- run "${conn[@]}" "$tmp/move.csv"
expect_in "$tmp/err" "protocol version 2" "version named"
stop_mock
expect_report motion_commands -eq 0 "no motion after a refused version"
start_mock dobot --bad-test-value
expect_code 5 "TestValue mismatch" -- run "${conn[@]}" "$tmp/move.csv"
expect_in "$tmp/err" "TestValue 0xEFCDAB8967452301" "TestValue quoted"
stop_mock
expect_report motion_commands -eq 0 "no motion after a bad TestValue"

# A robot in error or not enabled: exit 5, no motion.
start_mock dobot --robot-mode 9 --error-id 22
expect_code 5 "robot in alarm" -- run "${conn[@]}" "$tmp/move.csv"
expect_in "$tmp/err" "ROBOT_MODE_ERROR (9)" "mode named"
expect_in "$tmp/err" "22" "alarm id named"
stop_mock
expect_report motion_commands -eq 0 "no motion in alarm"
start_mock dobot --robot-mode 4
expect_code 5 "robot disabled" -- run "${conn[@]}" "$tmp/move.csv"
expect_in "$tmp/err" "EnableRobot()" "how to enable"
stop_mock
expect_report motion_commands -eq 0 "no motion when disabled"
start_mock ur --robot-mode 3
expect_code 5 "UR powered off" -- run "${conn[@]}" "$tmp/move.csv"
expect_in "$tmp/err" "ROBOT_MODE_POWER_OFF (3)" "UR mode named"
stop_mock
expect_report programs -eq 0 "no program uploaded when powered off"

# A trajectory that does not start at the actual pose, or leaves the limits: exit 3, no motion.
start_mock ur
expect_code 3 "start away from the actual pose" -- run "${conn[@]}" "$tmp/away.csv"
expect_in "$tmp/err" "J1 = 10 deg, but the robot is at 0 deg" "start named"
awk -F, 'NR == 1 { print; next } { $1 = $1 / 4; print }' OFS=, "$tmp/move.csv" >"$tmp/fast.csv"
expect_code 3 "four times too fast" -- run "${conn[@]}" "$tmp/fast.csv"
expect_in "$tmp/err" "limit 480 deg/s^2" "limit named"
expect_code 0 "dry run" -- run "${conn[@]}" "$tmp/move.csv" --dry-run
expect_in "$tmp/out" "nothing sent" "dry run says so"
stop_mock
expect_report motion_commands -eq 0 "no motion for refused trajectories or a dry run"
expect_report programs -eq 0 "no program for refused trajectories or a dry run"

# Faults during the motion: exit 6, the motion stopped, the log written.
for vendor in dobot ur; do
  start_mock $vendor --protective-stop-at-s 0.2
  expect_code 6 "$vendor protective stop" -- run "${conn[@]}" "$tmp/move.csv" --log "$tmp/stop.csv"
  [ $vendor = ur ] && expect_in "$tmp/err" "protective_stop" "UR protective stop named"
  [ $vendor = dobot ] && expect_in "$tmp/err" "went into alarm" "Dobot alarm named"
  expect_in "$tmp/err" "stop command sent" "stop sent"
  expect_in "$tmp/stop.csv" "time_s,unix_time_s,q1_cmd" "log written after a fault"
  stop_mock
  expect_report motion_commands_after_fault -le 3 "$vendor: at most the setpoints in flight after the stop"
  expect_report stop_commands -ge 1 "$vendor: the stop command reached the controller"

  start_mock $vendor --drop-at-s 0.2
  expect_code 6 "$vendor dropped connection" -- run "${conn[@]}" "$tmp/move.csv"
  grep -qE "connection_lost|feedback_timeout" "$tmp/err" || { echo "FAIL: $vendor drop: $(cat "$tmp/err")"; fail=1; }
  stop_mock
  expect_report motion_commands_after_fault -eq 0 "$vendor: nothing after the drop"

  start_mock $vendor --stall-feedback-at-s 0.2
  expect_code 6 "$vendor feedback timeout" -- run "${conn[@]}" "$tmp/move.csv" --format json
  expect_in "$tmp/err" "feedback_timeout" "timeout named"
  stop_mock
  expect_report stop_commands -ge 1 "$vendor: stopped after the feedback timeout"

  start_mock $vendor --slow-reader-at-s 0.2
  expect_code 6 "$vendor slow reader" -- run "${conn[@]}" "$tmp/long.csv"
  expect_in "$tmp/err" "not_keeping_up" "slow reader named"
  stop_mock

  start_mock $vendor --short-packet-at-s 0.2
  expect_code 6 "$vendor short packet" -- run "${conn[@]}" "$tmp/move.csv"
  grep -qE "malformed_packet|test_value" "$tmp/err" || { echo "FAIL: $vendor short packet: $(cat "$tmp/err")"; fail=1; }
  stop_mock
  expect_report stop_commands -ge 1 "$vendor: stopped after a short packet"

  # Ctrl-C: decelerate within the limits, then stop.
  start_mock $vendor
  "$settle" run "${conn[@]}" "$tmp/long.csv" --format json >"$tmp/int.json" 2>"$tmp/int.err" &
  run_pid=$!
  sleep 1.2
  kill -INT $run_pid
  wait $run_pid
  code=$?
  [ $code = 6 ] || { echo "FAIL: $vendor Ctrl-C: exit $code, expected 6"; cat "$tmp/int.err"; fail=1; }
  expect_in "$tmp/int.err" "interrupted" "interrupt named"
  expect_in "$tmp/int.json" '"kind": "interrupted"' "interrupt in the JSON summary"
  stop_mock
  expect_report stop_commands -ge 1 "$vendor: stopped after Ctrl-C"
  speed=$(report max_command_speed_rad_s)
  awk -v s="$speed" 'BEGIN { exit !(s < 0.54) }' ||  # 30 deg/s = 0.524 rad/s, the move's speed
    { echo "FAIL: $vendor Ctrl-C: a setpoint at $speed rad/s, faster than the move"; fail=1; }
done

start_mock dobot --firmware v4 --reject-at-s 0.2
expect_code 6 "rejected ServoJ" -- run "${conn[@]}" "$tmp/move.csv"
expect_in "$tmp/err" "ErrorID -40001" "ErrorID surfaced"
stop_mock

# --to-deg: planned from the actual pose and shaped at the command rate, then streamed.
start_mock dobot --firmware v4
expect_code 0 "plan and shape on the fly" -- run "${conn[@]}" --to-deg 0,20,90,0,90,0 --shaper zvd \
  --frequency-hz 10 --damping 0.02 --settle-s 0.2
expect_in "$tmp/out" "completed" "shaped move completed"
expect_code 2 "--shaper with a file" -- run "${conn[@]}" "$tmp/move.csv" --shaper zvd --frequency-hz 10
stop_mock
final=$(/usr/bin/python3 -c 'import json, sys; print(round(json.load(open(sys.argv[1]))["final_target_rad"][1] * 57.29577951308232, 6))' "$tmp/mock.json")
[ "$final" = 20.0 ] || { echo "FAIL: the shaped move ended at J2 = $final deg, not 20"; fail=1; }

# settle record: a log of the feedback for a fixed time, and the alignment's errors.
start_mock dobot
expect_code 0 "record" -- record "${conn[@]}" --duration-s 0.3 -o "$tmp/rec.csv"
expect_in "$tmp/rec.csv" "time_s,unix_time_s,q1_cmd,q2_cmd,q3_cmd,q4_cmd,q5_cmd,q6_cmd,q1_actual" "record columns"
stop_mock
rows=$(($(wc -l <"$tmp/rec.csv") - 1))
[ "$rows" -ge 25 ] && [ "$rows" -le 45 ] || { echo "FAIL: 0.3 s of 8 ms feedback gave $rows rows"; fail=1; }
printf 'unix_time_s,acc_x,acc_y,acc_z\n1,0,0,9.8\n2,0,0,9.8\n' >"$tmp/acc.csv"
expect_code 3 "accelerometer that does not overlap" -- record --from-log "$tmp/rec.csv" --accel "$tmp/acc.csv"
expect_in "$tmp/err" "does not overlap" "overlap named"
expect_code 2 "accelerometer offset nan" -- record --from-log "$tmp/rec.csv" --accel "$tmp/acc.csv" \
  --accel-offset-s nan
expect_in "$tmp/err" "offset nan" "offset named"
expect_code 2 "from-log without accel" -- record --from-log "$tmp/rec.csv"
expect_code 2 "record without a robot" -- record --duration-s 1

# ROS 2: a FollowJointTrajectory goal.
expect_code 0 "ros-goal" -- trajectory --from-deg 0,0,0,0,0,0 --to-deg 10,0,0,0,0,0 --format ros-goal \
  --sample-rate-hz 50 -o "$tmp/goal.yaml"
expect_in "$tmp/goal.yaml" "trajectory:" "goal has the trajectory"
expect_in "$tmp/goal.yaml" "  joint_names: [" "trajectory indented under the goal"
expect_in "$tmp/goal.yaml" "goal_time_tolerance:" "goal time tolerance"
exit $fail
