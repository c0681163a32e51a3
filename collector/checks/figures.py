"""The figure data of a report: what the checks measured for the plots to draw."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collector.checks.measure import gap_threshold
from collector.core.timing import NS_PER_MS
from collector.model.recipe import CheckSettings

HISTOGRAM_BINS = 80


@dataclass
class IntervalHistogram:
    """One stream's sample intervals, binned on every interval (the figure draws only bins)."""

    counts: np.ndarray
    edges_ms: np.ndarray
    median_ms: float
    nominal_ms: float
    over_gap: int  # intervals longer than the stream's gap threshold


def interval_histogram(
    t_ns: np.ndarray, nominal_hz: float | None, gap_threshold_s: float
) -> IntervalHistogram | None:
    """Histogram of the raw stamps' intervals; longer intervals land in the last bin."""
    if len(t_ns) < 3:
        return None
    d = np.true_divide(np.diff(np.asarray(t_ns, np.int64)), NS_PER_MS)
    over = int(np.count_nonzero(d > gap_threshold_s * 1e3))
    # the intervals are ours and only counted from here on: the order statistics reorder them in
    # place and the clip overwrites them (no copies of a long recording's length)
    med = float(np.median(d, overwrite_input=True))
    nominal = 1e3 / nominal_hz if nominal_hz else med
    hi = max(2.5 * max(med, nominal), float(np.percentile(d, 99.5, overwrite_input=True)), 1e-3)
    counts, edges = np.histogram(np.clip(d, 0, hi, out=d), bins=HISTOGRAM_BINS, range=(0, hi))
    return IntervalHistogram(counts, edges, med, nominal, over)


def interval_histograms(
    stamps: Mapping[str, np.ndarray], rates: Any, cs: CheckSettings
) -> dict[str, IntervalHistogram]:
    """:func:`interval_histogram` of each stream's raw stamps (``rates``: a recipe's [rates])."""
    out = {}
    for name, t_ns in stamps.items():
        hist = interval_histogram(t_ns, getattr(rates, name, None), gap_threshold(name, cs))
        if hist is not None:
            out[name] = hist
    return out


@dataclass
class StreamSpan:
    """A stream's coverage on the report's time axis (seconds from the first IMU sample)."""

    name: str
    start_s: float
    end_s: float
    gaps: np.ndarray  # (k, 2) start_s, length_s
    gap_threshold_s: float
    histogram: IntervalHistogram | None = None  # needs the raw stamps


@dataclass
class Series:
    """What the figures draw, every time axis in seconds from t0: the input's timeline, and the
    figure data the checks returned (each field is one :class:`Outcome` figure key)."""

    spans: list[StreamSpan] = field(default_factory=list)
    segment: tuple[float, float] | None = None  # compiled: this recording's span in the source
    trajectory: dict[str, np.ndarray] | None = None  # t_s, xy, speed, gap_xy (k, 2, 2)
    jumps_xy: np.ndarray | None = None
    xcorr: dict[str, Any] | None = None
    clock_model: dict[str, Any] | None = None  # chunk offsets, the fitted model, segments
    ori_error: dict[str, np.ndarray] | None = None  # t_s, err_deg, fit_deg
    world: dict[str, np.ndarray] | None = None  # t_s, acce (k,3) window means, tilt_deg
    world_up: str = "z"
    world_gyro: dict[str, np.ndarray] | None = None  # gyro_t_s, gyro_imu, gyro_gt (k, 3)
    static_s: float | None = None
