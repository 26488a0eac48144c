"""The Python module mirrors the C++ design API (settle::core)."""
import math
import re
import pathlib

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
    curve = settle.sensitivity_curve(s, 0.0, 2.0, 6.0, 5)
    assert len(curve) == 5 and curve[2][0] == 4.0
    assert curve[2][1] == pytest.approx(0.05, abs=1e-9)


def test_errors_are_python_exceptions():
    with pytest.raises(settle.InvalidArgument, match=r"damping ratio 1.2"):
        settle.zv(settle.Mode(5.0, 1.2))
    with pytest.raises(ValueError):
        settle.design("nope", [settle.Mode(5.0, 0.0)])
    with pytest.raises(settle.InvalidArgument, match="Nyquist"):
        settle.zv(settle.Mode(20.0, 0.0), 33.0)
    assert math.isfinite(settle.Mode(1.0, 0.0).omega_rad_s)
