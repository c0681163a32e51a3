"""The consumers' loaders, re-implemented from their published source for the tests.

``ronin_glob_speed`` follows RoNIN's ``GlobSpeedSequence.load`` and ``select_orientation_source``
(h5py + json + numpy-quaternion, same keys, same arithmetic, same per-sample gyro integration);
``imunet_proposed`` follows IMUNet's ``ProposedSequence.load`` (pandas). They deliberately do not
use any collector code, so a mistake in our writers cannot hide behind a matching mistake here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import quaternion


@dataclass
class Loaded:
    ts: np.ndarray  # seconds
    features: np.ndarray  # (N, 6): world gyro, world acce
    targets: np.ndarray  # (N - 1, 2)
    orientations: np.ndarray  # (N, 4)
    gt_pos: np.ndarray
    ori_source: str
    info: dict


def _gyro_integration(ts: np.ndarray, gyro: np.ndarray, init_q: np.ndarray) -> np.ndarray:
    """RoNIN's math_util.gyro_integration, verbatim in behaviour (first-order, per sample)."""
    output_q = np.zeros((gyro.shape[0], 4))
    output_q[0] = init_q
    dts = ts[1:] - ts[:-1]
    for i in range(1, gyro.shape[0]):
        w = gyro[i - 1]
        omega = 0.5 * np.array(
            [
                [0, -w[0], -w[1], -w[2]],
                [w[0], 0, w[2], -w[1]],
                [w[1], -w[2], 0, w[0]],
                [w[2], w[1], -w[0], 0],
            ]
        )
        output_q[i] = output_q[i - 1] + omega @ output_q[i - 1] * dts[i - 1]
        output_q[i] /= np.linalg.norm(output_q[i])
    return output_q


def _select_orientation_source(
    data_path: Path, max_ori_error: float, grv_only: bool, use_ekf: bool = True
) -> tuple[str, np.ndarray, float]:
    ori_names = ["gyro_integration", "game_rv"]
    ori_sources: list[np.ndarray | None] = [None, None, None]
    with open(data_path / "info.json") as f:
        info = json.load(f)
        ori_errors = np.array(
            [info["gyro_integration_error"], info["grv_ori_error"], info["ekf_ori_error"]]
        )
        init_gyro_bias = np.array(info["imu_init_gyro_bias"])
    with h5py.File(data_path / "data.hdf5", "r") as f:
        ori_sources[1] = np.copy(f["synced/game_rv"])
        if grv_only or ori_errors[1] < max_ori_error:
            min_id = 1
        else:
            if use_ekf:
                ori_names.append("ekf")
                ori_sources[2] = np.copy(f["pose/ekf_ori"])
            min_id = int(np.argmin(ori_errors[: len(ori_names)]))
            if min_id == 0:
                ts = np.asarray(f["synced/time"])
                gyro = np.asarray(f["synced/gyro_uncalib"]) - init_gyro_bias
                ori_sources[0] = _gyro_integration(ts, gyro, ori_sources[1][0])
    chosen = ori_sources[min_id]
    assert chosen is not None
    return ori_names[min_id], chosen, float(ori_errors[min_id])


def ronin_glob_speed(
    data_path: Path, *, grv_only: bool = False, max_ori_error: float = 20.0, interval: int = 1
) -> Loaded:
    with open(data_path / "info.json") as f:
        info = json.load(f)
    ori_source, ori, _err = _select_orientation_source(data_path, max_ori_error, grv_only)
    with h5py.File(data_path / "data.hdf5", "r") as f:
        gyro_uncalib = f["synced/gyro_uncalib"]
        acce_uncalib = f["synced/acce"]
        gyro = gyro_uncalib - np.array(info["imu_init_gyro_bias"])
        acce = np.array(info["imu_acce_scale"]) * (acce_uncalib - np.array(info["imu_acce_bias"]))
        ts = np.copy(f["synced/time"])
        tango_pos = np.copy(f["pose/tango_pos"])
        init_tango_ori = quaternion.quaternion(*f["pose/tango_ori"][0])
    ori_q = quaternion.from_float_array(ori)
    rot_imu_to_tango = quaternion.quaternion(*info["start_calibration"])
    init_rotor = init_tango_ori * rot_imu_to_tango * ori_q[0].conj()
    ori_q = init_rotor * ori_q
    dt = (ts[interval:] - ts[:-interval])[:, None]
    glob_v = (tango_pos[interval:] - tango_pos[:-interval]) / dt
    gyro_q = quaternion.from_float_array(np.concatenate([np.zeros([gyro.shape[0], 1]), gyro], 1))
    acce_q = quaternion.from_float_array(np.concatenate([np.zeros([acce.shape[0], 1]), acce], 1))
    glob_gyro = quaternion.as_float_array(ori_q * gyro_q * ori_q.conj())[:, 1:]
    glob_acce = quaternion.as_float_array(ori_q * acce_q * ori_q.conj())[:, 1:]
    start_frame = info.get("start_frame", 0)
    return Loaded(
        ts=ts[start_frame:],
        features=np.concatenate([glob_gyro, glob_acce], axis=1)[start_frame:],
        targets=glob_v[start_frame:, :2],
        orientations=quaternion.as_float_array(ori_q)[start_frame:],
        gt_pos=tango_pos[start_frame:],
        ori_source=ori_source,
        info=info,
    )


def imunet_proposed(path: Path, interval: int = 1) -> Loaded:
    imu_all = pd.read_csv(path / "processed" / "data.csv")
    ts = imu_all[["time"]].values / 1e09
    gyro = imu_all[["gyro_x", "gyro_y", "gyro_z"]].values
    acce = imu_all[["acce_x", "acce_y", "acce_z"]].values
    tango_pos = imu_all[["pos_x", "pos_y", "pos_z"]].values
    init_tango_ori = quaternion.quaternion(*imu_all[["ori_w", "ori_x", "ori_y", "ori_z"]].values[0])
    game_rv = quaternion.from_float_array(imu_all[["rv_w", "rv_x", "rv_y", "rv_z"]].values)
    init_rotor = init_tango_ori * game_rv[0].conj()
    ori = init_rotor * game_rv
    nz = np.zeros(ts.shape)
    gyro_q = quaternion.from_float_array(np.concatenate([nz, gyro], axis=1))
    acce_q = quaternion.from_float_array(np.concatenate([nz, acce], axis=1))
    gyro_glob = quaternion.as_float_array(ori * gyro_q * ori.conj())[:, 1:]
    acce_glob = quaternion.as_float_array(ori * acce_q * ori.conj())[:, 1:]
    targets = (tango_pos[interval:, :2] - tango_pos[:-interval, :2]) / (
        ts[interval:] - ts[:-interval]
    )
    return Loaded(
        ts=ts[:, 0],
        features=np.concatenate([gyro_glob, acce_glob], axis=1),
        targets=targets,
        orientations=quaternion.as_float_array(game_rv),
        gt_pos=tango_pos,
        ori_source="game_rv",
        info={},
    )


def gravity_angle_deg(world_acce: np.ndarray) -> float:
    """Angle between the mean world-frame acceleration and +Z."""
    m = world_acce.mean(axis=0)
    return float(np.degrees(np.arccos(np.clip(m[2] / np.linalg.norm(m), -1.0, 1.0))))


@dataclass
class TlioSequence:
    """What TLIO's ``MemMappedSequencesDataset`` (data_style="resampled") takes from a sequence."""

    ts_us: np.ndarray
    features: np.ndarray  # gyr, acc in the world
    orientation_xyzw: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    description: dict


def tlio_memmapped(root: Path, split: str, window_size: int = 200) -> dict[str, TlioSequence]:
    """TLIO's reader contract (FORMATS.md section 5): ``{split}_list.txt`` (blank lines
    ignored), per sequence ``imu0_resampled_description.json`` and ``imu0_resampled.npy`` opened
    with ``mmap_mode='c'``, columns sliced ``[:, 1:7]``, ``[:, -10:-6]``, ``[:, -6:-3]``,
    ``[:, -3:]``; at least ``window_size`` rows, the widths summing to the column count."""
    names = [n.strip() for n in (root / f"{split}_list.txt").read_text().splitlines()]
    out = {}
    for name in filter(None, names):
        desc = json.loads((root / name / "imu0_resampled_description.json").read_text())
        widths = [int(c.split("(")[1].split(")")[0]) for c in desc["columns_name(width)"]]
        data = np.load(root / name / "imu0_resampled.npy", mmap_mode="c")
        assert data.dtype == np.float64 and data.shape == (desc["num_rows"], sum(widths))
        assert desc["num_rows"] - window_size + 1 > 0
        float(desc["approximate_frequency_hz"])
        hours = 1e-6 * (desc["t_end_us"] - desc["t_start_us"]) / 3600
        assert hours > 0
        out[name] = TlioSequence(
            ts_us=data[:, 0],
            features=data[:, 1:7],
            orientation_xyzw=data[:, -10:-6],
            position=data[:, -6:-3],
            velocity=data[:, -3:],
            description=desc,
        )
    return out
