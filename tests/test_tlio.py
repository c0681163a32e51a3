"""TLIO output: read back through TLIO's reader contract (tests/loaders.py) and compared with the
simulator's truth: orientation, velocity, position, and the world-frame IMU features."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from collector.app.options import JobOptions
from collector.app.pipeline import run_pipeline
from collector.core import quat
from collector.io.formats.tlio import COLUMNS, world_velocity
from collector.testing.simulate import load_truth_table, simulate
from tests.loaders import TlioSequence, gravity_angle_deg, tlio_memmapped
from tests.test_sync_accuracy import (
    MEDIAN_ORIENTATION_ERROR_DEG,
    POSITION_RMSE_NOISE_FACTOR,
    WORLD_GRAVITY_TOLERANCE_DEG,
    WORLD_GYRO_RMSE_NOISE_FACTOR,
    Case,
    truth_at,
    world_from_truth,
)

#: RMS of vel_World against the true velocity, per axis (issue: 0.05 m/s).
VELOCITY_RMS_TOLERANCE = 0.05
#: |mean world specific force| against the simulator's gravity on a walk (1 %).
GRAVITY_NORM_TOLERANCE = 0.01


@pytest.fixture(scope="module")
def case(tmp_path_factory: pytest.TempPathFactory) -> Case:
    root = tmp_path_factory.mktemp("tlio")
    dump = root / "raw" / "walk"
    truth = simulate(dump, minutes=1.5, seed=41, pose_hz=30, time_offset_ms=-22.0)
    options = JobOptions(formats="ronin,tlio", validation=False)
    result = run_pipeline(dump, root / "dataset", options)
    return Case("walk", dump, truth, load_truth_table(dump), result)


@pytest.fixture(scope="module")
def loaded(case: Case) -> dict[str, TlioSequence]:
    root = Path(case.result.dataset_dir)
    names = [Path(p).name for p in case.result.outputs]
    (root / "train_list.txt").write_text("\n".join(names) + "\n\n")  # collector build's job
    return tlio_memmapped(root, "train")


def _truth(case: Case, seq: TlioSequence) -> dict[str, np.ndarray]:
    t_ns = np.round(seq.ts_us * 1e3).astype(np.int64)
    truth = truth_at(case, t_ns)
    tab = case.table
    truth["vel"] = np.column_stack([np.interp(t_ns, tab["t_ns"], tab[f"vel_{a}"]) for a in "xyz"])
    return truth


def test_description_matches_the_array(case: Case, loaded: dict[str, TlioSequence]) -> None:
    assert set(loaded) == {Path(p).name for p in case.result.outputs}
    for seq in loaded.values():
        desc = seq.description
        assert desc["columns_name(width)"] == [f"{n}({w})" for n, w in COLUMNS]
        assert desc["approximate_frequency_hz"] == pytest.approx(200.0)
        assert desc["t_start_us"] == seq.ts_us[0] and desc["t_end_us"] == seq.ts_us[-1]
        np.testing.assert_allclose(np.diff(seq.ts_us), 5000.0, atol=1e-6)  # the exact grid
        np.testing.assert_allclose(np.linalg.norm(seq.orientation_xyzw, axis=1), 1.0, atol=1e-9)


def test_orientation_velocity_position_match_the_truth(
    case: Case, loaded: dict[str, TlioSequence]
) -> None:
    q_ow, offset = world_from_truth(case)
    for name, seq in loaded.items():
        truth = _truth(case, seq)
        q_wxyz = np.column_stack([seq.orientation_xyzw[:, 3], seq.orientation_xyzw[:, :3]])
        ori_err = quat.angle_deg(q_wxyz, quat.multiply(q_ow, truth["q_ws"]))
        assert np.median(ori_err) < MEDIAN_ORIENTATION_ERROR_DEG, np.median(ori_err)
        vel_rms = np.sqrt(np.mean((seq.velocity - quat.rotate(q_ow, truth["vel"])) ** 2, axis=0))
        assert np.all(vel_rms < VELOCITY_RMS_TOLERANCE), vel_rms
        # the position is RoNIN's, so exactly as accurate
        with h5py.File(Path(case.result.dataset_dir) / name / "data.hdf5", "r") as f:
            np.testing.assert_array_equal(seq.position, f["pose/tango_pos"])
        pos_rmse = np.sqrt(np.mean((seq.position - quat.rotate(q_ow, truth["pos"]) - offset) ** 2))
        assert pos_rmse <= POSITION_RMSE_NOISE_FACTOR * case.truth.pose_pos_noise


def test_world_imu_is_specific_force_and_body_rate(
    case: Case, loaded: dict[str, TlioSequence]
) -> None:
    q_ow, _ = world_from_truth(case)
    for seq in loaded.values():
        truth = _truth(case, seq)
        acc = seq.features[:, 3:]
        assert gravity_angle_deg(acc) < WORLD_GRAVITY_TOLERANCE_DEG
        assert np.linalg.norm(acc.mean(0)) == pytest.approx(
            case.truth.gravity, rel=GRAVITY_NORM_TOLERANCE
        )
        true_rate = quat.rotate(quat.multiply(q_ow, truth["q_ws"]), truth["gyro_body"])
        rmse = np.sqrt(np.mean((seq.features[:, :3] - true_rate) ** 2))
        assert rmse <= WORLD_GYRO_RMSE_NOISE_FACTOR * case.truth.gyro_noise


def test_calibration_is_what_was_removed(case: Case) -> None:
    folder = Path(case.result.outputs[0])
    cal = json.loads((folder / "calibration.json").read_text())
    info = json.loads((folder / "info.json").read_text())
    assert cal["accelerometer"]["bias_offset_m_s2"] == info["imu_acce_bias"]
    assert np.allclose(
        np.diag(cal["accelerometer"]["rectification_matrix"]), info["imu_acce_scale"]
    )
    assert cal["gyroscope"]["bias_offset_rad_s"] == info["imu_init_gyro_bias"]
    assert cal["accelerometer"]["bias_offset_stderr_m_s2"] is not None
    rows = np.load(folder / "imu0_resampled.npy")
    with h5py.File(folder / "data.hdf5", "r") as f:
        raw, ori = np.asarray(f["synced/acce"]), np.asarray(f["pose/tango_ori"])
    calibrated = np.array(info["imu_acce_scale"]) * (raw - np.array(info["imu_acce_bias"]))
    np.testing.assert_allclose(rows[:, 4:7], quat.rotate(ori, calibrated), atol=1e-9)


def test_velocity_of_a_known_motion_is_exact_and_not_noisy() -> None:
    """A quadratic path is differentiated exactly (edges included); white noise on 30 Hz poses
    interpolated to 200 Hz is damped, not amplified as a 5 ms difference would."""
    t_ns = np.arange(2000) * 5_000_000
    t = t_ns / 1e9
    pos = np.column_stack([0.5 * t**2, 1.2 * t, np.full_like(t, 3.0)])
    expect = np.column_stack([t, np.full_like(t, 1.2), np.zeros_like(t)])
    np.testing.assert_allclose(world_velocity(t_ns, pos, 30.0), expect, atol=1e-9)
    rng = np.random.default_rng(3)
    t_pose = np.arange(0, t[-1], 1 / 30)
    noise = 0.002
    noisy = np.column_stack(
        [np.interp(t, t_pose, rng.normal(0, noise, len(t_pose))) for _ in range(3)]
    )
    naive = np.gradient(noisy, t, axis=0)
    vel_noise = np.sqrt(np.mean(world_velocity(t_ns, noisy, 30.0) ** 2))
    assert vel_noise < 0.2 * np.sqrt(np.mean(naive**2))
    assert vel_noise < 0.015  # m/s from 2 mm pose noise
