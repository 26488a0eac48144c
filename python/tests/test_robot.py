"""Robot descriptions, modal analysis and the twin from Python."""
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest
import settle


def test_robot_descriptions_are_found():
    assert {"cr16", "rig"} <= set(settle.robot_names())
    assert (pathlib.Path(settle.data_dir()) / "robots" / "cr16.json").exists()
    d = settle.read_robot_description("cr16")
    assert d.name == "cr16" and d.motors == 6 and d.home_rad.shape == (6,)
    with pytest.raises(settle.InvalidArgument, match="unknown robot 'nope'"):
        settle.Robot("nope")


def test_modes_agree_with_the_cli():
    robot = settle.Robot("cr16", 8.0)
    pose = np.radians([0, 30, 30, 0, 0, 0])
    a = robot.modes(pose)
    assert a.frequency_hz.shape == (robot.dof,) and np.all(np.diff(a.frequency_hz) >= 0)
    assert np.linalg.norm(a.modes[0].tcp_direction) == pytest.approx(1.0)
    cli = os.environ.get("SETTLE_CLI")
    if cli:  # the CLI's modes, computed by the same library through another client
        out = subprocess.run([cli, "modes", "--robot", "cr16", "--payload-kg", "8", "--pose-deg",
                              "0,30,30,0,0,0", "--format", "json"], check=True, capture_output=True)
        j = json.loads(out.stdout)
        assert [m["frequency_hz"] for m in j["modes"]] == pytest.approx(list(a.frequency_hz), rel=1e-12)


def test_the_twin_rings_at_its_first_mode():
    # The rig: one joint, one bending mode of the ruler (the paper's 17.872 rad/s).
    robot = settle.Robot("rig")
    mode = robot.modes().modes[0]
    move = settle.plan_move([0.0], [0.3], robot.motion_limits(0.5))
    log = settle.simulate(robot, move, settle_s=1.5, accel_rate_hz=1000.0, command_rate_hz=500.0)
    n = log["time_s"].shape[0]
    assert log["acc_mps2"].shape == (n, 3) and log["command_rad"].shape == (n, 1)
    assert log["encoder_rad"][-1, 0] == pytest.approx(0.3, abs=1e-3)
    after = log["time_s"] > move.end_time_s + 0.05
    r = settle.identify(log["acc_mps2"][after], time_s=log["time_s"][after])
    assert r.ok
    assert r.dominant.frequency_hz == pytest.approx(mode.frequency_hz, rel=0.02)
