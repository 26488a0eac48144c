#!/usr/bin/python3
"""The Python module's overhead on streaming shaping: 6 joints x 10^6 samples through
settle.StreamingShaper.step (one call for the whole block) against the C++ filter stepped tick by
tick on the same data (build/bench/bench_streaming --compare), in the same run.

Both sides: the same shaper (ZVD and three-hump EI of an undamped 10 Hz mode on a 1 kHz grid),
the filter set up with the same sizes before the clock starts, the output written into a
preallocated array, best processor time of --repeats runs; the outputs are checked to be
identical. The module is also timed allocating its output (step(x) without out=).

Usage: PYTHONPATH=build/python /usr/bin/python3 python/benchmarks/streaming_overhead.py
       [--build build] [--samples 1000000] [--repeats 7]
Results: docs/python.md, "Overhead".
"""
import argparse
import json
import os
import subprocess
import tempfile
import time

import numpy as np
import settle


def best_of(repeats, f):
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        f()
        best = min(best, time.process_time() - t0)
    return best


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--build", default="build")
    p.add_argument("--samples", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=7)
    a = p.parse_args()
    joints, rate = 6, 1000.0
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(0, 1e-3, size=(a.samples, joints)), axis=0)
    bench = os.path.join(a.build, "bench", "bench_streaming")
    print(f"{joints} joints x {a.samples} samples, best processor time of {a.repeats} runs")
    print(f"{'shaper':7s} {'C++ [ms]':>9s} {'module, out= [ms]':>18s} {'ratio':>6s} "
          f"{'module, allocating [ms]':>24s} {'ratio':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "x.f64")
        x.astype("<f8").tofile(data)
        for name, shaper in (("zvd", settle.zvd(settle.Mode(10.0, 0.0), rate)),
                             ("ei3", settle.ei3(settle.Mode(10.0, 0.0), 0.05, rate))):
            doc = os.path.join(tmp, name + ".json")
            with open(doc, "w") as f:
                f.write(shaper.to_json())
            out = os.path.join(tmp, name + ".f64")
            run = subprocess.run([bench, "--compare", data, str(joints), doc, out, str(a.repeats)],
                                 check=True, capture_output=True, text=True)
            cpp = json.loads(run.stdout)["seconds"]
            y_cpp = np.fromfile(out, dtype="<f8").reshape(-1, joints)
            delay = int(round(shaper.duration_s * rate))
            make = lambda: settle.StreamingShaper(shaper, x[0], max_delay_samples=delay,
                                                  max_impulses=len(shaper.impulses))
            y = np.empty_like(x)
            filters = [make() for _ in range(a.repeats)]
            it = iter(filters)
            py_out = best_of(a.repeats, lambda: next(it).step(x, out=y))
            assert np.array_equal(y, y_cpp), "module and C++ outputs differ"
            filters = [make() for _ in range(a.repeats)]
            it = iter(filters)
            py_alloc = best_of(a.repeats, lambda: next(it).step(x))
            print(f"{name:7s} {1e3 * cpp:9.2f} {1e3 * py_out:18.2f} {py_out / cpp:6.2f} "
                  f"{1e3 * py_alloc:24.2f} {py_alloc / cpp:6.2f}")


if __name__ == "__main__":
    main()
