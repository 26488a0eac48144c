"""Example 1 (Python): identify the vibration mode from a free-decay accelerometer record.

A 9.3 Hz mode with 2 % damping rings after a stop, sampled at 1 kHz with sensor noise;
settle.identify finds its frequency and damping with their standard deviations.
Run: PYTHONPATH=build/python /usr/bin/python3 examples/01_identify.py
"""
import numpy as np
import settle

f, zeta, rate = 9.3, 0.02, 1000.0
t = np.arange(3000) / rate
w = 2 * np.pi * f
acc = np.exp(-zeta * w * t) * np.cos(w * np.sqrt(1 - zeta**2) * t + 0.3)
acc += np.random.default_rng(1).normal(0, 0.01, t.size)

r = settle.identify(acc, sample_rate_hz=rate)
m = r.dominant
print(f"f = {m.frequency_hz:.4f} +- {m.frequency_std_hz:.4f} Hz, "
      f"zeta = {m.damping_ratio:.5f} +- {m.damping_std:.5f} (truth {f} Hz, {zeta})")
assert abs(m.frequency_hz - f) < 5 * m.frequency_std_hz
