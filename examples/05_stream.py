"""Example 5 (Python): shape a move in blocks of ticks at 500 Hz with the streaming filter, and
check it against offline shaping of the same samples.

Run: PYTHONPATH=build/python /usr/bin/python3 examples/05_stream.py
"""
import numpy as np
import settle

rate = 500.0
target = np.radians([45, -10, 30, 0, 20, 0])
limits = settle.Robot("cr16").motion_limits()
grid = settle.resample(settle.plan_move(np.zeros(6), target, limits), rate)
ei = settle.ei(settle.Mode(9.5, 0.02), 0.05, rate)
offline = settle.shape(grid, ei).trajectory.positions_rad

commands = np.vstack([grid.positions_rad,  # the move, then the target held
                      np.repeat(grid.positions_rad[-1:], offline.shape[0] - grid.samples, axis=0)])
stream = settle.StreamingShaper(ei, np.zeros(6))
out = np.empty_like(commands)
for k in range(0, commands.shape[0], 50):  # blocks of 50 ticks (0.1 s)
    stream.step(commands[k:k + 50], out=out[k:k + 50])
worst = np.max(np.abs(out - offline))
print(f"{stream.ticks} ticks, delay {stream.delay_samples} samples, "
      f"largest difference from offline {worst:.1e} rad")
assert worst < 1e-12
