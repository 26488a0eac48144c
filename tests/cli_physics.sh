#!/usr/bin/env bash
# The contract of `settle fit --model physics` and `settle predict` on a physics model file, run
# against the real executable: exit codes, JSON keys, error messages.
# Usage: cli_physics.sh path/to/settle
source "$(dirname "$0")/cli_lib.sh" "$1"

first_number() {  # first_number KEY FILE: the first value of "KEY" in a JSON file
  sed -n "s/.*\"$1\": *\([-0-9.eE+]*\).*/\1/p" "$2" | head -1
}

# A small dataset from the twin's modal truth (settle modes): 4 x 3 x 2 poses at 0, 8, 16 kg.
source "$(dirname "$0")/cli_data.sh"
modal_truth_dataset "$settle" "$tmp/data.csv" "0 8 16" "0 -30 -60 -90" "30 75 120" "60 120" ||
  { echo "FAIL: settle modes"; exit 1; }
echo "0,0.5,0.5,-0.5,1.5,0,8,0,0,0,0,0,0" >>"$tmp/data.csv"  # one failed stop

# A nominal description 25 % too heavy, so the fit has something to do.
robots="$(cd "$(dirname "$0")/../data/robots" && pwd)"
sed -e 's/"mass_scale": 1.6/"mass_scale": 2.0/' -e "s|\"mjcf\": \"cr16.xml\"|\"mjcf\": \"$robots/cr16.xml\"|" \
  "$robots/cr16.json" >"$tmp/heavy.json"

expect_code 0 "fit physics" -- fit "$tmp/data.csv" --model physics --robot "$tmp/heavy.json" --folds 3 --threads 2 -o "$tmp/m.json"
for text in "73 stops, 72 identified, 1 failed" "model     physics" "stiffness_scale.joint2" \
            "mass_scale" "damping_beta_s" "cross-validation: 3 folds" "within 2 std" \
            "model written to"; do
  expect_in "$tmp/out" "$text" "fit physics text"
done
# The fitted mass scale is the truth's 1.6, not the start's 2.0.
awk '/^  mass_scale/ { v = $4 + 0; if (v < 1.58 || v > 1.62) { print "FAIL: mass_scale " v ", truth 1.6"; exit 1 } }' "$tmp/out" || fail=1
for key in '"kind": "physics"' '"version": 1' '"physics"' '"robot"' '"source"' '"mjcf_fnv1a64"' \
           '"nominal"' '"parameters"' '"covariance"' '"frequency_log_std"' '"higher_mode_samples"' \
           '"unidentifiable_parameters"' '"cross_validation"' '"training"'; do
  expect_in "$tmp/m.json" "$key" "physics model file field"
done
expect_code 0 "fit physics json" -- fit "$tmp/data.csv" --model physics --robot "$tmp/heavy.json" --folds 0 --format json
for key in '"kind": "physics"' '"parameters"' '"relative_std"' '"unidentifiable_parameters"' \
           '"frequency_residual_std"' '"cross_validation": null'; do
  expect_in "$tmp/out" "$key" "fit physics JSON field"
done

expect_code 0 "predict physics json" -- predict --model "$tmp/m.json" --pose-deg 0,-45,75,0,90,0 --payload-kg 8 --format json
for key in '"frequency_hz"' '"damping_ratio"' '"frequency_std_hz"' '"damping_std"' '"extrapolated": false'; do
  expect_in "$tmp/out" "$key" "predict JSON field"
done
# Against the truth at that pose (settle modes).
"$settle" modes --robot cr16 --pose-deg 0,-45,75,0,90,0 --payload-kg 8 --format json >"$tmp/truth.json"
ft=$(first_number frequency_hz "$tmp/truth.json")
fp=$(first_number frequency_hz "$tmp/out")
awk -v a=$fp -v b=$ft 'BEGIN { e = a / b - 1; if (e < 0) e = -e; if (e > 0.005) { print "FAIL: predicted " a " Hz, truth " b " Hz"; exit 1 } }' || fail=1
expect_code 0 "predict modes" -- predict --model "$tmp/m.json" --pose-deg 0,-45,75,0,90,0 --payload-kg 8 --modes 3 --format json
expect_in "$tmp/out" '"modes": [' "modes array"
[ "$(grep -c '"frequency_std_hz"' "$tmp/out")" = 4 ] || { echo "FAIL: --modes 3 gave not 1 + 3 predictions"; cat "$tmp/out"; fail=1; }
expect_code 0 "predict text" -- predict --model "$tmp/m.json" --pose-deg 30,-45,75,0,90,-30 --payload-kg 8 --modes 2
expect_in "$tmp/out" "model         physics" "predict text"
expect_in "$tmp/out" "extrapolated  no" "axes 1 and 6 are not flagged"
expect_code 0 "predict extrapolated" -- predict --model "$tmp/m.json" --pose-deg 0,20,75,0,90,0 --payload-kg 8 --format json
expect_in "$tmp/out" '"extrapolated": true' "outside the training range"

# Bad input.
expect_code 2 "physics without robot" -- fit "$tmp/data.csv" --model physics
expect_in "$tmp/err" "--model physics needs --robot" "missing --robot message"
expect_code 2 "robot for quadratic" -- fit "$tmp/data.csv" --robot cr16
expect_code 2 "quadratic option for physics" -- fit "$tmp/data.csv" --model physics --robot cr16 --weighted
expect_code 2 "unknown robot" -- fit "$tmp/data.csv" --model physics --robot nosuch
expect_code 3 "missing robot file" -- fit "$tmp/data.csv" --model physics --robot "$tmp/none.json"
head -5 "$tmp/data.csv" >"$tmp/few.csv"
expect_code 4 "too few stops" -- fit "$tmp/few.csv" --model physics --robot cr16 --folds 0
expect_in "$tmp/err" "too few samples for the physics model" "too few message"
expect_code 2 "pose outside the limits" -- predict --model "$tmp/m.json" --pose-deg 0,-45,170,0,90,0 --payload-kg 8
expect_in "$tmp/err" "J3 = 170 deg is outside its limits" "limit message"
expect_code 2 "payload above max" -- predict --model "$tmp/m.json" --pose-deg 0,-45,75,0,90,0 --payload-kg 17
expect_code 2 "modes 0" -- predict --model "$tmp/m.json" --pose-deg 0,-45,75,0,90,0 --payload-kg 8 --modes 0
sed 's/"version": 1/"version": 7/' "$tmp/m.json" >"$tmp/v7.json"
expect_code 3 "wrong version" -- predict --model "$tmp/v7.json" --pose-deg 0,-45,75,0,90,0 --payload-kg 8
expect_in "$tmp/err" "physics model version 7 is not supported" "version message"
sed 's/"mass_scale": 2.0/"mass_scale": 2.1/' "$tmp/heavy.json" >"$tmp/heavy2.json" && mv "$tmp/heavy2.json" "$tmp/heavy.json"
expect_code 3 "description changed" -- predict --model "$tmp/m.json" --pose-deg 0,-45,75,0,90,0 --payload-kg 8
expect_in "$tmp/err" "does not match the one the model was fitted from: mass_scale" "mismatch message"
rm "$tmp/heavy.json"
expect_code 3 "description gone" -- predict --model "$tmp/m.json" --pose-deg 0,-45,75,0,90,0 --payload-kg 8
expect_in "$tmp/err" "cannot be read" "missing description message"

exit $fail
