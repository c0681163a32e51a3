"""Elementary measurements the checks share (no Python loops over samples)."""

from __future__ import annotations

import numpy as np

from collector.core.quat import row_norm
from collector.model.recipe import CheckSettings
from collector.model.streams import POSE_STREAMS, limit_key
from collector.model.streams import plausible_rows as plausible_kind_rows


def is_pose(name: str) -> bool:
    return name in POSE_STREAMS


def pct(x: float) -> str:
    return f"{100 * x:.2g}%" if x < 0.1 else f"{100 * x:.0f}%"


def gap_threshold(name: str, cs: CheckSettings) -> float:
    return cs.pose_gap_warn_s if is_pose(name) else cs.imu_gap_fail_s


def plausible_rows(values: np.ndarray, stream: str) -> np.ndarray:
    """Rows of a stream (or a compiled dataset such as ``synced/acce``) fit to use: finite, and
    within the stream's :data:`~collector.model.streams.PLAUSIBLE_LIMIT`."""
    return plausible_kind_rows(values, limit_key(stream))


def masked(values: np.ndarray, stream: str) -> np.ndarray:
    """``values`` with the rows :func:`plausible_rows` rejects set to NaN, so one corrupt sample
    neither overflows a mean nor stretches a figure (``non_finite`` names them)."""
    ok = plausible_rows(values, stream)
    if ok.all():
        return values
    out = np.array(values, np.float64, copy=True)
    out[~ok] = np.nan
    return out


def no_rotation_masked(q: np.ndarray) -> np.ndarray:
    """Quaternions ``q`` with the rows of norm 0 (no rotation at all, which no normalisation
    mends) set to NaN, so the orientations computed from them are NaN, not a division by zero
    (``quaternion_norm`` names them)."""
    bad = ~(row_norm(q) > 0)
    if not bad.any():
        return q
    out = np.array(q, np.float64, copy=True)
    out[bad] = np.nan
    return out


def decimate_index(n: int, target: int) -> np.ndarray:
    return np.arange(0, n, max(1, n // max(target, 1)))


def column_ranges(v: np.ndarray) -> np.ndarray:
    """``np.nanmax(v, axis=0) - np.nanmin(v, axis=0)`` of (N, C) rows, to the bit, column by
    column: a reduce down the rows of a few columns runs numpy's loop once a row (8x slower)."""
    return np.array([np.nanmax(v[:, k]) - np.nanmin(v[:, k]) for k in range(v.shape[1])])


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    num = np.linalg.norm(np.cross(a, b), axis=-1)
    den = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(num, den))
