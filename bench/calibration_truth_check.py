#!/usr/bin/env python3
"""Checks a calibration dataset against the twin's modal truth.

For every identified stop, the twin's linear modes at its pose and payload (`settle modes`)
are computed; the stop's frequency is assigned to the nearest mode (in log f). A stop
assigned to a mode other than the first is a wrong-mode pick; for the others the relative
error against the first mode is summarised. Usage:

    /usr/bin/python3 bench/calibration_truth_check.py DATASET.csv [--every K] [--settle build/settle]
"""
import argparse, csv, json, math, statistics, subprocess, sys
from concurrent.futures import ThreadPoolExecutor

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("dataset")
ap.add_argument("--every", type=int, default=1, help="check every K-th row")
ap.add_argument("--settle", default="build/settle")
ap.add_argument("--robot", default="cr16")
ap.add_argument("--list", action="store_true", help="print every wrong-mode stop")
a = ap.parse_args()
rows = list(csv.DictReader(open(a.dataset)))[:: a.every]

def truth(r):
    pose = ",".join(str(math.degrees(float(r[f"q{j}_rad"]))) for j in range(1, 7))
    out = subprocess.run([a.settle, "modes", "--robot", a.robot, "--payload-kg", r["payload_kg"],
                          "--pose-deg", pose, "--format", "json"], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)["modes"][:4]

ok = [r for r in rows if r.get("identified", "1") != "0"]
with ThreadPoolExecutor(4) as ex:
    modes = list(ex.map(truth, ok))
ef, ez, wrong = [], [], []
per_payload = {}
for r, ms in zip(ok, modes):
    f = float(r["frequency_hz"])
    k = min(range(len(ms)), key=lambda i: abs(math.log(f / ms[i]["frequency_hz"])))
    if k != 0:
        wrong.append((r, k, ms))
        continue
    e = abs(f / ms[0]["frequency_hz"] - 1)
    ef.append(e)
    per_payload.setdefault(r["payload_kg"], []).append(e)
    ez.append(abs(float(r["damping_ratio"]) / ms[0]["damping_ratio"] - 1))
close = sum(1 for _, k, ms in wrong if ms[1]["frequency_hz"] < 1.1 * ms[0]["frequency_hz"])
print(f"{len(rows)} stops, {len(ok)} identified, {len(wrong)} nearest to a higher mode"
      f" ({close} of them where modes 1 and 2 lie within 10 %)")
if ef:
    q = lambda v, p: sorted(v)[min(len(v) - 1, int(p * len(v)))]
    print("first-mode stops: frequency error median %.2f %% P95 %.2f %% max %.2f %%; damping median %.1f %% P95 %.1f %%"
          % (100 * statistics.median(ef), 100 * q(ef, 0.95), 100 * max(ef), 100 * statistics.median(ez), 100 * q(ez, 0.95)))
    for p, v in sorted(per_payload.items(), key=lambda x: float(x[0])):
        print("  payload %s kg: %d stops, frequency error median %.2f %% P95 %.2f %%" % (p, len(v), 100 * statistics.median(v), 100 * q(v, 0.95)))
if a.list:
    for r, k, ms in wrong:
        pose = " ".join("%.0f" % math.degrees(float(r[f"q{j}_rad"])) for j in range(1, 7))
        print("  %s kg  %s deg: %.2f Hz is mode %d; modes %s" % (r["payload_kg"], pose, float(r["frequency_hz"]), k + 1,
              " ".join("%.2f" % m["frequency_hz"] for m in ms)))
