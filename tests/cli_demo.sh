#!/usr/bin/env bash
# Contract of `settle demo` and `settle evaluate`: the quick demo writes a report with plots
# and a results file; evaluate reads the demo's model and prints the JSON summary; bad input
# gives the documented exit codes.
set -euo pipefail
settle="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

"$settle" demo --quick --out "$tmp/demo" > "$tmp/demo.txt" || fail "demo --quick exited $?"
[ -s "$tmp/demo/report.html" ] || fail "no report.html"
grep -q '<svg' "$tmp/demo/report.html" || fail "report.html has no svg"
grep -q 'Table 5' "$tmp/demo.txt" || fail "demo output lacks Table 5"
/usr/bin/python3 - "$tmp/demo/results.json" <<'PY' || fail "results.json malformed"
import json, sys
r = json.load(open(sys.argv[1]))
assert len(r["rig"]["table1"]) == 4
assert len(r["table5"]) == 10
assert set(r["evaluation"]["shapers"]) == {"none", "zv", "zvd", "ei", "ei2", "ei3", "si"}
assert set(r["evaluation_physics"]["shapers"]) == set(r["evaluation"]["shapers"]) | {"model", "model+zv"}
assert all("model" in row and "model_zv" in row for row in r["table5"])
# The physics model designs for two modes, the quadratic one for one.
assert all(len(c["shaped_modes"]) == 2 for c in r["evaluation_physics"]["cases"])
assert all(len(c["shaped_modes"]) == 1 for c in r["evaluation"]["cases"])
assert len(r["physics"]["parameters"]) == 8
assert r["calibration"]["identified"] > 0.9 * r["calibration"]["stops"]
PY
[ -s "$tmp/demo/physics.json" ] || fail "no physics.json"
[ -s "$tmp/demo/calibration.csv" ] || fail "no calibration.csv"
# The demo's files reproduce its fit from the command line.
"$settle" fit "$tmp/demo/calibration.csv" --model physics --robot "$tmp/demo/cr16-nominal.json" \
  --folds 0 -o "$tmp/refit.json" > /dev/null || fail "refit of the demo's physics model exited $?"

"$settle" evaluate --robot cr16 --model "$tmp/demo/physics.json" --poses 2 --seed 3 \
  --record-s 1 --format json > "$tmp/eval.json" || fail "evaluate exited $?"
/usr/bin/python3 - "$tmp/eval.json" <<'PY' || fail "evaluate JSON malformed"
import json, sys
r = json.load(open(sys.argv[1]))
for k in ("none", "zv", "zvd", "ei", "ei2", "ei3", "si"):
    s = r["shapers"][k]
    for f in ("median_reduction", "p10_reduction", "median_delay_s", "median_settle_s"):
        assert f in s, (k, f)
assert len(r["cases"]) == 2
assert all(len(c["shaped_modes"]) == 2 for c in r["cases"])  # --modes 2 by default
assert r["shapers"]["zvd"]["median_delay_s"] > r["shapers"]["zv"]["median_delay_s"] > 0
PY

# --payload-kg: one payload for every move, or a range.
"$settle" evaluate --robot cr16 --model "$tmp/demo/physics.json" --poses 1 --seed 3 \
  --record-s 1 --payload-kg 16 --format json > "$tmp/eval16.json" || fail "evaluate --payload-kg 16 exited $?"
/usr/bin/python3 -c 'import json, sys; c = json.load(open(sys.argv[1]))["cases"]; assert [x["payload_kg"] for x in c] == [16.0], c' \
  "$tmp/eval16.json" || fail "--payload-kg 16 must give a 16 kg move"

set +e
for p in 20 "8:4" "-1" "x"; do
  "$settle" evaluate --model "$tmp/demo/model.json" --poses 1 --payload-kg "$p" > /dev/null 2> "$tmp/err"
  [ $? -eq 2 ] || fail "--payload-kg $p must exit 2"
  grep -q "payload" "$tmp/err" || fail "--payload-kg $p: the message must name the payload: $(cat "$tmp/err")"
done
"$settle" evaluate --model "$tmp/demo/model.json" --poses 0 > /dev/null 2>&1
[ $? -eq 2 ] || fail "--poses 0 must exit 2"
"$settle" evaluate --model "$tmp/missing.json" --poses 1 > /dev/null 2>&1
[ $? -eq 3 ] || fail "a missing model file must exit 3"
echo '{"kind": "nonsense", "version": 1}' > "$tmp/bad.json"
"$settle" evaluate --model "$tmp/bad.json" --poses 1 > /dev/null 2>&1
[ $? -eq 3 ] || fail "a model of the wrong kind must exit 3"
"$settle" evaluate --robot rig --model "$tmp/demo/model.json" --poses 1 > /dev/null 2>&1
[ $? -eq 2 ] || fail "a robot that is not six-axis must exit 2"
echo "cli_demo: ok"
