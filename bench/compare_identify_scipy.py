#!/usr/bin/python3
"""Side by side: settle's identify() against numpy/scipy fits of the same records.

    /usr/bin/python3 bench/compare_identify_scipy.py [--build build] [--records 20] [--repeats 5]

Records: the paper's sensor, 1 s at 26.667 kHz, one mode (8 Hz, zeta 0.015, 0.2 g) on a
0.98 g offset, white noise for 30 dB SNR, quantised to 0.488 mg/LSB. The methods:

- settle: `settle::identify()` with its defaults, timed inside the process
  (bench_identify --compare: processor time of the library call, no process start, no parsing);
- numpy matrix pencil: what a competent numpy user writes. Decimate to 256 Hz (factor 104 =
  8 x 13 in two scipy.signal.decimate stages, as its documentation asks for factors over 13;
  zero-phase order-8 Chebyshev filters), then the total-least-squares matrix pencil (Hua &
  Sarkar 1990, doi:10.1109/29.56027) of order 3 (the offset and one mode) on the 257 samples,
  pencil parameter N/3;
- the same with scipy.signal.resample_poly (one polyphase FIR stage) instead of decimate,
  trimmed by the filter's 10 output samples at either end;
- scipy curve_fit: the five-parameter model (offset, amplitude, decay rate, damped
  frequency, phase) on the raw 26 667 samples, started from the peak of an 8x zero-padded
  periodogram (padded to a fast FFT length), the brute-force way.

All are scored against the truth and against the Cramer-Rao bound of the same record
(numerical Jacobian, unknown offset). Times are processor time per record, best of REPEATS
calls per record, median over the records, measured in the same run.
"""
import argparse
import json
import os
import subprocess
import tempfile

import numpy as np
import scipy
import scipy.fft
import scipy.signal
from scipy.optimize import curve_fit

from compare_streaming import best_of  # beside this script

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


def matrix_pencil(y, fs, order=3):
    """Poles of y by the TLS matrix pencil; returns (f_n [Hz], zeta) of the oscillating pole."""
    n = len(y)
    pencil = n // 3
    hankel = np.lib.stride_tricks.sliding_window_view(y, pencil + 1)
    _, _, vt = np.linalg.svd(hankel, full_matrices=False)
    v = vt[:order].T
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    s = np.log(z.astype(complex)) * fs
    s = s[s.imag > 0]
    if len(s) == 0:
        return float("nan"), float("nan")
    s = s[np.argmin(np.abs(s.real))]  # the least damped oscillating pole
    wn = abs(s)
    return wn / (2 * np.pi), -s.real / wn


def mp_decimate(x):
    y = scipy.signal.decimate(scipy.signal.decimate(x, 8), 13)
    return matrix_pencil(y, RATE / 104)


def mp_resample_poly(x):
    y = scipy.signal.resample_poly(x, 1, 104)[10:-10]
    return matrix_pencil(y, RATE / 104)


def curve_fit_raw(t, x):
    # 8x zero padding, to a length the FFT is fast at (8 x 26 667 has the prime factor 2963).
    n = scipy.fft.next_fast_len(8 * len(x), real=True)
    spectrum = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(len(x)), n))
    f0 = np.fft.rfftfreq(n, 1 / RATE)[np.argmax(spectrum[1:]) + 1]
    p, _ = curve_fit(model, t, x, p0=[x.mean(), np.ptp(x) / 2, 1.0, 2 * np.pi * f0, 0.0],
                     maxfev=20000)
    wnn = np.hypot(p[2], p[3])
    return wnn / (2 * np.pi), p[2] / wnn


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default="build", help="CMake build directory")
    ap.add_argument("--records", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=5, help="calls per record (best is kept)")
    args = ap.parse_args()
    rng = np.random.default_rng(20261213)
    t = np.arange(int(RATE)) / RATE
    wn = 2 * np.pi * F
    sigma = AMP / np.sqrt(2 * 10**3.0)
    clean = model(t, OFFSET, AMP, ZETA * wn, wn * np.sqrt(1 - ZETA**2), 0.3)
    bound_f, bound_z = crlb(t, np.sqrt(sigma**2 + LSB**2 / 12))
    records = [np.round((clean + sigma * rng.standard_normal(len(t))) / LSB) * LSB
               for _ in range(args.records)]

    names = ("settle identify()", "numpy matrix pencil, decimate", "numpy matrix pencil, resample_poly",
             "scipy curve_fit, raw samples")
    est = {n: [] for n in names}
    seconds = {n: [] for n in names}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "records.f64")
        np.concatenate(records).astype("<f8").tofile(path)
        run = subprocess.run([os.path.join(args.build, "bench", "bench_identify"), "--compare",
                              path, str(len(t)), str(RATE), str(args.repeats)],
                             check=True, capture_output=True, text=True)
        for line in run.stdout.splitlines():
            r = json.loads(line)
            est[names[0]].append((r.get("frequency_hz", np.nan), r.get("damping_ratio", np.nan)))
            seconds[names[0]].append(r["seconds"])
    for x in records:
        for name, f in ((names[1], lambda: mp_decimate(x)), (names[2], lambda: mp_resample_poly(x)),
                        (names[3], lambda: curve_fit_raw(t, x))):
            s, e = best_of(args.repeats, f)
            est[name].append(e)
            seconds[name].append(s)

    print(f"numpy {np.__version__}, scipy {scipy.__version__}; {args.records} records, 1 s at "
          f"26.667 kHz, 30 dB SNR, 0.488 mg/LSB; sqrt(CRLB): f {bound_f:.3g} Hz, zeta {bound_z:.3g}\n")
    print("| method | f bias [Hz] | f RMSE/sqrt(CRLB) | zeta bias | zeta RMSE/sqrt(CRLB) | "
          "CPU per record (median) | range over the records | settle is |")
    print("|---|---|---|---|---|---|---|---|")
    base = np.median(seconds[names[0]])
    for name in names:
        e = np.array(est[name]) - np.array([F, ZETA])
        rmse = np.sqrt((e**2).mean(axis=0))
        med = np.median(seconds[name])
        print(f"| {name} | {e[:, 0].mean():+.2e} | {rmse[0] / bound_f:.2f} | "
              f"{e[:, 1].mean():+.2e} | {rmse[1] / bound_z:.2f} | {1e3 * med:.2f} ms | "
              f"{1e3 * min(seconds[name]):.2f}–{1e3 * max(seconds[name]):.2f} ms | "
              f"{med / base:.1f}x |")
    print(f"(best of {args.repeats} calls per record, processor time; medians over the records)")


if __name__ == "__main__":
    main()
