"""Calibration figures of a compiled recording: gyro bias and RoNIN's orientation errors.

RoNIN's ``grv_ori_error`` and ``gyro_integration_error`` are the end-of-sequence angle, in
degrees, between the ground truth and each orientation source after aligning that source to the
ground truth at the first sample, the way its loader aligns it:
``ori = tango_ori[0] * start_calibration * conj(src[0]) * src``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector import quat
from collector.sync import rotations

NS_PER_S = 1_000_000_000

#: Per-axis standard deviation (rad/s) of the gyro below which a window counts as static.
STATIC_GYRO_STD = 0.02
#: Per-axis standard deviation (m/s^2) of the accelerometer below which a window is static.
STATIC_ACCE_STD = 0.15
#: The static stretch is looked for in this first part of the recording (the bias at the start).
STATIC_SEARCH_S = 120.0
#: Written as ``ekf_ori_error`` when no EKF orientation exists: far above any real angle, so
#: RoNIN's loader (argmin over the three errors) never selects the EKF source.
EKF_ABSENT_ERROR_DEG = 1.0e6
#: Duration (s) at the start of a segment over which gyro_uncalib - gyro is averaged.
UNCALIB_BIAS_WINDOW_S = 1.0


@dataclass
class StaticStretch:
    start_ns: int
    end_ns: int
    gyro_mean: np.ndarray

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S


def _rolling_std(x: np.ndarray, n: int) -> np.ndarray:
    """Per-column standard deviation of every window of ``n`` consecutive rows (len - n + 1)."""
    x = x - x.mean(axis=0)
    c1 = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    c2 = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x * x, axis=0)])
    s1 = c1[n:] - c1[:-n]
    s2 = c2[n:] - c2[:-n]
    var = np.maximum(s2 / n - (s1 / n) ** 2, 0.0)
    return np.sqrt(var)


def _window_samples(t_ns: np.ndarray, min_s: float) -> int | None:
    """Samples in ``min_s`` seconds at the stream's mean rate; None when the stream is shorter."""
    if len(t_ns) < 10 or min_s <= 0:
        return None
    duration = (t_ns[-1] - t_ns[0]) / NS_PER_S
    if duration < min_s:
        return None
    n = max(5, round(min_s * (len(t_ns) - 1) / duration))
    return n if n < len(t_ns) else None


def find_static_stretch(
    t_ns: np.ndarray,
    gyro: np.ndarray,
    acce_t_ns: np.ndarray,
    acce: np.ndarray,
    min_s: float,
) -> StaticStretch | None:
    """The first stretch of at least ``min_s`` seconds, within the first :data:`STATIC_SEARCH_S`
    seconds, where the phone does not move.

    A sample is static when some window of ``min_s`` around it has per-axis gyro and
    accelerometer standard deviations below :data:`STATIC_GYRO_STD` / :data:`STATIC_ACCE_STD`.
    """
    end = t_ns[0] + round(STATIC_SEARCH_S * NS_PER_S)
    k, ka = np.searchsorted(t_ns, end), np.searchsorted(acce_t_ns, end)
    t_ns, gyro, acce_t_ns, acce = t_ns[:k], gyro[:k], acce_t_ns[:ka], acce[:ka]
    n = _window_samples(t_ns, min_s)
    na = _window_samples(acce_t_ns, min_s)
    if n is None or na is None:
        return None
    quiet = np.all(_rolling_std(gyro, n) < STATIC_GYRO_STD, axis=1)
    # accelerometer: windows of the same length on its own samples; a gyro window is static
    # only if the accelerometer window starting nearest to it is static too
    a_quiet = np.all(_rolling_std(acce, na) < STATIC_ACCE_STD, axis=1)
    j = np.clip(np.searchsorted(acce_t_ns[: len(a_quiet)], t_ns[: len(quiet)]), 0, len(a_quiet) - 1)
    quiet &= a_quiet[j]
    if not quiet.any():
        return None
    # runs of consecutive quiet windows; a run spans from its first window's start to its last
    # window's end and must last min_s. The bias is averaged over the run's window *centres*
    # only: the half windows at its edges may hold the slow onset of motion, which a standard
    # deviation threshold does not see but a mean does.
    edges = np.diff(np.concatenate([[0], quiet.astype(np.int8), [0]]))
    run_a = np.flatnonzero(edges == 1)
    run_b = np.flatnonzero(edges == -1) - 1  # last quiet window start of the run
    long_enough = (t_ns[run_b + n - 1] - t_ns[run_a]) >= min_s * NS_PER_S
    if not long_enough.any():
        return None
    k = int(np.flatnonzero(long_enough)[0])
    i0, i1 = int(run_a[k]) + n // 2, int(run_b[k]) + n // 2
    return StaticStretch(int(t_ns[i0]), int(t_ns[i1]), gyro[i0 : i1 + 1].mean(axis=0))


def uncalib_bias(t_ns: np.ndarray, gyro_uncalib: np.ndarray, gyro: np.ndarray) -> np.ndarray:
    """RoNIN's ``gyro_uncalib[0] - gyro[0]``, as a median over the first second (noise-free)."""
    n = int(np.searchsorted(t_ns, t_ns[0] + UNCALIB_BIAS_WINDOW_S * NS_PER_S)) + 1
    return np.median(gyro_uncalib[:n] - gyro[:n], axis=0)


def aligned_end_error_deg(
    gt: np.ndarray, src_first: np.ndarray, src_last: np.ndarray, start_calibration: np.ndarray
) -> float:
    """Angle at the end between the ground truth and a source aligned at the start (RoNIN)."""
    rotor = quat.multiply(quat.multiply(gt[0], start_calibration), quat.conjugate(src_first))
    aligned = quat.multiply(rotor, src_last)
    return float(quat.angle_deg(aligned, quat.multiply(gt[-1], start_calibration)))


def grv_ori_error(gt: np.ndarray, game_rv: np.ndarray, start_calibration: np.ndarray) -> float:
    return aligned_end_error_deg(gt, game_rv[0], game_rv[-1], start_calibration)


def gyro_integration_error(
    t_ns: np.ndarray, gyro_calibrated: np.ndarray, gt: np.ndarray, start_calibration: np.ndarray
) -> float:
    """End error of the calibrated gyro integrated from the ground truth's first orientation."""
    t_s = (t_ns - t_ns[0]).astype(np.float64) / NS_PER_S
    q0 = quat.multiply(gt[0], start_calibration)
    end = rotations.integrate_body_rates(t_s, gyro_calibrated, q0)
    return aligned_end_error_deg(gt, q0, end, start_calibration)
