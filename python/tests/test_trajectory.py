"""Trajectories, planning, offline and streaming shaping on numpy arrays."""
import numpy as np
import pytest
import settle


def cr16_limits():
    return settle.Robot("cr16").motion_limits()


def planned(rng, joints=6):
    start = rng.uniform(-0.5, 0.5, size=joints)
    target = start + rng.uniform(-1.0, 1.0, size=joints)
    return start, target, settle.plan_move(start, target, cr16_limits())


def test_a_planned_move_as_arrays(rng):
    start, target, move = planned(rng)
    q = move.positions_rad
    assert q.shape == (move.samples, 6) and move.time_s.shape == (move.samples,)
    np.testing.assert_array_equal(q[0], start)
    np.testing.assert_allclose(q[-1], target, rtol=0, atol=1e-12)
    assert move.velocities_rad_s.shape == q.shape
    peaks = settle.peaks(move)
    assert np.all(peaks.velocity_rad_s <= cr16_limits().velocity_rad_s * (1 + 1e-9))
    grid = settle.resample(move, 125.0)
    assert settle.is_uniform(grid)
    assert np.allclose(np.diff(grid.time_s), 1 / 125.0)


def test_make_trajectory_from_arrays_and_csv_round_trip(tmp_path, rng):
    t = np.linspace(0, 1, 11)
    q = np.column_stack([np.sin(t), t**2])
    traj = settle.make_trajectory(t, q, joint_names=["a", "b"])
    assert traj.joint_names == ["a", "b"] and traj.positions_rad.shape == (11, 2)
    path = tmp_path / "move.csv"
    settle.write_trajectory_csv(path, traj)
    back = settle.read_trajectory_csv(path)
    np.testing.assert_array_equal(back.positions_rad, q)
    assert path.read_text().startswith("time_s,a,b")
    with pytest.raises(settle.InvalidArgument):
        settle.make_trajectory(t, np.zeros((10, 2)))


def test_offline_shaping_ends_on_the_target_and_keeps_the_peaks(rng):
    start, target, move = planned(rng)
    shaper = settle.design("zvd", [settle.Mode(8.0, 0.02)], sample_rate_hz=250.0)
    r = settle.shape(move, shaper, sample_rate_hz=250.0)
    np.testing.assert_allclose(r.trajectory.positions_rad[-1], target, rtol=0, atol=1e-12)
    assert r.within_unshaped_peaks
    assert r.trajectory.end_time_s >= move.end_time_s + shaper.duration_s - 1e-12
    # Arrays in, arrays out: the same shaped samples.
    grid = settle.resample(move, 250.0)
    t, y = settle.shape_array(grid.time_s, grid.positions_rad, shaper)
    ref = settle.shape(settle.make_trajectory(grid.time_s, grid.positions_rad), shaper)
    np.testing.assert_array_equal(y, ref.trajectory.positions_rad)
    np.testing.assert_array_equal(t, ref.trajectory.time_s)


def test_streaming_blocks_equal_offline_shaping_on_the_grid(rng):
    rate = 500.0
    _, _, move = planned(rng)
    grid = settle.resample(move, rate)
    shaper = settle.design("ei", [settle.Mode(float(rng.uniform(5, 12)), 0.02)], sample_rate_hz=rate)
    offline = settle.shape(grid, shaper).trajectory.positions_rad
    stream = settle.StreamingShaper(shaper, grid.positions_rad[0])
    assert stream.joints == 6 and stream.sample_rate_hz == rate
    commands = np.vstack([grid.positions_rad,
                          np.repeat(grid.positions_rad[-1:], offline.shape[0] - grid.samples, axis=0)])
    # Blocks of random sizes, and single ticks, give one output.
    out, k = [], 0
    while k < commands.shape[0]:
        n = int(rng.integers(1, 64))
        block = commands[k:k + n]
        out.append(stream.step(block) if n > 1 else stream.step(block[0]).reshape(1, -1))
        k += n
    out = np.vstack(out)
    assert stream.ticks == commands.shape[0]
    np.testing.assert_allclose(out, offline, rtol=0, atol=1e-12)
    with pytest.raises(settle.InvalidArgument, match="step takes"):
        stream.step(np.zeros((3, 5)))


def test_streaming_switches_segments_without_a_jump(rng):
    rate = 250.0
    a = settle.design("zv", [settle.Mode(6.0, 0.0)], sample_rate_hz=rate)
    b = settle.design("zvd", [settle.Mode(9.0, 0.0)], sample_rate_hz=rate)
    s = settle.StreamingShaper(a, np.zeros(2))
    y1 = s.step(np.ones((100, 2)))
    assert s.next_segment(b)
    y2 = s.step(np.full((200, 2), 2.0))
    assert np.max(np.abs(np.diff(np.vstack([y1, y2]), axis=0))) <= 1.0 + 1e-12
    np.testing.assert_allclose(y2[-1], [2.0, 2.0], atol=1e-12)
    with pytest.raises(settle.InvalidArgument, match="command rate"):
        settle.StreamingShaper(settle.zv(settle.Mode(5.0, 0.0)), np.zeros(2))


def test_a_path_with_segment_shapers(rng):
    waypoints = np.array([[0.0, 0.0], [0.5, -0.2], [1.0, 0.3]])
    limits = settle.JointLimits([1.0, 1.0], [4.0, 4.0], [40.0, 40.0])
    path = settle.plan_path(waypoints, limits, dwell_s=0.5)
    assert path.departure_times_s.shape == (2,)
    shapers = [settle.zv(settle.Mode(5.0, 0.0)), settle.zvd(settle.Mode(8.0, 0.0))]
    r = settle.shape(path.trajectory, list(zip(path.departure_times_s, shapers)))
    np.testing.assert_allclose(r.trajectory.positions_rad[-1], waypoints[-1], atol=1e-12)


def test_streaming_into_a_preallocated_output(rng):
    shaper = settle.zvd(settle.Mode(10.0, 0.0), 1000.0)
    x = np.cumsum(rng.normal(0, 1e-3, size=(500, 3)), axis=0)
    y = np.empty_like(x)
    a, b = settle.StreamingShaper(shaper, x[0]), settle.StreamingShaper(shaper, x[0])
    assert a.step(x, out=y) is y
    np.testing.assert_array_equal(y, b.step(x))
    for bad in (np.empty((500, 2)), np.empty((500, 3), dtype=np.float32), np.empty((3, 500)).T):
        with pytest.raises(settle.InvalidArgument, match="out must be"):
            a.step(x, out=bad)
