"""Clock offset between the pose clock and the IMU clock, estimated from the data.

The offset is ``d = t_pose_clock - t_imu_clock`` for the same instant (positive when pose stamps
run ahead): a pose stamped ``t`` happened at ``t - d`` on the IMU clock.

Method. Both sides are reduced to the same quantity, the magnitude of the *mean* angular velocity
over short windows (frame-free, so it also works for a camera pose before its rotation to the IMU
is known):

* ground truth: windows of ~:data:`WINDOW_S` between pose ``i`` and pose ``i + k``, the rotation
  angle of ``conj(q_i) * q_{i+k}`` over the window length;
* IMU: the same windows shifted by ``-d``, the gyro's exact mean over them from its cumulative
  (trapezoid) integral.

A coarse search evaluates the masked normalised cross-correlation of the two signals on a
:data:`GRID_HZ` grid for every lag in ``+-search_s`` (FFT). Both signals are high-passed first
(their moving mean over :data:`HIGHPASS_S` removed): slow turns and a steady hand otherwise make
a main lobe wider than the search range. The refinement minimises the vector misfit of the body
rates as a *continuous* function of ``d`` (bounded Brent) around the coarse peak, so the estimate
is not tied to any sample grid.

Confidence comes from the data, not from the curve's shape. The same estimate is made on
independent chunks of the recording (:data:`MIN_CHUNK_S`-:data:`MAX_CHUNK_S` s, refined on
:data:`REFINE_WINDOW_S` windows; chunks too still or too short are skipped). A robust line
``offset(t) = d0 + drift * (t - t_ref)`` is fitted through the chunk estimates; the drift is
applied only when significant (over :data:`MIN_DRIFT` and :data:`DRIFT_SIGMAS` standard errors,
and explaining the chunks' spread, :data:`DRIFT_SCATTER_RATIO`), else a constant, the mean of
the agreeing chunks (the whole recording's estimate gives the rotation and bias they hold, and
the coarse peak). Its standard error is the spread of the agreeing chunks. The estimate is
reliable when at least :data:`MIN_AGREEING_CHUNKS` chunks, and :data:`MIN_AGREE_FRACTION` of
those estimated, agree within :data:`AGREE_S`, and the truth is within
:data:`MAX_MODEL_ERROR_S` of the applied model
all along the walk at :data:`BOUND_SIGMAS` (:func:`_model_error_bound`). That bound takes the
truth to be a line with a drift prior of :data:`DRIFT_PRIOR_SIGMA` (1 ms/min): the IMU and the
camera of one phone share an oscillator, and two devices or a slewed delivery clock drift by a
few ms/min at most (3 ms/min, the simulator's drifting walks, is three sigma), which a walk of a
few minutes measures from its own data. A short walk is thus not refused for a drift it is too
short to suffer from, and a constant applied to a slow walk whose chunks cannot rule out a drift
is refused.

Nothing is made up when the model is not reliable. When the correlation and the refinement ran,
the data's own estimate is the model (method ``xcorr_unreliable``, ``reliable`` False, its
standard error and drift under the same rules as a reliable model): the files are aligned at
what the data say and the ``clock_offset`` check fails. Too little rotation or data, constant
signals, a peak at the edge of (or beyond) the search range, or chunks that do not back the
whole walk's number (none, or fewer than :data:`MIN_AGREE_FRACTION` of those estimated, agree:
an offset beyond the search correlates at some lag inside it) give no estimate at all (method
``none``, ``estimate_ns`` None): the sync stage then writes no dataset
(:class:`~collector.errors.ClockOffsetError`) unless ``--time-offset`` gives the offset.

Two cores. On a walk of :data:`PARALLEL_MIN_S` or longer a forked child process
(:mod:`collector.forked`) computes the whole recording's curve and refinement while the chunks'
curves, which need nothing of it, are computed here; then a second child refines half the
chunks (in the whole recording's fit) beside the other half here. The figures are the same to
the bit wherever they are computed; a child that fails is replaced by the same work done here.

Sign convention against Kalibr: Kalibr's ``timeshift_cam_imu`` satisfies
``t_imu = t_cam + shift``; here ``t_imu = t_pose - d``, so Kalibr's shift is ``-d``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy import fft as sfft
from scipy.optimize import minimize_scalar

from collector import forked, quat
from collector.blocks import row_blocks
from collector.errors import SyncError
from collector.sync import rotations
from collector.sync.models import ClockMethodName
from collector.timing import NS_PER_MS, NS_PER_S, exact_median

#: Ground-truth angular velocity is taken over windows of about this length (noise averaging)
#: for the coarse correlation ...
WINDOW_S = 0.1
#: and the whole recording's refinement; the chunks' refinement compares the rotation over
#: longer windows: the pose's orientation noise enters a window's mean rate as 1 / length, while
#: a slow turn changes the rate across a window in proportion to its length. On simulated slow
#: walks chunk errors against the truth drop from 1.55 to 0.70 ms RMS going from 0.1 to 0.4 s
#: (0.22-0.23 ms on brisk ones either way); the whole recording keeps 0.1 s, whose mean rate
#: has no coning error on brisk turns (0.1 ms less bias on the accuracy walks).
REFINE_WINDOW_S = 0.4
#: Coarse correlation grid rate.
GRID_HZ = 200.0
#: Pose pairs further apart than this many median pose intervals span a gap and are not used.
WINDOW_GAP_FACTOR = 1.5
#: Less valid ground-truth data than this gives no estimate.
MIN_DATA_S = 5.0
#: Standard deviation of the ground-truth angular speed (rad/s) below which rotation is too weak.
MIN_ROTATION_STD = 0.05
#: The correlation is also evaluated this many times further out than the search range: a
#: higher peak out there means the true offset lies beyond the search.
OUTER_FACTOR = 2.0
#: A correlation this much higher beyond the search range than inside it moves the verdict out.
MIN_PEAK_MARGIN = 0.05
#: Length of the moving mean removed from both angular speeds before correlating (s).
HIGHPASS_S = 1.0
#: Chunk length: the span divided by TARGET_CHUNKS, within these bounds (s).
MIN_CHUNK_S = 3.0
MAX_CHUNK_S = 15.0
TARGET_CHUNKS = 8
#: A chunk whose valid windows cover less than this fraction of it is skipped (too short).
MIN_CHUNK_COVERAGE = 0.6
#: A chunk estimate within this of the clock model agrees with it (s).
AGREE_S = 3e-3
#: Reliable needs this many agreeing chunks and this fraction of the estimated ones ...
MIN_AGREEING_CHUNKS = 3
MIN_AGREE_FRACTION = 0.6
#: ... and the truth within this of the applied model at BOUND_SIGMAS all along the walk.
MAX_MODEL_ERROR_S = 1e-3
BOUND_SIGMAS = 1.96
#: Prior on the drift between the two clocks (s per s, 1 ms/min = 17 ppm): a 3 ms/min drift
#: (two devices, delivery stamps on an NTP-slewed clock) is three of these.
DRIFT_PRIOR_SIGMA = 1.0e-3 / 60
#: Chunk scatter is taken to be at least this (s): three chunks may agree by luck.
MIN_CHUNK_SCATTER_S = 0.1e-3
#: Drift (s per s) is applied when over this (0.5 ms/min) and over DRIFT_SIGMAS stderr.
MIN_DRIFT = 0.5e-3 / 60
DRIFT_SIGMAS = 3.0
#: ... and when the chunks' robust spread about a constant is this many times that about the line.
DRIFT_SCATTER_RATIO = 2.0
#: Fewer distinct timestamps than this in the gyro or the pose stream cannot define rates.
MIN_DISTINCT_STAMPS = 10
#: The refinement uses at most this many windows, evenly spread (an hour at 30 Hz has 108 000;
#: 3 minutes already pin the offset to a few hundredths of a millisecond).
MAX_REFINE_WINDOWS = 20_000
#: The refinement follows the misfit at most this far from the coarse correlation peak (s).
REFINE_REACH_S = 0.03
#: Refinement tolerance, seconds.
REFINE_TOLERANCE_S = 2e-6
#: The coarse grid reads the whole gyro this many grid points at a time, each block through a
#: :meth:`GyroIntegral.part` (a short search and steps computed once, instead of a search of the
#: whole hour's stamps per point; the same figures).
GRID_BLOCK = 32_768
#: Walks at least this long (s) are estimated on two cores (see the module docstring): a child
#: costs 30-40 ms of CPU (its start, its copied pages, its exit) and a hand-over each way, which
#: a 5-minute walk (0.2-0.3 s of work) does not repay on a busy machine.
PARALLEL_MIN_S = 600.0
#: A child that has not answered by then is given up and its work done here (s).
FORK_TIMEOUT_S = 120.0

ChunkStatus = Literal["agrees", "disagrees", "too_still", "too_short", "edge"]


@dataclass
class RateFit:
    """``w_gt ~ rotation @ (gyro - bias)``: the ground-truth frame seen from the IMU, the bias."""

    rotation: np.ndarray  # (3, 3), IMU-frame vectors into the ground-truth body frame
    bias: np.ndarray  # (3,), rad/s
    rms: float  # rad/s, RMS vector misfit
    windows: int


@dataclass
class ChunkEstimate:
    """The offset estimated on one chunk alone."""

    t_ns: int  # chunk centre (IMU clock, absolute once the model is known)
    span_s: float
    status: ChunkStatus
    offset_s: float | None = None
    peak: float = float("nan")
    rotation_std: float = float("nan")


@dataclass
class OffsetEstimate:
    """The clock model: ``t_pose - t_imu = offset + drift * (t_pose - reference_ns)``."""

    offset_ns: int  # at reference_ns: the data's estimate (meaningless when method is none)
    method: ClockMethodName  # xcorr, xcorr_unreliable, or none (no estimate)
    confidence: float
    reliable: bool
    note: str = ""
    reference_ns: int = 0  # pose-clock stamp where offset_ns holds (the gyro's first stamp)
    stderr_s: float = float("nan")
    drift: float = 0.0  # s per s, fitted (applied only when drift_applied)
    drift_stderr: float = float("nan")
    drift_applied: bool = False
    chunks: list[ChunkEstimate] = field(default_factory=list)
    chunks_used: int = 0
    chunks_agreeing: int = 0
    lags_s: list[float] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    peak: float = float("nan")
    second_peak: float = float("nan")
    fit: RateFit | None = None  # rotation and gyro bias at the chosen offset
    rotation_std: float = float("nan")
    estimate_ns: int | None = None  # what the data said, even when not used

    @property
    def offset_s(self) -> float:
        return self.offset_ns / NS_PER_S

    @property
    def applied_drift(self) -> float:
        return self.drift if self.drift_applied else 0.0


@dataclass
class RateWindows:
    """Mean body angular velocity of the ground truth over pose windows ``[a, b]`` (pose clock)."""

    a_ns: np.ndarray
    b_ns: np.ndarray
    w: np.ndarray  # (M, 3), rad/s, in the pose's own frame

    def __len__(self) -> int:
        return len(self.a_ns)


def pose_rate_windows(t_ns: np.ndarray, q: np.ndarray, window_s: float = WINDOW_S) -> RateWindows:
    """Windows ``(i, i + k)`` of ``k`` poses spanning about ``window_s``; none across gaps."""
    if len(t_ns) < 3:
        z = np.zeros(0, dtype=np.int64)
        return RateWindows(z, z, np.zeros((0, 3)))
    dt_med = exact_median(np.diff(t_ns))
    k = max(1, round(window_s * NS_PER_S / dt_med))
    k = min(k, len(t_ns) - 1)
    a, b = t_ns[:-k], t_ns[k:]
    ok = (b - a) <= WINDOW_GAP_FACTOR * k * dt_med
    q = quat.unflip(quat.normalize(q))
    dt_s = (b[ok] - a[ok]).astype(np.float64) / NS_PER_S
    w = quat.mean_angular_velocity(q[:-k][ok], q[k:][ok], dt_s, "body")
    return RateWindows(a[ok], b[ok], w)


class GyroIntegral:
    """Cumulative trapezoid integral of a gyro: exact means over arbitrary windows."""

    def __init__(self, t_ns: np.ndarray, w: np.ndarray, max_gap_s: float) -> None:
        self.ref_ns = int(t_ns[0])
        self.t = (t_ns - self.ref_ns).astype(np.float64) / NS_PER_S
        dt = np.diff(self.t)
        # 0.5 * (w[1:] + w[:-1]) * dt, summed up in the integral's own buffer
        self.g = np.zeros((len(self.t), 3))
        inc = self.g[1:]
        np.add(w[1:], w[:-1], out=inc)
        inc *= 0.5
        inc *= dt[:, None]
        np.cumsum(inc, axis=0, out=inc)
        big = np.flatnonzero(dt > max_gap_s)
        self.gap_a = self.t[big]
        self.gap_b = self.t[big + 1]
        self.start, self.end = float(self.t[0]), float(self.t[-1])
        #: steps of ``t`` and ``g``, kept by a :meth:`part` only (small there)
        self.dt: np.ndarray | None = None
        self.dg: np.ndarray | None = None
        self.whole = self

    def part(self, lo: float, hi: float) -> GyroIntegral:
        """The same integral restricted to the samples around ``[lo, hi]`` (relative seconds).

        Its :meth:`at` and :meth:`mean` give bit-identical results for times in ``[lo, hi]``
        (and hand other times to the whole integral) at a fraction of the cost: the search runs
        over a few thousand samples and the steps are computed once; :meth:`covered` still
        judges against the whole gyro.
        """
        i0 = max(0, int(np.searchsorted(self.t, lo, side="right")) - 2)
        i1 = min(len(self.t), int(np.searchsorted(self.t, hi, side="right")) + 2)
        part = copy.copy(self)
        part.t, part.g = self.t[i0:i1], self.g[i0:i1]
        part.dt, part.dg = np.diff(part.t), np.diff(part.g, axis=0)
        return part

    def rel_s(self, t_ns: np.ndarray) -> np.ndarray:
        return (np.asarray(t_ns) - self.ref_ns).astype(np.float64) / NS_PER_S

    def covered(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Windows (relative seconds) inside the gyro span and clear of its gaps."""
        ok = (a >= self.start) & (b <= self.end)
        if len(self.gap_a):
            # a window touches gap j when a < gap_b[j] and b > gap_a[j]
            j = np.searchsorted(self.gap_a, b, side="left")  # gaps starting before b
            jb = np.clip(j - 1, 0, len(self.gap_a) - 1)
            hit = (j > 0) & (self.gap_b[jb] > a)
            ok &= ~hit
        return ok

    def between(self, i: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The integral at ``t``, interpolated between its samples ``i`` and ``i + 1``."""
        t0 = self.t.take(i)
        u = (t - t0) / (self.t.take(i + 1) - t0)
        g0 = self.g.take(i, axis=0)
        return g0 + (self.g.take(i + 1, axis=0) - g0) * u[:, None]

    def at(self, t: np.ndarray) -> np.ndarray:
        if self.dg is None or self.dt is None:
            i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
            return self.between(i, t)
        if len(t) and (t.min() < self.t[1] or t.max() >= self.t[-2]):
            return self.whole.at(t)  # outside the part, where the whole's ends decide
        i = np.searchsorted(self.t, t, side="right") - 1
        np.clip(i, 0, len(self.t) - 2, out=i)
        u = (t - self.t.take(i)) / self.dt.take(i)
        g = self.g.take(i, axis=0)
        g += self.dg.take(i, axis=0) * u[:, None]
        return g

    def mean(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        if self.dg is None:
            return (self.at(b) - self.at(a)) / (b - a)[:, None]
        g = self.at(np.concatenate([b, a]))  # one search for both ends
        return (g[: len(b)] - g[len(b) :]) / (b - a)[:, None]

    def shifted(self, a: np.ndarray, b: np.ndarray, lo: float, hi: float) -> ShiftedMeans:
        """:meth:`mean` of the windows ``[a - x, b - x]`` for any ``x`` in ``[lo, hi]``, through
        :class:`ShiftedMeans` (bit-identical; a few comparisons instead of a search per call).

        A part serves when every end read lies inside it (where it gives the whole's figures),
        else the whole integral does."""
        ends = np.concatenate([b, a])
        inside = self.dg is not None and len(ends) and ends.min() - hi >= self.t[1]
        inside = inside and ends.max() - lo < self.t[-2]
        return ShiftedMeans(self if inside else self.whole, ends, lo, hi)

    def mean_sorted(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """:meth:`mean` of many windows sorted by time, :data:`GRID_BLOCK` at a time through
        parts (bit-identical: a part reads the same samples the same way)."""
        if self.dg is not None or len(a) <= GRID_BLOCK:
            return self.mean(a, b)
        out = np.empty((len(a), 3))
        for block in row_blocks(len(a), GRID_BLOCK):
            ab, bb = a[block], b[block]
            out[block] = self.part(float(ab[0]), float(bb[-1])).mean(ab, bb)
        return out


class ShiftedMeans:
    """Gyro means over fixed windows shifted by an offset ``x`` that stays within ``[lo, hi]``.

    A window end ``e`` is read at ``e - x``, whose sample lies between the ones found at
    ``e - hi`` and at ``e - lo``: those few samples' stamps are gathered once, and each offset
    counts how many of them it passes instead of searching the whole gyro. The means are the
    whole integral's to the bit (the same samples, the same arithmetic); an offset outside the
    bracket is handed to :meth:`GyroIntegral.mean`.
    """

    def __init__(self, gyro: GyroIntegral, ends: np.ndarray, lo: float, hi: float) -> None:
        self.gyro, self.ends, self.lo, self.hi = gyro, ends, lo, hi
        self.first = np.searchsorted(gyro.t, ends - hi, side="right") - 1
        last = np.searchsorted(gyro.t, ends - lo, side="right") - 1
        width = int(np.max(last - self.first)) if len(ends) else 0
        # GyroIntegral.at clips the sample to the gyro's ends: needed only when an end reaches them
        self.clip = len(ends) > 0 and (np.min(self.first) < 0 or np.max(last) > len(gyro.t) - 2)
        # the stamps after each end's first sample, as far as its last can reach, and a column
        # that no end passes: the stamps an end passes are then the run before its first False
        reach = self.first[:, None] + np.arange(1, width + 2)
        np.minimum(reach, len(gyro.t) - 1, out=reach)
        self.stamps = gyro.t.take(reach)
        self.stamps[:, -1] = np.inf

    def mean(self, x: float) -> np.ndarray:
        n = len(self.ends) // 2
        if not self.lo <= x <= self.hi:
            return self.gyro.mean(self.ends[n:] - x, self.ends[:n] - x)
        t = self.gyro.t
        at = self.ends - x
        i = (self.stamps <= at[:, None]).argmin(axis=1)
        i += self.first
        if self.clip:
            np.clip(i, 0, len(t) - 2, out=i)
        values = self.gyro.between(i, at)
        return (values[:n] - values[n:]) / (at[:n] - at[n:])[:, None]


def check_stamps(t_ns: np.ndarray, what: str) -> None:
    """Refuse a stream with too few distinct timestamps to define rates (e.g. all equal)."""
    distinct = int(np.count_nonzero(np.diff(t_ns))) + 1 if len(t_ns) else 0
    if distinct < MIN_DISTINCT_STAMPS:
        raise SyncError(
            f"{what} has only {distinct} distinct timestamp(s) in {len(t_ns)} rows",
            expected=f"at least {MIN_DISTINCT_STAMPS} increasing timestamps",
            hint="check the timestamp column of this file",
        )


def estimate_offset(
    gyro_t_ns: np.ndarray,
    gyro_w: np.ndarray,
    pose_t_ns: np.ndarray,
    pose_q: np.ndarray,
    *,
    search_s: float,
    imu_gap_s: float,
) -> OffsetEstimate:
    """Estimate the clock model ``t_pose - t_imu`` from the gyro against the ground-truth rates.

    The whole recording gives the correlation curve and the most precise constant offset; the
    chunks give the uncertainty, the drift and the verdict (see the module docstring).
    """
    check_stamps(gyro_t_ns, "gyro")
    check_stamps(pose_t_ns, "pose")
    windows = pose_rate_windows(pose_t_ns, pose_q)
    gyro = GyroIntegral(gyro_t_ns, gyro_w, imu_gap_s)
    speed_gt = quat.row_norm(windows.w)
    a = gyro.rel_s(windows.a_ns)
    b = gyro.rel_s(windows.b_ns)
    outer_s = OUTER_FACTOR * search_s
    # windows that stay inside the gyro for every lag evaluated
    usable = gyro.covered(a - outer_s, b + outer_s) if len(a) else np.zeros(0, bool)
    overlap = _overlap_factor(windows)
    data_s = float(np.sum(b[usable] - a[usable])) / overlap
    rotation_std = float(np.std(speed_gt[usable])) if usable.any() else 0.0

    def no_estimate(note: str, **extra: object) -> OffsetEstimate:
        """The data give no offset at all (``note`` says why and what to do)."""
        est = OffsetEstimate(0, "none", 0.0, False, note, rotation_std=rotation_std)
        for key, value in extra.items():
            setattr(est, key, value)
        return est

    if data_s < MIN_DATA_S:
        return no_estimate(
            f"only {data_s:.1f} s of ground truth overlap the gyro within the +-{outer_s:g} s "
            f"lags evaluated (need {MIN_DATA_S:g} s): record longer, check that the files "
            "belong to one recording, or pass --time-offset S when the clocks are known"
        )
    if rotation_std < MIN_ROTATION_STD:
        return no_estimate(
            f"too little rotation to align clocks (angular speed std {rotation_std:.3f} rad/s < "
            f"{MIN_ROTATION_STD} rad/s): the walk is too still; record a walk that turns the "
            "phone, or pass --time-offset S when the clocks are known"
        )
    a, b, speed = a[usable], b[usable], speed_gt[usable]
    long = pose_rate_windows(pose_t_ns, pose_q, REFINE_WINDOW_S)
    ra, rb = gyro.rel_s(long.a_ns), gyro.rel_s(long.b_ns)
    keep = gyro.covered(ra - outer_s, rb + outer_s) if len(ra) else np.zeros(0, bool)
    rate = RateWindows(ra[keep], rb[keep], long.w[keep])  # relative seconds, not ns
    lags_all = _lags(outer_s)
    inner = np.abs(lags_all) <= search_s + 1e-9
    lags_s = lags_all[inner]
    # (a search of one lag has no step, nor a peak inside it: the whole recording's stops there)
    step = float(lags_s[1] - lags_s[0]) if len(lags_s) > 1 else 1.0 / GRID_HZ
    parallel = float(b[-1] - a[0]) >= PARALLEL_MIN_S
    chunking = _Chunking(gyro, a, b, speed, rate, overlap, search_s, step)
    peaks = None
    with forked.start(
        lambda: _whole_estimate(
            gyro, a, b, speed, windows.w[usable], inner, outer_s, search_s, step, len(rate) >= 3
        ),
        FORK_TIMEOUT_S,
        fork=parallel,
    ) as whole_job:
        if parallel:  # beside the whole recording's; else only once it gives an estimate
            peaks = [chunking.peak(k) for k in range(chunking.count)]
        whole = whole_job.result()
    shown = whole.shown
    if whole.note:
        return no_estimate(whole.note, **shown)
    if whole.fit is None:
        return no_estimate(
            f"too few pose windows of {REFINE_WINDOW_S:g} s for the refinement: record longer, "
            "or pass --time-offset S when the clocks are known"
        )
    d_s, fit = whole.offset_s, whole.fit
    shown.update(fit=fit, estimate_ns=round(d_s * NS_PER_S))
    if peaks is None:
        peaks = [chunking.peak(k) for k in range(chunking.count)]
    chunks = [chunk for chunk, _ in peaks]
    todo = [(k, lag) for k, (_, lag) in enumerate(peaks) if lag is not None]
    for (k, _), offset_s in zip(todo, _refine_chunks(chunking, todo, fit, parallel), strict=True):
        chunks[k].offset_s = offset_s
        chunks[k].status = "disagrees"  # until the clock model says otherwise
    model = _clock_model(chunks, d_s, (float(rate.a_ns[0]), float(rate.b_ns[-1])))
    for chunk in chunks:
        chunk.t_ns += gyro.ref_ns - round(model.offset_at(chunk.t_ns) * NS_PER_S)
    shown.update(
        chunks=chunks,
        chunks_used=model.used,
        chunks_agreeing=model.agreeing,
        stderr_s=model.stderr_s,
        drift=model.drift,
        drift_stderr=model.drift_stderr,
        drift_applied=model.drift_applied,
        estimate_ns=round(model.d0_s * NS_PER_S),
        reference_ns=gyro.ref_ns,
    )
    if model.agreeing == 0 or model.agreeing < MIN_AGREE_FRACTION * model.used:
        # the chunks do not back the whole walk's number: it is no estimate (e.g. an offset
        # beyond the search correlates at some lag inside it, which no two chunks share)
        suggested = shown.pop("estimate_ns") / NS_PER_MS
        return no_estimate(
            f"the data give no consistent clock offset: {model.why or 'no chunk estimate'} "
            f"(the whole walk alone suggests {suggested:+.1f} ms); the offset may lie beyond the "
            f"+-{search_s:g} s search (raise resample.time_offset_search_s in the recipe) or "
            "the ground truth may not belong to this IMU; pass --time-offset S when the clocks "
            "are known",
            **shown,
        )
    fraction = model.agreeing / model.used
    confidence = float(np.clip(shown["peak"], 0.0, 1.0) * fraction)
    method: ClockMethodName = "xcorr" if model.reliable else "xcorr_unreliable"
    est = OffsetEstimate(round(model.d0_s * NS_PER_S), method, confidence, model.reliable)
    for key, value in shown.items():
        setattr(est, key, value)
    est.rotation_std = rotation_std
    if not model.reliable:
        est.note = f"clock offset not reliable: {model.why}"
        return est
    drift = f", drifting {model.drift * 6e4:+.2f} ms/min" if model.drift_applied else ""
    est.note = (
        f"pose clock {'ahead of' if model.d0_s >= 0 else 'behind'} the IMU clock by "
        f"{abs(model.d0_s) * 1e3:.2f} +- {model.stderr_s * 1e3:.2f} ms{drift} "
        f"({model.agreeing} of {model.used} chunks agree; peak {shown['peak']:.2f})"
    )
    return est


@dataclass
class _Model:
    d0_s: float  # offset at the reference (gyro start), s
    drift: float  # s per s
    drift_stderr: float
    drift_applied: bool
    stderr_s: float
    used: int
    agreeing: int
    reliable: bool
    why: str

    def offset_at(self, t_rel_ns: int) -> float:
        """Offset (s) at ``t_rel_ns`` ns after the reference (pose or IMU clock alike)."""
        return self.d0_s + (self.drift if self.drift_applied else 0.0) * t_rel_ns / NS_PER_S


def _robust_sigma(r: np.ndarray) -> float:
    return 1.4826 * float(np.median(np.abs(r - np.median(r))))


def _theil_sen(t: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """Theil-Sen line ``(slope, intercept)``: the median of the pairwise slopes, the intercept
    ``median(d) - slope * median(t)``; scipy.stats.theilslopes' figures to the bit (importing
    scipy.stats would add 0.4 s to every run for two small fits)."""
    dt = t[:, None] - t
    dd = d[:, None] - d
    slope = float(np.median(dd[dt > 0] / dt[dt > 0]))
    return slope, float(np.median(d) - slope * np.median(t))


@dataclass
class _Line:
    slope: float
    intercept: float
    stderr: float  # of the slope
    intercept_stderr: float


def _least_squares(t: np.ndarray, d: np.ndarray) -> _Line:
    """Least-squares line with the standard errors of its slope and intercept, computed as
    scipy.stats.linregress does (to the bit), for at least three points of distinct ``t``."""
    t_mean, d_mean = np.mean(t, None), np.mean(d, None)
    ssxm, ssxym, _, ssym = np.cov(t, d, bias=True).flat
    if ssym == 0.0:
        r = math.nan if ssxym == 0 else 0.0
    else:
        r = float(np.clip(ssxym / np.sqrt(ssxm * ssym), -1.0, 1.0))
    slope = ssxym / ssxm
    stderr = np.sqrt((1 - r**2) * ssym / ssxm / (len(t) - 2))
    return _Line(
        float(slope),
        float(d_mean - slope * t_mean),
        float(stderr),
        float(stderr * np.sqrt(ssxm + t_mean**2)),
    )


def _jackknife_slope_se(t: np.ndarray, d: np.ndarray) -> float:
    n = len(t)
    if n < 4:
        return math.inf
    keep = ~np.eye(n, dtype=bool)
    slopes = np.array([np.polyfit(t[k], d[k], 1)[0] for k in keep])  # n small fits, n <= chunks
    return float(np.sqrt((n - 1) / n * np.sum((slopes - slopes.mean()) ** 2)))


@dataclass
class _Whole:
    """The whole recording's correlation and refinement (:func:`_whole_estimate`)."""

    shown: dict[str, Any]  # the curve and its peaks, as OffsetEstimate fields
    note: str = ""  # why the curve gives no estimate
    offset_s: float = math.nan
    fit: RateFit | None = None


def _whole_estimate(
    gyro: GyroIntegral,
    a: np.ndarray,
    b: np.ndarray,
    speed: np.ndarray,
    w_gt: np.ndarray,
    inner: np.ndarray,
    outer_s: float,
    search_s: float,
    step: float,
    refine: bool,
) -> _Whole:
    """The whole recording's correlation over every lag evaluated (``_lags(outer_s)``;
    ``inner``: those inside the search), its verdict, and when it gives a peak and ``refine``,
    the refined offset."""
    lags_all, curve_all = _coarse_curve(gyro, a, b, speed, outer_s)
    lags_s, curve = lags_all[inner], curve_all[inner]
    if not np.isfinite(curve).any():
        return _Whole(
            {},
            "cross-correlation undefined (constant signals): check the gyro and pose files, or "
            "pass --time-offset S when the clocks are known",
        )
    ipk = int(np.nanargmax(curve))
    peak = float(curve[ipk])
    outside = np.where(inner, -np.inf, np.nan_to_num(curve_all, nan=-np.inf))
    beyond = int(np.argmax(outside))
    shown: dict[str, Any] = {
        "lags_s": [round(float(x), 6) for x in lags_s],
        "values": _rounded(curve),
        "peak": peak,
        "second_peak": _second_peak(curve, ipk),
    }
    if outside[beyond] > peak + MIN_PEAK_MARGIN:
        return _Whole(
            shown,
            f"correlation is higher ({outside[beyond]:.2f}) at {lags_all[beyond] * 1e3:+.0f} ms, "
            f"beyond the +-{search_s:g} s search (peak inside {peak:.2f}); raise "
            "resample.time_offset_search_s in the recipe or pass --time-offset S",
        )
    if ipk in (0, len(curve) - 1):
        return _Whole(
            shown,
            f"correlation peaks at the edge of the +-{search_s:g} s search; the offset may be "
            "larger: raise resample.time_offset_search_s in the recipe or pass --time-offset S",
        )
    if not refine:
        return _Whole(shown)
    d_s, fit = _refine(gyro, a, b, w_gt, float(lags_s[ipk]), step)
    return _Whole(shown, offset_s=d_s, fit=fit)


class _Chunking:
    """Consecutive pieces of the pose time line (gaps included), each estimated alone.

    ``a``, ``b``, ``speed``: the coarse windows; ``rate``: the refinement's (relative seconds).
    A chunk's coarse peak (:meth:`peak`) needs nothing of the whole recording's estimate, its
    refinement (:meth:`refine`) the whole recording's fit.
    """

    def __init__(
        self,
        gyro: GyroIntegral,
        a: np.ndarray,
        b: np.ndarray,
        speed: np.ndarray,
        rate: RateWindows,
        overlap: float,
        search_s: float,
        step: float,
    ) -> None:
        self.gyro, self.a, self.b, self.speed, self.rate = gyro, a, b, speed, rate
        self.overlap, self.search_s, self.step = overlap, search_s, step
        mid = 0.5 * (a + b)
        self.start = float(mid[0])
        span = float(mid[-1] - mid[0])
        length = float(np.clip(span / TARGET_CHUNKS, MIN_CHUNK_S, MAX_CHUNK_S))
        self.count = max(1, int(span // length))
        self.length = span / self.count
        which = np.minimum(((mid - mid[0]) // self.length).astype(np.int64), self.count - 1)
        self.bounds = np.searchsorted(which, np.arange(self.count + 1))
        rmid = 0.5 * (rate.a_ns + rate.b_ns)
        self.rbounds = np.searchsorted(rmid, mid[0] + np.arange(self.count + 1) * self.length)
        self.rbounds[-1] = len(rmid)
        # the gyro a chunk's curve and refinement read: its windows' midpoints, their lags and
        # a second for the windows' half-lengths
        self.reach = search_s + max(REFINE_REACH_S, 1.5 * step) + 1.0

    def part(self, k: int) -> GyroIntegral:
        start = self.start + k * self.length
        return self.gyro.part(start - self.reach, start + self.length + self.reach)

    def peak(self, k: int) -> tuple[ChunkEstimate, float | None]:
        """Chunk ``k`` up to its coarse correlation peak, and the lag to refine from (None when
        the chunk gives no estimate: too short, too still, no curve, a peak at the edge)."""
        i, j = int(self.bounds[k]), int(self.bounds[k + 1])
        centre = self.start + (k + 0.5) * self.length
        chunk = ChunkEstimate(t_ns=round(centre * NS_PER_S), span_s=self.length, status="too_short")
        rows = slice(i, j)
        covered = float(np.sum(self.b[rows] - self.a[rows])) / self.overlap
        if j - i < 3 or covered < MIN_CHUNK_COVERAGE * self.length:
            return chunk, None
        chunk.rotation_std = float(np.std(self.speed[rows]))
        if chunk.rotation_std < MIN_ROTATION_STD:
            chunk.status = "too_still"
            return chunk, None
        lags, curve = _coarse_curve(
            self.part(k), self.a[rows], self.b[rows], self.speed[rows], self.search_s
        )
        if not np.isfinite(curve).any():
            return chunk, None
        ipk = int(np.nanargmax(curve))
        chunk.peak = float(curve[ipk])
        if ipk in (0, len(curve) - 1):
            chunk.status = "edge"
            return chunk, None
        if self.rbounds[k + 1] - self.rbounds[k] < 3:
            return chunk, None
        return chunk, float(lags[ipk])

    def refine(self, k: int, lag: float, held: RateFit) -> float:
        """Chunk ``k``'s offset refined from its peak's ``lag``, in the whole recording's fit."""
        rows = slice(int(self.rbounds[k]), int(self.rbounds[k + 1]))
        rate = self.rate
        d_s, _fit = _refine(
            self.part(k), rate.a_ns[rows], rate.b_ns[rows], rate.w[rows], lag, self.step, held
        )
        return d_s


def _refine_chunks(
    chunking: _Chunking, todo: list[tuple[int, float]], held: RateFit, parallel: bool
) -> list[float]:
    """:meth:`_Chunking.refine` of the chunks ``todo`` (index, lag); when ``parallel``, the
    later half in a child process beside the first half here."""
    half = len(todo) // 2 if parallel else len(todo)
    with forked.start(
        lambda: [chunking.refine(k, lag, held) for k, lag in todo[half:]],
        FORK_TIMEOUT_S,
        fork=0 < half < len(todo),
    ) as later:
        first = [chunking.refine(k, lag, held) for k, lag in todo[:half]]
        return first + later.result()


def _clock_model(chunks: list[ChunkEstimate], whole_s: float, span: tuple[float, float]) -> _Model:
    """Robust line through the chunk offsets; the drift is kept only when significant.

    Chunks agree with a line when within :data:`AGREE_S` of it. The line starts as Theil-Sen
    (robust to a minority of wrong chunks), then least squares over the agreeing chunks gives the
    slope and its standard error. Without significant drift the model is the mean of the
    agreeing chunks (a stretch that disagrees stays out; ``whole_s``, the whole recording's
    estimate, is only what the data suggest when no chunk gives one), its standard error their
    spread. ``span`` is the walk (s after the reference): the model must
    hold all along it (:func:`_model_error_bound`).
    """
    est = [c for c in chunks if c.offset_s is not None]
    used = len(est)
    if used == 0:
        reasons = ", ".join(sorted({c.status.replace("_", " ") for c in chunks}))
        return _Model(whole_s, 0.0, math.nan, False, math.nan, 0, 0, False,
                      f"no chunk gave an estimate ({len(chunks)} chunks: {reasons})")  # fmt: skip
    t = np.array([c.t_ns for c in est], float) / NS_PER_S
    d = np.array([c.offset_s for c in est], float)
    ok = np.abs(d - np.median(d)) <= AGREE_S
    if used >= 3 and np.ptp(t) > 0:
        slope, intercept = _theil_sen(t, d)
        ok = np.abs(d - (intercept + slope * t)) <= AGREE_S
    if not ok.any():  # a line through no chunk: the chunks scatter over more than AGREE_S
        why = f"no two of {used} chunk estimates agree within {AGREE_S * 1e3:g} ms"
        return _Model(whole_s, 0.0, math.nan, False, math.nan, used, 0, False, why)
    drift, drift_se, applied = 0.0, math.nan, False
    if np.count_nonzero(ok) >= 3 and np.ptp(t[ok]) > 0:
        line = _least_squares(t[ok], d[ok])
        drift = float(line.slope)
        # chunk errors are not Gaussian (slow stretches give worse estimates): the larger of
        # the textbook and the jackknife standard error decides
        drift_se = max(float(line.stderr), _jackknife_slope_se(t[ok], d[ok]))
        # and the line must explain the spread: slow walks give chunk errors that wander
        # over a few ms, which a line can follow by chance
        flat = _robust_sigma(d[ok] - np.median(d[ok]))
        sloped = _robust_sigma(d[ok] - (line.intercept + drift * t[ok]))
        applied = (
            abs(drift) > MIN_DRIFT
            and abs(drift) > DRIFT_SIGMAS * drift_se
            and flat >= DRIFT_SCATTER_RATIO * sloped
        )
    if applied:
        d0, slope_applied = float(line.intercept), drift
    else:
        d0, slope_applied = float(np.mean(d[ok])), 0.0
    agree = np.abs(d - (d0 + slope_applied * t)) <= AGREE_S
    if not applied and agree.any() and not np.array_equal(agree, ok):
        d0 = float(np.mean(d[agree]))
        agree = np.abs(d - d0) <= AGREE_S
    for c, a_ok in zip(est, agree, strict=True):
        c.status = "agrees" if a_ok else "disagrees"
    n = int(np.count_nonzero(agree))
    if applied:
        stderr = float(line.intercept_stderr)
    elif n >= 2:
        stderr = float(np.std(d[agree], ddof=1) / math.sqrt(n))
    else:
        stderr = math.nan
    why = ""
    if n < MIN_AGREEING_CHUNKS:
        why = (
            f"only {n} of {used} chunk estimates agree within {AGREE_S * 1e3:g} ms "
            f"(need {MIN_AGREEING_CHUNKS}; {len(chunks)} chunks of {chunks[0].span_s:.1f} s)"
        )
    elif n < MIN_AGREE_FRACTION * used:
        why = f"chunk estimates disagree: only {n} of {used} within {AGREE_S * 1e3:g} ms"
    else:
        bound = _model_error_bound(t[agree], d[agree], d0, slope_applied, span)
        if not bound <= MAX_MODEL_ERROR_S:
            why = (
                f"the clock model is not pinned along the whole walk: the truth may be "
                f"{bound * 1e3:.2f} ms off it (need under {MAX_MODEL_ERROR_S * 1e3:g} ms; "
                f"offset {d0 * 1e3:+.2f} +- {stderr * 1e3:.2f} ms, drift {drift * 6e4:+.2f} +- "
                f"{drift_se * 6e4:.2f} ms/min from {n} chunks over {np.ptp(span) / 60:.1f} min): "
                "the walk turns the phone too little or too slowly, or is too short to pin a "
                "drift; record a walk with brisk turns, or pass --time-offset S when the clocks "
                "are known"
            )
    return _Model(d0, drift, drift_se, applied, stderr, used, n, not why, why)


def _model_error_bound(
    t: np.ndarray, d: np.ndarray, d0: float, slope: float, span: tuple[float, float]
) -> float:
    """How far the truth may be from the applied model ``d0 + slope * t`` along the walk (s).

    The truth is a line whose drift has the prior :data:`DRIFT_PRIOR_SIGMA` (clocks of one rig
    drift little, see the module docstring); with the agreeing chunk estimates ``(t, d)`` this
    gives its posterior mean and covariance (chunk scatter from the data: about the applied
    model, at least about the least-squares line). The bound is the worst, over the walk's two
    ends, of the applied model's distance from that mean plus :data:`BOUND_SIGMAS` of its
    standard error. A short walk is thereby not refused for a drift it cannot measure yet
    could not suffer from, and a constant applied to a long walk must rule out a drift the
    chunks cannot.
    """
    n = len(t)
    centre = float(np.mean(t))
    x = np.column_stack([np.ones(n), t - centre])
    model = d0 + slope * t
    scatter = float(np.sum((d - model) ** 2)) / max(n - (2 if slope else 1), 1)
    lsq, *_ = np.linalg.lstsq(x, d, rcond=None)
    if n > 2:
        scatter = max(scatter, float(np.sum((d - x @ lsq) ** 2)) / (n - 2))
    precision = x.T @ x / max(scatter, MIN_CHUNK_SCATTER_S**2) + np.diag(
        [0.0, DRIFT_PRIOR_SIGMA**-2]
    )
    cov = np.linalg.inv(precision)
    mean = cov @ (x.T @ d) / max(scatter, MIN_CHUNK_SCATTER_S**2)
    ends = np.array([[1.0, span[0] - centre], [1.0, span[1] - centre]])
    sigma = np.sqrt(np.einsum("ij,jk,ik->i", ends, cov, ends))
    applied = d0 + slope * np.array(span)
    return float(np.max(np.abs(applied - ends @ mean) + BOUND_SIGMAS * sigma))


def _overlap_factor(windows: RateWindows) -> float:
    """How many windows cover each instant (windows overlap when they span several poses)."""
    if len(windows) < 2:
        return 1.0
    span = float(windows.b_ns[-1] - windows.a_ns[0])
    total = float(np.sum(windows.b_ns - windows.a_ns))
    return max(1.0, total / span) if span > 0 else 1.0


def _rounded(values: np.ndarray) -> list[float]:
    return [round(float(v), 5) if np.isfinite(v) else 0.0 for v in values]


def _lags(search_s: float) -> np.ndarray:
    """The coarse grid's lags for ``-search_s .. +search_s`` (s)."""
    h = 1.0 / GRID_HZ
    nlag = int(np.ceil(search_s / h))
    return np.arange(-nlag, nlag + 1) * h


def _coarse_curve(
    gyro: GyroIntegral, a: np.ndarray, b: np.ndarray, speed_gt: np.ndarray, search_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Masked normalised cross-correlation for lags ``-search_s .. +search_s`` on a uniform grid.

    Lag ``d`` pairs the ground truth at pose time ``u`` with the gyro at IMU time ``u - d``.
    """
    h = 1.0 / GRID_HZ
    length = exact_median(b - a)
    mid = 0.5 * (a + b)
    lags = _lags(search_s)
    nlag = len(lags) // 2
    j0 = int(np.floor(mid[0] / h)) - nlag - 1
    j1 = int(np.ceil(mid[-1] / h)) + nlag + 1
    u = (j0 + np.arange(j1 - j0 + 1)) * h

    # ground truth on the grid: linear between window midpoints, masked across gaps
    gt = np.interp(u, mid, speed_gt)
    k = np.clip(np.searchsorted(mid, u, side="right") - 1, 0, len(mid) - 2)
    dmid = np.diff(mid)
    max_step = WINDOW_GAP_FACTOR * exact_median(dmid) if len(dmid) else 0.0
    m_gt = (u >= mid[0]) & (u <= mid[-1]) & (dmid[k] <= max_step)
    del k

    # gyro on the grid (IMU clock): box mean over the same window length
    ga, gb = u - length / 2, u + length / 2
    m_gy = gyro.covered(ga, gb)
    gy = np.zeros_like(u)
    if m_gy.any():
        gy[m_gy] = quat.row_norm(gyro.mean_sorted(ga[m_gy], gb[m_gy]))
    del ga, gb

    hp = max(1, round(HIGHPASS_S / h))
    x, y = _highpass(gt, m_gt, hp), _highpass(gy, m_gy, hp)
    del gt, gy
    # a linear (not circular) correlation for lags up to nlag needs only n + nlag points
    nfft = sfft.next_fast_len(len(u) + nlag, real=True)
    del u

    def spec(v: np.ndarray) -> np.ndarray:
        return sfft.rfft(v, nfft)

    def corr(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        # sum_j P[j] Q[j - lag], for lag = -nlag .. nlag
        c = sfft.irfft(p * np.conj(q), nfft)
        return np.concatenate([c[-nlag:], c[: nlag + 1]])

    # Each grid-length signal and spectrum is dropped after its last use (an hour at 200 Hz is
    # 720 000 points: the masks, signals and six spectra held together were the peak of compiling).
    fmx, fmy = spec(m_gt.astype(np.float64)), spec(m_gy.astype(np.float64))
    del m_gt, m_gy
    f = spec(x * x)
    sxx = corr(f, fmy)
    del f
    f = spec(y * y)
    syy = corr(fmx, f)
    del f
    fx, fy = spec(x), spec(y)
    del x, y
    s1 = corr(fmx, fmy)
    sx, sy = corr(fx, fmy), corr(fmx, fy)
    del fmx, fmy
    sxy = corr(fx, fy)
    del fx, fy
    with np.errstate(invalid="ignore", divide="ignore"):
        s1 = np.where(s1 > 0.5, s1, np.nan)
        cov = sxy - sx * sy / s1
        vx = sxx - sx * sx / s1
        vy = syy - sy * sy / s1
        r = cov / np.sqrt(vx * vy)
    return lags, r


def _highpass(v: np.ndarray, mask: np.ndarray, n: int) -> np.ndarray:
    """``v`` minus its centred moving mean over ``n`` points (masked points ignored, set to 0).

    The window sums are differences of cumulative sums, read as shifted slices (the window is
    clipped at both ends) into four grid-length arrays in all, not a dozen index and gather
    temporaries.
    """
    m, h = len(v), n // 2
    c = np.zeros(m + 1)
    np.cumsum(np.where(mask, v, 0.0), out=c[1:])
    k = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(mask, out=k[1:])
    total = _window_diff(c, h)
    count = _window_diff(k, h)
    np.maximum(count, 1, out=count)
    np.divide(total, count, out=total)  # the mean
    np.subtract(v, total, out=total)
    total[~mask] = 0.0
    return total


def _window_diff(cum: np.ndarray, h: int) -> np.ndarray:
    """``cum[hi] - cum[lo]`` with ``lo = clip(i - h, 0, m)``, ``hi = clip(i + h + 1, 0, m)``
    for each ``i < m = len(cum) - 1``, from slices of ``cum``."""
    m = len(cum) - 1
    out = np.empty(m, dtype=cum.dtype)
    a = min(max(m - h, 0), m)  # rows whose window ends inside: hi = i + h + 1
    out[:a] = cum[h + 1 : h + 1 + a]
    out[a:] = cum[m]
    b = min(h, m)  # rows whose window starts at 0: lo = 0
    out[:b] -= cum[0]
    out[b:] -= cum[: m - b]
    return out


def _second_peak(curve: np.ndarray, ipk: int) -> float:
    """Highest local maximum outside the main lobe (the run around the peak above half of it).

    Search-range ends count as maxima when the curve rises towards them. A curve that never
    drops below half the peak has no separated peak: the peak itself is returned (flat).
    """
    c = np.nan_to_num(curve, nan=-1.0)
    peak = c[ipk]
    below = c < 0.5 * peak
    left = np.flatnonzero(below[:ipk])
    right = np.flatnonzero(below[ipk:])
    if not len(left) and not len(right):
        return float(peak)
    lo = int(left[-1]) if len(left) else -1
    hi = ipk + int(right[0]) if len(right) else len(c)
    padded = np.concatenate([[-np.inf], c, [-np.inf]])
    is_max = (padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:])
    idx = np.flatnonzero(is_max)
    idx = idx[(idx <= lo) | (idx >= hi)]
    return float(c[idx].max()) if len(idx) else 0.0


def fit_rates(
    gyro: GyroIntegral, a: np.ndarray, b: np.ndarray, w_gt: np.ndarray, d_s: float
) -> RateFit:
    """Fit ``w_gt ~ R (gyro_mean - bias)`` over the windows shifted by the offset ``d_s``."""
    return _fit_means(gyro.mean(a - d_s, b - d_s), w_gt)


def _fit_means(g: np.ndarray, w_gt: np.ndarray) -> RateFit:
    """:func:`fit_rates` from the windows' gyro means ``g``."""
    r, bias = rotations.fit_rotation_bias(g, w_gt)
    err = w_gt - (g - bias) @ r.T
    return RateFit(r, bias, float(np.sqrt(np.mean(np.sum(err**2, axis=1)))), len(g))


def _refine(
    gyro: GyroIntegral,
    a: np.ndarray,
    b: np.ndarray,
    w_gt: np.ndarray,
    d0: float,
    step: float,
    held: RateFit | None = None,
) -> tuple[float, RateFit]:
    """Minimise the vector misfit of the body rates as a continuous function of the offset.

    The rotation and bias are fitted at the current offset and held while Brent searches ``d``
    in a bracket of +-1.5 coarse steps. A minimum on the bracket's edge moves the bracket there
    (at most :data:`REFINE_REACH_S` from the coarse peak: the correlation peak of a slow stretch
    can sit several steps off its misfit minimum); a last round in a narrower bracket makes the
    result independent of the coarse grid. A chunk passes the whole recording's fit as ``held``:
    the frames and the bias are shared, and a rotation fitted on a few seconds of slow motion
    would trade off against the offset.
    """
    reach = max(REFINE_REACH_S, 1.5 * step)
    lo, hi = d0 - reach, d0 + reach
    keep = np.flatnonzero(gyro.covered(a - hi, b - lo))
    keep = keep[:: max(1, len(keep) // MAX_REFINE_WINDOWS)]
    a, b, w_gt = a[keep], b[keep], w_gt[keep]
    means: ShiftedMeans | None = None  # the last search's, kept while a bracket lies inside it

    def search(d: float, half: float) -> tuple[float, bool]:
        """Brent around ``d`` with the fit at ``d``; whether the minimum hit the bracket edge."""
        nonlocal means
        bounds = (max(lo, d - half), min(hi, d + half))  # d lies inside
        if means is None or not means.lo <= bounds[0] <= bounds[1] <= means.hi:
            means = gyro.shifted(a, b, *bounds)
        fit = held or _fit_means(means.mean(d), w_gt)
        rt, bias = fit.rotation.T, fit.bias

        def misfit(x: float) -> float:
            return float(np.sum((w_gt - (means.mean(x) - bias) @ rt) ** 2))

        res = minimize_scalar(
            misfit, bounds=bounds, method="bounded", options={"xatol": REFINE_TOLERANCE_S}
        )
        x = float(res.x)
        edge = min(x - bounds[0], bounds[1] - x) < 0.05 * half and lo < x < hi
        return x, edge

    d, edge = search(d0, 1.5 * step)
    moves = 0
    while edge and moves < round(reach / step):
        d, edge = search(d, 1.5 * step)
        moves += 1
    d, _ = search(d, 0.25 * step)
    assert means is not None
    return d, held or _fit_means(means.mean(d), w_gt)
