"""The Python module mirrors the C++ design API (settle::core)."""
import math
import pathlib
import re

import numpy as np

import pytest
import settle


def test_version_matches_cmake():
    cmake = (pathlib.Path(__file__).parents[2] / "CMakeLists.txt").read_text()
    assert settle.__version__ == re.search(r"project\(settle VERSION (\S+)", cmake).group(1)


def test_paper_zv_shaper():
    # The paper's eq. 33 with omega_n = 17.872 rad/s (the paper's "Hz" is rad/s), zeta = 0.0089.
    s = settle.zv(settle.mode_from_omega(17.872, 0.0089))
    assert [round(i.amplitude, 4) for i in s.impulses] == [0.5070, 0.4930]  # the paper prints 0.5070 and 0.4930
    assert s.impulses[1].time_s == pytest.approx(0.1758, abs=5e-5)


def test_design_by_name_on_a_grid_keeps_zero_vibration():
    mode = settle.Mode(7.7, 0.02)
    for kind in ("zv", "zvd", "zvdd", "mzv"):
        s = settle.design(kind, [mode], sample_rate_hz=250.0)
        assert s.sample_rate_hz == 250.0
        assert settle.residual_vibration(s, mode) < 1e-9
        for imp in s.impulses:
            assert abs(imp.time_s * 250.0 - round(imp.time_s * 250.0)) < 1e-9


def test_ei_width_and_json_round_trip():
    mode = settle.Mode(4.0, 0.0)
    s = settle.ei(mode, 0.05)
    assert settle.insensitivity_width(s, mode, 0.05) == pytest.approx(0.400, abs=0.003)
    assert settle.shaper_from_json(s.to_json()) == s
    f, v = settle.sensitivity_curve(s, 0.0, 2.0, 6.0, 5)
    assert f.shape == v.shape == (5,) and f[2] == 4.0
    assert v[2] == pytest.approx(0.05, abs=1e-9)


def test_errors_are_python_exceptions():
    with pytest.raises(settle.InvalidArgument, match=r"damping ratio 1.2"):
        settle.zv(settle.Mode(5.0, 1.2))
    with pytest.raises(ValueError):
        settle.design("nope", [settle.Mode(5.0, 0.0)])
    with pytest.raises(settle.InvalidArgument, match="Nyquist"):
        settle.zv(settle.Mode(20.0, 0.0), 33.0)
    assert math.isfinite(settle.Mode(1.0, 0.0).omega_rad_s)


def test_impulses_as_arrays_and_back():
    s = settle.ei2(settle.Mode(6.5, 0.03), 0.05, 500.0)
    assert s.times_s.dtype == np.float64 and s.times_s.shape == (len(s.impulses),)
    assert list(s.times_s) == [i.time_s for i in s.impulses]
    assert list(s.amplitudes) == [i.amplitude for i in s.impulses]
    again = settle.make_shaper(s.name, s.modes, s.times_s, s.amplitudes, s.sample_rate_hz)
    assert again == s
    with pytest.raises(settle.InvalidArgument, match="amplitudes 2"):
        settle.make_shaper("custom", [], np.array([0.0, 0.1, 0.2]), np.array([0.5, 0.5]))


def test_residual_curve_is_vectorised_over_frequency_and_damping(rng):
    mode = settle.Mode(float(rng.uniform(3, 20)), float(rng.uniform(0, 0.1)))
    s = settle.zvd(mode)
    f = rng.uniform(0.5, 3.0, size=(4, 8)) * mode.frequency_hz
    v = settle.residual_vibration(s, f, mode.damping_ratio)
    assert v.shape == f.shape
    for x, y in zip(f.ravel(), v.ravel()):
        assert y == settle.residual_vibration(s, settle.Mode(float(x), mode.damping_ratio))
    z = rng.uniform(0, 0.2, size=8)
    vz = s.residual(mode.frequency_hz, z)
    assert vz.shape == (8,)
    assert vz[0] == settle.residual_vibration(s, settle.Mode(mode.frequency_hz, float(z[0])))
    # The method's default damping is the design mode's: zero vibration at the mode itself.
    assert s.residual(mode.frequency_hz) < 1e-12
    assert isinstance(s.residual(mode.frequency_hz), float)
    # The same curve as sensitivity_curve's sweep.
    fs, vs = settle.sensitivity_curve(s, mode.damping_ratio, 1.0, 30.0, 57)
    np.testing.assert_allclose(s.residual(fs), vs, rtol=1e-12, atol=1e-15)
    with pytest.raises(settle.InvalidArgument, match="damping ratio"):
        s.residual(np.array([5.0, 6.0]), np.array([0.1, 1.5]))


def test_tune_recommends_the_shortest_shaper_within_the_tolerance(rng):
    mode = settle.Mode(float(rng.uniform(4, 15)), float(rng.uniform(0.005, 0.03)))
    t = settle.tune(mode, 0.01 * mode.frequency_hz, 0.002, margin=0.1, sample_rate_hz=500.0)
    lo, hi = t.band_hz
    assert lo <= 0.9 * mode.frequency_hz + 1e-12 and hi >= 1.1 * mode.frequency_hz - 1e-12
    delays = [c.delay_s for c in t.candidates]
    assert delays == sorted(delays) and len(t.candidates) == 9
    f = np.linspace(lo, hi, 4001)
    for c in t.candidates:  # the worst case against the vectorised residual
        dense = max(c.shaper.residual(f, z).max() for z in np.linspace(*t.damping_range, 5))
        assert dense * (1 - 1e-9) <= c.worst.residual <= dense * (1 + 1e-4) + 1e-12
    meeting = [c for c in t.candidates if c.worst.residual <= 0.05 * (1 + 1e-6)]
    if meeting:
        assert t.recommendation.shaper.name == meeting[0].shaper.name
        assert t.reason.startswith(meeting[0].shaper.name)
    else:
        assert t.recommendation.worst.residual == min(c.worst.residual for c in t.candidates)
