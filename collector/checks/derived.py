"""What the checks derive from their subject once and share: the IMU's stillness and arrays,
the ground-truth track and its speed, and the pose streams timed by one clock.

:mod:`collector.checks.subjects` builds these; the theme modules read them. Nothing
here is a check, so this module imports no check module.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from collector.core.blocks import row_blocks
from collector.core.quat import row_norm
from collector.core.timing import find_gaps
from collector.model.diagnostics import SplitPoint
from collector.model.manifest import StreamManifest
from collector.model.recipe import CheckSettings
from collector.model.streams import POSE_STREAMS
from collector.sync.stillness import Stillness

SPEED_BASELINE_S = 1.0


@dataclass(frozen=True)
class ImuData:
    """What the IMU checks read: the stillness of acce and gyro and the arrays themselves."""

    still: Stillness
    acce: np.ndarray
    gyro: np.ndarray
    gyro_name: str
    info_bias: Sequence[float] | None = None  # info.json's imu_init_gyro_bias
    late_start: str | None = None  # why a still start cannot be expected (a later segment)


def speed_series(t_s: np.ndarray, pos: np.ndarray, gap_s: float, baseline_s: float) -> np.ndarray:
    """Speed (m/s) at each sample over a centred ``baseline_s``, never across a gap.

    :data:`~collector.core.blocks.BLOCK_ROWS` samples at a time (each one's speed reads only its
    stretch's ends and the positions interpolated around it)."""
    n = len(t_s)
    if n < 2:
        return np.full(n, np.nan)
    breaks = np.flatnonzero(np.diff(t_s) > gap_s) + 1  # the first sample after each gap
    firsts = np.concatenate([[0], breaks])  # each stretch's first and last sample
    lasts = np.concatenate([breaks - 1, [n - 1]])
    columns = [np.ascontiguousarray(pos[:, k]) for k in range(pos.shape[1])]  # read per block
    speed = np.empty(n)
    for rows in row_blocks(n):
        stretch = np.searchsorted(breaks, np.arange(rows.start, rows.stop), side="right")
        t = t_s[rows]
        lo = np.maximum(t - baseline_s / 2, t_s[firsts[stretch]])
        hi = np.minimum(t + baseline_s / 2, t_s[lasts[stretch]])
        p_lo = np.column_stack([np.interp(lo, t_s, c) for c in columns])
        p_hi = np.column_stack([np.interp(hi, t_s, c) for c in columns])
        span = hi - lo
        with np.errstate(invalid="ignore", divide="ignore"):
            block = row_norm(p_hi - p_lo) / span
        block[span < 0.5 * baseline_s] = np.nan
        speed[rows] = block
    return speed


def to_z_up(v: np.ndarray, up: str) -> np.ndarray:
    """World vectors of a pose world whose up axis is ``up`` in the Z-up world: ARCore's Y-up
    axes turn (x, -z, y), the rotation the sync stage applies for a +Y up."""
    if up == "y":
        return np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])
    return v


def horizontal(pos: np.ndarray, up: str) -> np.ndarray:
    """Top-view coordinates: the first two of the Z-up world."""
    return to_z_up(pos, up)[:, :2]


@dataclass(frozen=True)
class Track:
    """Ground-truth positions ``pos`` at ``t_s`` (seconds from t0) in a world whose up axis is
    ``up``, with the IMU's span and the tracking gaps sync split out of the segments."""

    name: str
    t_s: np.ndarray
    pos: np.ndarray
    up: str
    imu_span: tuple[float, float]
    cs: CheckSettings
    split_gaps: Sequence[SplitPoint] = ()

    @cached_property
    def gaps(self) -> np.ndarray:
        return find_gaps(self.t_s, self.cs.pose_gap_warn_s)

    @cached_property
    def xy(self) -> np.ndarray:
        return horizontal(self.pos, self.up)

    @cached_property
    def speed(self) -> np.ndarray:
        """Horizontal speed over :data:`SPEED_BASELINE_S`, never across a gap."""
        return speed_series(self.t_s, self.xy, self.cs.pose_gap_warn_s, SPEED_BASELINE_S)


def shared_pose_clocks(streams: Mapping[str, StreamManifest]) -> dict[str, list[str]]:
    """Pose streams written from the same tracked frames (same first and last stamp, same rate),
    as ``{judged stream: [streams sharing its clock]}``; a stream in no group judges itself.

    ARCore writes ``pose``, ``pose_sensor`` and ``pose_display`` for each camera frame: their
    timing is one measurement, judged once on the first of :data:`POSE_STREAMS` present.
    """
    groups: dict[str, list[str]] = {}
    for name in (p for p in POSE_STREAMS if p in streams):
        s = streams[name]
        head = next(
            (
                h
                for h in groups
                if streams[h].start_ns == s.start_ns
                and streams[h].end_ns == s.end_ns
                and abs(streams[h].rate_hz / max(s.rate_hz, 1e-9) - 1) < 1e-3
            ),
            None,
        )
        if head is None:
            groups[name] = []
        else:
            groups[head].append(name)
    return groups
