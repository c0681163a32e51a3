"""A compiled recording built directly from a simulated dump's truth, per FORMATS.md section 3.

Used to develop and test the compiled-recording checks independently of the pipeline: it writes
data.hdf5 (RoNIN layout), info.json, sync.json (:class:`SyncDiagnostics`) and manifest.json (the
ingest manifest of the dump) on the truth's 200 Hz grid, with the simulator's biases and noise.
``frame_bug=True`` leaves pose/tango_ori in the Y-up pose world while positions are Z-up, the
mistake the world-frame checks exist to catch.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np

from collector.app.ingest import read_dump
from collector.core import quat
from collector.model.diagnostics import SegmentSpan, SyncDiagnostics
from collector.testing.simulate import SimulationTruth, load_truth_table

GRID_HZ = 200.0


def make_compiled(dump: Path, out: Path, *, frame_bug: bool = False, seed: int = 0) -> Path:
    truth = SimulationTruth.load(dump)
    table = load_truth_table(dump)
    rng = np.random.default_rng(seed)
    t_ns = table["t_ns"].to_numpy()
    n = len(t_ns)
    pos = table[["pos_x", "pos_y", "pos_z"]].to_numpy()
    acc = table[["acc_x", "acc_y", "acc_z"]].to_numpy()
    q_ws = table[["q_w", "q_x", "q_y", "q_z"]].to_numpy()
    omega = table[["gyro_body_x", "gyro_body_y", "gyro_body_z"]].to_numpy()
    q_sw = quat.conjugate(q_ws)
    g = np.array([0.0, 0.0, truth.gravity])
    gyro_bias = np.array(truth.gyro_bias)
    acce_bias = np.array(truth.acce_bias)
    gyro_uncalib = omega + gyro_bias + rng.normal(0, truth.gyro_noise, (n, 3))
    acce = quat.rotate(q_sw, acc + g) + acce_bias + rng.normal(0, truth.acce_noise, (n, 3))
    tau = (t_ns - truth.t0_ns) / 1e9
    yaw = np.radians(truth.game_rv_yaw0_deg + truth.game_rv_drift_deg_per_min * tau / 60)
    q_yaw = np.zeros((n, 4))
    q_yaw[:, 0], q_yaw[:, 3] = np.cos(yaw / 2), np.sin(yaw / 2)
    game_rv = quat.multiply(q_yaw, q_ws)
    ori = q_ws
    if frame_bug:
        ori = quat.multiply(quat.from_axis_angle([1.0, 0.0, 0.0], -math.pi / 2), q_ws)
    out.mkdir(parents=True, exist_ok=True)
    with h5py.File(out / "data.hdf5", "w") as f:
        f["synced/time"] = t_ns / 1e9
        f["synced/gyro_uncalib"] = gyro_uncalib
        f["synced/gyro"] = gyro_uncalib - gyro_bias
        f["synced/acce"] = acce
        f["synced/game_rv"] = game_rv
        f["synced/grav"] = quat.rotate(q_sw, g)
        f["synced/gravity"] = quat.rotate(q_sw, g)
        f["synced/linacce"] = quat.rotate(q_sw, acc)
        f["synced/magnet"] = quat.rotate(q_sw, np.array(truth.magnet_world))
        f["pose/tango_pos"] = pos
        f["pose/tango_ori"] = ori
        f["pose/ekf_ori"] = ori
    info = {
        "imu_init_gyro_bias": gyro_bias.tolist(),
        "imu_acce_bias": acce_bias.tolist(),
        "imu_acce_scale": [1.0, 1.0, 1.0],
        "start_calibration": [1.0, 0.0, 0.0, 0.0],
        "gyro_integration_error": 0.0,
        "grv_ori_error": 0.0,
        "ekf_ori_error": 0.0,
        "device": "simulated",
        "length": float(tau[-1] - tau[0]),
        "type": "annotated",
    }
    (out / "info.json").write_text(json.dumps(info, indent=2))
    lags = np.linspace(-0.5, 0.5, 201)
    off = truth.time_offset_ns / 1e9
    sync = SyncDiagnostics(
        recording=dump.name,
        grid_hz=GRID_HZ,
        time_offset_s=off,
        time_offset_method="xcorr",
        time_offset_confidence=0.92,
        time_offset_reliable=True,
        xcorr_lags_s=lags.tolist(),
        xcorr_values=(0.2 + 0.75 * np.exp(-(((lags - off) / 0.04) ** 2))).tolist(),
        ground_truth_source="pose_sensor",
        camera_to_imu_wxyz=[1.0, 0.0, 0.0, 0.0],
        camera_to_imu_residual_deg=0.4,
        up_axis_pose_world=[0.0, 1.0, 0.0],
        up_axis_tilt_deg=0.1,
        pose_world_to_output_wxyz=quat.from_axis_angle([1.0, 0.0, 0.0], math.pi / 2).tolist(),
        segments=[SegmentSpan(name=out.name, start_ns=int(t_ns[0]), end_ns=int(t_ns[-1]), rows=n)],
        resample_residual={"acce": 0.04, "gyro": 0.01, "game_rv": 0.001},
    )
    (out / "sync.json").write_text(sync.model_dump_json(indent=2))
    read_dump(dump).manifest.save(out)
    return out
