#!/usr/bin/env bash
# Every subcommand fed the classic bad inputs (missing, empty, header-only and binary files,
# NaN, infinity, 1e308, negative values, duplicate and unsorted times, a megabyte-long line,
# non-UTF-8 names, mistyped, truncated and deeply nested JSON, unwritable and full outputs):
# each must exit with its documented code (2 bad usage, 3 bad input data or unwritable
# output, 4 no result) within 60 s, with one line on stderr naming the value and the option
# or file, nothing on stdout and no output file left behind. Usage: cli_robustness.sh settle
source "$(dirname "$0")/cli_lib.sh" "$1"
source "$(dirname "$0")/cli_data.sh"

out="$tmp/outdir"  # every -o goes in here; it must stay empty
mkdir -p "$out"
no_output() {  # no_output DESCRIPTION: nothing (not even a temporary file) was left in $out
  if [ -n "$(ls -A "$out")" ]; then
    echo "FAIL: $1: left behind: $(ls -A "$out")"; fail=1; rm -rf "${out:?}"/*
  fi
}

# ---- fixtures ----------------------------------------------------------------------------------
bad_files() {  # bad_files PREFIX HEADER: the classic bad CSV files for a table with HEADER
  : >"$tmp/$1_empty.csv"
  printf '%s\n' "$2" >"$tmp/$1_header.csv"
  awk 'BEGIN { for (i = 0; i < 4096; i++) printf "%c", (i * 37 + 11) % 256 }' >"$tmp/$1_binary.csv"
}
bad_files traj "time_s,J1"
bad_files ident "time_s,acc"
bad_files data "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,frequency_std_hz,damping_std,quality,identified"
printf 'time_s,J1\n0,0\n0.1,nan\n' >"$tmp/traj_nan.csv"
printf 'time_s,J1\n0,0\n0.1,inf\n' >"$tmp/traj_inf.csv"
printf 'time_s,J1\n0,0\n0.1,1e999\n' >"$tmp/traj_overflow.csv"
printf 'time_s,J1\n0,0\n0.1,1\n0.1,2\n' >"$tmp/traj_dup.csv"
printf 'time_s,J1\n0,0\n0.2,1\n0.1,2\n' >"$tmp/traj_unsorted.csv"
printf 'time_s,J1\n0,0\n1e308,1\n' >"$tmp/traj_huge_time.csv"
printf 'time_s,J1\n0,0\n0.001,0.001\n3e9,1\n' >"$tmp/traj_long_ros.csv"
printf 'time_s,J1\n0,0\n0.1,abc\n' >"$tmp/traj_text.csv"
printf 'time_s,J1\n0,0\n0.1\n' >"$tmp/traj_fields.csv"
printf 'J1,time_s\n0,0\n1,0.1\n' >"$tmp/traj_first.csv"
printf 'time_s\n0\n0.1\n' >"$tmp/traj_only_time.csv"
printf 'time_s,J1,J1\n0,0,0\n0.1,1,1\n' >"$tmp/traj_dup_joint.csv"
printf 'time_s,J\377\n0,0\n0.1,0.5\n0.2,1\n' >"$tmp/traj_latin1.csv"
{ printf 'time_s,J1\n0,'; head -c 1000000 /dev/zero | tr '\0' '7'; printf '\n'; } >"$tmp/traj_long_line.csv"
"$settle" trajectory --from-deg 0,0,0,0,0,0 --to-deg 20,10,-5,0,0,0 -o "$tmp/move.csv" 2>/dev/null
"$settle" trajectory --from-deg 0 --to-deg 20 --max-velocity-deg-s 90 --max-acceleration-deg-s2 400 \
  --max-jerk-deg-s3 8000 -o "$tmp/one_joint.csv" 2>/dev/null
printf 'time_s,J1,J2,J3,J4,J5,J6,J7\n0,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0.1\n' >"$tmp/seven.csv"
awk 'BEGIN { print "time_s,acc"; for (i = 0; i < 2000; i++) printf "%.4f,%.6f\n", i / 1000, exp(-i / 400) * cos(0.06 * i) }' >"$tmp/decay.csv"
awk 'BEGIN { print "acc"; for (i = 0; i < 2000; i++) printf "%.6f\n", exp(-i / 400) * cos(0.06 * i) }' >"$tmp/untimed.csv"
printf 'time_s,acc\n0,0\n0.001,nan\n' >"$tmp/ident_nan.csv"
printf 'time_s,acc\n0,0\n0.001,1\n0.001,2\n' >"$tmp/ident_dup.csv"
printf 'time_s,acc\n0,0\n0.002,1\n0.001,2\n' >"$tmp/ident_unsorted.csv"
awk 'BEGIN { print "time_s,acc"; for (i = 0; i < 64; i++) printf "%g,%s1e308\n", i / 1000, i % 2 ? "-" : "" }' >"$tmp/ident_huge.csv"
awk 'BEGIN { print "time_s,acc"; for (i = 0; i < 400; i++) printf "%.17g,%.6f\n", i * 1e-300, exp(-i / 100) * cos(0.3 * i) }' >"$tmp/ident_tiny_dt.csv"
synthetic_dataset "$tmp/data.csv"
sed '3 s/^0,[^,]*/0,nan/' "$tmp/data.csv" >"$tmp/data_nan.csv"
sed '3 s/,1$/,2/' "$tmp/data.csv" >"$tmp/data_flag.csv"
cut -d, -f1-8 "$tmp/data.csv" >"$tmp/data_columns.csv"
sed '3 s/^0,[^,]*/0,1e308/' "$tmp/data.csv" >"$tmp/data_huge.csv"
"$settle" fit "$tmp/data.csv" --model quadratic -o "$tmp/model.json" >/dev/null 2>&1
python3 - "$tmp" "$(dirname "$0")/../data/robots" <<'PY'
import json, sys
tmp, robots = sys.argv[1], sys.argv[2]
good = open(f'{robots}/rig.json').read()
rig = json.loads(good)
def variant(file, **changes):
    d = dict(rig); d.update(changes); d['mjcf'] = f'{robots}/rig.xml'
    json.dump(d, open(f'{tmp}/{file}.json', 'w'))
variant('robot_title', title=5)
variant('robot_notes', notes=[1])
variant('robot_beta', damping_beta_s=1e308)
variant('robot_mass', mass_scale=-1)
variant('robot_name', name=7)
variant('robot_motors', motors=[])
variant('robot_speed', motors=[{'name': 'motor', 'joint': 'joint1', 'max_speed_deg_s': float('nan')}])
variant('robot_stiff', elastic_joints=[dict(j, stiffness_nm_per_rad=1e300) for j in rig['elastic_joints']])
open(f'{tmp}/robot_trunc.json', 'w').write(good[: len(good) // 2])
open(f'{tmp}/deep.json', 'w').write('[' * 200000 + ']' * 200000)
open(f'{tmp}/robot_array.json', 'w').write('[1, 2, 3]')
model = open(f'{tmp}/model.json').read()
open(f'{tmp}/model_trunc.json', 'w').write(model[: len(model) // 2])
m = json.loads(model)
json.dump(dict(m, kind='cubic'), open(f'{tmp}/model_kind.json', 'w'))
json.dump(dict(m, version=99), open(f'{tmp}/model_version.json', 'w'))
json.dump(dict(m, training=5), open(f'{tmp}/model_training.json', 'w'))
open(f'{tmp}/model_binary.json', 'wb').write(bytes((i * 37 + 11) % 256 for i in range(4096)))
PY
: >"$tmp/empty.json"
[ -s "$tmp/model.json" ] || { echo "FAIL: fixture model.json"; exit 1; }

# ---- settle design -------------------------------------------------------------------------------
D=(design --shaper zv)
for v in nan inf -inf -5 0 1e308 1e-300 abc ""; do
  expect_error 2 "frequency-hz" "design --frequency-hz '$v'" -- "${D[@]}" --frequency-hz "$v"
done
for v in nan 1 -0.1 1.5 abc 1e308; do
  expect_error 2 "$v" "design --damping '$v'" -- "${D[@]}" --frequency-hz 5 --damping "$v"
done
expect_error 2 "range of damping ratios applies to si" "damping range for zv" -- "${D[@]}" --frequency-hz 5 --damping 0.1:0.2
for v in 0 1 nan 1e-322 -1 2 abc; do
  expect_error 2 "$v" "design --vtol '$v'" -- design --shaper ei --frequency-hz 5 --vtol "$v"
done
expect_error 2 "--vtol applies to ei" "vtol for zv" -- "${D[@]}" --frequency-hz 5 --vtol 0.1
for v in -1 nan inf 1e+308 abc; do
  expect_error 2 "$v" "design --sample-rate-hz '$v'" -- "${D[@]}" --frequency-hz 5 --sample-rate-hz "$v"
done
expect_error 2 "Nyquist" "mode above Nyquist" -- "${D[@]}" --frequency-hz 20 --sample-rate-hz 33
for v in 8 8: :0.1 8:0.1:3 nan:0.1 8:nan 1e9:0 -8:0.1 8:1; do
  expect_error 2 "--mode" "design --mode '$v'" -- "${D[@]}" --mode "$v"
done
expect_error 2 "either --mode or --frequency-hz" "mode and frequency" -- "${D[@]}" --mode 8:0.1 --frequency-hz 5
for v in 8 12:8 nan:9 0:5 1:1e9 a:b; do
  expect_error 2 "band" "design si --band-hz '$v'" -- design --shaper si --band-hz "$v"
done
expect_error 2 "span a ratio" "si band ratio" -- design --shaper si --band-hz 0.01:50
expect_error 2 "band-hz is only meaningful for si" "band for zv" -- "${D[@]}" --frequency-hz 5 --band-hz 4:6
expect_error 2 "unknown shaper 'zz'" "unknown shaper" -- design --shaper zz --frequency-hz 5
expect_error 2 "unknown shaper ''" "empty shaper" -- design --shaper "" --frequency-hz 5
expect_error 2 "no mode given" "no mode" -- "${D[@]}"
expect_error 2 "shaper" "no shaper" -- design --frequency-hz 5
expect_error 2 "7 modes of zvd" "too many modes" -- design --shaper zvd --mode 2:0 --mode 3.1:0 \
  --mode 4.3:0 --mode 5.7:0 --mode 7.2:0 --mode 8.9:0 --mode 10.1:0
expect_error 4 "no result" "si infeasible" -- design --shaper si --band-hz 0.5:200 --vtol 0.001
expect_error 4 "more work than a design may take" "si work bound" -- design --shaper si --band-hz 1:20 --sample-rate-hz 1000
expect_error 2 "--format" "design bad format" -- "${D[@]}" --frequency-hz 5 --format xml
expect_error 2 "--bogus" "design unknown option" -- "${D[@]}" --frequency-hz 5 --bogus
"$settle" design --shaper zv --frequency-hz 5 >/dev/full 2>"$tmp/err"
[ $? = 3 ] && grep -q "cannot write to standard output" "$tmp/err" || { echo "FAIL: design > /dev/full"; fail=1; }
cases=$((cases + 1))

# ---- settle sensitivity --------------------------------------------------------------------------
S=(sensitivity --shaper zv --frequency-hz 5 --from-hz 2 --to-hz 8)
for v in 0 1 -5 2000000000 abc 1e3; do
  expect_error 2 "$v" "sensitivity --points '$v'" -- "${S[@]}" --points "$v"
done
expect_error 2 "frequency range" "sensitivity reversed" -- sensitivity --shaper zv --frequency-hz 5 --from-hz 8 --to-hz 2
expect_error 2 "frequency range nan" "sensitivity nan from" -- sensitivity --shaper zv --frequency-hz 5 --from-hz nan --to-hz 2
expect_error 2 "frequency range -1" "sensitivity negative" -- sensitivity --shaper zv --frequency-hz 5 --from-hz -1 --to-hz 2
expect_error 2 "--to-hz" "sensitivity missing --to-hz" -- sensitivity --shaper zv --frequency-hz 5 --from-hz 2
for o in /nonexistent-dir/s.csv /proc/settle-s.csv "$out"; do
  expect_error 3 "cannot write '$o'" "sensitivity -o $o" -- "${S[@]}" -o "$o"
done
expect_error 3 "cannot write '/dev/full'" "sensitivity -o /dev/full" -- "${S[@]}" -o /dev/full
no_output "sensitivity"

# ---- settle trajectory ---------------------------------------------------------------------------
T=(trajectory --from-deg 0,0,0,0,0,0)
for v in "" a,b,c,d,e,f nan,0,0,0,0,0 inf,0,0,0,0,0 "1,,2,0,0,0"; do
  expect_error 2 "--to-deg" "trajectory --to-deg '$v'" -- "${T[@]}" --to-deg "$v"
done
expect_error 2 "joint 1 of waypoint 1 is 1e+308°" "trajectory --to-deg 1e308" -- "${T[@]}" --to-deg 1e308,0,0,0,0,0
expect_error 2 "joint" "trajectory joint count mismatch" -- "${T[@]}" --to-deg 1,2,3
expect_error 2 "170" "trajectory outside the limits" -- "${T[@]}" --to-deg 0,0,170,0,0,0
for v in 0 -1 1e-300 1e308 nan 0.5 2e5; do
  expect_error 2 "--sample-rate-hz" "trajectory --sample-rate-hz '$v'" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --sample-rate-hz "$v"
done
expect_error 2 "bogus" "trajectory --profile" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --profile bogus
for v in 0 -1 nan 1,2; do
  expect_error 2 "velocity" "trajectory --max-velocity-deg-s '$v'" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --max-velocity-deg-s "$v"
done
expect_error 2 "acceleration" "trajectory --max-acceleration-deg-s2 0" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --max-acceleration-deg-s2 0
expect_error 2 "--max-jerk-deg-s3 applies to --profile scurve" "jerk with trapezoid" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --profile trapezoid --max-jerk-deg-s3 100
expect_error 2 "--dwell-s is the rest at each --via-deg stop" "dwell without via" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --dwell-s 1
for v in -1 nan; do
  expect_error 2 "dwell" "trajectory --dwell-s '$v'" -- "${T[@]}" --via-deg 5,0,0,0,0,0 --to-deg 10,0,0,0,0,0 --dwell-s "$v"
done
expect_error 2 "named 'a'" "duplicate joint names" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --joint-names a,a,b,c,d,e
expect_error 2 "joint" "joint name count" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --joint-names a,b
expect_error 2 "CSV column name" "joint name with a line break" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --joint-names $'a\nb,c,d,e,f,g'
expect_error 2 "not valid UTF-8" "non-UTF-8 joint name as ROS" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --joint-names $'\xff,b,c,d,e,f' --format ros
expect_error 2 "not valid UTF-8" "non-UTF-8 joint name as ROS YAML" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --joint-names $'\xff,b,c,d,e,f' --format ros-yaml
expect_error 2 "six joints" "servoj with one joint" -- trajectory --from-deg 0 --to-deg 10 --max-velocity-deg-s 90 --max-acceleration-deg-s2 400 --max-jerk-deg-s3 8000 --format servoj
expect_error 2 "ServoJ's t" "servoj at 1 kHz" -- "${T[@]}" --to-deg 10,0,0,0,0,0 --format servoj
expect_error 2 "limits" "seven joints without limits" -- trajectory --from-deg 0,0,0,0,0,0,0 --to-deg 1,0,0,0,0,0,0
for o in /nonexistent-dir/t.csv "$out" /dev/full; do
  expect_error 3 "cannot write '$o'" "trajectory -o $o" -- "${T[@]}" --to-deg 10,0,0,0,0,0 -o "$o"
done
no_output "trajectory"

# ---- settle shape --------------------------------------------------------------------------------
Z=(--shaper zv --frequency-hz 5 --sample-rate-hz 100 -q)
expect_error 3 "cannot open '$tmp/missing.csv'" "shape missing file" -- shape "$tmp/missing.csv" "${Z[@]}"
expect_error 3 "empty file" "shape empty file" -- shape "$tmp/traj_empty.csv" "${Z[@]}"
expect_error 3 "a header but no data rows" "shape header only" -- shape "$tmp/traj_header.csv" "${Z[@]}"
expect_error 3 "traj_binary.csv" "shape binary file" -- shape "$tmp/traj_binary.csv" "${Z[@]}"
expect_error 3 "line 3, column 'J1': 'nan' is not a finite number" "shape NaN" -- shape "$tmp/traj_nan.csv" "${Z[@]}"
expect_error 3 "line 3, column 'J1': 'inf'" "shape inf" -- shape "$tmp/traj_inf.csv" "${Z[@]}"
expect_error 3 "'1e999'" "shape overflowing number" -- shape "$tmp/traj_overflow.csv" "${Z[@]}"
expect_error 3 "line 4: time_s 0.1 does not come after 0.1" "shape duplicate time" -- shape "$tmp/traj_dup.csv" "${Z[@]}"
expect_error 3 "line 4: time_s 0.1 does not come after 0.2" "shape unsorted time" -- shape "$tmp/traj_unsorted.csv" "${Z[@]}"
expect_error 2 "1e+308" "shape 1e308 time" -- shape "$tmp/traj_huge_time.csv" "${Z[@]}"
expect_error 3 "'abc' is not a number" "shape text" -- shape "$tmp/traj_text.csv" "${Z[@]}"
expect_error 3 "line 3: 1 fields, the header has 2" "shape field count" -- shape "$tmp/traj_fields.csv" "${Z[@]}"
expect_error 3 "the first column is 'J1'" "shape first column" -- shape "$tmp/traj_first.csv" "${Z[@]}"
expect_error 3 "only a time_s column" "shape only time" -- shape "$tmp/traj_only_time.csv" "${Z[@]}"
expect_error 3 "'J1' appears twice" "shape duplicate joint" -- shape "$tmp/traj_dup_joint.csv" "${Z[@]}"
expect_error 3 "is not a number" "shape megabyte line" -- shape "$tmp/traj_long_line.csv" "${Z[@]}"
[ "$(wc -c <"$tmp/err")" -lt 300 ] || { echo "FAIL: the megabyte field is quoted in full"; fail=1; }
expect_error 2 "not valid UTF-8" "shape non-UTF-8 to ROS" -- shape "$tmp/traj_latin1.csv" "${Z[@]}" --format ros
expect_error 2 "not valid UTF-8" "shape non-UTF-8 to ROS YAML" -- shape "$tmp/traj_latin1.csv" "${Z[@]}" --format ros-yaml
expect_error 2 "ROS Duration" "shape 3e9 s to ROS" -- shape "$tmp/traj_long_ros.csv" --shaper zv --frequency-hz 5 -q --format ros
expect_error 3 "cannot represent the 600 Hz mode" "shape input rate below the mode" -- shape "$tmp/move.csv" --shaper zv --frequency-hz 600 -q
expect_error 2 "needs --shaper" "shape without shaper" -- shape "$tmp/move.csv"
expect_error 2 "--payload-kg is only used with --model" "shape payload without model" -- shape "$tmp/move.csv" "${Z[@]}" --payload-kg 1
expect_error 2 "--allow-extrapolation is only used with --model" "allow without model" -- shape "$tmp/move.csv" "${Z[@]}" --allow-extrapolation
expect_error 2 "needs --payload-kg" "shape model without payload" -- shape "$tmp/move.csv" --model "$tmp/model.json"
expect_error 2 "drop --frequency-hz" "shape model and damping" -- shape "$tmp/move.csv" --model "$tmp/model.json" --payload-kg 8 --damping 0.1
expect_error 3 "model_trunc.json: not valid JSON" "shape truncated model" -- shape "$tmp/move.csv" --model "$tmp/model_trunc.json" --payload-kg 8
expect_error 3 "nested deeper than 64" "shape deep model" -- shape "$tmp/move.csv" --model "$tmp/deep.json" --payload-kg 8
expect_error 3 "cannot open" "shape missing model" -- shape "$tmp/move.csv" --model "$tmp/missing.json" --payload-kg 8
"$settle" trajectory --from-deg 0,45,60,-60,0,0 --to-deg 0,300,60,-60,0,0 -o "$tmp/far.csv" 2>/dev/null
expect_error 2 "spread above 25 %" "shape --model far outside the calibration" -- shape "$tmp/far.csv" --model "$tmp/model.json" --payload-kg 8 -o "$out/s.csv"
expect_code 0 "shape --model --allow-extrapolation" -- shape "$tmp/far.csv" --model "$tmp/model.json" --payload-kg 8 -q --allow-extrapolation -o "$tmp/far_shaped.csv"
[ -s "$tmp/far_shaped.csv" ] || { echo "FAIL: --allow-extrapolation wrote nothing"; fail=1; }
cases=$((cases + 1))
expect_error 2 "needs 6" "shape model with one joint" -- shape "$tmp/one_joint.csv" --model "$tmp/model.json" --payload-kg 8
# --method model: its own options only with it, the shaper path's options not with it.
for o in "--servo-bandwidth-hz 40" "--smoothing-s 0.02"; do
  # shellcheck disable=SC2086
  expect_error 2 "only used with --method model" "shape $o without --method model" -- shape "$tmp/move.csv" "${Z[@]}" $o
done
M=(shape "$tmp/move.csv" --method model --model "$tmp/model.json")
expect_error 2 "needs --model" "shape --method model without a model" -- shape "$tmp/move.csv" --method model --payload-kg 8
expect_error 2 "needs --payload-kg" "shape --method model without payload" -- "${M[@]}"
expect_error 2 "drop --frequency-hz/--mode/--damping/--band-hz" "shape --method model and damping" -- "${M[@]}" --payload-kg 8 --damping 0.1
expect_error 2 "drop --frequency-hz/--mode/--damping/--band-hz" "shape --method model and band" -- "${M[@]}" --payload-kg 8 --band-hz 1:2
expect_error 2 "--centre-delay" "shape --method model --centre-delay" -- "${M[@]}" --payload-kg 8 --centre-delay
expect_error 2 "--allow-extrapolation applies to --method shaper" "shape --method model --allow-extrapolation" -- "${M[@]}" --payload-kg 8 --allow-extrapolation
expect_error 2 "--vtol sets the tolerance of the --shaper" "shape --method model --vtol without shaper" -- "${M[@]}" --payload-kg 8 --vtol 0.1
for v in nan -1 inf; do
  expect_error 2 "--payload-kg $v" "shape --method model --payload-kg '$v'" -- "${M[@]}" --payload-kg "$v"
done
expect_error 2 "bogus" "shape --method bogus" -- shape "$tmp/move.csv" "${Z[@]}" --method bogus
expect_error 3 "needs a physics model" "shape --method model with a quadratic model" -- "${M[@]}" --payload-kg 8
for o in /nonexistent-dir/s.csv "$out" /dev/full; do
  expect_error 3 "cannot write '$o'" "shape -o $o" -- shape "$tmp/move.csv" "${Z[@]}" -o "$o"
done
expect_error 3 "cannot write '$out/sub/x.csv'" "shape into a missing folder" -- shape "$tmp/move.csv" "${Z[@]}" -o "$out/sub/x.csv"
no_output "shape"

# ---- settle identify -----------------------------------------------------------------------------
expect_error 3 "cannot open" "identify missing file" -- identify "$tmp/missing.csv"
expect_error 3 "empty file" "identify empty" -- identify "$tmp/ident_empty.csv"
expect_error 3 "a header but no data rows" "identify header only" -- identify "$tmp/ident_header.csv"
expect_error 3 "ident_binary.csv" "identify binary" -- identify "$tmp/ident_binary.csv"
expect_error 3 "'nan' is not a finite number" "identify NaN" -- identify "$tmp/ident_nan.csv"
expect_error 3 "time" "identify duplicate time" -- identify "$tmp/ident_dup.csv"
expect_error 3 "time" "identify unsorted time" -- identify "$tmp/ident_unsorted.csv"
expect_error 4 "no result" "identify 1e308 signal" -- identify "$tmp/ident_huge.csv"
expect_error 4 "no result" "identify tiny time step" -- identify "$tmp/ident_tiny_dt.csv"
expect_error 3 "is not a number" "identify megabyte line" -- identify "$tmp/traj_long_line.csv"
expect_error 3 "no column 'x'" "identify missing signal" -- identify "$tmp/decay.csv" --signal x
expect_error 3 "no column 't'" "identify missing time column" -- identify "$tmp/decay.csv" --time t
expect_error 3 "no column 'time_s'" "identify no time column" -- identify "$tmp/untimed.csv"
for v in 0 -3 nan inf 1e+308 1e+10 abc; do
  expect_error 2 "$v" "identify --sample-rate-hz '$v'" -- identify "$tmp/untimed.csv" --sample-rate-hz "$v"
done
expect_error 2 "has a time_s column" "identify rate with a time column" -- identify "$tmp/decay.csv" --sample-rate-hz 1000
expect_error 2 "either --time or --sample-rate-hz" "identify time and rate" -- identify "$tmp/decay.csv" --time time_s --sample-rate-hz 10
expect_error 2 "bogus" "identify --method" -- identify "$tmp/decay.csv" --method bogus
expect_error 2 "--modes" "identify --modes -1" -- identify "$tmp/decay.csv" --modes -1
for v in 12:8 nan:3 0:0 5; do
  expect_error 2 "band" "identify --band-hz '$v'" -- identify "$tmp/decay.csv" --band-hz "$v"
done
expect_error 2 "--stop picks a stop" "identify stop without joint" -- identify "$tmp/decay.csv" --stop 2
expect_error 3 "no column 'q9'" "identify missing joint column" -- identify "$tmp/decay.csv" --joint q9
for o in --lsb --sensor-range; do
  expect_error 2 "-1" "identify $o -1" -- identify "$tmp/decay.csv" "$o" -1
done
"$settle" identify "$tmp/decay.csv" >/dev/full 2>"$tmp/err"
[ $? = 3 ] && grep -q "cannot write to standard output" "$tmp/err" || { echo "FAIL: identify > /dev/full"; fail=1; }
cases=$((cases + 1))

# ---- settle fit ----------------------------------------------------------------------------------
expect_error 3 "cannot open" "fit missing dataset" -- fit "$tmp/missing.csv"
expect_error 3 "empty file" "fit empty" -- fit "$tmp/data_empty.csv"
expect_error 3 "a header but no data rows" "fit header only" -- fit "$tmp/data_header.csv"
expect_error 3 "data_binary.csv" "fit binary" -- fit "$tmp/data_binary.csv"
expect_error 3 "line 3, column 'q2_rad': 'nan'" "fit NaN" -- fit "$tmp/data_nan.csv"
expect_error 3 "column 'identified': 2 must be 1" "fit identified flag" -- fit "$tmp/data_flag.csv"
expect_error 3 "missing column(s) damping_ratio" "fit missing columns" -- fit "$tmp/data_columns.csv"
expect_error 3 "line 3" "fit 1e308 angle" -- fit "$tmp/data_huge.csv"
expect_error 2 "--model 'cubic' is not known" "fit bad kind" -- fit "$tmp/data.csv" --model cubic
expect_error 2 "--model physics needs --robot" "fit physics without robot" -- fit "$tmp/data.csv" --model physics
expect_error 2 "--robot applies to --model physics only" "fit robot with quadratic" -- fit "$tmp/data.csv" --robot cr16
expect_error 2 "--folds 1" "fit one fold" -- fit "$tmp/data.csv" --folds 1
expect_error 2 "--threads applies to --model physics only" "fit threads with quadratic" -- fit "$tmp/data.csv" --threads 2
expect_error 2 "--seed shuffles the cross-validation" "fit seed without folds" -- fit "$tmp/data.csv" --folds 0 --seed 3
expect_error 2 "bogus" "fit bad transform" -- fit "$tmp/data.csv" --frequency-transform bogus
expect_error 2 "apply to --model quadratic only" "fit physics with quadratic options" -- fit "$tmp/data.csv" --model physics --robot cr16 --weighted
for r in robot_title robot_notes robot_beta robot_mass robot_trunc deep robot_array; do
  expect_error 3 "$r.json" "fit physics --robot $r" -- fit "$tmp/data.csv" --model physics --robot "$tmp/$r.json"
done
expect_error 2 "unknown robot 'cr17'" "fit unknown robot" -- fit "$tmp/data.csv" --model physics --robot cr17
for o in /nonexistent-dir/m.json "$out" /dev/full; do
  expect_error 3 "cannot write '$o'" "fit -o $o" -- fit "$tmp/data.csv" --folds 0 -o "$o"
done
no_output "fit"

# ---- settle predict ------------------------------------------------------------------------------
P=(--pose-deg 0,30,30,0,0,0 --payload-kg 8)
expect_error 3 "cannot open" "predict missing model" -- predict --model "$tmp/missing.json" "${P[@]}"
expect_error 3 "empty.json: not valid JSON" "predict empty model" -- predict --model "$tmp/empty.json" "${P[@]}"
expect_error 3 "model_binary.json: not valid JSON" "predict binary model" -- predict --model "$tmp/model_binary.json" "${P[@]}"
expect_error 3 "model_trunc.json: not valid JSON" "predict truncated model" -- predict --model "$tmp/model_trunc.json" "${P[@]}"
expect_error 3 "nested deeper than 64" "predict deep model" -- predict --model "$tmp/deep.json" "${P[@]}"
expect_error 3 "model kind 'cubic' is not supported" "predict unknown kind" -- predict --model "$tmp/model_kind.json" "${P[@]}"
expect_error 3 "version 99 is not supported" "predict version" -- predict --model "$tmp/model_version.json" "${P[@]}"
expect_error 3 "field 'training'" "predict mistyped field" -- predict --model "$tmp/model_training.json" "${P[@]}"
for v in "" 0,0,0,0,0 nan,0,0,0,0,0 1e308,0,0,0,0,0 0,0,400,0,0,0 a,b,c,d,e,f; do
  expect_error 2 "--pose-deg" "predict --pose-deg '$v'" -- predict --model "$tmp/model.json" --pose-deg "$v" --payload-kg 8
done
for v in -1 nan 1e308 17 abc; do
  expect_error 2 "payload" "predict --payload-kg '$v'" -- predict --model "$tmp/model.json" --pose-deg 0,30,30,0,0,0 --payload-kg "$v"
done
for v in 0 7 abc; do
  expect_error 2 "--modes" "predict --modes '$v'" -- predict --model "$tmp/model.json" "${P[@]}" --modes "$v"
done
for r in robot_title robot_notes deep robot_trunc; do
  expect_error 3 "$r.json" "predict --robot $r" -- predict --model "$tmp/model.json" "${P[@]}" --robot "$tmp/$r.json"
done

# ---- settle modes --------------------------------------------------------------------------------
expect_error 2 "unknown robot 'cr17'" "modes unknown robot" -- modes --robot cr17
expect_error 3 "cannot open robot description" "modes missing file" -- modes --robot "$tmp/missing.json"
expect_error 3 "empty.json: not valid JSON" "modes empty file" -- modes --robot "$tmp/empty.json"
expect_error 3 "model_binary.json: not valid JSON" "modes binary file" -- modes --robot "$tmp/model_binary.json"
expect_error 3 "'title' must be a string, got 5" "modes title 5" -- modes --robot "$tmp/robot_title.json"
expect_error 3 "'notes' must be a string, got [1]" "modes notes [1]" -- modes --robot "$tmp/robot_notes.json"
expect_error 3 "'damping_beta_s' 1e+308 s must be in [0, 1] s" "modes beta 1e308" -- modes --robot "$tmp/robot_beta.json"
expect_error 3 "'mass_scale' -1" "modes negative mass scale" -- modes --robot "$tmp/robot_mass.json"
expect_error 3 "'name' must be a string, got 7" "modes name 7" -- modes --robot "$tmp/robot_name.json"
expect_error 3 "'motors' must be a non-empty array" "modes no motors" -- modes --robot "$tmp/robot_motors.json"
expect_error 3 "max_speed_deg_s" "modes NaN speed" -- modes --robot "$tmp/robot_speed.json"
expect_error 3 "must be in (0, 1e12]" "modes absurd stiffness" -- modes --robot "$tmp/robot_stiff.json"
expect_error 3 "robot_trunc.json: not valid JSON" "modes truncated" -- modes --robot "$tmp/robot_trunc.json"
expect_error 3 "nested deeper than 64" "modes deep" -- modes --robot "$tmp/deep.json"
expect_error 3 "a robot description is a JSON object" "modes array" -- modes --robot "$tmp/robot_array.json"
for v in -1 nan 1e+308 17 abc; do
  expect_error 2 "$v" "modes --payload-kg '$v'" -- modes --robot cr16 --payload-kg "$v"
done
for v in nan,0,0,0,0,0 1e308,0,0,0,0,0 0,0,400,0,0,0 0,0,0 a; do
  expect_error 2 "pose" "modes --pose-deg '$v'" -- modes --robot cr16 --pose-deg "$v"
done
"$settle" modes --robot rig >/dev/full 2>"$tmp/err"
[ $? = 3 ] && grep -q "cannot write to standard output" "$tmp/err" || { echo "FAIL: modes > /dev/full"; fail=1; }
cases=$((cases + 1))

# ---- settle simulate -----------------------------------------------------------------------------
M=(simulate --robot rig --settle-s 0.1)
expect_error 3 "cannot open" "simulate missing trajectory" -- "${M[@]}" --trajectory "$tmp/missing.csv"
expect_error 3 "empty file" "simulate empty" -- "${M[@]}" --trajectory "$tmp/traj_empty.csv"
expect_error 3 "a header but no data rows" "simulate header only" -- "${M[@]}" --trajectory "$tmp/traj_header.csv"
expect_error 3 "traj_binary.csv" "simulate binary" -- "${M[@]}" --trajectory "$tmp/traj_binary.csv"
expect_error 3 "'nan' is not a finite number" "simulate NaN" -- "${M[@]}" --trajectory "$tmp/traj_nan.csv"
expect_error 3 "does not come after" "simulate duplicate time" -- "${M[@]}" --trajectory "$tmp/traj_dup.csv"
expect_error 3 "has 7 joint columns" "simulate joint count" -- "${M[@]}" --trajectory "$tmp/seven.csv"
expect_error 2 "1e+308" "simulate 1e308 s" -- "${M[@]}" --trajectory "$tmp/traj_huge_time.csv"
for v in 0 1e-300 nan 1e308 -1; do
  expect_error 2 "command rate" "simulate --command-rate-hz '$v'" -- "${M[@]}" --trajectory "$tmp/one_joint.csv" --command-rate-hz "$v"
done
for v in 0 1e-300 nan 1e7; do
  expect_error 2 "accelerometer sample rate" "simulate --accel-rate-hz '$v'" -- "${M[@]}" --trajectory "$tmp/one_joint.csv" --accel-rate-hz "$v"
done
for v in -1 nan 1e308; do
  expect_error 2 "settle time" "simulate --settle-s '$v'" -- simulate --robot rig --trajectory "$tmp/one_joint.csv" --settle-s "$v"
done
for v in -1 nan 1e308; do
  expect_error 2 "servo bandwidth" "simulate --servo-bandwidth-hz '$v'" -- "${M[@]}" --trajectory "$tmp/one_joint.csv" --servo-bandwidth-hz "$v"
done
expect_error 2 "--interpolation" "simulate --interpolation" -- "${M[@]}" --trajectory "$tmp/one_joint.csv" --interpolation cubic
expect_error 3 "robot_title.json" "simulate bad robot" -- simulate --robot "$tmp/robot_title.json" --trajectory "$tmp/one_joint.csv"
for o in /nonexistent-dir/log.csv "$out" /dev/full; do
  expect_error 3 "cannot write '$o'" "simulate -o $o" -- "${M[@]}" --trajectory "$tmp/one_joint.csv" -o "$o"
done
no_output "simulate"

# ---- settle evaluate -----------------------------------------------------------------------------
E=(evaluate --poses 1 -o "$out/e.json")  # a refused run leaves no report and no journal
expect_error 3 "cannot open" "evaluate missing model" -- "${E[@]}" --model "$tmp/missing.json"
expect_error 3 "model_trunc.json: not valid JSON" "evaluate truncated model" -- "${E[@]}" --model "$tmp/model_trunc.json"
expect_error 3 "nested deeper than 64" "evaluate deep model" -- "${E[@]}" --model "$tmp/deep.json"
for v in 0 -1 1000000 abc; do
  expect_error 2 "pose" "evaluate --poses '$v'" -- evaluate --model "$tmp/model.json" --poses "$v"
done
for v in 0 -1 nan 1e308; do
  expect_error 2 "record" "evaluate --record-s '$v'" -- "${E[@]}" --model "$tmp/model.json" --record-s "$v"
done
for v in 0 9; do
  expect_error 2 "modes" "evaluate --modes '$v'" -- "${E[@]}" --model "$tmp/model.json" --modes "$v"
done
for v in 0 nan 1e308; do
  expect_error 2 "command rate" "evaluate --command-rate-hz '$v'" -- "${E[@]}" --model "$tmp/model.json" --command-rate-hz "$v"
done
expect_error 3 "robot_title.json" "evaluate bad robot" -- "${E[@]}" --model "$tmp/model.json" --robot "$tmp/robot_title.json"
expect_error 2 "unknown robot" "evaluate unknown robot" -- "${E[@]}" --model "$tmp/model.json" --robot cr17
# The model commands' options need a physics model: with a quadratic one they would be ignored.
for o in "--servo-bandwidth-hz 40" "--smoothing 0.02" "--smoothing-boxes 2" "--command-shaper zv" "--stiffness-error 0.1"; do
  # shellcheck disable=SC2086
  expect_error 2 "${o%% *} applies to the model commands" "evaluate quadratic with $o" -- "${E[@]}" --model "$tmp/model.json" $o
done
expect_error 2 "smoothing-boxes" "evaluate --smoothing-boxes -1" -- "${E[@]}" --model "$tmp/model.json" --smoothing-boxes -1
for o in /nonexistent-dir/e.json "$out" /dev/full; do
  expect_error 3 "'$o" "evaluate -o $o" -- evaluate --model "$tmp/model.json" --poses 1 --record-s 0.5 -o "$o"
done
no_output "evaluate"

# ---- settle demo ---------------------------------------------------------------------------------
expect_error 3 "/proc/nope" "demo --out /proc/nope" -- demo --quick --out /proc/nope
expect_error 3 "/proc/nope/demo" "demo below /proc" -- demo --quick --out /proc/nope/demo
expect_error 3 "$tmp/move.csv" "demo --out a file" -- demo --quick --out "$tmp/move.csv"

# ---- settle calibrate ----------------------------------------------------------------------------
for v in nan -1 17 abc 1e308; do
  expect_error 2 "payload" "calibrate --payload-kg '$v'" -- calibrate --grid coarse --payload-kg "$v" -o "$out/c.csv"
done
expect_error 2 "bogus" "calibrate --grid" -- calibrate --grid bogus --payload-kg 0
expect_error 3 "cannot open" "calibrate missing log" -- calibrate --log "$tmp/missing.csv" --payload-kg 0
expect_error 3 "empty file" "calibrate empty log" -- calibrate --log "$tmp/traj_empty.csv" --payload-kg 0
expect_error 3 "traj_binary.csv" "calibrate binary log" -- calibrate --log "$tmp/traj_binary.csv" --payload-kg 0
expect_error 3 "'nan' is not a finite number" "calibrate NaN log" -- calibrate --log "$tmp/traj_nan.csv" --payload-kg 0
expect_error 2 "--log takes one --payload-kg" "calibrate log two payloads" -- calibrate --log "$tmp/decay.csv" --payload-kg 0,8
for o in --nominal --grid --threads --seed --command-rate-hz --accel-rate-hz --settle-s --excitation-deg; do
  expect_error 2 "$o applies to a run on the twin" "calibrate --log with $o" -- calibrate --log "$tmp/decay.csv" --payload-kg 0 "$o" 1
done
for o in --threads --seed --command-rate-hz --settle-s; do
  expect_error 2 "$o applies to a run on the twin; --list-poses" "calibrate --list-poses with $o" -- calibrate --list-poses --payload-kg 0 "$o" 1
done
expect_error 2 "--list-poses plans from --robot" "calibrate --list-poses with --nominal" -- calibrate --list-poses --payload-kg 0 --nominal cr16
expect_error 3 "cannot open" "calibrate missing poses" -- calibrate --poses "$tmp/missing.csv" --payload-kg 0
expect_error 3 "empty file" "calibrate empty poses" -- calibrate --poses "$tmp/traj_empty.csv" --payload-kg 0
expect_error 3 "no column 'q1_deg'" "calibrate poses without columns" -- calibrate --poses "$tmp/decay.csv" --payload-kg 0
expect_error 3 "robot_title.json" "calibrate bad robot" -- calibrate --robot "$tmp/robot_title.json" --list-poses --payload-kg 0
for o in /nonexistent-dir/c.csv "$out" /dev/full; do
  expect_error 3 "cannot write '$o'" "calibrate -o $o" -- calibrate --grid coarse --list-poses --payload-kg 0 -o "$o"
done
no_output "calibrate"

# ---- anywhere ------------------------------------------------------------------------------------
expect_error 2 "subcommand" "no subcommand" --
expect_error 2 "unknown command 'bogus'" "unknown subcommand" -- bogus
expect_error 2 "unknown option '--nope'" "unknown global option" -- --nope

echo "cli_robustness: $cases cases"
[ "$cases" -ge 200 ] || { echo "FAIL: only $cases cases"; fail=1; }
exit $fail
