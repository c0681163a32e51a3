"""Timestamps: their unit, their order, repeats, and sub-resolution reconstruction.

All functions work on whole arrays; nothing loops over samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The project's one definition of a second in the int64 nanosecond time base.
NS_PER_S = 1_000_000_000

#: Nanoseconds per millisecond and per microsecond (the same time base).
NS_PER_MS = 1_000_000
NS_PER_US = 1_000

#: Nanoseconds per unit for the units recorders are known to write.
UNIT_NS: dict[str, int] = {"ns": 1, "us": NS_PER_US, "ms": NS_PER_MS, "s": NS_PER_S}

#: A clock whose resolution is at least this fraction of the sampling interval cannot separate
#: jittered neighbours: two real samples land on one stamp (epoch milliseconds at 200-500 Hz).
COARSE_CLOCK_FRACTION = 0.05

#: Rows looked at to decide the timestamp unit.
UNIT_SAMPLE_ROWS = 20_000

#: On a clock fine enough for its rate a stamp is one sample: rows repeating a stamp with other
#: values are a second writer or a corrupted copy, and which row is the sensor's cannot be told.
#: A few are re-delivered events (the first row is kept); past this fraction of the rows the
#: stream is refused, naming its file.
CONFLICTING_STAMP_FRACTION = 0.01

#: Rows per stretch of a stream whose sampling interval is compared with the rest of the
#: stream's (fewer in a short stream, down to :data:`UNIT_BLOCK_MIN_ROWS`): enough that no odd
#: step moves its median.
UNIT_BLOCK_ROWS = 64
UNIT_BLOCK_MIN_ROWS = 8


def find_gaps(t: np.ndarray, max_gap: float) -> np.ndarray:
    """``(k, 2)`` ``[start, length]`` of every step ``t[i] -> t[i + 1]`` longer than ``max_gap``,
    in the unit and dtype of ``t`` (start: the last sample before the gap).

    The one definition of a gap, used where the recording is split and where a check reports it.
    """
    t = np.asarray(t)
    i = np.flatnonzero(np.diff(t) > max_gap) if len(t) >= 2 else np.zeros(0, dtype=np.intp)
    return np.column_stack([t[i], t[i + 1] - t[i]])


def exact_median(x: np.ndarray, *, overwrite: bool = False) -> float:
    """``np.median`` of a non-empty 1-D array without NaNs, bit for bit, from one partition.

    ``np.median`` of floats also partitions at the last element to find NaNs, which costs it
    five times as long on the millions of intervals of an hour at 500 Hz. ``overwrite``:
    partition ``x`` itself (a temporary of the caller's) instead of a copy.
    """
    k = len(x) // 2
    if overwrite:
        x.partition(k)
        part = x
    else:
        part = np.partition(x, k)
    if len(x) % 2:
        return float(part[k])
    return float((np.float64(part[:k].max()) + np.float64(part[k])) / 2)


def median_interval(t: np.ndarray) -> float:
    """Median step between distinct stamps, robust to runs of repeated stamps.

    On a coarse clock most steps can be zero, so the median of raw steps would be zero: a run of
    ``k`` samples sharing a stamp counts as ``k`` steps over the gap to the next distinct stamp.
    """
    t = np.asarray(t)
    if len(t) < 2:
        return float("nan")
    steps = np.diff(t)
    if np.any(steps < 0):
        t = np.sort(t)
        steps = np.diff(t)
    if np.all(steps > 0):
        return exact_median(steps)
    first, counts = _runs(t)
    if len(first) < 2:
        return float("nan")
    per_sample = np.diff(t[first]).astype(np.float64) / counts[:-1]
    return exact_median(np.repeat(per_sample, counts[:-1]))


def _runs(t_sorted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start index and length of each run of equal values in a sorted array."""
    first = np.flatnonzero(np.concatenate([[True], t_sorted[1:] != t_sorted[:-1]]))
    counts = np.diff(np.append(first, len(t_sorted)))
    return first, counts


def detect_unit(t: np.ndarray, nominal_hz: float) -> str:
    """The unit whose reading of the median sampling interval is closest to ``nominal_hz``.

    The magnitude of the stamps says nothing reliable (a boot clock in ns can be ~1e12, like
    epoch ms); the sampling interval does: a 500 Hz stream steps by ~2e6 in ns and ~2 in ms.
    """
    # The units are a factor 1000 apart: the first rows tell the interval well enough.
    return _nearest_unit(median_interval(t[:UNIT_SAMPLE_ROWS]), nominal_hz)


def _nearest_unit(dt: float, nominal_hz: float) -> str:
    """The unit in which a sampling interval of ``dt`` raw units is closest to ``nominal_hz``."""
    if not np.isfinite(dt) or dt <= 0:
        return "ns"
    scores = {
        unit: abs(np.log10(dt * scale * 1e-9 * nominal_hz)) for unit, scale in UNIT_NS.items()
    }
    return min(scores, key=lambda u: scores[u])


@dataclass(frozen=True)
class UnitChange:
    """Where the stamps of a stream change unit, in file order."""

    row: int  # the first row in the other unit (index among the stream's rows)
    stamp: float  # its raw stamp
    rows: int  # rows in that unit (all of them, also any after a change back)
    step: float  # their median step, raw units
    unit: str  # the unit that step reads as at the nominal rate
    before_step: float  # the median step of the rows in the first row's unit
    before_unit: str


def find_unit_change(t: np.ndarray, nominal_hz: float) -> UnitChange | None:
    """Where raw stamps ``t`` (file order) change unit, if they do.

    The unit is a property of the whole file, decided from its sampling interval
    (:func:`detect_unit`). The stamps, sorted, are cut into stretches of
    :data:`UNIT_BLOCK_ROWS`; a stretch is in another unit when its median step reads as another
    power of 1000 than the stream's median step (further than the geometric midpoint, a factor
    10^1.5, between two units) while the ratio of its mean step to its median stays the
    stream's typical one: a gap moves only the mean, bunched stamps only the median, a change
    of unit both by the same factor. Sorting first also finds the rows of two units interleaved
    (two writers of one file). Only the stretches whose steps are mostly that far off are
    ranked (a median of their own): in a file of one unit, none.
    """
    t = np.asarray(t, dtype=np.float64)
    block = min(UNIT_BLOCK_ROWS, (len(t) - 1) // 4)
    if block < UNIT_BLOCK_MIN_ROWS:
        return None
    steps = np.diff(t)
    low = steps.min()
    in_order = low >= 0
    s = t if in_order else np.sort(t)
    if not in_order:
        steps = np.diff(s)
        low = steps.min()
    repeats = low == 0  # sorted: no step is negative
    # Without repeats, no stretch is in another unit when no step lies beyond the midpoints
    # about the typical step: told before the median when the steps span less than the
    # midpoints' ratio (the margin, far above rounding, keeps the result the same).
    high = steps.max()
    if not repeats and high < 0.999 * _UNIT_MIDPOINT * low:
        return None
    positive = steps[steps > 0] if repeats else steps
    if len(positive) < 2:
        return None
    typical = exact_median(positive, overwrite=repeats)  # (a copy of its own, if any)
    if not repeats and typical / _UNIT_MIDPOINT <= low and high <= typical * _UNIT_MIDPOINT:
        return None
    nb = len(steps) // block
    blk = steps[: nb * block].reshape(nb, block)
    count = np.count_nonzero(blk, axis=1) if repeats else np.full(nb, block)
    if repeats:  # a coarser unit's tick can read like the rest's step: told by its mean step
        coarser = _coarser_unit(t, s, steps, blk, count, nominal_hz)
        if coarser is not None:
            return coarser
    below = np.count_nonzero(blk < typical / _UNIT_MIDPOINT, axis=1) - (block - count)
    above = np.count_nonzero(blk > typical * _UNIT_MIDPOINT, axis=1)
    side = np.where(2 * below > count, -1, 0) + np.where(2 * above > count, 1, 0)
    candidates = np.flatnonzero(side)
    if len(candidates) == 0:
        return None
    med, shape = _block_stats(blk[candidates])
    others = np.flatnonzero((side == 0) & (count > 0))
    sample = others[:: max(1, len(others) // 1000)]  # the typical shape, from up to ~1000
    rest_med, rest_shape = _block_stats(blk[sample])
    typical_shape = float(np.median(rest_shape)) if len(sample) else 1.0
    moved = np.abs(np.log10(shape / typical_shape)) <= np.log10(_UNIT_MIDPOINT)
    other = np.zeros(nb, dtype=bool)
    other[candidates[moved]] = True
    if not other.any():
        return None
    f = int(np.argmax(other))
    stretch = other & (side == side[f])
    g = f + (int(np.argmin(stretch[f:])) if not stretch[f:].all() else nb - f)
    block_med = np.zeros(nb)
    block_med[candidates] = med
    stretch_step = float(np.median(block_med[f:g]))
    rest_step = float(np.median(rest_med)) if len(sample) else typical
    return _change(t, s, steps, block, f, g, stretch_step, rest_step, nominal_hz)


#: Fewest blocks in a row, and distinct stamps among them, that make a stretch of a coarser
#: unit (see :func:`_coarser_unit`): a batch of rows delivered at one stamp is shorter, and
#: has no ticks of its own.
COARSER_UNIT_MIN_BLOCKS = 4
COARSER_UNIT_MIN_TICKS = 2


def _coarser_unit(
    t: np.ndarray,
    s: np.ndarray,
    steps: np.ndarray,
    blk: np.ndarray,
    count: np.ndarray,
    nominal_hz: float,
) -> UnitChange | None:
    """A stretch whose stamps are in a unit 1000 times coarser than the rest's and repeat
    (epoch seconds after epoch milliseconds: many rows a second). Its few positive steps are
    its clock's tick, which can read like the rest's step; what gives it away is its mean step
    (span over rows), a power of 1000 below that of the stretches whose steps mostly advance.
    A file of one coarse unit throughout has no such stretches to compare with; a batch of rows
    at one stamp is caught up by the step after it, and does not tick.
    """
    block = blk.shape[1]
    mean = blk.sum(axis=1) / block
    advancing = 2 * count > block
    if not advancing.any() or advancing.all():
        return None
    rest_step = float(np.median(mean[advancing]))
    low = ~advancing & (mean < rest_step / _UNIT_MIDPOINT)
    # Runs of low blocks: [starts, ends) over block indices.
    edges = np.diff(np.concatenate([[0], low.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    cum = np.concatenate([[0], np.cumsum(count)])
    ticks = cum[ends] - cum[starts]
    span = s[ends * block] - s[starts * block]
    rows = (ends - starts) * block
    ok = (
        (ends - starts >= COARSER_UNIT_MIN_BLOCKS)
        & (ticks >= COARSER_UNIT_MIN_TICKS)
        & (span < rows * rest_step / _UNIT_MIDPOINT)
    )
    if not ok.any():
        return None
    k = int(np.argmax(ok))
    f, g = int(starts[k]), int(ends[k])
    stretch_step = float(span[k] / rows[k])
    return _change(t, s, steps, block, f, g, stretch_step, rest_step, nominal_hz)


def _change(
    t: np.ndarray,
    s: np.ndarray,
    steps: np.ndarray,
    block: int,
    f: int,
    g: int,
    stretch_step: float,
    rest_step: float,
    nominal_hz: float,
) -> UnitChange:
    """The change for the stretch of blocks ``f`` to ``g`` (of sorted stamps ``s``) whose
    median step is ``stretch_step`` against the rest's ``rest_step``."""
    nb = len(steps) // block
    # The stretch's ends, to the row: the largest step about each of its block boundaries.
    lo = 0 if f == 0 else _largest_step(steps, (f - 1) * block, (f + 1) * block) + 1
    hi = len(s) if g == nb else _largest_step(steps, (g - 1) * block, (g + 1) * block) + 1
    inside = (t >= s[lo]) & (t <= s[max(hi, lo + 1) - 1])
    if inside[0]:  # the file begins in the stretch's unit: the change is to the rest's
        inside = ~inside
        stretch_step, rest_step = rest_step, stretch_step
    row = int(np.argmax(inside))
    return UnitChange(
        row=row,
        stamp=float(t[row]),
        rows=int(np.count_nonzero(inside)),
        step=stretch_step,
        unit=_nearest_unit(stretch_step, nominal_hz),
        before_step=rest_step,
        before_unit=_nearest_unit(rest_step, nominal_hz),
    )


#: Two steps read as different units when further apart than this factor: the geometric
#: midpoint between units 1000 apart (what the nearest-unit rule of :func:`detect_unit` is).
_UNIT_MIDPOINT = 10**1.5


def _block_stats(blk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each row's (of steps) median positive step and ratio of its mean step to that."""
    positive = blk > 0
    count = np.maximum(positive.sum(axis=1), 1)
    ranked = np.sort(np.where(positive, blk, np.inf), axis=1)
    med = np.take_along_axis(ranked, ((count - 1) // 2)[:, None], axis=1)[:, 0]
    return med, blk.sum(axis=1) / blk.shape[1] / med


def _largest_step(steps: np.ndarray, a: int, b: int) -> int:
    """Index of the largest of ``steps[a:b]``."""
    return a + int(np.argmax(steps[a:b]))


def representable(t_int: np.ndarray, unit: str) -> np.ndarray:
    """Stamps that fit int64 nanoseconds (with room for differences) once in ``unit``."""
    limit = np.iinfo(np.int64).max // 4 // UNIT_NS[unit]
    t = np.asarray(t_int, dtype=np.int64)
    return (t > -limit) & (t < limit)  # not np.abs: it leaves the int64 minimum negative


def all_representable(t_int: np.ndarray, unit: str) -> bool:
    """Whether every stamp is :func:`representable`, judged by the extremes (no full-length
    mask)."""
    return len(t_int) == 0 or bool(representable(np.array([t_int.min(), t_int.max()]), unit).all())


def to_ns(
    t_int: np.ndarray, t_frac_e9: np.ndarray | None, unit: str, *, overwrite: bool = False
) -> np.ndarray:
    """Exact conversion of raw (integer part, fraction * 1e9 or ``None``) stamps to int64
    nanoseconds; ``overwrite``: the result may take ``t_int``'s memory (a writeable int64 array).

    The stamps must be :func:`representable` in ``unit``.
    """
    scale = UNIT_NS[unit]
    if overwrite and t_int.dtype == np.int64 and t_int.flags.writeable:
        t_ns = t_int
        if scale != 1:
            t_ns *= scale
    else:
        t_ns = np.asarray(t_int, dtype=np.int64) * scale
    if t_frac_e9 is not None and np.any(t_frac_e9):
        t_ns = t_ns + (np.asarray(t_frac_e9, dtype=np.int64) * scale) // NS_PER_S
    return t_ns


@dataclass
class CleanedTimes:
    order: np.ndarray | None  # indices into the input rows, in output order (None: all, as given)
    t_ns: np.ndarray  # int64, strictly increasing
    reordered: int  # backward steps found in the input
    duplicate: int  # exact repeats of a row (stamp and values)
    duplicate_timestamp: int  # repeated stamp with other values, on a fine clock
    clock_resolution_ns: int
    coarse_clock: bool
    reconstructed: int  # samples whose stamp was reconstructed below the clock resolution
    median_step_ns: float | None  # median of np.diff(t_ns) when found on the way, else None
    steps_ns: np.ndarray | None = None  # np.diff(t_ns) when found on the way, else None


def clean_times(t_ns: np.ndarray, values: np.ndarray, unit_ns: int = 1) -> CleanedTimes:
    """Sort stably, drop exact duplicates, then resolve repeated stamps.

    On a fine clock a repeated stamp is a duplicate delivery, or contamination (see
    :data:`CONFLICTING_STAMP_FRACTION`): the first row is kept. On a coarse clock (see
    :data:`COARSE_CLOCK_FRACTION`; judged by the clock's tick, never by how many stamps repeat)
    every row is a real sample, and the samples sharing a stamp are spread at the local
    sampling interval, never past the next distinct stamp. ``unit_ns`` is the tick of the raw
    stamps (1e6 for ms).
    """
    n = len(t_ns)
    steps = np.diff(t_ns)
    order: np.ndarray | None = None  # None: the input's rows, all of them, as given
    t = t_ns
    reordered = duplicate = 0
    if n >= 2 and steps.min() <= 0:  # something to sort or drop
        reordered = int(np.count_nonzero(steps < 0))
        if reordered:
            order = np.argsort(t_ns, kind="stable")
            t = t_ns[order]
            steps = np.diff(t)
        same = np.concatenate([[False], steps == 0])
        if same.any():
            exact = _exact_repeats(t, values, order, same)
            duplicate = int(np.count_nonzero(exact))
            if duplicate:
                keep = ~exact
                order = np.flatnonzero(keep) if order is None else order[keep]
                t = t[keep]
                steps = np.diff(t)
    if len(t) >= 2 and steps.min() > 0:  # in order, every stamp distinct: what recorders write
        interval = exact_median(steps)
        resolution = clock_resolution(t, interval, unit_ns, steps=steps)
        return CleanedTimes(
            order=order,
            t_ns=t,
            reordered=reordered,
            duplicate=duplicate,
            duplicate_timestamp=0,
            clock_resolution_ns=resolution,
            coarse_clock=bool(
                np.isfinite(interval) and resolution >= COARSE_CLOCK_FRACTION * interval
            ),
            reconstructed=0,
            median_step_ns=interval,
            steps_ns=steps,
        )

    # Repeated stamps with other values (or fewer than two stamps).
    same = np.concatenate([[False], t[1:] == t[:-1]]) if len(t) > 1 else np.zeros(len(t), bool)
    n_same = int(np.count_nonzero(same))
    # Whether the clock is coarse is told by its tick against the step between distinct stamps,
    # never by how many stamps repeat: rows repeated at one instant would halve the run-aware
    # interval and call a fine clock coarse.
    distinct = np.diff(t[~same]) if n_same else np.diff(t)
    step = exact_median(distinct) if len(distinct) else float("nan")
    resolution = clock_resolution(t, step, unit_ns, steps=distinct)
    coarse = bool(np.isfinite(step) and resolution >= COARSE_CLOCK_FRACTION * step)
    median_step = None
    if not n_same:  # fewer than two stamps
        t_out = t
        dup_ts = 0
        reconstructed = 0
        median_step = step  # NaN: no two stamps
    elif coarse:
        t_out = _spread_repeats(t, median_interval(t))
        dup_ts = 0
        reconstructed = n_same
    else:
        order = np.flatnonzero(~same) if order is None else order[~same]
        t_out = t[~same]
        dup_ts = n_same
        reconstructed = 0
    return CleanedTimes(
        order=order,
        t_ns=t_out,
        reordered=reordered,
        duplicate=duplicate,
        duplicate_timestamp=dup_ts,
        clock_resolution_ns=resolution,
        coarse_clock=coarse,
        reconstructed=reconstructed,
        median_step_ns=median_step,
    )


def clock_resolution(
    t: np.ndarray, interval: float, unit_ns: int, *, steps: np.ndarray | None = None
) -> int:
    """The smallest step the clock can express, in ns.

    The common divisor of all steps reveals a clock tick (1 ms for epoch milliseconds, 1 us for a
    microsecond clock written in ns) unless sampling is so regular that every step is the sampling
    interval itself; then only the unit's tick is known. ``steps``: ``np.diff(t)``, all
    positive, when the caller has it.
    """
    if steps is None:
        steps = np.diff(t)
        steps = steps[steps > 0]
    if len(steps) == 0:
        return unit_ns
    gcd = _common_divisor(steps)
    return unit_ns if gcd >= 0.5 * interval else gcd


def _common_divisor(steps: np.ndarray) -> int:
    """``np.gcd.reduce`` of positive integers, from a head and the rest's remainders by its
    divisor: gcd(g, s) = gcd(g, s mod g), and a fine clock's head already gives 1."""
    head = 4096
    gcd = int(np.gcd.reduce(steps[:head]))
    if gcd > 1 and len(steps) > head:
        rest = steps[head:] % gcd
        rest = rest[rest != 0]
        if len(rest):
            gcd = int(np.gcd(gcd, np.gcd.reduce(rest)))
    return gcd


def _exact_repeats(
    t: np.ndarray, values: np.ndarray, order: np.ndarray | None, same: np.ndarray
) -> np.ndarray:
    """Rows (of time-sorted ``t``) equal in stamp and values to an earlier row; ``values`` are the
    input's rows, ``order`` the sort (None: in order). Only the rows sharing a stamp are read."""
    n = len(t)
    in_group = same.copy()
    in_group[:-1] |= same[1:]
    idx = np.flatnonzero(in_group)
    v = values[idx if order is None else order[idx]]
    keys = [v[:, k] for k in range(v.shape[1] - 1, -1, -1)]
    sub = np.lexsort([idx, *keys, t[idx]])  # equal rows end up adjacent, earliest first
    srt, v, ts = idx[sub], v[sub], t[idx[sub]]
    equal_prev = np.concatenate([[False], (ts[1:] == ts[:-1]) & np.all(v[1:] == v[:-1], axis=1)])
    exact = np.zeros(n, dtype=bool)
    exact[srt[equal_prev]] = True
    return exact


def _spread_repeats(t: np.ndarray, interval: float) -> np.ndarray:
    """Reconstruct stamps for runs of samples that share a coarse stamp.

    The k-th sample of a run at stamp T gets ``T + k * step``, with ``step`` the local sampling
    interval: the run's share of the time to the next distinct stamp, capped at the median
    interval so a run before a real gap is not stretched across it.
    """
    first, counts = _runs(t)
    next_gap = np.append(np.diff(t[first]).astype(np.float64), interval * counts[-1])
    step = np.minimum(next_gap / counts, interval)
    run = np.repeat(np.arange(len(first)), counts)
    k = np.arange(len(t)) - first[run]
    return (t + np.round(k * step[run])).astype(np.int64)


@dataclass
class TimingStats:
    start_ns: int
    end_ns: int
    duration_s: float
    rate_hz: float
    jitter_ms: float
    longest_gap_s: float


def timing_stats(
    t_ns: np.ndarray, median_step: float | None = None, *, steps: np.ndarray | None = None
) -> TimingStats:
    """Span, measured rate (median interval) and jitter (std of the interval about its median).

    ``median_step``: the median of ``np.diff(t_ns)`` when the caller has it already; ``steps``:
    ``np.diff(t_ns)`` itself.
    """
    if len(t_ns) < 2:
        start = int(t_ns[0]) if len(t_ns) else 0
        return TimingStats(start, start, 0.0, 0.0, 0.0, 0.0)
    dt = (np.diff(t_ns) if steps is None else steps).astype(np.float64)
    med = exact_median(dt) if median_step is None else median_step
    longest = float(dt.max())
    np.subtract(dt, med, out=dt)  # dt's own memory: the absolute deviations
    mad = exact_median(np.abs(dt, out=dt), overwrite=True)
    return TimingStats(
        start_ns=int(t_ns[0]),
        end_ns=int(t_ns[-1]),
        duration_s=float(t_ns[-1] - t_ns[0]) / NS_PER_S,
        rate_hz=NS_PER_S / med if med > 0 else 0.0,
        jitter_ms=1.4826 * mad / NS_PER_MS,
        longest_gap_s=longest / NS_PER_S,
    )
