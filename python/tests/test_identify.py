"""settle.identify on numpy arrays: modes with their standard deviations."""
import json

import numpy as np
import pytest
import settle

from conftest import decay


def test_identifies_a_noisy_decay_within_its_stds(rng):
    f, zeta, rate = float(rng.uniform(5, 15)), float(rng.uniform(0.005, 0.03)), 1000.0
    t, s = decay(f, zeta, rate, 3.0)
    noise = 0.01
    s = s + rng.normal(0, noise, size=s.shape)
    r = settle.identify(s, sample_rate_hz=rate)
    assert r.ok and r.status == "ok"
    d = r.dominant
    assert d is not None and d.dominant
    # The stds cover the truth (5 sigma: the test must pass for any seed) and are honest
    # (not huge: the bound for this record is well below 1 % of f).
    assert abs(d.frequency_hz - f) < 5 * d.frequency_std_hz + 1e-9
    assert abs(d.damping_ratio - zeta) < 5 * d.damping_std + 1e-9
    assert 0 < d.frequency_std_hz < 0.01 * f
    assert r.noise_std == pytest.approx(noise, rel=0.3)
    # The arrays view of the modes.
    assert r.frequency_hz.shape == (len(r.modes),)
    assert r.frequency_hz[list(m.dominant for m in r.modes).index(True)] == d.frequency_hz
    assert r.frequency_std_hz.dtype == np.float64
    # The same identification from time stamps instead of a rate.
    r2 = settle.identify(s, time_s=t)
    assert r2.dominant.frequency_hz == pytest.approx(d.frequency_hz, rel=1e-9)
    # settle identify's JSON document.
    j = json.loads(r.to_json())
    assert j["status"] == "ok" and j["modes"][0]["frequency_hz"] == pytest.approx(d.frequency_hz)


def test_three_axes_are_projected_on_the_direction_of_motion(rng):
    f, zeta, rate = 9.0, 0.02, 800.0
    _, s = decay(f, zeta, rate, 2.5)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    axes = np.outer(s, direction) + rng.normal(0, 0.005, size=(s.size, 3)) + [0.0, 0.0, 9.81]
    r = settle.identify(axes, sample_rate_hz=rate)
    assert r.ok
    assert abs(abs(float(np.dot(r.direction, direction))) - 1) < 1e-3
    assert r.dominant.frequency_hz == pytest.approx(f, rel=1e-3)


def test_no_decay_is_a_status_not_a_mode(rng):
    r = settle.identify(rng.normal(0, 1, size=4000), sample_rate_hz=1000.0)
    assert not r.ok and r.status in ("no-decaying-mode", "no-signal")
    assert r.modes == [] and r.dominant is None and r.frequency_hz.shape == (0,)
    assert r.message


def test_bad_input_names_the_argument():
    _, s = decay(8.0, 0.02, 500.0, 1.0)
    with pytest.raises(settle.InvalidArgument, match="time_s or sample_rate_hz"):
        settle.identify(s)
    with pytest.raises(settle.InvalidArgument, match=r"signal must be 1-D or a 2-D array \(samples, axes\), got 3"):
        settle.identify(np.zeros((4, 4, 4)), sample_rate_hz=100.0)
    with pytest.raises(settle.InvalidArgument):
        settle.identify(s, sample_rate_hz=500.0, method="nope")
    with pytest.raises(settle.InvalidData):
        settle.identify(s, time_s=np.zeros(s.size))


def test_stops_in_a_log_are_found_and_identified():
    rate = 1000.0
    t = np.arange(int(4 * rate)) / rate
    # One joint moves for 1 s, then rests: the accelerometer rings after the stop.
    q = np.where(t < 1.0, 0.5 * (1 - np.cos(np.pi * t)), 1.0)
    after = np.clip(t - 1.0, 0, None)
    acc = np.where(t >= 1.0, np.exp(-0.02 * 2 * np.pi * 7 * after) * np.sin(2 * np.pi * 7 * after), 0.0)
    stops = settle.find_stops(t, q.reshape(-1, 1))
    assert len(stops) == 1 and stops[0].time_s == pytest.approx(1.0, abs=2e-3)
    results = settle.identify_stops(t, acc, q.reshape(-1, 1))
    assert len(results) == 1 and results[0].ok
    assert results[0].dominant.frequency_hz == pytest.approx(7.0, rel=1e-3)
