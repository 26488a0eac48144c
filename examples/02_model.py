"""Example 2 (Python): model how the first mode varies with pose and payload, and predict it.

The "calibration" here is the modal analysis of the cr16 description at random poses and
payloads (on a real arm: settle calibrate, one identified stop per pose); the paper's quadratic
model is fitted to it and predicts the mode at a pose it has not seen.
Run: PYTHONPATH=build/python /usr/bin/python3 examples/02_model.py
"""
import numpy as np
import settle

rng = np.random.default_rng(2)
poses, payloads, f, zeta = [], [], [], []
for kg in (0.0, 8.0, 16.0):
    robot = settle.Robot("cr16", kg)
    for _ in range(25):
        pose = np.radians([0, rng.uniform(-20, 40), rng.uniform(30, 120), 0, 90, 0])
        first = robot.modes(pose).modes[0]
        poses.append(pose), payloads.append(kg), f.append(first.frequency_hz), zeta.append(first.damping_ratio)
dataset = settle.CalibrationDataset(np.array(poses), np.array(payloads), np.array(f), np.array(zeta))
model = settle.fit_quadratic(dataset)

pose = np.radians([0, 15, 75, 0, 90, 0])
p = model.predict(pose, 12.0)
truth = settle.Robot("cr16", 12.0).modes(pose).modes[0].frequency_hz
print(f"predicted f = {p.frequency_hz:.3f} +- {p.frequency_std_hz:.3f} Hz at 12 kg, "
      f"modal analysis {truth:.3f} Hz")
assert abs(p.frequency_hz - truth) < 0.05 * truth
