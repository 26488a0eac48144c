"""Example 3 (Python): design shapers for the paper's single-joint rig.

Run: PYTHONPATH=build/python /usr/bin/python3 examples/03_design_shaper.py
"""
import settle

rig = settle.mode_from_omega(17.872, 0.0089)  # rad/s, as the paper's eq. 33 implies
for kind in ("zv", "zvd", "ei", "ei2"):
    s = settle.design(kind, [rig])
    off = settle.Mode(rig.frequency_hz * 1.1, rig.damping_ratio)
    print(f"{kind:4s} delay {s.duration_s:.4f} s, V(+10 %) {100 * settle.residual_vibration(s, off):.2f} %")
