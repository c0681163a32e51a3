"""Resampling onto an exact integer-nanosecond grid, without extrapolation.

The grid is ``t_k = t0 + k * period_ns`` in int64, with ``t0`` a multiple of the period on the
IMU clock (so grids of one recording's segments line up). Vectors are interpolated linearly,
quaternions by slerp (vectorised, shorter arc, sign-continuous output). Every interpolator finds
its brackets with one ``searchsorted`` and refuses target times outside the source span.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from collector.core import blocks, quat
from collector.core.errors import SyncError
from collector.core.timing import NS_PER_S


def period_ns(hz: float) -> int:
    """The grid period in integer nanoseconds for a rate in Hz (200 Hz -> 5 000 000 ns)."""
    if not np.isfinite(hz) or hz <= 0:
        raise SyncError(f"grid rate {hz} Hz is not positive", hint="check --hz")
    period = round(NS_PER_S / hz)
    if period < 1:
        raise SyncError(f"grid rate {hz} Hz is above 1 GHz", hint="check --hz")
    return int(period)


def snap_inward(start_ns: Any, end_ns: Any, step_ns: int) -> tuple[Any, Any]:
    """The first and the last multiple of ``step_ns`` in ``[start_ns, end_ns]`` (ints or int64
    arrays; the first exceeds the last when there is none)."""
    return -(-start_ns // step_ns) * step_ns, (end_ns // step_ns) * step_ns


def grid(start_ns: int, end_ns: int, step_ns: int) -> np.ndarray:
    """Every multiple of ``step_ns`` in ``[start_ns, end_ns]``, as exact int64 nanoseconds."""
    first, last = snap_inward(int(start_ns), int(end_ns), step_ns)
    if last < first:
        return np.zeros(0, dtype=np.int64)
    n = (last - first) // step_ns + 1
    return first + np.arange(n, dtype=np.int64) * np.int64(step_ns)


def _check_span(t_src: np.ndarray, t_dst: np.ndarray, what: str) -> None:
    if len(t_src) == 0:
        raise SyncError(f"cannot resample {what}: it has no samples")
    if len(t_dst) and (t_dst[0] < t_src[0] or t_dst[-1] > t_src[-1]):
        raise SyncError(
            f"cannot resample {what}: target times "
            f"[{int(t_dst[0])}, {int(t_dst[-1])}] ns leave its span "
            f"[{int(t_src[0])}, {int(t_src[-1])}] ns; refusing to extrapolate"
        )


def brackets(t_src: np.ndarray, t_dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left source index and weight of the right neighbour for each target time (one search).

    Times are int64 nanoseconds; the weights are exact ratios of integer differences.
    """
    n = len(t_src)
    if n == 1:
        return np.zeros(len(t_dst), dtype=np.int64), np.zeros(len(t_dst))
    # in place where the figures allow it: a grid of hours holds two arrays per thread, not eight
    i = np.searchsorted(t_src, t_dst, side="right")
    i -= 1
    np.clip(i, 0, n - 2, out=i)
    left = t_src.take(i)
    span = t_src.take(i + 1)
    span -= left
    np.subtract(t_dst, left, out=left)
    u = left.astype(np.float64)
    del left
    u /= span
    return i, u


def interp_linear(
    t_src: np.ndarray,
    values: np.ndarray,
    t_dst: np.ndarray,
    *,
    what: str = "stream",
    order: Literal["C", "F"] = "C",
) -> np.ndarray:
    """Linear interpolation of ``values`` (N, C) at sorted int64 ``t_src`` onto ``t_dst``.

    ``order="F"`` returns the same figures column-major, each column computed on its own (the
    column writers' layout, without a transposing copy afterwards).
    """
    t_src = np.asarray(t_src, dtype=np.int64)
    t_dst = np.asarray(t_dst, dtype=np.int64)
    _check_span(t_src, t_dst, what)
    values = np.asarray(values, dtype=np.float64)
    if len(t_src) == 1:
        return np.asarray(np.repeat(values[:1], len(t_dst), axis=0), order=order)
    i, u = brackets(t_src, t_dst)
    j = i + 1
    if order == "C":
        a = values.take(i, axis=0)
        out = values.take(j, axis=0)
        out -= a
        out *= u[:, None]
        out += a
        return out
    out = np.empty((len(t_dst), values.shape[1]), order="F")
    for c in range(values.shape[1]):  # columns, a handful
        column, o = values[:, c], out[:, c]
        a = column.take(i)
        np.subtract(column.take(j), a, out=o)
        o *= u
        o += a
    return out


def interp_slerp(
    t_src: np.ndarray, q_src: np.ndarray, t_dst: np.ndarray, *, what: str = "stream"
) -> np.ndarray:
    """Slerp of w x y z quaternions onto ``t_dst``; unit norm, sign-continuous along the output.

    A long grid is slerped :data:`~collector.core.blocks.BLOCK_ROWS` rows at a time from the source
    samples that bracket the block, so the slerp's temporaries (a dozen arrays of the grid's
    length) exist for one block only. The figures are the same: each row depends only on its two
    neighbours, and the stamps' differences from any reference are exact in float64 (below
    2**53 ns, 104 days).
    """
    t_src = np.asarray(t_src, dtype=np.int64)
    t_dst = np.asarray(t_dst, dtype=np.int64)
    _check_span(t_src, t_dst, what)
    n = len(t_src)
    # a grid of one block (or a source too short to bracket) is slerped whole: no copy into out
    if n < 2 or len(t_dst) <= blocks.BLOCK_ROWS:
        return quat.unflip(quat.slerp(t_src, q_src, t_dst))
    q_src = np.asarray(q_src)
    out = np.empty((len(t_dst), 4))
    for rows in blocks.row_blocks(len(t_dst)):
        td = t_dst[rows]
        lo = min(max(0, int(np.searchsorted(t_src, td[0], side="right")) - 1), n - 2)
        hi = min(n, int(np.searchsorted(t_src, td[-1], side="right")) + 1)
        out[rows] = quat.slerp(t_src[lo:hi], q_src[lo:hi], td)
    return quat.unflip(out)


def residual_linear(
    t_src: np.ndarray, values: np.ndarray, t_grid: np.ndarray, resampled: np.ndarray
) -> float:
    """RMS of (the grid interpolated back to the source times inside the grid - the source)."""
    inside = _inside_grid(t_src, t_grid)
    if inside is None:
        return float("nan")
    back = interp_linear(t_grid, resampled, t_src[inside])
    return float(np.sqrt(np.mean((back - values[inside]) ** 2)))


def residual_slerp_deg(
    t_src: np.ndarray, q_src: np.ndarray, t_grid: np.ndarray, resampled: np.ndarray
) -> float:
    """RMS angle (degrees) between the grid slerped back to the source times and the source."""
    inside = _inside_grid(t_src, t_grid)
    if inside is None:
        return float("nan")
    back = quat.slerp(t_grid, resampled, t_src[inside])
    return float(np.sqrt(np.mean(quat.angle_deg(back, q_src[inside]) ** 2)))


def _inside_grid(t_src: np.ndarray, t_grid: np.ndarray) -> np.ndarray | None:
    """Mask of the source times the grid covers; ``None`` when there are none to compare."""
    if len(t_grid) < 2:
        return None
    inside = (t_src >= t_grid[0]) & (t_src <= t_grid[-1])
    return inside if inside.any() else None
