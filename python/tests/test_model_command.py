"""settle shape --method model and --format ros-goal from Python: model_command() on a physics
model and trajectory_to_ros_goal_yaml(), checked against the CLI (SETTLE_CLI) on the same files."""
import os
import subprocess

import numpy as np
import pytest

import settle

CLI = os.environ.get("SETTLE_CLI")


def modal_truth_dataset():
    """The cr16 twin's modal truth (Robot.modes) at 0, 8, 16 kg and axis 2, 3, 5 angles, as a
    calibration dataset (tests/cli_data.sh builds the same one through the CLI)."""
    rows = ["q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,"
            "frequency_std_hz,damping_std,quality,identified"]
    for m in (0.0, 8.0, 16.0):
        robot = settle.Robot("cr16", m)
        for a2 in (0, -45, -90):
            for a3 in (30, 120):
                for a5 in (60, 120):
                    q = np.radians([0, a2, a3, 0, a5, 0])
                    mode = robot.modes(q).modes[0]
                    f, z = mode.frequency_hz, mode.damping_ratio
                    rows.append(",".join(f"{v:.17g}" for v in (*q, m, f, z, 0.003 * f, 0.08 * z))
                                + ",0.99,1")
    return settle.parse_calibration_dataset("\n".join(rows) + "\n")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """(model, model path, plan, plan path): a physics model fitted to the modal truth and a
    move inside its calibrated range, read back from the CSV the CLI reads."""
    tmp = tmp_path_factory.mktemp("model_command")
    model = settle.fit_physics(modal_truth_dataset(), "cr16")
    model_path = tmp / "physics.json"
    settle.write_pose_model(model_path, model)
    start = np.array([0.0, -0.3, 1.0, 0.0, 1.5, 0.0])
    target = np.array([0.4, -0.9, 1.6, 0.2, 1.2, -0.3])
    plan_path = tmp / "move.csv"
    move = settle.plan_move(start, target, settle.Robot("cr16").motion_limits(0.5))
    settle.write_trajectory_csv(plan_path, settle.resample(move, 500.0))
    return settle.read_pose_model(model_path), model_path, settle.read_trajectory_csv(plan_path), plan_path


def cli(*args):
    return subprocess.run([CLI, *map(str, args)], check=True, capture_output=True, text=True).stdout


def test_the_model_command_holds_its_setpoints(files):
    model, _, plan, _ = files
    r = settle.model_command(model, plan, 8.0)
    assert r.command.joints == 6 and r.command_rate_hz == 500.0 and r.shaper is None
    assert r.command.samples == r.link_reference.samples
    assert np.allclose(np.diff(r.command.time_s), 1 / 500.0)
    assert np.array_equal(r.command.positions_rad[-1], r.final_pose_rad)
    assert np.allclose(r.final_pose_rad - plan.positions_rad[-1], r.static_compensation_rad)
    assert r.delay_s > 0 and r.peaks.velocity_rad_s.shape == (6,)
    top = settle.model_command(model, plan, 8.0, shaper="ei", vtol=0.03)
    assert top.shaper is not None and top.shaper.name.lower().startswith("ei")
    assert top.delay_s > r.delay_s


def test_the_model_command_refuses_what_the_cli_refuses(files):
    model, _, plan, _ = files
    with pytest.raises(ValueError, match=r"--payload-kg 20 is outside the model's calibrated range \[0, 16\]"):
        settle.model_command(model, plan, 20.0)
    with pytest.raises(ValueError, match="must be a finite mass"):
        settle.model_command(model, plan, -1.0)
    with pytest.raises(ValueError, match="--vtol applies to ei, ei2, ei3 and si; zv"):
        settle.model_command(model, plan, 8.0, shaper="zv", vtol=0.05)
    with pytest.raises(ValueError, match="give --shaper"):
        settle.model_command(model, plan, 8.0, vtol=0.05)
    far = settle.make_trajectory([0.0, 1.0], [[0.0, -0.3, 1.0, 0, 1.5, 0], [0.0, 0.5, 1.0, 0, 1.5, 0]])
    with pytest.raises(ValueError, match=r"the plan sample 2 joint J2 \[rad\] 0.5 is outside"):
        settle.model_command(model, far, 8.0)


@pytest.mark.skipif(not CLI, reason="SETTLE_CLI (the settle executable) not set")
@pytest.mark.parametrize("shaper, rate", [(None, 500.0), ("zv", 500.0), ("ei", 250.0)])
def test_the_model_command_is_the_clis(files, shaper, rate):
    model, model_path, plan, plan_path = files
    args = ["shape", plan_path, "--method", "model", "--model", model_path, "--payload-kg", 8,
            "--sample-rate-hz", rate, "-q"]
    if shaper:
        args += ["--shaper", shaper]
    r = settle.model_command(model, plan, 8.0, command_rate_hz=rate, shaper=shaper)
    assert settle.trajectory_to_csv(r.command) == cli(*args)
    assert settle.trajectory_to_ros_goal_yaml(r.command) == cli(*args, "--format", "ros-goal")


def test_the_ros_goal_takes_its_options(files):
    _, _, plan, _ = files
    default = settle.trajectory_to_ros_goal_yaml(plan)
    assert "goal_time_tolerance" in default
    assert settle.trajectory_to_ros_goal_yaml(plan, goal_time_tolerance_s=0.5) == default
    tight = settle.trajectory_to_ros_goal_yaml(plan, goal_time_tolerance_s=0.1,
                                               goal_position_tolerance_rad=0.01)
    assert tight != default and "position: 0.01" in tight
    with pytest.raises(TypeError):
        settle.trajectory_to_ros_goal_yaml(plan, 0.1)  # keyword arguments only
    with pytest.raises(ValueError):
        settle.trajectory_to_ros_goal_yaml(plan, goal_time_tolerance_s=-1.0)
