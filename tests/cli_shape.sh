#!/usr/bin/env bash
# The contract of `settle trajectory` and `settle shape`, run against the real executable:
# formats, exactness of the end points, exit codes, messages, and that a failed run leaves no
# output file. Usage: cli_shape.sh path/to/settle
py=/usr/bin/python3
source "$(dirname "$0")/cli_lib.sh" "$1"

expect_no_file() {  # expect_no_file PATH DESCRIPTION
  if [ -e "$1" ] || ls "$1".tmp.* >/dev/null 2>&1; then echo "FAIL: $2: $1 was left behind"; fail=1; fi
}
last_fields() { tail -n 1 "$1" | cut -d, -f2-; }

# ---- settle trajectory
expect_code 0 "trajectory help" -- trajectory --help
expect_in "$tmp/out" "--via-deg" "trajectory help lists the multi-point form"
expect_in "$tmp/out" "120 deg/s" "trajectory help states the CR16 defaults"
expect_code 0 "shape help" -- shape --help
expect_in "$tmp/out" "--shaper" "shape help has the design options"

expect_code 0 "trajectory csv" -- trajectory --from-deg 0,0,0,0,0,0 --via-deg 30,10,0,0,0,0 \
  --to-deg 60,20,-30,0,0,0 --dwell-s 0.3 -o "$tmp/path.csv"
expect_in "$tmp/path.csv" "time_s,J1,J2,J3,J4,J5,J6" "trajectory CSV header"
[ "$(sed -n 3p "$tmp/path.csv" | cut -d, -f1)" = 0.001 ] || { echo "FAIL: default 1 kHz"; fail=1; }
want=$($py -c 'import math; print(",".join(repr(math.radians(x)) if x else "0" for x in (60,20,-30,0,0,0)))')
[ "$(last_fields "$tmp/path.csv")" = "$want" ] || { echo "FAIL: trajectory ends at --to-deg: $(last_fields "$tmp/path.csv") vs $want"; fail=1; }
expect_code 0 "trapezoid at 125 Hz with names" -- trajectory --from-deg 0,0,0 --to-deg 10,-20,5 \
  --profile trapezoid --max-velocity-deg-s 90 --max-acceleration-deg-s2 400 \
  --joint-names base,shoulder,elbow --sample-rate-hz 125 -o "$tmp/three.csv"
expect_in "$tmp/three.csv" "time_s,base,shoulder,elbow" "joint names"
expect_in "$tmp/three.csv" "0.008," "125 Hz spacing"

expect_code 2 "mismatched poses" -- trajectory --from-deg 0,0,0,0,0,0 --to-deg 1,2 -o "$tmp/x.csv"
expect_in "$tmp/err" "waypoint 1 has 2 joints" "pose size message"
expect_no_file "$tmp/x.csv" "mismatched poses"
expect_code 2 "J3 beyond its limit" -- trajectory --from-deg 0,0,0,0,0,0 --to-deg 0,0,170,0,0,0
expect_in "$tmp/err" "joint 3 of waypoint 1 is 170°" "position limit message"
expect_code 2 "not a number" -- trajectory --from-deg 0,0,x,0,0,0 --to-deg 0,0,1,0,0,0
expect_in "$tmp/err" "'x' is not a finite number" "number message"
expect_code 2 "unknown profile" -- trajectory --from-deg 0 --to-deg 1 --profile bang
expect_code 2 "two joints need limits" -- trajectory --from-deg 0,0 --to-deg 1,1
expect_in "$tmp/err" "give --max-velocity-deg-s" "limits message"
# --robot: the plan keeps that robot's motion limits. The rig (one joint, 360 deg/s, +-180 deg)
# plans what its limits given explicitly plan, and refuses poses of six joints.
expect_code 0 "trajectory --robot rig" -- trajectory --robot rig --from-deg 0 --to-deg 90 -o "$tmp/rig.csv"
expect_code 0 "the rig's limits given" -- trajectory --from-deg 0 --to-deg 90 --max-velocity-deg-s 360 \
  --max-acceleration-deg-s2 1440 --max-jerk-deg-s3 28800 -o "$tmp/rig_given.csv"
$py - "$tmp/rig.csv" "$tmp/rig_given.csv" <<'PY' || { echo "FAIL: --robot rig plans with the rig's motion limits"; fail=1; }
import sys
a, b = ([[float(x) for x in line.split(",")] for line in open(f).read().split()[1:]] for f in sys.argv[1:])
assert len(a) == len(b) and all(abs(x - y) <= 1e-12 for ra, rb in zip(a, b) for x, y in zip(ra, rb))
PY
expect_code 2 "trajectory --robot rig with six joints" -- trajectory --robot rig --from-deg 0,0,0,0,0,0 --to-deg 1,0,0,0,0,0
expect_in "$tmp/err" "the poses have 6 joints; --robot rig has 1" "robot joint count message"
expect_code 2 "rig's limits" -- trajectory --robot rig --from-deg 0 --to-deg 200
expect_in "$tmp/err" "joint 1 of waypoint 1 is 200°; its limits are [-180, 180]°" "the rig's position limit"
expect_code 2 "bad rate" -- trajectory --from-deg 0,0,0,0,0,0 --to-deg 1,0,0,0,0,0 --sample-rate-hz 0
expect_code 2 "bad format" -- trajectory --from-deg 0,0,0,0,0,0 --to-deg 1,0,0,0,0,0 --format xml

# ---- settle shape
expect_code 0 "shape zvd" -- shape "$tmp/path.csv" --shaper zvd --frequency-hz 8 --damping 0.02 -o "$tmp/shaped.csv"
expect_in "$tmp/shaped.csv" "time_s,J1,J2,J3,J4,J5,J6" "shape keeps the column names"
expect_in "$tmp/err" "unshaped -> shaped" "peak report on stderr"
[ "$(last_fields "$tmp/shaped.csv")" = "$want" ] || { echo "FAIL: shaped end is not exact"; fail=1; }
[ "$(sed -n 2p "$tmp/shaped.csv")" = "$(sed -n 2p "$tmp/path.csv")" ] || { echo "FAIL: shaped start"; fail=1; }
rows_in=$(wc -l <"$tmp/path.csv"); rows_out=$(wc -l <"$tmp/shaped.csv")
# ZVD at 8 Hz, ζ = 0.02 lasts one damped period (0.125 s): 126 more samples at 1 kHz.
[ $((rows_out - rows_in)) = 126 ] || { echo "FAIL: shaped length $rows_out vs $rows_in"; fail=1; }
expect_code 0 "shape from stdin, quiet" -- shape - --shaper zv --frequency-hz 8 -q -o "$tmp/stdin.csv" <"$tmp/path.csv"
[ -s "$tmp/stdin.csv" ] && [ ! -s "$tmp/err" ] || { echo "FAIL: stdin input or --quiet"; fail=1; }
expect_code 0 "centred" -- shape "$tmp/path.csv" --shaper zv --frequency-hz 8 --centre-delay -q -o "$tmp/c.csv"
[ "$(sed -n 2p "$tmp/c.csv" | cut -c1)" = "-" ] || { echo "FAIL: centred output starts before 0"; fail=1; }
expect_code 0 "shape resampled to 125 Hz" -- shape "$tmp/path.csv" --shaper zvd --frequency-hz 8 \
  --damping 0.02 --sample-rate-hz 125 -q -o "$tmp/s125.csv"
expect_in "$tmp/s125.csv" "0.016," "125 Hz output grid"

expect_code 0 "ros json" -- shape "$tmp/three.csv" --shaper ei --frequency-hz 6 --damping 0.01 --format ros -q -o "$tmp/ros.json"
$py - "$tmp/ros.json" "$tmp/three.csv" <<'PY' || fail=1
import json, sys
d = json.load(open(sys.argv[1]))
assert d["joint_names"] == ["base", "shoulder", "elbow"], d["joint_names"]
p = d["points"]
for key in ("positions", "velocities", "accelerations", "time_from_start"):
    assert all(key in q for q in p), key
assert p[0]["time_from_start"] == {"sec": 0, "nanosec": 0}
assert p[1]["time_from_start"] == {"sec": 0, "nanosec": 8000000}, p[1]["time_from_start"]
assert all(len(q["velocities"]) == 3 for q in p)
assert p[-1]["velocities"] == [0.0, 0.0, 0.0]
last = open(sys.argv[2]).read().split()[-1].split(",")[1:]
assert [float(x) for x in last] == p[-1]["positions"], (last, p[-1]["positions"])
PY
expect_code 0 "ros yaml" -- trajectory --from-deg 0,0,0,0,0,0 --to-deg 10,0,0,0,0,0 --sample-rate-hz 50 --format ros-yaml -o "$tmp/ros.yaml"
expect_in "$tmp/ros.yaml" "joint_names: [\"J1\"," "yaml joint names"
expect_in "$tmp/ros.yaml" "    time_from_start:" "yaml time_from_start"
expect_in "$tmp/ros.yaml" "  - positions: [0.0, 0.0," "yaml floats keep a decimal point"
if $py -c 'import yaml' 2>/dev/null; then
  $py -c 'import sys, yaml; d = yaml.safe_load(open(sys.argv[1])); assert all(isinstance(x, float) for q in d["points"] for x in q["positions"])' "$tmp/ros.yaml" || { echo "FAIL: yaml numbers are not all floats"; fail=1; }
fi

expect_code 0 "servoj" -- shape "$tmp/path.csv" --shaper zv --frequency-hz 8 --damping 0.02 --sample-rate-hz 33 --format servoj -q -o "$tmp/servoj.txt"
[ "$(grep -c '^ServoJ(.*,t=0.0303030303)$' "$tmp/servoj.txt")" = "$(wc -l <"$tmp/servoj.txt")" ] || { echo "FAIL: ServoJ lines"; head -3 "$tmp/servoj.txt"; fail=1; }
[ "$(tail -n 1 "$tmp/servoj.txt")" = "ServoJ(60.000000,20.000000,-30.000000,0.000000,0.000000,0.000000,t=0.0303030303)" ] || { echo "FAIL: ServoJ end: $(tail -n 1 "$tmp/servoj.txt")"; fail=1; }
expect_code 2 "servoj at 1 kHz" -- shape "$tmp/path.csv" --shaper zv --frequency-hz 8 --format servoj -o "$tmp/x.txt"
expect_in "$tmp/err" "ServoJ's t must be in [0.02, 3600] s" "servoj rate message"
expect_no_file "$tmp/x.txt" "servoj at 1 kHz"
expect_code 2 "servoj needs six joints" -- shape "$tmp/three.csv" --shaper zv --frequency-hz 5 --sample-rate-hz 25 --format servoj

# Bad input data: exit 3, a message naming the line, and no output file.
bad() {  # bad DESCRIPTION CSV-TEXT MESSAGE
  printf '%b' "$2" >"$tmp/bad.csv"
  expect_code 3 "$1" -- shape "$tmp/bad.csv" --shaper zv --frequency-hz 2 -o "$tmp/bad_out.csv"
  expect_in "$tmp/err" "$3" "$1 message"
  expect_no_file "$tmp/bad_out.csv" "$1"
}
bad "non-increasing time" 'time_s,J1\n0,0\n0.1,1\n0.1,2\n' "bad.csv line 4: time_s 0.1 does not come after 0.1"
bad "NaN" 'time_s,J1\n0,0\nnan,1\n' "bad.csv line 3, column 'time_s': 'nan' is not a finite number"
bad "non-number" '# a comment\ntime_s,J1\n0,0\n0.1,abc\n' "bad.csv line 4, column 'J1': 'abc' is not a number"
bad "too few columns" 'time_s\n0\n0.1\n' "needs at least one joint column"
bad "short row" 'time_s,J1,J2\n0,0,0\n0.1,1\n' "bad.csv line 3: 2 fields, the header has 3"
bad "no time column" 'J1,J2\n0,0\n' "the first column is 'J1'"
bad "empty file" '' "empty file"
bad "mode the command rate cannot represent" 'time_s,J1\n0,0\n0.25,1\n0.5,1\n' \
  "a command rate that cannot represent the 2 Hz mode (Nyquist 2 Hz)"
expect_code 3 "missing input" -- shape "$tmp/none.csv" --shaper zv --frequency-hz 2 -o "$tmp/bad_out.csv"
expect_no_file "$tmp/bad_out.csv" "missing input"
expect_code 3 "unwritable output" -- shape "$tmp/path.csv" --shaper zv --frequency-hz 8 -q -o /nonexistent-dir/o.csv

# Option errors: exit 2.
expect_code 2 "no shaper" -- shape "$tmp/path.csv" --frequency-hz 8 -o "$tmp/x.csv"
expect_in "$tmp/err" "shape needs --shaper NAME" "no shaper message"
expect_code 2 "no mode" -- shape "$tmp/path.csv" --shaper zv -o "$tmp/x.csv"
expect_code 2 "rate below the mode's Nyquist rate" -- shape "$tmp/path.csv" --shaper zv --frequency-hz 20 --sample-rate-hz 33 -o "$tmp/x.csv"
expect_in "$tmp/err" "Nyquist" "Nyquist message"
expect_no_file "$tmp/x.csv" "option errors"
# A failed run leaves an existing output as it was.
echo keep >"$tmp/keep.csv"
expect_code 3 "failure keeps the old file" -- shape "$tmp/none.csv" --shaper zv --frequency-hz 2 -o "$tmp/keep.csv"
[ "$(cat "$tmp/keep.csv")" = keep ] || { echo "FAIL: failed run touched the output"; fail=1; }

exit $fail
