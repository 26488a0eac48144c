"""Example 6 (Python): prove it on the twin. The paper's single-joint rig swings its flexible ruler
0.3 rad; unshaped, the ruler rings after the stop; shaped with ZVD for the mode of its modal
analysis, it stops. Prints the peak residual acceleration after the move.

Run: PYTHONPATH=build/python /usr/bin/python3 examples/06_simulate.py
"""
import numpy as np
import settle

rig = settle.Robot("rig")
mode = rig.modes().modes[0].to_mode()
move = settle.plan_move([0.0], [0.3], rig.motion_limits(0.5))
zvd = settle.zvd(mode, 500.0)
end_s = move.end_time_s + zvd.duration_s


def residual_after(log):
    a = log["acc_mps2"][:, 0]  # the x axis, (rows,)
    return np.max(np.abs(a[log["time_s"] > end_s] - a[-1]))


twin = dict(settle_s=3.0, command_rate_hz=500.0, accel_rate_hz=1000.0)
unshaped = residual_after(settle.simulate(rig, move, **twin))
shaped = residual_after(settle.simulate(rig, settle.shape(move, zvd, sample_rate_hz=500.0).trajectory, **twin))
print(f"mode {mode.frequency_hz:.3f} Hz; residual after the move: unshaped {unshaped:.3f} m/s^2, "
      f"ZVD {shaped:.4f} m/s^2 ({100 * (1 - shaped / unshaped):.1f} % less)")
assert shaped < 0.5 * unshaped
