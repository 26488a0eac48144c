"""Calibration datasets and pose models from numpy arrays and files."""
import json

import numpy as np
import pytest
import settle


def synthetic_dataset(rng, n=120):
    """Stops whose first mode follows a known smooth law of q2, q3 and the payload."""
    pose = np.zeros((n, 6))
    pose[:, 1] = rng.uniform(-0.8, 0.8, n)
    pose[:, 2] = rng.uniform(0.5, 2.0, n)
    pose[:, 3] = rng.uniform(-1.0, 1.0, n)
    kg = rng.choice([0.0, 8.0, 16.0], n)
    f = 14.0 * np.exp(-0.03 * kg + 0.1 * pose[:, 1] - 0.05 * pose[:, 2] ** 2)
    zeta = 0.02 * np.exp(0.01 * kg)
    return settle.CalibrationDataset(pose, kg, f, zeta, 0.001 * f, 0.001 * np.ones(n)), (pose, kg, f, zeta)


def test_dataset_arrays_and_csv_round_trip(tmp_path, rng):
    d, (pose, kg, f, zeta) = synthetic_dataset(rng)
    assert len(d) == 120 and d.identified_count == 120
    np.testing.assert_array_equal(d.pose_rad, pose)
    np.testing.assert_array_equal(d.frequency_hz, f)
    path = tmp_path / "dataset.csv"
    settle.write_calibration_dataset(path, d)
    back = settle.read_calibration_dataset(path)
    np.testing.assert_array_equal(back.payload_kg, kg)
    np.testing.assert_array_equal(back.damping_ratio, zeta)
    with pytest.raises(settle.InvalidArgument, match="payload_kg has 3 values"):
        settle.CalibrationDataset(pose, kg[:3], f, zeta)


def test_quadratic_fit_predicts_the_law_it_was_fitted_to(tmp_path, rng):
    d, (pose, kg, f, _) = synthetic_dataset(rng)
    model = settle.fit_quadratic(d)
    assert model.kind == "quadratic" and "q1" not in model.identifiable
    p = model.predict(pose[0], kg[0])
    assert p.frequency_hz == pytest.approx(f[0], rel=0.01) and p.frequency_std_hz > 0
    fs, zs, fstd, zstd = model.predict_many(pose[:10], kg[:10])
    assert fs.shape == (10,)
    assert fs[3] == model.predict(pose[3], kg[3]).frequency_hz
    errors = model.evaluate(d)
    assert errors["frequency_median_relative_error"] < 0.01
    # The model file round trip, and settle fit's route from a dataset file.
    path = tmp_path / "model.json"
    settle.write_pose_model(path, model)
    again = settle.read_pose_model(path)
    assert isinstance(again, settle.QuadraticPoseModel)
    assert again.predict(pose[5], kg[5]).frequency_hz == model.predict(pose[5], kg[5]).frequency_hz
    assert json.loads(again.to_json())["kind"] == "quadratic"
    settle.write_calibration_dataset(tmp_path / "d.csv", d)
    fitted = settle.fit_pose_model(tmp_path / "d.csv", "quadratic")
    assert fitted.predict(pose[1], kg[1]).frequency_hz == model.predict(pose[1], kg[1]).frequency_hz
    with pytest.raises(settle.InvalidArgument, match="pose_rad has 5 angles"):
        model.predict(np.zeros(5), 0.0)


def test_csv_tables(tmp_path):
    data = np.array([[0.0, 1.5], [0.1, 2.5]])
    settle.write_csv(tmp_path / "t.csv", ["time_s", "acc_1"], data)
    t = settle.read_csv(tmp_path / "t.csv")
    assert t.columns == ["time_s", "acc_1"] and t.rows == 2
    np.testing.assert_array_equal(t.data, data)
    np.testing.assert_array_equal(t["acc_1"], [1.5, 2.5])
    assert "time_s" in t and "nope" not in t
    with pytest.raises(settle.InvalidData, match="nope"):
        t.column("nope")
    with pytest.raises(settle.IoError):
        settle.read_csv(tmp_path / "missing.csv")


def test_cross_validation_holds_every_sample_out_once(rng):
    d, (_, _, f, _) = synthetic_dataset(rng)
    cv = settle.cross_validate(d, "quadratic", folds=4, seed=3)
    assert cv["folds"] == 4 and sorted(cv["sample_index"]) == list(range(len(d)))
    held_out = np.array([p.frequency_hz for p in cv["predictions"]])
    np.testing.assert_allclose(held_out, f[cv["sample_index"]], rtol=0.02)
    assert cv["frequency_median_relative_error"] < 0.01
