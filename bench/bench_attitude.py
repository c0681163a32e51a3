"""Which attitude filter holds best where a recorder logged no orientation.

Simulated 5-minute iPhone walks without an attitude file (``ios-logger``, 100 Hz IMU, 60 Hz
ARKit), compiled as ``collector run`` does; each filter of the ``ahrs`` package then runs on the
same calibrated inputs collector's own gives its filter (the gyro less the ground truth's
fitted bias, the calibrated accelerometer, stepped at 100 Hz), and its orientation is compared
with the compiled ground truth after the start alignment RoNIN's loader makes: the error after
5 minutes (``grv_ori_error``) and the median over the walk, and the filter's time.

Run: python bench/bench_attitude.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from collector.app.ingest import read_dump
from collector.core import quat
from collector.io.inputs.base import default_recipe
from collector.sync import attitude, calibration
from collector.sync.compile import compile_recording
from collector.testing.simulate import simulate


def filters(gyr: np.ndarray, acc: np.ndarray, hz: float) -> dict:
    from ahrs.common.orientation import acc2q
    from ahrs.filters import EKF, Madgwick, Mahony

    q0 = acc2q(acc[: int(hz)].mean(axis=0))
    return {
        "Madgwick (IMU)": lambda: Madgwick(gyr=gyr, acc=acc, frequency=hz,
                                           gain=attitude.MADGWICK_GAIN, q0=q0).Q,
        "Mahony (IMU)": lambda: Mahony(gyr=gyr, acc=acc, frequency=hz, q0=q0).Q,
        "EKF (IMU, ENU)": lambda: EKF(gyr=gyr, acc=acc, frequency=hz, frame="ENU", q0=q0).Q,
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    rows: dict[str, list[tuple[float, float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(1, args.seeds + 1):
            dump = Path(tmp) / f"walk{seed}"
            simulate(dump, minutes=5.0, layout="ios-logger", seed=seed, imu_hz=100.0,
                     pose_hz=60.0, attitude=False)  # fmt: skip
            compiled = compile_recording(read_dump(dump), default_recipe("ios-logger"))
            seg, diag = compiled.segments[0], compiled.sync
            step = round(diag.grid_hz / attitude.FILTER_HZ)
            gyr = seg.imu["gyro_uncalib"][::step] - np.asarray(diag.gyro_bias_ground_truth)
            acc = seg.acce_calibrated[::step]
            truth = seg.orientation[::step]
            for name, run in filters(np.ascontiguousarray(gyr), np.ascontiguousarray(acc),
                                     diag.grid_hz / step).items():  # fmt: skip
                t0 = time.perf_counter()
                q = quat.unflip(quat.normalize(run()))
                seconds = time.perf_counter() - t0
                end = calibration.grv_ori_error(truth, q, np.array(quat.IDENTITY))
                rotor = quat.multiply(truth[:1], quat.conjugate(q[:1]))
                median = float(np.median(quat.angle_deg(quat.multiply(rotor, q), truth)))
                rows.setdefault(name, []).append((end, median, seconds))
    print("| filter | error after 5 min (deg) | median error (deg) | time per 5 min (s) |")
    print("|---|---|---|---|")
    for name, r in rows.items():
        a = np.array(r)
        print(f"| {name} | {a[:, 0].mean():.2f} (worst {a[:, 0].max():.2f}) | "
              f"{a[:, 1].mean():.2f} | {a[:, 2].mean():.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
