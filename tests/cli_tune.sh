#!/usr/bin/env bash
# The contract of `settle tune`: on a synthetic decay and on the measured beams (when the shared
# data are there), the JSON's worst-case residual of every shaper over the band it states is
# what an independent evaluation of the same impulses gives (numpy, eq. 8 on a 20001-point grid
# at the same dampings), and the recommendation is the shortest shaper that meets the
# tolerance by that evaluation; the report has its three figures; bad options are usage errors.
# Usage: cli_tune.sh path/to/settle [SHARED_DATA_DIR]
source "$(dirname "$0")/cli_lib.sh" "$1"
shared=${2:-}
py=/usr/bin/python3
[ -x "$py" ] || py=python3

# A 9.3 Hz, 1.5 % decay at 1 kHz after 0.3 s of rest, with noise (seed from SETTLE_TEST_SEED).
"$py" - "$tmp/decay.csv" "${SETTLE_TEST_SEED:-20261213}" <<'PY'
import sys
import numpy as np
rng = np.random.default_rng(int(sys.argv[2]))
t = np.arange(4000) / 1000.0
w = 2 * np.pi * 9.3
tau = np.clip(t - 0.3, 0, None)
acc = np.where(t >= 0.3, np.exp(-0.015 * w * tau) * np.sin(w * np.sqrt(1 - 0.015**2) * tau), 0.0)
acc += rng.normal(0, 0.005, t.size)
np.savetxt(sys.argv[1], np.column_stack([t, acc]), delimiter=",", header="time_s,acc", comments="", fmt="%.9g")
PY

# check_tune JSON: the independent evaluation of every shaper and of the recommendation.
check_tune() {
  "$py" - "$1" <<'PY' || { echo "FAIL: independent evaluation of $1"; fail=1; }
import json, sys
import numpy as np
j = json.load(open(sys.argv[1]))
lo, hi = j["band_hz"]["low"], j["band_hz"]["high"]
zlo, zhi = j["damping_range"]["low"], j["damping_range"]["high"]
n = j["dampings"]
zs = [0.5 * (zlo + zhi)] if n == 1 else list(np.linspace(zlo, zhi, n))
f = np.linspace(lo, hi, 20001)
ok = True
best = None
for s in j["shapers"]:
    t = np.array([i["time_s"] for i in s["impulses"]])
    a = np.array([i["amplitude"] for i in s["impulses"]])
    worst = 0.0
    for z in zs:
        w = 2 * np.pi * f[:, None]
        v = np.abs(np.sum(a * np.exp((z * w + 1j * w * np.sqrt(1 - z * z)) * (t - t[-1])), axis=1))
        worst = max(worst, v.max())
    rep = s["worst_residual"]
    # The reported maximum is refined between grid points: never below the fine grid's, and
    # the fine grid's is within 1e-5 of the true maximum.
    if not (worst * (1 - 1e-9) <= rep <= worst * (1 + 1e-5) + 1e-12):
        print(f"{s['shaper']}: reported {rep}, independent {worst}"); ok = False
    if abs(s["delay_s"] - t[-1]) > 1e-12:
        print(f"{s['shaper']}: delay {s['delay_s']} is not the last impulse {t[-1]}"); ok = False
    if worst <= j["vtol"] * (1 + 1e-6) and (best is None or t[-1] < best[1]):
        best = (s["shaper"], t[-1])
rec = j["recommendation"]["shaper"]
if best is not None and rec != best[0]:
    # Equal delays: the one listed first (smaller residual) is recommended.
    same = [s["shaper"] for s in j["shapers"] if abs(s["delay_s"] - best[1]) < 1e-12
            and s["worst_residual"] <= j["vtol"] * (1 + 1e-6)]
    if rec not in same:
        print(f"recommended {rec}, the shortest meeting vtol is {best[0]}"); ok = False
if best is None and rec != min(j["shapers"], key=lambda s: s["worst_residual"])["shaper"]:
    print("no shaper meets vtol, yet the recommendation is not the least residual"); ok = False
if not j["recommendation"]["reason"].startswith((rec + " ", "no design")):
    print("reason does not name the recommendation:", j["recommendation"]["reason"]); ok = False
sys.exit(0 if ok else 1)
PY
}

expect_code 0 "tune help" -- tune --help
expect_code 0 "tune synthetic json" -- tune "$tmp/decay.csv" --sample-rate-hz 500 --format json --report "$tmp/r.html"
cp "$tmp/out" "$tmp/synthetic.json"
check_tune "$tmp/synthetic.json"
"$py" -c "import json; j=json.load(open('$tmp/synthetic.json')); m=j['mode']; import sys; sys.exit(0 if abs(m['frequency_hz']-9.3) < 0.01 and len(j['shapers']) == 9 and j['sample_rate_hz'] == 500 else 1)" ||
  { echo "FAIL: synthetic mode, shaper count or rate"; fail=1; }
[ "$(grep -c '<svg' "$tmp/r.html")" = 3 ] || { echo "FAIL: report does not have 3 figures"; fail=1; }
expect_in "$tmp/r.html" "Recommendation:" "report states the recommendation"
expect_in "$tmp/r.html" "residual V [dB]" "report's residual axis in dB"
expect_code 0 "tune text" -- tune "$tmp/decay.csv" --sample-rate-hz 500 --margin 20 --shapers zv,zvd,ei
expect_in "$tmp/out" "recommendation: " "text recommendation"
expect_in "$tmp/out" "±20 % margin" "text margin"
expect_code 0 "tune continuous, tight tolerance" -- tune "$tmp/decay.csv" --vtol 0.001 --margin 30 --shapers zv,zvd --format json
cp "$tmp/out" "$tmp/none.json"
check_tune "$tmp/none.json"
expect_in "$tmp/none.json" "no design keeps the residual" "no shaper meets a 0.1 % tolerance over ±30 %"

expect_error 2 "--margin 95" "margin over 90 %" -- tune "$tmp/decay.csv" --margin 95
for v in nan inf -1; do
  expect_error 2 "$v" "--vtol '$v'" -- tune "$tmp/decay.csv" --vtol "$v"
  expect_error 2 "$v" "--sample-rate-hz '$v'" -- tune "$tmp/decay.csv" --sample-rate-hz "$v"
  expect_error 2 "$v" "--sigma '$v'" -- tune "$tmp/decay.csv" --sigma "$v"
done
expect_error 2 "nope" "unknown shaper" -- tune "$tmp/decay.csv" --shapers zv,nope
expect_error 2 "Nyquist" "band beyond the grid's Nyquist" -- tune "$tmp/decay.csv" --sample-rate-hz 16
expect_error 2 "--record-rate-hz" "rate with a time column" -- tune "$tmp/decay.csv" --record-rate-hz 1000
expect_error 2 "one --signal column" "several signals" -- tune "$tmp/decay.csv" --signal acc,acc
"$py" -c "import numpy as np; np.savetxt('$tmp/noise.csv', np.column_stack([np.arange(2000)/1e3, np.random.default_rng(1).normal(size=2000)]), delimiter=',', header='time_s,acc', comments='')"
expect_error 4 "noise.csv" "nothing to tune to" -- tune "$tmp/noise.csv"
expect_error 3 "nowhere" "unwritable report" -- tune "$tmp/decay.csv" --report "$tmp/nowhere/r.html"

# From a pose model (--model) instead of a record: a quadratic model fitted to a synthetic
# dataset (q2, q3 and the payload varied); the predicted mode is tuned for, checked by the same
# independent evaluation, and a query far outside the calibration is refused.
awk 'BEGIN { print "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,frequency_std_hz,damping_std,quality,identified"
  for (m = 0; m <= 16; m += 8) for (a = 0; a <= 6; a++) for (b = 0; b <= 6; b++) {
    q2 = a * 0.25; q3 = b * 0.25 - 0.5
    f = 10 + 2 * sin(q2) - 0.3 * cos(q3) - 0.15 * m + 0.01 * ((a * 7 + b * 3 + m) % 5 - 2)
    printf "0,%.6f,%.6f,0,0,0,%g,%.6f,0.02,0.01,0.0005,0.99,1\n", q2, q3, m, f } }' >"$tmp/data.csv"
expect_code 0 "fit a model for tune" -- fit "$tmp/data.csv" --model quadratic --folds 0 -o "$tmp/m.json"
expect_code 0 "tune --model json" -- tune --model "$tmp/m.json" --pose-deg 0,40,0,0,0,0 --payload-kg 8 \
  --sample-rate-hz 500 --format json --report "$tmp/rm.html"
cp "$tmp/out" "$tmp/model_tune.json"
check_tune "$tmp/model_tune.json"
expect_in "$tmp/model_tune.json" '"kind": "quadratic"' "tune --model names the model kind"
[ "$(grep -c '<svg' "$tmp/rm.html")" = 1 ] || { echo "FAIL: a model's report has the one shaper figure"; fail=1; }
expect_code 0 "tune --model text" -- tune --model "$tmp/m.json" --pose-deg 0,40,0,0,0,0 --payload-kg 8
expect_in "$tmp/out" "(predicted)" "text says the mode is predicted"
expect_error 2 "allow-extrapolation" "a prediction far outside the calibration" \
  -- tune --model "$tmp/m.json" --pose-deg 0,350,-160,0,0,0 --payload-kg 16
expect_error 2 "needs --pose-deg and --payload-kg" "tune --model without a pose" -- tune --model "$tmp/m.json"
expect_error 2 "not both" "a record and a model" \
  -- tune "$tmp/decay.csv" --model "$tmp/m.json" --pose-deg 0,0,0,0,0,0 --payload-kg 1
expect_error 2 "--pose-deg applies to --model" "a pose with a record" -- tune "$tmp/decay.csv" --pose-deg 0,0,0,0,0,0
expect_error 2 "needs a record FILE" "neither a record nor a model" -- tune

# The measured beams: the same independent evaluation, at a 250 Hz command rate.
if [ -n "$shared" ] && [ -d "$shared/free-decay" ]; then
  for beam in steel aluminium; do
    expect_code 0 "tune $beam beam" -- tune "$shared/free-decay/cantilever_${beam}_2048hz.csv" --signal acc_1 \
      --sample-rate-hz 250 --format json
    cp "$tmp/out" "$tmp/$beam.json"
    check_tune "$tmp/$beam.json"
  done
elif [ "${SETTLE_REQUIRE_DATA:-0}" = 1 ]; then
  echo "FAIL: no measured recordings at '$shared/free-decay' (SETTLE_REQUIRE_DATA=1)"
  fail=1
else
  echo "note: no measured recordings at '$shared/free-decay': the beams are not checked"
fi
echo "cli_tune: $cases error cases"
exit $fail
