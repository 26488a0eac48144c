#!/usr/bin/python3
"""Streaming shaping side by side: settle's StreamingShaper against numpy.convolve and
scipy.signal.lfilter on the same data.

The data are 6 joints x N samples of a random walk at 1 kHz; the shapers are designed by
`settle design ... --sample-rate-hz 1000 --format json` (ZVD: 3 impulses, three-hump EI:
5 impulses, both for an undamped 10 Hz mode, so every impulse lies on the grid). settle runs
the real-time filter tick by tick (bench_streaming --compare); numpy and scipy filter whole
arrays with the shaper as a dense FIR kernel (one tap per sample of its duration), which is
how one shapes with them (context); the fair baselines sum the shifted arrays (numpy, sparse:
one term per impulse): naively (`y += a * x[...]`, a temporary per impulse), with
preallocated buffers and `out=` (no allocation in the timed region), and the same in blocks
of rows that stay in the cache. Outputs are checked to agree, then the best processor time of
several runs is compared; the ratio that counts is against the fastest numpy formulation.

Usage: /usr/bin/python3 bench/compare_streaming.py [--build build] [--samples 1000000]
       [--repeats 5] [--block 4096]
Needs Debian's python3-numpy and python3-scipy (plain `python3` may be a pyenv without them).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import scipy.signal


def best_of(repeats, f):
    """Best processor time of `repeats` calls (the machine may be shared; settle's side
    measures processor time too)."""
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.process_time()
        out = f()
        best = min(best, time.process_time() - t0)
    return best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default="build", help="CMake build directory")
    ap.add_argument("--samples", type=int, default=1_000_000, help="samples per joint")
    ap.add_argument("--repeats", type=int, default=5, help="runs per method (best is kept)")
    ap.add_argument("--block", type=int, default=4096,
                    help="rows per block of the blocked numpy formulation")
    args = ap.parse_args()

    settle = os.path.join(args.build, "settle")
    bench = os.path.join(args.build, "bench", "bench_streaming")
    joints, rate = 6, 1000.0
    rng = np.random.default_rng(20261213)
    x = np.cumsum(rng.normal(0.0, 1e-3, size=(args.samples, joints)), axis=0)

    print(f"numpy {np.__version__}, scipy {scipy.__version__}; {joints} joints x "
          f"{args.samples} samples at {rate:g} Hz; best of {args.repeats}")
    print(f"{'shaper':<6} {'impulses':>8} {'taps':>5}  {'method':<28} {'time [ms]':>10} "
          f"{'M joint-samples/s':>18} {'settle is':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "x.f64")
        x.astype("<f8").tofile(data)
        for name, extra in (("zvd", []), ("ei3", ["--vtol", "0.05"])):
            doc = subprocess.run(
                [settle, "design", "--shaper", name, "--frequency-hz", "10", "--damping", "0",
                 "--sample-rate-hz", str(rate), "--format", "json", *extra],
                check=True, capture_output=True, text=True).stdout
            shaper = json.loads(doc)
            path = os.path.join(tmp, name + ".json")
            with open(path, "w") as f:
                f.write(doc)
            delays = [round(p["time_s"] * rate) for p in shaper["impulses"]]
            amps = [p["amplitude"] for p in shaper["impulses"]]
            taps = delays[-1] + 1
            h = np.zeros(taps)
            for d, a in zip(delays, amps):
                h[d] += a

            out = os.path.join(tmp, name + ".out")
            run = subprocess.run([bench, "--compare", data, str(joints), path, out,
                                  str(args.repeats)], check=True, capture_output=True, text=True)
            ours = json.loads(run.stdout)
            y_settle = np.fromfile(out, dtype="<f8").reshape(-1, joints)

            # The filter starts at rest at the first sample: pad with it for the array methods.
            pad = np.vstack([np.repeat(x[:1], taps - 1, axis=0), x])

            def conv():
                return np.stack([np.convolve(pad[:, j], h)[taps - 1: taps - 1 + len(x)]
                                 for j in range(joints)], axis=1)

            def lfilt():
                return scipy.signal.lfilter(h, [1.0], pad, axis=0)[taps - 1:]

            def shifts():
                y = np.zeros_like(x)
                for d, a in zip(delays, amps):
                    y += a * pad[taps - 1 - d: taps - 1 - d + len(x)]
                return y

            # Preallocated outside the timed region: the output and one scratch buffer.
            n = len(x)
            y_out, scratch = np.empty_like(x), np.empty_like(x)
            terms = [(taps - 1 - d, a) for d, a in zip(delays, amps)]

            def shifts_out():
                (o, a), rest = terms[0], terms[1:]
                np.multiply(pad[o:o + n], a, out=y_out)
                for o, a in rest:
                    np.multiply(pad[o:o + n], a, out=scratch)
                    np.add(y_out, scratch, out=y_out)
                return y_out

            y_blk = np.empty_like(x)
            blk = np.empty((args.block, joints))

            def shifts_blocked():
                (o0, a0), rest = terms[0], terms[1:]
                for s in range(0, n, args.block):
                    e = min(s + args.block, n)
                    yb, bb = y_blk[s:e], blk[:e - s]
                    np.multiply(pad[o0 + s:o0 + e], a0, out=yb)
                    for o, a in rest:
                        np.multiply(pad[o + s:o + e], a, out=bb)
                        np.add(yb, bb, out=yb)
                return y_blk

            rows = [("settle StreamingShaper", ours["seconds"], y_settle)]
            for label, f in (("numpy.convolve", conv), ("scipy.signal.lfilter", lfilt),
                             ("numpy shifted sums", shifts), ("numpy shifted, out=", shifts_out),
                             (f"numpy out=, {args.block}-row blocks", shifts_blocked)):
                t, y = best_of(args.repeats, f)
                rows.append((label, t, y.copy()))
            reference = rows[1][2]
            for label, t, y in rows:
                err = np.max(np.abs(y - reference))
                if err > 1e-12:
                    sys.exit(f"{label} disagrees with numpy.convolve by {err:g}")
                rate_ms = joints * len(x) / t / 1e6
                ratio = t / rows[0][1]
                print(f"{name:<6} {len(delays):>8} {taps:>5}  {label:<28} {1e3 * t:>10.2f} "
                      f"{rate_ms:>18.1f} {ratio:>9.1f}x")
            best = min(rows[1:], key=lambda r: r[1])
            print(f"{name}: settle against the fastest array formulation ({best[0]}): "
                  f"{best[1] / rows[0][1]:.2f}x")
    print("(settle: one step() per tick, as in a control loop; the others filter whole arrays)")


if __name__ == "__main__":
    main()
