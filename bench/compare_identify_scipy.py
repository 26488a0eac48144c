#!/usr/bin/python3
"""Side-by-side: settle identify against scipy.optimize.curve_fit on the same records.

    /usr/bin/python3 bench/compare_identify_scipy.py build/settle [--records N]

Records: the paper's sensor, 1 s at 26.667 kHz, one mode (8 Hz, zeta 0.015, 0.2 g) on a
0.98 g offset, white noise for 30 dB SNR, quantised to 0.488 mg/LSB. scipy fits the
five-parameter model (offset, amplitude, decay rate, damped frequency, phase) to the raw
26 667 samples, started from the periodogram peak (the best a user would start it from);
settle is the CLI with its defaults. Both are scored against the truth and against the
Cramer-Rao bound of the same record (numerical Jacobian, unknown offset). The times are
curve_fit's own and settle's wall time including process start and CSV parsing; the
library's time is in bench_identify (docs/performance.md).
"""
import json
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.optimize import curve_fit

RATE, F, ZETA, AMP, OFFSET, LSB = 26667.0, 8.0, 0.015, 0.2, 0.98, 0.488e-3


def model(t, c, a, sigma, omega, phi):
    return c + a * np.exp(-sigma * t) * np.cos(omega * t + phi)


def crlb(t, noise):
    wn = 2 * np.pi * F
    p = np.array([OFFSET, AMP, ZETA * wn, wn * np.sqrt(1 - ZETA**2), 0.3])
    jac = np.empty((len(t), 5))
    for k in range(5):
        h = 1e-6 * max(abs(p[k]), 1e-3)
        up, dn = p.copy(), p.copy()
        up[k] += h
        dn[k] -= h
        jac[:, k] = (model(t, *up) - model(t, *dn)) / (2 * h)
    cov = noise**2 * np.linalg.inv(jac.T @ jac)
    s, w = p[2], p[3]
    wnn = np.hypot(s, w)
    gf = np.array([0, 0, s / wnn, w / wnn, 0]) / (2 * np.pi)
    gz = np.array([0, 0, w * w / wnn**3, -s * w / wnn**3, 0])
    return np.sqrt(gf @ cov @ gf), np.sqrt(gz @ cov @ gz)


def main():
    settle = sys.argv[1]
    records = int(sys.argv[sys.argv.index("--records") + 1]) if "--records" in sys.argv else 20
    rng = np.random.default_rng(20261213)
    t = np.arange(int(RATE)) / RATE
    wn = 2 * np.pi * F
    sigma = AMP / np.sqrt(2 * 10**3.0)
    clean = model(t, OFFSET, AMP, ZETA * wn, wn * np.sqrt(1 - ZETA**2), 0.3)
    bound_f, bound_z = crlb(t, np.sqrt(sigma**2 + LSB**2 / 12))
    err = {"settle": [], "scipy": []}
    seconds = {"settle": [], "scipy": []}
    for _ in range(records):
        x = np.round((clean + sigma * rng.standard_normal(len(t))) / LSB) * LSB
        with tempfile.NamedTemporaryFile("w", suffix=".csv") as f:
            f.write("acc\n")
            np.savetxt(f, x, fmt="%.6f")
            f.flush()
            start = time.perf_counter()
            out = subprocess.run([settle, "identify", f.name, "--sample-rate-hz", str(RATE),
                                  "--format", "json"], capture_output=True, text=True, check=True)
            seconds["settle"].append(time.perf_counter() - start)
        mode = json.loads(out.stdout)["modes"][0]
        err["settle"].append((mode["frequency_hz"] - F, mode["damping_ratio"] - ZETA))
        start = time.perf_counter()
        spectrum = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(len(x)), 8 * len(x)))
        f0 = np.fft.rfftfreq(8 * len(x), 1 / RATE)[np.argmax(spectrum[1:]) + 1]
        p, _ = curve_fit(model, t, x, p0=[x.mean(), np.ptp(x) / 2, 1.0, 2 * np.pi * f0, 0.0],
                         maxfev=20000)
        seconds["scipy"].append(time.perf_counter() - start)
        wnn = np.hypot(p[2], p[3])
        err["scipy"].append((wnn / (2 * np.pi) - F, p[2] / wnn - ZETA))
    print(f"{records} records, 1 s at 26.667 kHz, 30 dB SNR, 0.488 mg/LSB; "
          f"sqrt(CRLB): f {bound_f:.3g} Hz, zeta {bound_z:.3g}\n")
    print("| | f bias [Hz] | f RMSE/sqrt(CRLB) | zeta bias | zeta RMSE/sqrt(CRLB) | time per record |")
    print("|---|---|---|---|---|---|")
    for name in ("settle", "scipy"):
        e = np.array(err[name])
        rmse = np.sqrt((e**2).mean(axis=0))
        what = "wall, incl. process start" if name == "settle" else "curve_fit"
        print(f"| {name} | {e[:, 0].mean():+.2e} | {rmse[0] / bound_f:.2f} | "
              f"{e[:, 1].mean():+.2e} | {rmse[1] / bound_z:.2f} | "
              f"{1e3 * np.median(seconds[name]):.1f} ms ({what}) |")


if __name__ == "__main__":
    main()
