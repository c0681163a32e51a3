"""TLIO's resampled sequence (CathIAS/TLIO ``src/dataloader/``, FORMATS.md section 5).

Per compiled folder:

* ``imu0_resampled.npy``: float64 (N, 17), one row per grid sample: ``ts_us`` (IMU clock),
  ``gyr_compensated_rotated_in_World`` and ``acc_compensated_rotated_in_World`` (the gyro minus
  its bias and ``acce_scale * (acce - acce_bias)``, rotated into the Z-up world by the
  ground-truth orientation; the accelerometer stays specific force, about (0, 0, 9.81) at rest),
  ``qxyzw_World_Device`` (scipy's ``Rotation.from_quat`` order), ``pos_World_Device``,
  ``vel_World``;
* ``imu0_resampled_description.json``: the column names with widths, ``num_rows``,
  ``approximate_frequency_hz``, ``t_start_us``, ``t_end_us``;
* ``calibration.json``: the biases and scale removed above (with their standard errors and where
  they came from) and the camera-to-IMU rotation applied to the ground truth.

The dataset-level ``train_list.txt`` / ``val_list.txt`` / ``test_list.txt`` are written by
``collector build``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from collector.core import quat
from collector.core.errors import UsageError
from collector.core.timing import NS_PER_S, NS_PER_US
from collector.io.formats.base import Arrays, check_finite, check_unit
from collector.model.compiled import CompiledSegment

NPY_NAME = "imu0_resampled.npy"
DESCRIPTION_NAME = "imu0_resampled_description.json"
CALIBRATION_NAME = "calibration.json"
#: TLIO's own column names and widths, in the order its reader slices them.
COLUMNS: tuple[tuple[str, int], ...] = (
    ("ts_us", 1),
    ("gyr_compensated_rotated_in_World", 3),
    ("acc_compensated_rotated_in_World", 3),
    ("qxyzw_World_Device", 4),
    ("pos_World_Device", 3),
    ("vel_World", 3),
)
#: The label of each of the 17 columns, for the refusal of a non-finite one.
COLUMN_LABELS = tuple(
    name if width == 1 else f"{name}[{k}]" for name, width in COLUMNS for k in range(width)
)
#: The velocity fit spans this many pose intervals (see :func:`world_velocity`).
VELOCITY_WINDOW_POSE_INTERVALS = 6.0


def world_velocity(t_ns: np.ndarray, position: np.ndarray, pose_hz: float) -> np.ndarray:
    """Velocity of the ground-truth positions on the grid, m/s.

    A Savitzky-Golay derivative (local quadratic least squares: a central difference averaged
    over a window) spanning :data:`VELOCITY_WINDOW_POSE_INTERVALS` pose intervals (0.2 s at
    30 Hz). The grid positions are interpolated from poses at ``pose_hz``: differencing 5 ms
    neighbours gives each pose's noise divided by one pose interval, constant between poses and
    jumping at each. A window of several pose intervals averages independent poses instead and
    is still short against a walk's step rhythm (about 2 Hz). Measured on a simulated 30 Hz walk
    with 3 mm pose noise (RMS per axis against the true velocity): 0.11 m/s for the plain
    gradient, 0.07 / 0.03 / 0.02 m/s for windows of 2 / 4 / 6 intervals; at 8 the step bounce
    starts to be flattened (vertical error up again). The fit covers the first and last half
    window too, with no padding.
    """
    n = len(t_ns)
    if n < 5:
        raise UsageError(f"{n} rows: too short for format tlio", hint="drop tlio from --formats")
    period_s = float(np.median(np.diff(t_ns))) / NS_PER_S
    window = round(VELOCITY_WINDOW_POSE_INTERVALS / (pose_hz * period_s)) | 1  # odd
    window = max(5, min(window, n if n % 2 else n - 1))
    from scipy.signal import savgol_filter  # on use: 0.3 s that `collector formats` never needs

    return savgol_filter(position, window, 2, deriv=1, delta=period_s, axis=0, mode="interp")


def pose_rate_hz(segment: CompiledSegment) -> float:
    """The rate of the ground-truth stream the positions were interpolated from; without the
    source manifest (a RoNIN dataset's own files, ``collector convert``) the grid rate, which
    ``collector convert`` states in the output's provenance."""
    stream = segment.manifest.streams.get(segment.meta.ground_truth_source or "")
    return segment.meta.grid_hz if stream is None else stream.rate_hz


class TlioWriter:
    name: ClassVar[str] = "tlio"
    description: ClassVar[str] = "TLIO imu0_resampled.npy (+ description, calibration)"
    files: ClassVar[tuple[str, ...]] = (NPY_NAME, DESCRIPTION_NAME, CALIBRATION_NAME)

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        if segment.position is None or segment.orientation is None:
            raise UsageError(
                f"{segment.name} has no ground-truth poses: format tlio needs the orientation "
                "and velocity",
                hint="drop tlio from --formats for IMU-only recordings",
            )
        ori = segment.orientation
        check_unit(segment, NPY_NAME, ori, "qxyzw_World_Device")
        check_finite(segment, NPY_NAME, segment.position, COLUMN_LABELS[11:14])  # the fit's input
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
            rows = np.column_stack(
                [
                    segment.t_ns / NS_PER_US,
                    quat.rotate(ori, segment.gyro_calibrated),
                    quat.rotate(ori, segment.acce_calibrated),
                    ori[:, 1:],
                    ori[:, :1],
                    segment.position,
                    world_velocity(segment.t_ns, segment.position, pose_rate_hz(segment)),
                ]
            ).astype(np.float64)
        check_finite(segment, NPY_NAME, rows, COLUMN_LABELS)
        npy = folder / NPY_NAME
        np.save(npy, rows)
        description = {
            "columns_name(width)": [f"{name}({width})" for name, width in COLUMNS],
            "num_rows": int(rows.shape[0]),
            "approximate_frequency_hz": segment.meta.grid_hz,
            "t_start_us": float(segment.t_ns[0]) / NS_PER_US,
            "t_end_us": float(segment.t_ns[-1]) / NS_PER_US,
        }
        paths = [npy, folder / DESCRIPTION_NAME, folder / CALIBRATION_NAME]
        paths[1].write_text(json.dumps(description, indent=2) + "\n")
        paths[2].write_text(json.dumps(calibration(segment), indent=2) + "\n")
        return paths

    def read(self, folder: Path) -> Arrays:
        rows = np.load(folder / NPY_NAME)
        ori = rows[:, 7:11]
        return {
            "t_ns": np.round(rows[:, 0] * NS_PER_US).astype(np.int64),
            "orientation": np.column_stack([ori[:, 3], ori[:, :3]]),
            "position": rows[:, 11:14],
        }


def calibration(segment: CompiledSegment) -> dict[str, Any]:
    """``calibration.json``: what was removed from the IMU columns, and how well it is known."""
    cal = segment.meta.calibration
    scale = cal.acce_scale or [1.0, 1.0, 1.0]
    return {
        "applied": "imu0_resampled.npy holds calibrated = rectification @ (raw - bias_offset), "
        "then rotated into the world by qxyzw_World_Device",
        "accelerometer": {
            "bias_offset_m_s2": cal.acce_bias or [0.0, 0.0, 0.0],
            "bias_offset_stderr_m_s2": cal.acce_bias_stderr,
            "rectification_matrix": np.diag(scale).tolist(),
            "scale_stderr": cal.acce_scale_stderr,
            "estimated": cal.acce_bias is not None,
        },
        "gyroscope": {
            "bias_offset_rad_s": cal.gyro_bias,
            "bias_source": cal.gyro_bias_source,
            "bias_offset_stderr_rad_s": None,
            "rectification_matrix": np.eye(3).tolist(),
            "estimated": cal.gyro_bias_source != "none",
        },
        "camera_to_imu": {
            "q_wxyz": cal.camera_to_imu_wxyz,
            "residual_deg": segment.sync.camera_to_imu_residual_deg,
            "note": "q_world_imu = q_world_camera * q; null: the ground truth is the IMU's own",
        },
    }
