"""Stillness: the windows in which the phone does not move.

One detector for the sync stage (the gyro bias of a still start) and the validation (gravity at
rest, the still start, the gyro bias); each use names its thresholds. The signals are cut into
back-to-back windows; a window is still when it holds enough samples of both streams, |acce|
and the gyro are steady in it and the gyro does not turn steadily; still windows count only in
runs lasting ``min_s`` (shorter steady stretches are smooth motion, not rest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector.core.blocks import row_blocks
from collector.core.quat import row_norm
from collector.model.streams import plausible

#: A window turning steadily faster than this (rad/s) is smooth motion, never a gyro bias.
MAX_STILL_GYRO = 0.5
#: A window with fewer samples of either stream than this is not judged (not still).
MIN_WINDOW_SAMPLES = 5


@dataclass
class Stillness:
    window_s: float
    starts: np.ndarray  # window start times
    still: np.ndarray  # bool per window
    acce_mean: np.ndarray  # (W, 3)
    gyro_mean: np.ndarray  # (W, 3)
    gyro_weight: np.ndarray  # samples per window
    static_start_s: float  # how long the phone is still from the first window on


def continued_cumsum(x: np.ndarray, last: np.ndarray | None) -> np.ndarray:
    """``np.cumsum`` of the rows of a block, continued from the previous block's last running sum
    ``last`` (one row; None for the first block): the whole array's cumsum, to the bit."""
    if last is None:
        return np.cumsum(x, axis=0)
    return np.cumsum(np.vstack([last, x]), axis=0)[1:]


def window_stats(
    t: np.ndarray, v: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Count, mean and std of ``v`` (N, C) in each window ``[edges[i], edges[i+1])``.

    Rows with a non-finite value are left out (a NaN must not poison every later window).
    """
    v = v.reshape(len(v), -1)
    ok = plausible(v, "finite")
    idx = np.searchsorted(t, edges)
    c_ok = np.concatenate([[0], np.cumsum(ok)])
    counts = c_ok[idx[1:]] - c_ok[idx[:-1]]
    every = bool(ok.all())
    if every and v.flags.c_contiguous:
        ref = v.mean(axis=0)  # what v[ok] (a C-ordered copy) would give, without the copy
    else:
        ref = v[ok].mean(axis=0) if ok.any() else np.zeros(v.shape[1])
    # the running sums of (v - ref) and its square at the edges, a block of rows at a time (each
    # block's sums run on from the last: the whole array's, to the bit)
    cs, cs2 = np.zeros((len(idx), v.shape[1])), np.zeros((len(idx), v.shape[1]))
    carry: tuple[np.ndarray, np.ndarray] | None = None
    for rows in row_blocks(len(v)):
        d = v[rows] - ref
        if not every:
            d[~ok[rows]] = 0.0
        sums = [
            continued_cumsum(x, last)
            for x, last in zip((d, d * d), carry or (None, None), strict=True)
        ]
        at = slice(*np.searchsorted(idx, [rows.start, rows.stop], side="right"))  # in (start, stop]
        cs[at], cs2[at] = (c[idx[at] - rows.start - 1] for c in sums)
        carry = (sums[0][-1:], sums[1][-1:])
    n = np.maximum(counts, 1)[:, None]
    s1 = cs[1:] - cs[:-1]
    s2 = cs2[1:] - cs2[:-1]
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


def find_stillness(
    acce_t: np.ndarray,
    acce: np.ndarray,
    gyro_t: np.ndarray,
    gyro: np.ndarray,
    *,
    window_s: float,
    gyro_std: float,
    acce_std: float,
    min_s: float,
) -> Stillness:
    """Windows of ``window_s`` seconds (times in seconds) where the phone is still.

    Still: the norm of the gyro's per-axis standard deviations under ``gyro_std`` (rad/s), the
    standard deviation of |acce| under ``acce_std`` (m/s^2), in a run of still windows lasting
    ``min_s`` seconds.
    """
    t0 = min(acce_t[0], gyro_t[0])
    t1 = max(acce_t[-1], gyro_t[-1])
    w = window_s
    edges = t0 + w * np.arange(int((t1 - t0) // w) + 2)
    na, a_mean, _ = window_stats(acce_t, acce, edges)
    _, _, an_std = window_stats(acce_t, row_norm(acce), edges)
    ng, g_mean, g_std = window_stats(gyro_t, gyro, edges)
    still = (
        (na >= MIN_WINDOW_SAMPLES)
        & (ng >= MIN_WINDOW_SAMPLES)
        & (an_std[:, 0] < acce_std)
        & (np.linalg.norm(g_std, axis=1) < gyro_std)
        & (np.linalg.norm(g_mean, axis=1) < MAX_STILL_GYRO)
    )
    # a still moment lasts: shorter steady stretches are smooth motion, not rest
    min_run = max(1, int(np.ceil(min_s / w - 1e-9)))
    starts, lengths = runs(still)
    still = np.zeros_like(still)
    for s0, n in zip(starts[lengths >= min_run], lengths[lengths >= min_run], strict=True):
        still[s0 : s0 + n] = True
    moving = np.flatnonzero(~still)
    lead = int(moving[0]) if len(moving) else len(still)
    return Stillness(w, edges[:-1], still, a_mean, g_mean, ng, lead * w)
