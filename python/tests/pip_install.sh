#!/usr/bin/env bash
# `pip install .` of the settle package, offline, into a fresh virtual environment that sees
# Debian's numpy (--system-site-packages), reusing BUILD's compiled libraries
# (SETTLE_BUILD_DIR); then, from another folder, the installed module runs
# identify -> fit -> predict -> design -> shape on arrays and finds its robot data inside the
# package. Usage: pip_install.sh SOURCE_DIR BUILD_DIR PYTHON
set -u
src=$(cd "$1" && pwd) build=$(cd "$2" && pwd) python=$3
work=$build/package-test/pip
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
"$python" -m venv --system-site-packages "$work/venv" >"$work/venv.log" 2>&1 ||
  { cat "$work/venv.log"; fail "python3 -m venv (python3-venv)"; }
(cd "$src" && SETTLE_BUILD_DIR=$build SETTLE_BUILD_JOBS=2 "$work/venv/bin/python" -m pip install \
   --no-build-isolation --no-index --no-deps --disable-pip-version-check . >"$work/pip.log" 2>&1) ||
  { tail -40 "$work/pip.log"; fail "pip install ."; }
cd "$work" || exit 1
env -u PYTHONPATH -u SETTLE_DATA_DIR "$work/venv/bin/python" - "$work/venv" <<'PY' || fail "the installed module"
import pathlib, sys
import numpy as np
import settle

venv = pathlib.Path(sys.argv[1]).resolve()
where = pathlib.Path(settle.__file__).resolve()
assert venv in where.parents, f"settle imported from {where}, not the venv"
data = pathlib.Path(settle.data_dir()).resolve()
assert data == where.parent / "data", f"data_dir() is {data}, not the package's"
assert {"cr16", "rig"} <= set(settle.robot_names())
assert (where.parent / "__init__.pyi").exists() and (where.parent / "py.typed").exists()

# identify: a decay at 9 Hz
rate = 1000.0
t = np.arange(3000) / rate
acc = np.exp(-0.02 * 2 * np.pi * 9 * t) * np.cos(2 * np.pi * 9 * t * np.sqrt(1 - 0.02**2))
mode = settle.identify(acc, sample_rate_hz=rate).dominant
assert abs(mode.frequency_hz - 9.0) < 1e-3, mode
# model: a pose model fitted to a dataset of such stops, then predicted at a pose
rng = np.random.default_rng(1)
pose = np.zeros((60, 6)); pose[:, 1] = rng.uniform(-0.5, 0.5, 60); pose[:, 2] = rng.uniform(0.5, 2, 60)
kg = rng.choice([0.0, 8.0, 16.0], 60)
f = mode.frequency_hz * np.exp(-0.02 * kg + 0.1 * pose[:, 1])
model = settle.fit_quadratic(settle.CalibrationDataset(pose, kg, f, np.full(60, mode.damping_ratio)))
predicted = model.predict(pose[0], kg[0])
# design and shape
shaper = settle.design("ei", [predicted.mode()], sample_rate_hz=250.0)
move = settle.plan_move(np.zeros(6), np.radians([30, 10, -20, 0, 0, 0]), settle.Robot("cr16").motion_limits())
shaped = settle.shape(move, shaper, sample_rate_hz=250.0).trajectory
assert shaper.residual(predicted.frequency_hz) <= 0.05 + 1e-9  # EI: V = vtol at its mode
assert np.allclose(shaped.positions_rad[-1], np.radians([30, 10, -20, 0, 0, 0]), atol=1e-12)
print("installed settle", settle.__version__, "at", where.parent)
PY
rm -rf "$work"
