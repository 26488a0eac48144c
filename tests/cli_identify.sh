#!/usr/bin/env bash
# The contract of `settle identify` (docs/identification.md), run against the real executable on records
# generated here: JSON fields, exit codes 0/2/3/4, error messages naming line and column.
# Usage: cli_identify.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"

# first_number KEY: the first numeric value of "KEY" in the JSON output
first_number() { sed -n "s/.*\"$1\": \([-0-9.e+]*\).*/\1/p" "$tmp/out" | head -1; }
expect_near() {  # expect_near VALUE TRUTH RELATIVE_TOLERANCE DESCRIPTION
  if ! awk -v v="$1" -v t="$2" -v r="$3" 'BEGIN { d = v - t; if (d < 0) d = -d; exit !(v != "" && d <= r * t) }'; then
    echo "FAIL: $4: $1 is not within $3 of $2"; fail=1
  fi
}

source "$(dirname "$0")/cli_data.sh"  # decay

decay "$tmp/one.csv" 3000 1.5 "10 0.02 0.2" 0.01
decay "$tmp/two.csv" 3000 2 "8 0.02 0.2 21 0.03 0.1" 0.005
decay "$tmp/noise.csv" 1000 3 "" 0.01
decay "$tmp/short.csv" 1000 0.15 "10 0.02 0.2" 0.0005
decay "$tmp/untimed.csv" 3000 1.5 "10 0.02 0.2" 0.01 acc

expect_code 0 "identify help" -- identify --help
expect_code 0 "one mode, json" -- identify "$tmp/one.csv" --format json
for key in '"method"' '"segment"' '"start_s"' '"end_s"' '"modes"' '"frequency_hz"' '"damping_ratio"' '"amplitude"' '"frequency_std_hz"' '"damping_std"' '"displacement_amplitude"' '"dominant": true' '"status": "ok"' '"message"'; do
  expect_in "$tmp/out" "$key" "identify JSON field"
done
expect_in "$tmp/out" '"method": "auto"' "default method"
expect_near "$(first_number frequency_hz)" 10 0.003 "one-mode frequency"
expect_near "$(first_number damping_ratio)" 0.02 0.08 "one-mode damping"
expect_code 0 "one mode, text" -- identify "$tmp/one.csv"
expect_in "$tmp/out" "frequency [Hz]" "text table"
for method in auto matrix-pencil log-decrement two-peak nls; do
  expect_code 0 "method $method" -- identify "$tmp/one.csv" --method "$method" --format json
  expect_in "$tmp/out" "\"method\": \"$method\"" "method echoed"
  expect_near "$(first_number frequency_hz)" 10 0.01 "$method frequency"
done
expect_code 0 "two modes" -- identify "$tmp/two.csv" --modes 2 --format json
[ "$(grep -c '"frequency_hz"' "$tmp/out")" -ge 2 ] || { echo "FAIL: two modes expected"; cat "$tmp/out"; fail=1; }
expect_near "$(first_number frequency_hz)" 8 0.005 "modes by frequency: 8 Hz first"
[ "$(grep -c '"dominant": true' "$tmp/out")" = 1 ] || { echo "FAIL: one dominant mode expected"; cat "$tmp/out"; fail=1; }
# --modes 1 keeps the largest displacement: 8 Hz (0.2 g) over 21 Hz (0.1 g, 14 times less).
expect_code 0 "one mode by displacement" -- identify "$tmp/two.csv" --modes 1 --format json
[ "$(grep -c '"frequency_hz"' "$tmp/out")" = 1 ] || { echo "FAIL: one mode expected"; cat "$tmp/out"; fail=1; }
expect_near "$(first_number frequency_hz)" 8 0.005 "--modes 1 keeps the larger displacement"
expect_code 0 "two modes, text" -- identify "$tmp/two.csv"
expect_in "$tmp/out" "dominant" "text flags the dominant mode"
expect_in "$tmp/out" "displacement" "text reports the displacement"
expect_code 0 "band restricts" -- identify "$tmp/two.csv" --band-hz 15:30 --format json
expect_near "$(first_number frequency_hz)" 21 0.005 "mode in band"
expect_code 0 "sample rate instead of time" -- identify "$tmp/untimed.csv" --sample-rate-hz 3000 --format json
expect_near "$(first_number frequency_hz)" 10 0.003 "untimed frequency"

# Three axes: the decay along (0.6, 0.8) in x/y, gravity on z.
awk 'BEGIN { pi = atan2(0, -1); print "time_s,ax,ay,az"
  for (i = 0; i < 3000; i++) { t = i / 2000; v = 0.2 * exp(-0.02 * 2 * pi * 12 * t) * cos(2 * pi * 12 * t)
    printf "%.6f,%.6f,%.6f,%.6f\n", t, 0.6 * v + 0.01, 0.8 * v - 0.02, 0.98 + 0.001 * sin(7 * i) } }' >"$tmp/axes.csv"
expect_code 0 "three axes" -- identify "$tmp/axes.csv" --signal ax,ay,az --format json
expect_in "$tmp/out" '"direction"' "direction reported"
expect_near "$(first_number frequency_hz)" 12 0.003 "three-axis frequency"

# A log with a joint command: move, stop, decay, move, stop, decay.
awk 'BEGIN { pi = atan2(0, -1); print "time_s,q1,acc"
  for (i = 0; i < 4000; i++) { t = i / 1000; q = (t < 0.5 ? t : 0.5) + (t > 2 ? (t < 2.5 ? t - 2 : 0.5) : 0)
    a = 0.98; if (t >= 0.5 && t < 2) a += 0.2 * exp(-0.03 * 2 * pi * 9 * (t - 0.5)) * cos(2 * pi * 9 * (t - 0.5))
    if (t >= 2.5) a += 0.15 * exp(-0.02 * 2 * pi * 14 * (t - 2.5)) * cos(2 * pi * 14 * (t - 2.5))
    printf "%.4f,%.6f,%.6f\n", t, q, a } }' >"$tmp/log.csv"
expect_code 0 "first stop" -- identify "$tmp/log.csv" --signal acc --joint q1 --format json
expect_near "$(first_number frequency_hz)" 9 0.003 "first stop frequency"
expect_code 0 "second stop" -- identify "$tmp/log.csv" --signal acc --joint q1 --stop 1 --format json
expect_near "$(first_number frequency_hz)" 14 0.003 "second stop frequency"
expect_code 2 "stop out of range" -- identify "$tmp/log.csv" --signal acc --joint q1 --stop 5
expect_in "$tmp/err" "the log has 2 stops" "stop range message"
# No stop at all in the commands: exit 4, and JSON with the status and the reason.
awk 'BEGIN { print "time_s,q1,acc"; for (i = 0; i < 1000; i++) printf "%.4f,%.6f,%.6f\n", i / 1000, 0.3, 0.98 + 0.01 * sin(i) }' >"$tmp/still.csv"
expect_code 4 "no stop in the log" -- identify "$tmp/still.csv" --signal acc --joint q1 --format json
expect_in "$tmp/out" '"status": "no-decaying-mode"' "no-stop JSON status"
expect_in "$tmp/out" "never come to a stop" "no-stop JSON message"

# No result: exit 4 with a clear message, no made-up mode.
expect_code 4 "white noise" -- identify "$tmp/noise.csv" --format json
expect_in "$tmp/err" "no decaying mode" "white noise message"
# JSON still says what happened: the status and the message, and no made-up mode.
expect_in "$tmp/out" '"status": "no-decaying-mode"' "no-result JSON status"
expect_in "$tmp/out" '"message": "no decaying mode' "no-result JSON message"
expect_in "$tmp/out" '"modes": []' "no-result JSON has no modes"
expect_code 4 "white noise, text" -- identify "$tmp/noise.csv"
[ -s "$tmp/out" ] && { echo "FAIL: white noise printed a text result"; cat "$tmp/out"; fail=1; }
printf 'time_s,acc\n' >"$tmp/constant.csv"
for i in $(seq 0 499); do echo "$i,0.98"; done >>"$tmp/constant.csv"
expect_code 4 "constant signal" -- identify "$tmp/constant.csv"
expect_in "$tmp/err" "constant" "constant message"
expect_code 4 "fewer than two cycles" -- identify "$tmp/short.csv"
expect_in "$tmp/err" "two cycles" "short record message"

# Unreadable input: exit 3, naming line and column.
printf 'time_s,acc\n0,1\n0.001,nan\n' >"$tmp/nan.csv"
expect_code 3 "nan in the data" -- identify "$tmp/nan.csv"
expect_in "$tmp/err" "line 3, column 'acc'" "nan message"
printf 'time_s,acc\n0,1\n0.001,abc\n' >"$tmp/text.csv"
expect_code 3 "text in the data" -- identify "$tmp/text.csv"
expect_in "$tmp/err" "'abc' is not a number" "text message"
{ head -3 "$tmp/one.csv"; sed -n '2p' "$tmp/one.csv"; tail -n +4 "$tmp/one.csv"; } >"$tmp/back.csv"
expect_code 3 "non-increasing time" -- identify "$tmp/back.csv"
expect_in "$tmp/err" "time does not increase" "time message"
expect_code 3 "missing signal column" -- identify "$tmp/one.csv" --signal nope
expect_in "$tmp/err" "no column 'nope'" "column message"
expect_code 3 "missing time column" -- identify "$tmp/untimed.csv"
expect_in "$tmp/err" "no column 'time_s'" "time column message"
expect_code 3 "missing file" -- identify "$tmp/does-not-exist.csv"

# Bad usage: exit 2.
expect_code 2 "no file" -- identify
expect_code 2 "unknown method" -- identify "$tmp/one.csv" --method fft
expect_in "$tmp/err" "unknown identification method 'fft'" "method message"
expect_code 2 "malformed band" -- identify "$tmp/one.csv" --band-hz 5
expect_code 2 "reversed band" -- identify "$tmp/one.csv" --band-hz 30:5
expect_code 2 "time and rate" -- identify "$tmp/one.csv" --time time_s --sample-rate-hz 100
expect_code 2 "negative rate" -- identify "$tmp/untimed.csv" --sample-rate-hz -3
expect_code 2 "negative modes" -- identify "$tmp/one.csv" --modes -1
expect_in "$tmp/err" "--modes" "negative count names the option"
grep -q "18446744073709551615" "$tmp/err" && { echo "FAIL: -1 read as a huge count"; cat "$tmp/err"; fail=1; }
expect_code 2 "negative stop" -- identify "$tmp/log.csv" --signal acc --joint q1 --stop -1
expect_code 2 "rate with a time column" -- identify "$tmp/one.csv" --sample-rate-hz 3000
expect_in "$tmp/err" "has a time_s column" "rate/time conflict message"
expect_code 2 "stop without joints" -- identify "$tmp/one.csv" --stop 1
expect_in "$tmp/err" "--joint" "stop needs joints"

exit $fail
