"""Elementary measurements the checks share (no Python loops over samples)."""

from __future__ import annotations

import numpy as np

from collector.recipe import CheckSettings
from collector.streams import POSE_STREAMS, by_short_name, limit_kind
from collector.streams import plausible_rows as plausible_kind_rows


def is_pose(name: str) -> bool:
    return name in POSE_STREAMS


def pct(x: float) -> str:
    return f"{100 * x:.2g}%" if x < 0.1 else f"{100 * x:.0f}%"


def gap_threshold(name: str, cs: CheckSettings) -> float:
    return cs.pose_gap_warn_s if is_pose(name) else cs.imu_gap_fail_s


def plausible_rows(values: np.ndarray, stream: str) -> np.ndarray:
    """Rows of a stream (or a compiled dataset such as ``synced/acce``) fit to use: finite, and
    within the stream's :data:`~collector.streams.PLAUSIBLE_LIMIT`."""
    return plausible_kind_rows(values, limit_key(stream))


def limit_key(stream: str) -> str:
    """The limit key of a stream or a compiled dataset (``synced/grav``, ``pose/tango_pos``)."""
    name = stream.rsplit("/", 1)[-1]
    return limit_kind("pose" if name == "tango_pos" else by_short_name(name))


def masked(values: np.ndarray, stream: str) -> np.ndarray:
    """``values`` with the rows :func:`plausible_rows` rejects set to NaN, so one corrupt sample
    neither overflows a mean nor stretches a figure (``non_finite`` names them)."""
    ok = plausible_rows(values, stream)
    if ok.all():
        return values
    out = np.array(values, np.float64, copy=True)
    out[~ok] = np.nan
    return out


def window_stats(
    t_s: np.ndarray, v: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Count, mean and std of ``v`` (N, C) in each window ``[edges[i], edges[i+1])``.

    Rows with a non-finite value are left out (a NaN must not poison every later window).
    """
    v = v.reshape(len(v), -1)
    ok = np.all(np.isfinite(v), axis=1)
    idx = np.searchsorted(t_s, edges)
    c_ok = np.concatenate([[0], np.cumsum(ok)])
    counts = c_ok[idx[1:]] - c_ok[idx[:-1]]
    every = bool(ok.all())
    if every and v.flags.c_contiguous:
        ref = v.mean(axis=0)  # what v[ok] (a C-ordered copy) would give, without the copy
    else:
        ref = v[ok].mean(axis=0) if ok.any() else np.zeros(v.shape[1])
    d = v - ref if every else np.where(ok[:, None], v - ref, 0.0)
    cs, cs2 = np.zeros((len(v) + 1, v.shape[1])), np.zeros((len(v) + 1, v.shape[1]))
    np.cumsum(d, axis=0, out=cs[1:])
    np.cumsum(d * d, axis=0, out=cs2[1:])
    n = np.maximum(counts, 1)[:, None]
    s1 = cs[idx[1:]] - cs[idx[:-1]]
    s2 = cs2[idx[1:]] - cs2[idx[:-1]]
    mean = s1 / n
    var = np.maximum(s2 / n - mean**2, 0.0)
    empty = counts == 0
    mean[empty] = np.nan
    var[empty] = np.nan
    return counts, mean + ref, np.sqrt(var)


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start indices and lengths of runs of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return starts, ends - starts


def decimate_index(n: int, target: int) -> np.ndarray:
    return np.arange(0, n, max(1, n // max(target, 1)))


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    num = np.linalg.norm(np.cross(a, b), axis=-1)
    den = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(num, den))
