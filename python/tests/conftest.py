"""Shared by the Python tests: the seed of the randomised tests (SETTLE_TEST_SEED, as the C++
suite) and a synthetic free-decay record."""
import os

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(int(os.environ.get("SETTLE_TEST_SEED", "20261213")))


def decay(f_hz, zeta, rate_hz, seconds, amplitude=1.0, phase=0.3):
    """A damped cosine sampled at rate_hz from t = 0: (t, s)."""
    t = np.arange(int(seconds * rate_hz)) / rate_hz
    w = 2 * np.pi * f_hz
    wd = w * np.sqrt(1 - zeta * zeta)
    return t, amplitude * np.exp(-zeta * w * t) * np.cos(wd * t + phase)
