"""Example 4 (Python): plan a joint move and shape it offline for an 8 Hz mode on a 125 Hz grid.

The shaped command ends on the target exactly, later by the shaper's delay, and never faster
than the planned one.
Run: PYTHONPATH=build/python /usr/bin/python3 examples/04_shape.py
"""
import numpy as np
import settle

target = np.radians([60, 20, -30, 0, 0, 0])
move = settle.plan_move(np.zeros(6), target, settle.Robot("cr16").motion_limits())
zvd = settle.zvd(settle.Mode(8.0, 0.02), 125.0)
r = settle.shape(move, zvd, sample_rate_hz=125.0)
q = r.trajectory.positions_rad  # (samples, joints)
end_error = np.max(np.abs(q[-1] - target))
print(f"move {move.end_time_s:.3f} s, shaped {r.trajectory.end_time_s:.3f} s (+{zvd.duration_s:.3f} s), "
      f"{q.shape[0]} samples at 125 Hz, end error {end_error:.1e} rad")
print(f"J1 peak speed {r.unshaped.velocity_rad_s[0]:.3f} rad/s unshaped, "
      f"{r.shaped.velocity_rad_s[0]:.3f} shaped; within the peaks: {r.within_unshaped_peaks}")
assert end_error < 1e-12 and r.within_unshaped_peaks
