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

The verdict comes from the data's own uncertainty, not from a vote. After the whole recording's
peak and refinement, everything is chosen on the IMU clock at its offset: the windows that
overlap the gyro once aligned, the chunks' bounds (:data:`MIN_CHUNK_S`-:data:`MAX_CHUNK_S` s)
and their searches, centred on it. A pose clock shifted by any amount inside the search gives
the same windows, chunks and verdict, and an offset moved by exactly the shift. Each chunk is
refined on :data:`REFINE_WINDOW_S` windows, from its own correlation peak and from the whole
recording's offset (the lower misfit wins), and carries a standard error from its own misfit
curve (:func:`_offset_stderr`); chunks too still or too short are skipped. Two clock models are
fitted to the chunks by weighted least squares (:func:`_clock_model`): a constant, and a line
``offset(t) = d0 + drift * (t - t_ref)`` whose drift is kept only when the data support it. The
chunks must be consistent with the model chosen (a chi-square test against their errors): a
tight chunk far off it refuses the walk, named, while an uninformative one moves nothing. The
applied model's standard error along the walk (a constant's against a truth that may drift,
:data:`DRIFT_PRIOR_SIGMA`; the stamps' resolution as a uniform error) must stay within the
recipe's ``resample.clock_tolerance_ms`` at :data:`BOUND_SIGMAS`.

Nothing is made up when the model is not reliable. A model consistent with the chunks but not
pinned within the tolerance is the data's own estimate (method ``xcorr_unreliable``,
``reliable`` False): the files are aligned at what the data say and the ``clock_offset`` check
fails. Too little rotation or data, constant signals, a peak at the edge of (or beyond) the
search range, fewer than :data:`MIN_CHUNKS` chunk estimates, chunks that no one clock explains,
or a model that pins nothing (:data:`NO_ESTIMATE_TOLERANCES`) give no estimate at all (method
``none``, ``estimate_ns`` None): the sync stage then writes no dataset
(:class:`~collector.core.errors.ClockOffsetError`) unless ``--time-offset`` gives the offset.

Two cores. On a walk of :data:`PARALLEL_MIN_S` or longer a forked child process
(:mod:`collector.core.forked`) estimates half the chunks beside the other half here. The figures are
the same to the bit wherever they are computed; a child that fails is replaced by the same work
done here.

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

from collector.core import forked, quat
from collector.core.blocks import row_blocks
from collector.core.errors import SyncError
from collector.core.timing import NS_PER_MS, NS_PER_S, exact_median
from collector.model.diagnostics import ClockMethodName
from collector.sync import rotations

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
#: Fewer chunk estimates than this cannot be cross-checked (two give one degree of freedom).
MIN_CHUNKS = 2
#: A chunk's standard error is taken to be at least this (s), added in quadrature: what its
#: misfit curve cannot see (the simulator's pose interpolation and coning on slow turns).
CHUNK_SYSTEMATIC_S = 0.1e-3
#: The chunks are consistent with the chosen model unless the chi-square of their residuals
#: (against their own standard errors) has a p-value below this: one chunk about 4.5 of its
#: standard errors off, among eight, refuses the walk; an uninformative chunk cannot.
CONSISTENCY_P = 1e-3
#: Prior on the drift between the two clocks (s per s, 2 ms/min = 33 ppm): the IMU and the
#: camera of one phone share an oscillator; two devices or delivery stamps on an NTP-slewed
#: clock drift by a few ms/min at most (3 ms/min, the simulator's drifting walks, is 1.5 of
#: these). It only bounds what a walk too short to measure a drift may suffer from it.
DRIFT_PRIOR_SIGMA = 2.0e-3 / 60
#: A model whose error band (at BOUND_SIGMAS) exceeds this many tolerances is no estimate: a
#: slow stretch or a slightly noisy one may miss the tolerance and is written at the data's own
#: estimate for inspection (the check fails), but chunks that pin nothing (an offset beyond the
#: search, whose chunks settle on noise tens of ms wide) are not written at all.
NO_ESTIMATE_TOLERANCES = 4.0
#: A fitted drift is applied when it is this many of its standard errors from zero.
DRIFT_SIGMAS = 3.0
#: The model's error band is stated at this many standard errors against the tolerance.
BOUND_SIGMAS = 3.0
#: The clock model's error band is stated at this many points along the walk.
BAND_POINTS = 21
#: A chunk's standard error: the gyro means are differentiated over this shift (s) ...
HAC_STEP_S = 1e-3
#: ... and the misfit's score is taken to be correlated over this span (s): the refinement's
#: windows overlap (0.4 s) and the hand's motion errors last about a stride.
HAC_SPAN_S = 1.0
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

ChunkStatus = Literal["agrees", "disagrees", "too_still", "too_short"]


@dataclass
class RateFit:
    """``w_gt ~ rotation @ (gyro - bias)``: the ground-truth frame seen from the IMU, the bias."""

    rotation: np.ndarray  # (3, 3), IMU-frame vectors into the ground-truth body frame
    bias: np.ndarray  # (3,), rad/s
    rms: float  # rad/s, RMS vector misfit
    windows: int


@dataclass
class ChunkEstimate:
    """The offset estimated on one chunk alone, with its standard error from its own data."""

    t_ns: int  # chunk centre (IMU clock, absolute once the estimate is made)
    span_s: float
    status: ChunkStatus
    offset_s: float | None = None
    stderr_s: float | None = None  # from the chunk's misfit curve (see _Refined)
    peak: float = float("nan")
    rotation_std: float = float("nan")


ClockModelName = Literal["constant", "drift"]


@dataclass
class ClockFit:
    """One candidate clock model fitted to the chunks, weighted by their standard errors:
    ``offset(t) = offset_s + drift * t`` (``t`` s after the reference)."""

    name: ClockModelName
    offset_s: float
    offset_stderr_s: float
    drift: float  # s per s (0 for the constant)
    drift_stderr: float
    chi2: float
    dof: int

    def at(self, t_s: np.ndarray | float) -> np.ndarray | float:
        return self.offset_s + self.drift * t_s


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
    model: ClockModelName = "constant"
    fits: list[ClockFit] = field(default_factory=list)  # both candidates, the chosen one first
    #: the applied model's standard error along the walk: (s after the reference, s)
    band: list[tuple[float, float]] = field(default_factory=list)
    tolerance_s: float = float("nan")
    consistency_p: float = float("nan")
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

    @property
    def model_error_s(self) -> float:
        """The applied model's worst standard error along the walk."""
        return band_max(self.band)


def band_max(band: list[tuple[float, float]]) -> float:
    """The largest standard error of a clock model's band (NaN for no band)."""
    return max((sigma for _, sigma in band), default=math.nan)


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
    tolerance_s: float,
    resolution_s: float = 0.0,
) -> OffsetEstimate:
    """Estimate the clock model ``t_pose - t_imu`` from the gyro against the ground-truth rates.

    The whole recording gives the correlation curve, the lobe and the frames; the chunks, on the
    IMU clock after alignment, give the model, its uncertainty and the verdict against
    ``tolerance_s``; ``resolution_s`` is the coarser of the two clocks' resolutions (see the
    module docstring).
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
    a_all, b_all, w_all = a, b, windows.w
    a, b, speed = a[usable], b[usable], speed_gt[usable]
    long = pose_rate_windows(pose_t_ns, pose_q, REFINE_WINDOW_S)
    ra, rb = gyro.rel_s(long.a_ns), gyro.rel_s(long.b_ns)
    lags_all = _lags(outer_s)
    inner = np.abs(lags_all) <= search_s + 1e-9
    lags_s = lags_all[inner]
    # (a search of one lag has no step, nor a peak inside it: the whole recording's stops there)
    step = float(lags_s[1] - lags_s[0]) if len(lags_s) > 1 else 1.0 / GRID_HZ
    parallel = float(b[-1] - a[0]) >= PARALLEL_MIN_S
    whole = _whole_estimate(gyro, a, b, speed, w_all[usable], inner, outer_s, search_s, step)
    shown = whole.shown
    if whole.note:
        return no_estimate(whole.note, **shown)
    # Everything after the lobe is found is chosen on the IMU clock, at the whole recording's
    # offset: the windows that overlap the gyro once aligned, the chunks' bounds and their
    # searches. A pose clock shifted by any amount inside the search then gives the same
    # windows, chunks and verdict, and an offset moved by the shift.
    margin = max(REFINE_REACH_S, 1.5 * step) + HAC_STEP_S
    d1 = whole.offset_s
    aligned = gyro.covered(a_all - d1 - margin, b_all - d1 + margin)
    held = _refine(gyro, a_all[aligned], b_all[aligned], w_all[aligned], d1, step)
    d_s, fit = held.offset_s, held.fit
    shown.update(fit=fit, estimate_ns=round(d_s * NS_PER_S))
    coarse = gyro.covered(a_all - d_s - search_s, b_all - d_s + search_s)
    keep = gyro.covered(ra - d_s - margin, rb - d_s + margin) if len(ra) else np.zeros(0, bool)
    rate = RateWindows(ra[keep], rb[keep], long.w[keep])  # relative seconds, not ns
    if len(rate) < 3 or np.count_nonzero(coarse) < 3:
        return no_estimate(
            f"too few pose windows of {REFINE_WINDOW_S:g} s overlap the gyro once aligned: "
            "record longer, or pass --time-offset S when the clocks are known",
            **shown,
        )
    chunking = _Chunking(
        gyro, a_all[coarse], b_all[coarse], speed_gt[coarse], rate, overlap, search_s, step, d_s
    )
    chunks = _estimate_chunks(chunking, fit, parallel)
    span = (chunking.start, chunking.start + chunking.count * chunking.length)
    model = _clock_model(chunks, span, tolerance_s, resolution_s)
    for chunk in chunks:
        chunk.t_ns += gyro.ref_ns
    shown.update(
        chunks=chunks,
        chunks_used=model.used,
        chunks_agreeing=model.agreeing,
        reference_ns=gyro.ref_ns,
        tolerance_s=tolerance_s,
    )
    line = next((f for f in model.fits if f.name == "drift"), None)
    if line is not None:  # the fitted drift, applied or not, refused or not
        shown.update(drift=line.drift, drift_stderr=line.drift_stderr)
    pinned_nothing = not BOUND_SIGMAS * model.error_s <= NO_ESTIMATE_TOLERANCES * tolerance_s
    if model.chosen is None or not model.consistent or pinned_nothing:
        # too few chunks to cross-check, chunks that no one clock explains, or a model that pins
        # nothing: the whole recording's number stays a suggestion (an offset beyond the search
        # correlates at some lag inside it, which the chunks do not share)
        suggested = shown.pop("estimate_ns") / NS_PER_MS
        beyond = (
            f"the offset may lie beyond the +-{search_s:g} s search (raise "
            "resample.time_offset_search_s in the recipe)"
        )
        if model.chosen is None:
            what, fix = "no confirmed clock offset", "record a walk that turns the phone"
        elif not model.consistent:
            what = "no consistent clock offset"
            fix = f"{beyond}, the clocks may jump, or the ground truth may not belong to this IMU"
        else:
            what = "no clock offset within several tolerances"
            fix = (
                "the walk turns the phone too little to pin the clocks within "
                f"resample.clock_tolerance_ms ({tolerance_s * 1e3:g} ms), or {beyond}"
            )
        if model.chosen is not None:
            shown.update(model=model.chosen.name, fits=model.fits, consistency_p=model.p)
        return no_estimate(
            f"the data give {what}: {model.why} (the whole walk alone suggests "
            f"{suggested:+.1f} ms); {fix}; pass --time-offset S when the clocks are known",
            **shown,
        )
    chosen = model.chosen
    shown.update(
        stderr_s=chosen.offset_stderr_s,
        drift_applied=chosen.name == "drift",
        model=chosen.name,
        fits=model.fits,
        band=model.band,
        consistency_p=model.p,
        estimate_ns=round(chosen.offset_s * NS_PER_S),
    )
    confidence = float(np.clip(shown["peak"], 0.0, 1.0) * model.agreeing / model.used)
    method: ClockMethodName = "xcorr" if model.reliable else "xcorr_unreliable"
    est = OffsetEstimate(round(chosen.offset_s * NS_PER_S), method, confidence, model.reliable)
    for key, value in shown.items():
        setattr(est, key, value)
    est.rotation_std = rotation_std
    if not model.reliable:
        est.note = (
            f"clock offset not reliable: {model.why}: the walk turns the phone too little or too "
            "slowly to pin the clocks; record a walk with brisk turns, or pass --time-offset S "
            "when the clocks are known"
        )
        return est
    drift = f", drifting {chosen.drift * 6e4:+.2f} ms/min" if chosen.name == "drift" else ""
    est.note = (
        f"pose clock {'ahead of' if chosen.offset_s >= 0 else 'behind'} the IMU clock by "
        f"{abs(chosen.offset_s) * 1e3:.2f} +- {chosen.offset_stderr_s * 1e3:.2f} ms{drift} "
        f"(model {chosen.name}, within {BOUND_SIGMAS * model.error_s * 1e3:.2f} ms along the "
        f"walk at {BOUND_SIGMAS:g} sigma; {model.agreeing} of {model.used} chunks agree; peak "
        f"{shown['peak']:.2f})"
    )
    return est


@dataclass
class _Model:
    """The clock model chosen from the chunks (:func:`_clock_model`)."""

    chosen: ClockFit | None  # None: too few chunks to cross-check
    consistent: bool  # the chunks' chi-square against it passes
    fits: list[ClockFit]
    band: list[tuple[float, float]]
    p: float  # consistency of the chunks with the chosen model
    used: int
    agreeing: int
    reliable: bool
    why: str

    @property
    def error_s(self) -> float:
        """The applied model's worst standard error along the walk."""
        return band_max(self.band)


@dataclass
class _Whole:
    """The whole recording's correlation and refinement (:func:`_whole_estimate`)."""

    shown: dict[str, Any]  # the curve and its peaks, as OffsetEstimate fields
    note: str = ""  # why the curve gives no estimate
    offset_s: float = math.nan  # refined on the windows that cover every lag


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
) -> _Whole:
    """The whole recording's correlation over every lag evaluated (``_lags(outer_s)``;
    ``inner``: those inside the search), its verdict, and when it gives a peak, the refined
    offset."""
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
    return _Whole(shown, offset_s=_refine(gyro, a, b, w_gt, float(lags_s[ipk]), step).offset_s)


class _Chunking:
    """Consecutive pieces of the aligned walk on the IMU clock (gaps included), each estimated
    alone.

    ``a``, ``b``, ``speed``: the coarse windows, ``rate``: the refinement's (relative seconds,
    pose clock), both those that overlap the gyro at ``centre_s``, the whole recording's offset.
    Chunk bounds, centres and searches are on the IMU clock, around ``centre_s``.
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
        centre_s: float,
    ) -> None:
        self.gyro, self.a, self.b, self.speed, self.rate = gyro, a, b, speed, rate
        self.overlap, self.search_s, self.step, self.centre_s = overlap, search_s, step, centre_s
        mid = 0.5 * (a + b) - centre_s
        self.start = float(mid[0])
        span = float(mid[-1] - mid[0])
        length = float(np.clip(span / TARGET_CHUNKS, MIN_CHUNK_S, MAX_CHUNK_S))
        self.count = max(1, int(span // length))
        self.length = span / self.count if span > 0 else length
        which = np.minimum(((mid - mid[0]) // self.length).astype(np.int64), self.count - 1)
        self.bounds = np.searchsorted(which, np.arange(self.count + 1))
        rmid = 0.5 * (rate.a_ns + rate.b_ns) - centre_s
        self.rbounds = np.searchsorted(rmid, mid[0] + np.arange(self.count + 1) * self.length)
        self.rbounds[-1] = len(rmid)
        # the gyro a chunk's curve and refinement read: its windows' midpoints, their lags and
        # a second for the windows' half-lengths
        self.reach = search_s + max(REFINE_REACH_S, 1.5 * step) + 1.0

    def part(self, k: int) -> GyroIntegral:
        start = self.start + k * self.length
        return self.gyro.part(start - self.reach, start + self.length + self.reach)

    def estimate(self, k: int, held: RateFit) -> ChunkEstimate:
        """Chunk ``k``'s offset and standard error, in the whole recording's fit ``held``.

        The refinement starts from the chunk's own correlation peak and from the whole
        recording's offset, and keeps the lower misfit: a chunk whose curve peaks on another
        lobe of a slow stretch is not mistaken for a disagreement, while one whose data really
        sit elsewhere still lands there.
        """
        i, j = int(self.bounds[k]), int(self.bounds[k + 1])
        centre = self.start + (k + 0.5) * self.length
        chunk = ChunkEstimate(t_ns=round(centre * NS_PER_S), span_s=self.length, status="too_short")
        rows = slice(i, j)
        covered = float(np.sum(self.b[rows] - self.a[rows])) / self.overlap
        rrows = slice(int(self.rbounds[k]), int(self.rbounds[k + 1]))
        if j - i < 3 or covered < MIN_CHUNK_COVERAGE * self.length or rrows.stop - rrows.start < 3:
            return chunk
        chunk.rotation_std = float(np.std(self.speed[rows]))
        if chunk.rotation_std < MIN_ROTATION_STD:
            chunk.status = "too_still"
            return chunk
        part = self.part(k)
        c = self.centre_s
        lags, curve = _coarse_curve(
            part, self.a[rows] - c, self.b[rows] - c, self.speed[rows], self.search_s
        )
        starts = [c]
        if np.isfinite(curve).any():
            ipk = int(np.nanargmax(curve))
            chunk.peak = float(curve[ipk])
            if 0 < ipk < len(curve) - 1 and abs(lags[ipk]) > 2 * self.step:
                starts.append(c + float(lags[ipk]))
        rate = self.rate
        tries = [
            _refine(part, rate.a_ns[rrows], rate.b_ns[rrows], rate.w[rrows], d, self.step, held)
            for d in starts
        ]
        best = min(tries, key=lambda r: r.misfit)
        if not math.isfinite(best.stderr_s):  # a misfit flat in the offset: no information
            chunk.status = "too_still"
            return chunk
        chunk.offset_s, chunk.stderr_s = best.offset_s, best.stderr_s
        chunk.status = "disagrees"  # until the clock model says otherwise
        return chunk


def _estimate_chunks(chunking: _Chunking, held: RateFit, parallel: bool) -> list[ChunkEstimate]:
    """:meth:`_Chunking.estimate` of every chunk; when ``parallel``, the later half in a child
    process beside the first half here."""
    half = chunking.count // 2 if parallel else chunking.count
    with forked.start(
        lambda: [chunking.estimate(k, held) for k in range(half, chunking.count)],
        FORK_TIMEOUT_S,
        fork=0 < half < chunking.count,
    ) as later:
        first = [chunking.estimate(k, held) for k in range(half)]
        return first + later.result()


def _clock_model(
    chunks: list[ChunkEstimate], span: tuple[float, float], tolerance_s: float, resolution_s: float
) -> _Model:
    """The clock model from the chunk estimates, each weighted by its own standard error.

    Two candidates are fitted by weighted least squares, a constant and a line; the line's drift
    is kept when it differs from zero by more than :data:`DRIFT_SIGMAS` of its own standard
    error, or when the line explains chunks that a constant cannot (see below). The chunks must
    be consistent with the chosen model: its chi-square has a p-value of
    at least :data:`CONSISTENCY_P`, else the walk is refused naming the chunk furthest off; an
    excess scatter short of that widens the errors by sqrt(chi2 / dof). The
    applied model's standard error along the walk (``span``, s after the reference; a constant's
    taken against a truth that may drift, :data:`DRIFT_PRIOR_SIGMA`; the stamps' resolution
    ``resolution_s`` counted as a uniform error) must stay within ``tolerance_s`` at
    :data:`BOUND_SIGMAS`.
    """
    est = [c for c in chunks if c.offset_s is not None and c.stderr_s is not None]
    used = len(est)
    if used < MIN_CHUNKS:
        reasons = ", ".join(sorted({c.status.replace("_", " ") for c in chunks if c not in est}))
        why = (
            f"only {used} of {len(chunks)} chunks of {chunks[0].span_s:.1f} s gave an estimate "
            f"(need {MIN_CHUNKS} to cross-check{'; the others: ' + reasons if reasons else ''})"
            if chunks
            else "no chunk to estimate"
        )
        return _Model(None, False, [], [], math.nan, used, 0, False, why)
    t = np.array([c.t_ns for c in est], float) / NS_PER_S
    d = np.array([c.offset_s for c in est], float)
    sigma = np.hypot(np.array([c.stderr_s for c in est], float), CHUNK_SYSTEMATIC_S)
    fits = [_weighted_fit(t, d, sigma, "constant")]
    drift_fit = _weighted_fit(t, d, sigma, "drift") if np.ptp(t) > 0 else None
    if drift_fit is not None:
        fits.append(drift_fit)
        if _prefers_drift(fits[0], drift_fit):
            fits.reverse()
    chosen = fits[0]
    resid = d - chosen.at(t)
    p = _chi2_sf(chosen.chi2, chosen.dof)
    scale = _birge(chosen.chi2, chosen.dof)
    z = resid / (sigma * scale)
    agree = np.abs(z) <= BOUND_SIGMAS
    for c, ok in zip(est, agree, strict=True):
        c.status = "agrees" if ok else "disagrees"
    n = int(np.count_nonzero(agree))
    # the applied model's standard error along the walk: a line's own, or a constant's against
    # a truth that may drift as the chunks and the drift prior allow; a clock that resolves
    # only r places the data no better than a uniform error over r, which no chunk averages away
    centre = float(np.average(t, weights=sigma**-2))
    x = np.column_stack([np.ones(used), t - centre]) / (sigma * scale)[:, None]
    tb = np.linspace(span[0], span[1], BAND_POINTS)
    xb = np.column_stack([np.ones(BAND_POINTS), tb - centre])
    if chosen.name == "drift":
        cov = np.linalg.inv(x.T @ x)
        band_var = np.einsum("ij,jk,ik->i", xb, cov, xb)
    else:
        cov = np.linalg.inv(x.T @ x + np.diag([0.0, DRIFT_PRIOR_SIGMA**-2]))
        drift_mean = float((cov @ (x.T @ (d / (sigma * scale))))[1])
        band_var = cov[0, 0] + (tb - centre) ** 2 * (drift_mean**2 + cov[1, 1])
    band_s = np.sqrt(band_var + resolution_s**2 / 12.0)
    band = [(float(u), float(v)) for u, v in zip(tb, band_s, strict=True)]
    error = float(np.max(band_s))
    why = ""
    if p < CONSISTENCY_P:
        worst = int(np.argmax(np.abs(resid / sigma)))
        why = (
            f"the chunks are not consistent with one clock: the chunk at {t[worst]:.1f} s gives "
            f"{d[worst] * 1e3:+.2f} +- {sigma[worst] * 1e3:.2f} ms, "
            f"{abs(resid[worst] / sigma[worst]):.1f} of its standard errors from the {chosen.name} "
            f"model ({chosen.at(t[worst]) * 1e3:+.2f} ms; chi-square {chosen.chi2:.1f} on "
            f"{chosen.dof} degrees of freedom, p = {p:.1g} < {CONSISTENCY_P:g})"
        )
    elif not BOUND_SIGMAS * error <= tolerance_s:
        at = float(tb[int(np.argmax(band_s))])
        why = (
            f"the clock model is not pinned along the whole walk: {BOUND_SIGMAS:g} standard "
            f"errors are {BOUND_SIGMAS * error * 1e3:.2f} ms at {at:.0f} s, over the "
            f"{tolerance_s * 1e3:g} ms tolerance (resample.clock_tolerance_ms; {chosen.name} "
            f"model {chosen.offset_s * 1e3:+.2f} +- {chosen.offset_stderr_s * 1e3:.2f} ms from "
            f"{used} chunks over {(span[1] - span[0]) / 60:.1f} min)"
        )
    consistent = not p < CONSISTENCY_P
    return _Model(chosen, consistent, fits, band, p, used, n, not why, why)


def _weighted_fit(
    t: np.ndarray, d: np.ndarray, sigma: np.ndarray, name: ClockModelName
) -> ClockFit:
    """Weighted least squares of ``d`` (errors ``sigma``) by a constant or a line in ``t``; its
    standard errors widened by the chunks' excess scatter about it (:func:`_birge`)."""
    n = len(t)
    cols = [np.ones(n)] if name == "constant" else [np.ones(n), t]
    x = np.column_stack(cols) / sigma[:, None]
    y = d / sigma
    cov = np.linalg.inv(x.T @ x)
    beta = cov @ (x.T @ y)
    chi2 = float(np.sum((y - x @ beta) ** 2))
    k = len(cols)
    widen = _birge(chi2, n - k)
    drift, drift_se = (float(beta[1]), float(math.sqrt(cov[1, 1]))) if k == 2 else (0.0, 0.0)
    return ClockFit(
        name, float(beta[0]), widen * math.sqrt(cov[0, 0]), drift, widen * drift_se, chi2, n - k
    )


def _prefers_drift(constant: ClockFit, line: ClockFit) -> bool:
    """Whether the chunks support a drift: it is :data:`DRIFT_SIGMAS` of its standard errors
    from 0, or the line explains chunks that a constant cannot (:data:`CONSISTENCY_P`)."""
    significant = abs(line.drift) > DRIFT_SIGMAS * line.drift_stderr
    needed = _chi2_sf(constant.chi2, constant.dof) < CONSISTENCY_P <= _chi2_sf(line.chi2, line.dof)
    return significant or needed


def _birge(chi2: float, dof: int) -> float:
    """How much the chunks scatter beyond their stated errors about a fit (at least 1)."""
    return max(1.0, math.sqrt(chi2 / dof)) if dof > 0 else 1.0


def _chi2_sf(chi2: float, dof: int) -> float:
    """P(a chi-square of ``dof`` degrees of freedom exceeds ``chi2``); 1 with no freedom."""
    if dof <= 0:
        return 1.0
    from scipy.special import gammaincc

    return float(gammaincc(dof / 2.0, chi2 / 2.0))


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


@dataclass
class _Refined:
    """A refined offset, the fit it was refined in, and what its misfit curve says of it."""

    offset_s: float
    fit: RateFit
    stderr_s: float  # see _offset_stderr
    misfit: float  # mean squared vector misfit per window at the offset, (rad/s)^2


def _refine(
    gyro: GyroIntegral,
    a: np.ndarray,
    b: np.ndarray,
    w_gt: np.ndarray,
    d0: float,
    step: float,
    held: RateFit | None = None,
) -> _Refined:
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
    keep = np.flatnonzero(gyro.covered(a - hi - HAC_STEP_S, b - lo + HAC_STEP_S))
    keep = keep[:: max(1, len(keep) // MAX_REFINE_WINDOWS)]
    a, b, w_gt = a[keep], b[keep], w_gt[keep]
    means: ShiftedMeans | None = None  # the last search's, kept while a bracket lies inside it

    def search(d: float, half: float) -> tuple[float, bool]:
        """Brent around ``d`` with the fit at ``d``; whether the minimum hit the bracket edge."""
        nonlocal means
        bounds = (max(lo, d - half), min(hi, d + half))  # d lies inside
        if means is None or not means.lo <= bounds[0] <= bounds[1] <= means.hi:
            means = gyro.shifted(a, b, bounds[0] - HAC_STEP_S, bounds[1] + HAC_STEP_S)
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
    fit = held or _fit_means(means.mean(d), w_gt)
    resid = w_gt - (means.mean(d) - fit.bias) @ fit.rotation.T
    slope = (means.mean(d + HAC_STEP_S) - means.mean(d - HAC_STEP_S)) @ fit.rotation.T
    slope /= -2.0 * HAC_STEP_S  # d(resid) / d(offset)
    stderr = _offset_stderr(resid, slope, float(exact_median(np.diff(a))) if len(a) > 1 else 1.0)
    return _Refined(d, fit, stderr, float(np.mean(np.sum(resid**2, axis=1))))


def _offset_stderr(resid: np.ndarray, slope: np.ndarray, spacing_s: float) -> float:
    """Standard error of a least-squares offset from its own residuals (s).

    The Gauss-Newton sandwich ``sum(s_i s_j) / (sum J_i . J_i)^2`` of the windows' scores
    ``s_i = J_i . r_i`` (``J``: the residuals' slope in the offset), with the score's
    autocovariance summed over :data:`HAC_SPAN_S` under Bartlett weights (Newey-West): windows
    overlap, and the hand's errors last longer than a window; the overlap's negative
    correlations (a pose shared by the end of one window and the start of another) count too. On
    simulated walks the chunks' errors against the truth are then 0.96-0.99 of these (RMS),
    brisk or slow. A chunk with little turning has a flat misfit curve (a small ``sum J . J``)
    and so a wide error: it widens nothing and vetoes nothing in the clock model.
    """
    score = np.sum(slope * resid, axis=1)
    info = float(np.sum(slope * slope))
    n = len(score)
    if n < 2 or not info > 0:
        return math.inf
    lags = min(n - 1, max(1, math.ceil(HAC_SPAN_S / max(spacing_s, 1e-9))))
    nfft = sfft.next_fast_len(n + lags, real=True)
    spec = sfft.rfft(score, nfft)
    acov = sfft.irfft(spec * np.conj(spec), nfft)[: lags + 1]
    weights = 1.0 - np.arange(1, lags + 1) / (lags + 1.0)
    var = float(acov[0] + 2.0 * np.dot(weights, acov[1:]))
    return math.sqrt(max(var, float(acov[0]))) / info
