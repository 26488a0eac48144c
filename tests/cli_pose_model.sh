#!/usr/bin/env bash
# The contract of `settle fit` and `settle predict`, run against the real executable: exit
# codes, JSON field names, error messages. Usage: cli_pose_model.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"

# A paper-like calibration dataset: axes 1 and 6 fixed, axes 2-5 on a grid, three payloads,
# a physics-like law f = f0 / sqrt(1 + payload * lever(q)), one failed stop.
awk 'BEGIN {
  pi = 3.14159265358979; d = pi / 180
  print "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,frequency_std_hz,damping_std,quality,identified"
  for (m = 0; m <= 16; m += 8)
    for (a2 = 0; a2 <= 90; a2 += 15)
      for (a3 = 0; a3 <= 120; a3 += 30)
        for (a4 = -120; a4 <= 0; a4 += 30)
          for (a5 = -60; a5 <= 60; a5 += 60) {
            lever = 0.05 + 0.04 * sin(a2 * d + 0.5 * a3 * d)^2 + 0.01 * cos(a5 * d)
            f = 21 / sqrt(1 + m * lever)
            z = 0.004 + 6.3e-4 * f
            printf "0,%.6f,%.6f,%.6f,%.6f,0,%g,%.6f,%.6f,0.01,0.0005,0.95,1\n", a2*d, a3*d, a4*d, a5*d, m, f, z
          }
  print "0,0.5,0.5,-0.5,0,0,8,0,0,0,0,0,0"
}' >"$tmp/data.csv"

expect_code 0 "fit help" -- fit --help
expect_code 0 "fit" -- fit "$tmp/data.csv" --model quadratic -o "$tmp/m.json" --folds 4 --seed 3
for text in "1576 stops, 1575 identified, 1 failed" "21 of 36 identifiable" "unidentifiable" \
            "q1, q6, q1^2" "cross-validation: 4 folds, seed 3" "median" "P95" "within 2 std" \
            "model written to"; do
  expect_in "$tmp/out" "$text" "fit text"
done
[ -s "$tmp/m.json" ] || { echo "FAIL: fit -o wrote nothing"; fail=1; }
for key in '"kind": "quadratic"' '"version": 1' '"unidentifiable_terms"' '"cross_validation"' \
           '"median_relative_error"' '"p95_relative_error"' '"training"' '"coefficients"'; do
  expect_in "$tmp/m.json" "$key" "model file field"
done
expect_code 0 "fit json" -- fit "$tmp/data.csv" --folds 3 --format json
for key in '"kind"' '"rank": 21' '"unidentifiable_terms"' '"frequency_transform": "log"' \
           '"median_relative_error"'; do
  expect_in "$tmp/out" "$key" "fit JSON field"
done
expect_code 0 "fit paper form, no CV" -- fit "$tmp/data.csv" --paper --folds 0 -o "$tmp/paper.json"
expect_in "$tmp/paper.json" '"transform": "identity"' "paper form"
expect_in "$tmp/paper.json" '"cross_validation": null' "no CV"

expect_code 0 "predict help" -- predict --help
expect_code 0 "predict json" -- predict --model "$tmp/m.json" --pose-deg 0,45,60,-60,0,0 --payload-kg 8 --format json
for key in '"frequency_hz"' '"damping_ratio"' '"frequency_std_hz"' '"damping_std"' '"extrapolated": false'; do
  expect_in "$tmp/out" "$key" "predict JSON field"
done
# The prediction is close to the law at this pose: 21/sqrt(1 + 8 lever) = 15.749 Hz.
awk -F'[:,]' '/"frequency_hz"/ { f = $2 + 0; if (f < 15.4 || f > 16.1) { print "FAIL: predicted " f " Hz, law 15.749 Hz"; exit 1 } }' "$tmp/out" || fail=1
expect_code 0 "predict text" -- predict --model "$tmp/m.json" --pose-deg 10,45,60,-60,0,30 --payload-kg 8
expect_in "$tmp/out" "extrapolated  no" "axes 1 and 6 are assumed invariant"
expect_code 0 "predict extrapolated" -- predict --model "$tmp/m.json" --pose-deg 0,110,60,-60,0,0 --payload-kg 8 --format json
expect_in "$tmp/out" '"extrapolated": true' "outside the training range"

# Bad input.
expect_code 2 "unknown model kind" -- fit "$tmp/data.csv" --model cubic
expect_in "$tmp/err" "--model 'cubic'" "model kind message"
expect_code 2 "one fold" -- fit "$tmp/data.csv" --folds 1
expect_code 2 "unknown transform" -- fit "$tmp/data.csv" --frequency-transform cube
expect_code 3 "missing dataset" -- fit "$tmp/none.csv"
cut -d, -f1-10 "$tmp/data.csv" >"$tmp/cols.csv"
expect_code 3 "missing columns" -- fit "$tmp/cols.csv"
expect_in "$tmp/err" "missing column(s) damping_std, quality" "missing column message"
sed '5s/,0.01,0.0005,/,nan,0.0005,/' "$tmp/data.csv" >"$tmp/nan.csv"
expect_code 3 "nan" -- fit "$tmp/nan.csv"
expect_in "$tmp/err" "line 5, column 'frequency_std_hz': 'nan' is not a finite number" "nan message"
# 30 stops that move every input: 30 identifiable terms, no residual degree of freedom.
awk 'BEGIN { srand(5); print "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,frequency_std_hz,damping_std,quality"
  for (i = 0; i < 30; ++i) printf "%f,%f,%f,%f,%f,%f,%f,%f,0.01,0.01,0.001,1\n", rand(), rand(), rand(), rand(), rand(), rand(), 16 * rand(), 8 + rand() }' >"$tmp/few.csv"
expect_code 4 "too few rows" -- fit "$tmp/few.csv" --folds 0
expect_in "$tmp/err" "too few samples for the quadratic model" "too few rows message"
expect_code 4 "too few rows for the folds" -- fit "$tmp/few.csv" --folds 40
sed 's/"kind": "quadratic"/"kind": "cubic"/' "$tmp/m.json" >"$tmp/kind.json"
expect_code 3 "wrong model kind" -- predict --model "$tmp/kind.json" --pose-deg 0,45,60,-60,0,0 --payload-kg 8
expect_in "$tmp/err" "model kind 'cubic' is not supported (known: quadratic, physics)" "kind message"
sed 's/"version": 1/"version": 7/' "$tmp/m.json" >"$tmp/version.json"
expect_code 3 "wrong model version" -- predict --model "$tmp/version.json" --pose-deg 0,45,60,-60,0,0 --payload-kg 8
expect_in "$tmp/err" "quadratic model version 7 is not supported" "version message"
expect_code 3 "missing model" -- predict --model "$tmp/none.json" --pose-deg 0,45,60,-60,0,0 --payload-kg 8
expect_code 3 "not a model" -- predict --model "$tmp/data.csv" --pose-deg 0,45,60,-60,0,0 --payload-kg 8
expect_code 2 "five joints" -- predict --model "$tmp/m.json" --pose-deg 0,45,60,-60,0 --payload-kg 8
expect_in "$tmp/err" "5 angles given, a pose has 6" "joint count message"
expect_code 2 "joint 3 beyond 160 deg" -- predict --model "$tmp/m.json" --pose-deg 0,45,170,-60,0,0 --payload-kg 8
expect_in "$tmp/err" "J3 = 170 deg is outside its limits [-160, 160] deg" "limit message"
expect_code 2 "unknown robot for the limits" -- predict --model "$tmp/m.json" --pose-deg 0,45,60,-60,0,0 --payload-kg 8 --robot cr17
expect_in "$tmp/err" "cr17" "unknown robot named"
expect_code 2 "joint 1 beyond 360 deg" -- predict --model "$tmp/m.json" --pose-deg 361,45,60,-60,0,0 --payload-kg 8
expect_code 2 "angle not a number" -- predict --model "$tmp/m.json" --pose-deg 0,x,60,-60,0,0 --payload-kg 8
expect_code 2 "negative payload" -- predict --model "$tmp/m.json" --pose-deg 0,45,60,-60,0,0 --payload-kg -1
expect_code 2 "payload above 16 kg" -- predict --model "$tmp/m.json" --pose-deg 0,45,60,-60,0,0 --payload-kg 17
expect_code 2 "missing pose" -- predict --model "$tmp/m.json" --payload-kg 8

exit $fail
