"""Quality checks: pure functions over in-memory arrays, each returning typed :class:`Check` s.

Every check has an id from a closed set (:data:`collector.validate.models.CHECK_IDS`), a status
(pass / info / warn / fail / skip; ``info`` is advice that is not a defect and never changes the
verdict), the measured value, the threshold it was judged against (from the
recipe's ``[checks]``, :class:`collector.recipe.CheckSettings`) and a one-line message.

input
    ``readable``           the recording could be read at all (dataset folders) -- fail
    ``compiled_contract``  data.hdf5 datasets and info.json keys RoNIN's loader reads -- fail;
                           an IMU-only recording (no ground truth by design) needs every dataset
                           but pose/: complete, it is an ``info`` note (inference only)
    ``grid_uniform``       synced/time is one uniform grid (to 1 us) -- fail; other rate than
                           the recipe's ``[resample] hz`` -- warn
stream (one per stream)
    ``rate``               measured rate against the recipe's nominal ``[rates]``: slower by more
                           than ``rate_tolerance`` warns (faster is an ``info`` note), IMU below
                           ``rate_fail_fraction`` fails
    ``jitter``             robust std of the sample interval over ``jitter_warn_fraction`` of
                           the interval warns, unless no larger than the clock's resolution
                           (quantisation); pose streams sharing one clock are judged once
    ``gaps``               intervals > ``imu_gap_fail_s`` fail (IMU streams); count, longest and
                           where; pose streams list theirs (> ``pose_gap_warn_s``) and leave the
                           verdict to ``gt_tracking_gaps``
    ``duplicates``         repeated rows dropped at ingest: > ``duplicate_warn_fraction`` warns,
                           > ``duplicate_fail_fraction`` fails
    ``backwards``          backward time steps > ``backwards_warn_fraction`` warns
    ``dropped``            unusable rows (by reason) > ``dropped_warn_fraction`` warns; rows of
                           other streams interleaved in a file are reported, not judged
    ``non_finite``         NaN/inf in the data fails; non-finite rows dropped at ingest warn
    ``saturation``         ``saturation_min_run`` samples in a row stuck at the extreme: warns,
                           over ``saturation_fail_fraction`` of the samples fails
    ``quaternion_norm``    written quaternions off unit norm by > ``quaternion_norm_tolerance``
                           fail; bad-norm rows dropped at ingest warn
IMU
    ``gravity_at_rest``    |acce| while still, off 9.81 by > ``gravity_norm_tolerance`` warns,
                           by > ``gravity_norm_fail_tolerance`` fails
    ``static_start``       still stretch at the start shorter than ``static_min_s``: an ``info``
                           note (advice, not a defect; skipped for a compiled segment that starts
                           mid-recording)
    ``gyro_bias``          |mean gyro| while still > ``gyro_bias_warn`` warns
ground truth
    ``gt_source``          which pose stream is the ground truth; a camera pose on ARCore warns
    ``gt_tracking_gaps``   tracking gaps > ``pose_gap_warn_s`` or coverage of the IMU span below
                           ``gt_coverage_warn`` warn
    ``gt_jumps``           speed over ``jump_window_s`` (or across a gap) > ``max_speed_mps`` warns
    ``gt_speed``           95th percentile of the 1 s speed > ``max_speed_mps`` warns
    ``gt_path_length``     horizontal path shorter than ``min_path_length_m`` warns
synchronisation and frames
    ``clock_offset``       not estimated reliably (chunk estimates too few or disagreeing, too
                           still, peak at the edge of the search) and no ``--time-offset``
                           fails; confidence < ``offset_confidence_warn`` or a segment whose
                           chunks sit off the clock model warns
    ``camera_to_imu``      rotation residual > ``camera_to_imu_warn_deg`` warns
    ``grv_drift``          game rotation vector against the ground truth, slope of the error,
                           > ``grv_drift_warn_deg_per_min`` warns
    ``world_gravity``      mean world-frame acce off +up by > ``world_gravity_warn_deg`` warns,
                           > ``world_gravity_fail_deg`` fails
    ``world_gyro``         RMS world gyro - ground-truth angular velocity (0.2 s windows)
                           > ``world_gyro_warn_rad_s`` warns, > ``world_gyro_fail_rad_s`` fails
    ``resample_residual``  per stream, from sync.json: > ``resample_residual_warn`` warns
    ``acce_calibration``   accelerometer bias (and scale) fitted against the ground truth, with
                           world gravity off +Z before and after; not fitted is ``info``

Nothing here loops over samples; loops run over streams, columns or a handful of segments.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collector import quat
from collector.models import StreamManifest
from collector.recipe import CheckSettings
from collector.streams import (
    PLAUSIBLE_LIMIT,
    POSE_STREAMS,
    STANDARD_GRAVITY,
    STREAMS,
    Kind,
    limit_kind,
    plausible,
)
from collector.streams import plausible_rows as plausible_kind_rows
from collector.sync.clock import AGREE_S, MIN_ROTATION_STD
from collector.sync.models import SplitPoint, SyncDiagnostics
from collector.timing import gap_indices
from collector.validate.models import CHECK_IDS, Check, Status

#: |value| a sensor must reach before a flat top counts as saturation (2 g, 4 rad/s, 200 uT).
SATURATION_FLOOR = {
    "acce": 19.0,
    "linacce": 19.0,
    "gyro": 4.0,
    "gyro_uncalib": 4.0,
    "magnet": 200.0,
}
#: Reasons a row is dropped that are judged by their own check, or not a lost sample at all.
OWN_CHECK_REASONS = {"duplicate", "duplicate_timestamp", "non_finite", "implausible", "bad_norm"}
FOREIGN_ROW_REASONS = {"wrong_column_count"}
SPEED_BASELINE_S = 1.0
#: A window turning steadily faster than this (rad/s) is smooth motion, never a gyro bias.
MAX_STILL_GYRO = 0.5
WORLD_GYRO_WINDOW_S = 0.2
#: Jitter up to this many ticks of the stream's clock is quantisation, not irregular sampling.
JITTER_TICKS = 1.5
GAP_DETAIL_LIMIT = 10
HISTOGRAM_BINS = 80
NOT_COMPILED = "needs a compiled recording (sync.json); run 'collector run' first"


def make_check(
    check_id: str,
    status: Status,
    message: str,
    *,
    stream: str | None = None,
    value: float | int | str | None = None,
    threshold: float | None = None,
    unit: str = "",
    **details: Any,
) -> Check:
    if isinstance(value, float | np.floating):
        value = float(value) if np.isfinite(value) else None
    return Check(
        id=check_id,
        section=CHECK_IDS[check_id],
        stream=stream,
        status=status,
        value=value,
        threshold=None if threshold is None else float(threshold),
        unit=unit,
        message=message,
        details=_jsonable(details),
    )


def skip(check_id: str, message: str, stream: str | None = None) -> Check:
    return make_check(check_id, "skip", message, stream=stream)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return round(float(obj), 6) if np.isfinite(obj) else None
    return obj


def graded(value: float, warn: float | None, fail: float | None) -> tuple[Status, float | None]:
    """Status of ``value`` against a warn and a fail level (higher is worse), and the level the
    report shows: the fail level once failed, else the warn level (or the fail level alone)."""
    if fail is not None and not value <= fail:
        return "fail", fail
    if warn is not None and not value <= warn:
        return "warn", warn
    return "pass", warn if warn is not None else fail


def is_pose(name: str) -> bool:
    return name in POSE_STREAMS


def _pct(x: float) -> str:
    return f"{100 * x:.2g}%" if x < 0.1 else f"{100 * x:.0f}%"


# --- series the checks share with the plots -----------------------------------------------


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
    d = np.diff(np.asarray(t_ns, np.int64)).astype(np.float64) / 1e6
    med = float(np.median(d))
    nominal = 1e3 / nominal_hz if nominal_hz else med
    hi = max(2.5 * max(med, nominal), float(np.percentile(d, 99.5)), 1e-3)
    counts, edges = np.histogram(np.clip(d, 0, hi), bins=HISTOGRAM_BINS, range=(0, hi))
    over = int(np.count_nonzero(d > gap_threshold_s * 1e3))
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
    """What the figures draw; filled by the checks, every time axis in seconds from t0."""

    spans: list[StreamSpan] = field(default_factory=list)
    segment: tuple[float, float] | None = None  # compiled: this recording's span in the source
    trajectory: dict[str, np.ndarray] | None = None  # t_s, xy, speed, gap_xy (k, 2, 2)
    jumps_xy: np.ndarray | None = None
    xcorr: dict[str, Any] | None = None
    clock_model: dict[str, Any] | None = None  # chunk offsets, the fitted model, segments
    ori_error: dict[str, np.ndarray] | None = None  # t_s, err_deg, fit_deg
    world: dict[str, np.ndarray] | None = None  # t_s, acce (k,3) window means, tilt_deg; gyro
    world_up: str = "z"
    static_s: float | None = None


# --- elementary measurements ----------------------------------------------------------------


def plausible_rows(values: np.ndarray, stream: str) -> np.ndarray:
    """Rows of a stream (or a compiled dataset such as ``synced/acce``) fit to use: finite, and
    within the stream's :data:`~collector.streams.PLAUSIBLE_LIMIT`."""
    return plausible_kind_rows(values, _limit_kind(stream))


def _limit_kind(stream: str) -> str:
    """The limit key of a stream or a compiled dataset (``synced/grav``, ``pose/tango_pos``)."""
    name = stream.rsplit("/", 1)[-1]
    return limit_kind({"grav": "gravity", "tango_pos": "pose"}.get(name, name))


def masked(values: np.ndarray, stream: str) -> np.ndarray:
    """``values`` with the rows :func:`plausible_rows` rejects set to NaN, so one corrupt sample
    neither overflows a mean nor stretches a figure (``non_finite`` names them)."""
    ok = plausible_rows(values, stream)
    if ok.all():
        return values
    out = np.array(values, np.float64, copy=True)
    out[~ok] = np.nan
    return out


def find_gaps(t_s: np.ndarray, threshold_s: float) -> np.ndarray:
    """``(k, 2)`` array of ``[start_s, length_s]`` for every interval longer than threshold."""
    idx = gap_indices(t_s, threshold_s)
    return np.column_stack([t_s[idx], t_s[idx + 1] - t_s[idx]])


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
    ref = v[ok].mean(axis=0) if ok.any() else np.zeros(v.shape[1])
    d = np.where(ok[:, None], v - ref, 0.0)
    cs = np.vstack([np.zeros((1, v.shape[1])), np.cumsum(d, axis=0)])
    cs2 = np.vstack([np.zeros((1, v.shape[1])), np.cumsum(d * d, axis=0)])
    n = np.maximum(counts, 1)[:, None]
    s1 = cs[idx[1:]] - cs[idx[:-1]]
    s2 = cs2[idx[1:]] - cs2[idx[:-1]]
    mean = s1 / n
    var = np.maximum(s2 / n - mean**2, 0.0)
    empty = counts == 0
    mean[empty] = np.nan
    var[empty] = np.nan
    return counts, mean + ref, np.sqrt(var)


@dataclass
class Stillness:
    window_s: float
    starts: np.ndarray  # window start times
    still: np.ndarray  # bool per window
    acce_mean: np.ndarray  # (W, 3)
    gyro_mean: np.ndarray  # (W, 3)
    gyro_weight: np.ndarray  # samples per window
    static_start_s: float


def find_stillness(
    acce_t: np.ndarray, acce: np.ndarray, gyro_t: np.ndarray, gyro: np.ndarray, cs: CheckSettings
) -> Stillness:
    """Windows where the phone is still: steady |acce| and steady gyro."""
    t0 = min(acce_t[0], gyro_t[0])
    t1 = max(acce_t[-1], gyro_t[-1])
    w = cs.static_window_s
    edges = t0 + w * np.arange(int((t1 - t0) // w) + 2)
    na, a_mean, _ = window_stats(acce_t, acce, edges)
    _, _, an_std = window_stats(acce_t, np.linalg.norm(acce, axis=1), edges)
    ng, g_mean, g_std = window_stats(gyro_t, gyro, edges)
    still = (
        (na >= 5)
        & (ng >= 5)
        & (an_std[:, 0] < cs.static_acce_std)
        & (np.linalg.norm(g_std, axis=1) < cs.static_gyro_std)
        & (np.linalg.norm(g_mean, axis=1) < MAX_STILL_GYRO)
    )
    # a still moment lasts: shorter steady stretches are smooth motion, not rest
    min_run = max(1, int(np.ceil(cs.static_min_s / w - 1e-9)))
    starts, lengths = runs(still)
    still = np.zeros_like(still)
    for s0, n in zip(starts[lengths >= min_run], lengths[lengths >= min_run], strict=True):
        still[s0 : s0 + n] = True
    moving = np.flatnonzero(~still)
    lead = int(moving[0]) if len(moving) else len(still)
    return Stillness(w, edges[:-1], still, a_mean, g_mean, ng, lead * w)


def speed_series(t_s: np.ndarray, pos: np.ndarray, gap_s: float, baseline_s: float) -> np.ndarray:
    """Speed (m/s) at each sample over a centred ``baseline_s``, never across a gap."""
    n = len(t_s)
    if n < 2:
        return np.full(n, np.nan)
    seg = np.concatenate([[0], np.cumsum(np.diff(t_s) > gap_s)])
    first = np.searchsorted(seg, seg, side="left")
    last = np.searchsorted(seg, seg, side="right") - 1
    lo = np.maximum(t_s - baseline_s / 2, t_s[first])
    hi = np.minimum(t_s + baseline_s / 2, t_s[last])
    p_lo = np.column_stack([np.interp(lo, t_s, pos[:, k]) for k in range(pos.shape[1])])
    p_hi = np.column_stack([np.interp(hi, t_s, pos[:, k]) for k in range(pos.shape[1])])
    span = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = np.linalg.norm(p_hi - p_lo, axis=1) / span
    speed[span < 0.5 * baseline_s] = np.nan
    return speed


def horizontal(pos: np.ndarray, up: str) -> np.ndarray:
    """Top-view coordinates: Z-up (x, y); ARCore's Y-up world (x, -z), as the Z-up conversion."""
    if up == "y":
        return np.column_stack([pos[:, 0], -pos[:, 2]])
    return pos[:, :2]


def to_z_up(v: np.ndarray, up: str) -> np.ndarray:
    """World vectors with ARCore's Y-up axes turned Z-up (x, -z, y), as the pipeline does."""
    if up == "y":
        return np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])
    return v


def up_vector(up: str) -> np.ndarray:
    return np.array([0.0, 1.0, 0.0]) if up == "y" else np.array([0.0, 0.0, 1.0])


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


# --- per-stream checks -----------------------------------------------------------------------


def rate_check(
    name: str, measured_hz: float, nominal_hz: float | None, cs: CheckSettings, *, source: str = ""
) -> Check:
    if nominal_hz is None or nominal_hz <= 0:
        return make_check(
            "rate",
            "pass",
            f"{source}{measured_hz:.1f} Hz (no nominal rate in the recipe)",
            stream=name,
            value=measured_hz,
            unit="Hz",
        )
    rel = measured_hz / nominal_hz - 1.0
    status: Status = "pass"
    if rel < -cs.rate_tolerance:
        status = "warn"
    elif rel > cs.rate_tolerance:
        status = "info"  # more samples than the recipe expects: another device, not a defect
    if not is_pose(name) and measured_hz < cs.rate_fail_fraction * nominal_hz:
        status = "fail"
    msg = f"{source}{measured_hz:.1f} Hz against {nominal_hz:g} Hz nominal ({rel:+.0%})"
    if status == "info":
        msg += "; faster than the recipe expects (set [rates] in a recipe for this device)"
    return make_check(
        "rate",
        status,
        msg,
        stream=name,
        value=measured_hz,
        unit="Hz",
        threshold=nominal_hz,
        tolerance=cs.rate_tolerance,
    )


def jitter_check(
    name: str,
    jitter_ms: float,
    rate_hz: float,
    cs: CheckSettings,
    *,
    resolution_ns: int | None = None,
    shared_with: Sequence[str] = (),
    source: str = "",
) -> Check:
    """Jitter judged against the stream's own interval: 4 ms is noise at 30 Hz, a defect at 500 Hz.

    Jitter of at most :data:`JITTER_TICKS` clock ticks is the clock's quantisation (a millisecond
    clock at 500 Hz gives intervals of 1, 2 and 3 ms), not irregular sampling.
    """
    period_ms = 1e3 / rate_hz if rate_hz > 0 else float("nan")
    limit_ms = cs.jitter_warn_fraction * period_ms
    tick_ms = resolution_ns / 1e6 if resolution_ns else 0.0
    quantised = 0 < jitter_ms <= JITTER_TICKS * tick_ms
    status: Status = "warn" if not quantised and jitter_ms > limit_ms else "pass"
    frac = jitter_ms / period_ms if period_ms > 0 else float("nan")
    msg = (
        f"{source}sample interval jitter {jitter_ms:.3g} ms, {_pct(frac)} of the "
        f"{period_ms:.3g} ms interval"
    )
    if quantised:
        msg += f" (the quantisation of a {tick_ms:g} ms clock)"
    elif status == "warn":
        msg += f", over {_pct(cs.jitter_warn_fraction)}: irregular sample stamps"
    if shared_with:
        msg += f"; {', '.join(shared_with)} share this clock"
    return make_check(
        "jitter",
        status,
        msg,
        stream=name,
        value=jitter_ms,
        unit="ms",
        threshold=limit_ms,
        fraction=frac,
        clock_resolution_ms=tick_ms or None,
        shared_with=list(shared_with),
    )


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


def timing_checks(
    name: str,
    info: StreamManifest,
    nominal_hz: float | None,
    cs: CheckSettings,
    clocks: Mapping[str, Sequence[str]],
    *,
    source: str = "",
) -> list[Check]:
    """Rate and jitter of a stream, or nothing for a pose stream judged with another (``clocks``
    from :func:`shared_pose_clocks`)."""
    if is_pose(name) and name not in clocks:
        return []
    shared = list(clocks.get(name, ()))
    return [
        rate_check(name, info.rate_hz, nominal_hz, cs, source=source),
        jitter_check(
            name,
            info.jitter_ms,
            info.rate_hz,
            cs,
            resolution_ns=info.clock_resolution_ns,
            shared_with=shared,
            source=source,
        ),
    ]


def gap_threshold(name: str, cs: CheckSettings) -> float:
    return cs.pose_gap_warn_s if is_pose(name) else cs.imu_gap_fail_s


def gaps_check(
    name: str, gaps: np.ndarray, cs: CheckSettings, *, longest_s: float, note: str = ""
) -> Check:
    """``gaps`` (k, 2) of [start_s, length_s] already above the stream's threshold."""
    thr = gap_threshold(name, cs)
    n = len(gaps)
    if n == 0:
        msg = f"no gap over {thr:g} s (longest interval {longest_s:.3g} s){note}"
        return make_check(
            "gaps", "pass", msg, stream=name, value=longest_s, threshold=thr, unit="s", count=0
        )
    # pose gaps are tracking loss, judged once for the ground truth by gt_tracking_gaps
    status: Status = "pass" if is_pose(name) else "fail"
    if is_pose(name):
        note += "; judged by gt_tracking_gaps"
    longest = float(gaps[:, 1].max())
    at = float(gaps[int(np.argmax(gaps[:, 1])), 0])
    where = ", ".join(f"{s:.1f} s" for s in gaps[:3, 0]) + (" ..." if n > 3 else "")
    if n == 1:
        msg = f"a {longest:.3g} s gap at {at:.1f} s (over {thr:g} s){note}"
    else:
        msg = (
            f"{n} gaps over {thr:g} s, longest {longest:.3g} s at {at:.1f} s, total "
            f"{gaps[:, 1].sum():.3g} s (at {where}){note}"
        )
    return make_check(
        "gaps",
        status,
        msg,
        stream=name,
        value=longest,
        threshold=thr,
        unit="s",
        count=n,
        total_s=float(gaps[:, 1].sum()),
        where=gaps[:GAP_DETAIL_LIMIT],
    )


def duplicates_check(name: str, info: StreamManifest, cs: CheckSettings) -> Check:
    dup = info.dropped.get("duplicate", 0) + info.dropped.get("duplicate_timestamp", 0)
    frac = dup / max(info.input_rows, 1)
    status, thr = graded(frac, cs.duplicate_warn_fraction, cs.duplicate_fail_fraction)
    msg = (
        f"{dup} of {info.input_rows} rows duplicated ({_pct(frac)}), dropped at ingest"
        if dup
        else "no duplicated rows"
    )
    return make_check(
        "duplicates",
        status,
        msg,
        stream=name,
        value=frac,
        unit="fraction",
        threshold=thr,
        rows=dup,
        exact=info.dropped.get("duplicate", 0),
        same_stamp=info.dropped.get("duplicate_timestamp", 0),
    )


def backwards_check(name: str, info: StreamManifest, cs: CheckSettings) -> Check:
    frac = info.reordered / max(info.input_rows, 1)
    status: Status = "warn" if frac > cs.backwards_warn_fraction else "pass"
    msg = (
        f"{info.reordered} backward time steps ({_pct(frac)}), fixed by sorting at ingest"
        if info.reordered
        else "timestamps never step backwards"
    )
    return make_check(
        "backwards",
        status,
        msg,
        stream=name,
        value=frac,
        threshold=cs.backwards_warn_fraction,
        unit="fraction",
        steps=info.reordered,
    )


def dropped_check(name: str, info: StreamManifest, cs: CheckSettings) -> Check:
    lost = {
        k: v
        for k, v in info.dropped.items()
        if k not in OWN_CHECK_REASONS and k not in FOREIGN_ROW_REASONS
    }
    foreign = sum(v for k, v in info.dropped.items() if k in FOREIGN_ROW_REASONS)
    n_lost = sum(lost.values())
    frac = n_lost / max(info.input_rows, 1)
    status: Status = "warn" if frac > cs.dropped_warn_fraction else "pass"
    parts = [f"{k} {v}" for k, v in sorted(lost.items())]
    msg = (
        f"{n_lost} unusable rows dropped ({_pct(frac)}: {', '.join(parts)})"
        if n_lost
        else "no unusable rows"
    )
    if foreign:
        msg += f"; {foreign} rows of other streams in {info.file} skipped"
    return make_check(
        "dropped",
        status,
        msg,
        stream=name,
        value=frac,
        unit="fraction",
        threshold=cs.dropped_warn_fraction,
        by_reason=dict(info.dropped),
    )


def non_finite_check(
    name: str,
    values: np.ndarray | None,
    info: StreamManifest | None,
    *,
    where: str = "",
    t_s: np.ndarray | None = None,
) -> Check:
    """NaN/inf, and finite values no sensor produces (:data:`PLAUSIBLE_LIMIT`), fail."""
    bad = 0
    wild = np.zeros(0, bool)
    if values is not None and len(values):
        finite = np.isfinite(values.reshape(len(values), -1))
        bad = int(finite.size - np.count_nonzero(finite))
        wild = np.all(finite, axis=1) & ~plausible_rows(values, name)
    nan_rows = info.dropped.get("non_finite", 0) if info is not None else 0
    wild_rows = info.dropped.get("implausible", 0) if info is not None else 0
    if bad or wild.any():
        parts = [f"{bad} non-finite values"] if bad else []
        if wild.any():
            assert values is not None
            v = values.reshape(len(values), -1)[wild]
            first = int(np.flatnonzero(wild)[0])
            at = f" at {t_s[first]:.1f} s" if t_s is not None else f" (row {first})"
            limit = PLAUSIBLE_LIMIT[_limit_kind(name)]
            parts.append(
                f"{int(wild.sum())} implausible rows{where} (|value| up to "
                f"{np.abs(v).max():.3g}, over {limit:g}; first{at}), left out of the other "
                "checks and the figures"
            )
        elif where:
            parts[0] += where
        return make_check(
            "non_finite",
            "fail",
            "; ".join(parts),
            stream=name,
            value=bad + int(wild.sum()),
            threshold=0,
            unit="values",
        )
    if nan_rows or wild_rows:
        dropped = [f"{nan_rows} rows with NaN/inf"] if nan_rows else []
        dropped += [f"{wild_rows} implausible rows"] if wild_rows else []
        return make_check(
            "non_finite",
            "warn",
            f"{' and '.join(dropped)} dropped at ingest",
            stream=name,
            value=nan_rows + wild_rows,
            threshold=0,
            unit="rows",
        )
    return make_check(
        "non_finite",
        "pass",
        f"all values finite{where}",
        stream=name,
        value=0,
        threshold=0,
        unit="values",
    )


def saturation_check(name: str, values: np.ndarray, cs: CheckSettings) -> Check | None:
    floor = SATURATION_FLOOR.get(name)
    if floor is None or len(values) == 0:
        return None
    stuck = 0
    worst: tuple[int, float] | None = None
    for k in range(values.shape[1]):
        col = values[:, k]
        a = np.abs(col)
        peak = float(np.nanmax(a)) if np.isfinite(a).any() else 0.0
        if peak < floor:
            continue
        _, lengths = runs(a >= peak * (1 - 1e-9))
        long = lengths >= cs.saturation_min_run
        n = int(lengths[long].sum())
        if n:
            stuck += n
            worst = (k, peak)
    frac = stuck / (len(values) * values.shape[1])
    unit = STREAMS[name].unit
    if not stuck:
        return make_check(
            "saturation",
            "pass",
            f"no samples stuck at a limit (runs of {cs.saturation_min_run})",
            stream=name,
            value=0.0,
            unit="fraction",
            threshold=cs.saturation_fail_fraction,
        )
    assert worst is not None
    status: Status = "fail" if frac > cs.saturation_fail_fraction else "warn"
    msg = (
        f"{stuck} samples stuck at +-{worst[1]:.4g} {unit} on axis {'xyz'[worst[0]]} "
        f"({_pct(frac)}): the sensor range is exceeded"
    )
    return make_check(
        "saturation",
        status,
        msg,
        stream=name,
        value=frac,
        unit="fraction",
        threshold=cs.saturation_fail_fraction,
        samples=stuck,
    )


def quaternion_norm_check(
    name: str, q: np.ndarray | None, info: StreamManifest | None, cs: CheckSettings
) -> Check:
    if q is not None and len(q):
        dev = float(np.nanmax(np.abs(np.linalg.norm(q, axis=1) - 1.0)))
        status: Status = "fail" if not dev <= cs.quaternion_norm_tolerance else "pass"
        return make_check(
            "quaternion_norm",
            status,
            f"largest |norm - 1| {dev:.2g}",
            stream=name,
            value=dev,
            threshold=cs.quaternion_norm_tolerance,
        )
    bad = info.dropped.get("bad_norm", 0) if info is not None else 0
    status = "warn" if bad else "pass"
    msg = (
        f"{bad} rows with a non-unit quaternion dropped at ingest"
        if bad
        else "every quaternion unit norm (rows were normalised at ingest)"
    )
    return make_check(
        "quaternion_norm", status, msg, stream=name, value=bad, unit="rows", threshold=0
    )


def raw_stream_checks(
    name: str,
    t_s: np.ndarray,
    values: np.ndarray,
    info: StreamManifest | None,
    nominal_hz: float | None,
    cs: CheckSettings,
    clocks: Mapping[str, Sequence[str]] | None = None,
) -> tuple[list[Check], StreamSpan]:
    """Every per-stream check of a raw (ingested or in-memory) stream; ``t_s`` from t0.
    ``clocks``: pose streams sharing one clock (:func:`shared_pose_clocks`), timed once."""
    from collector.timing import timing_stats

    t_ns = np.round(t_s * 1e9).astype(np.int64)
    stats = timing_stats(t_ns)
    thr = gap_threshold(name, cs)
    gaps = find_gaps(t_s, thr)
    if info is not None:
        checks = timing_checks(name, info, nominal_hz, cs, clocks or {name: []})
    else:
        checks = [
            rate_check(name, stats.rate_hz, nominal_hz, cs),
            jitter_check(name, stats.jitter_ms, stats.rate_hz, cs),
        ]
    checks.append(gaps_check(name, gaps, cs, longest_s=stats.longest_gap_s))
    if info is not None:
        checks += [
            duplicates_check(name, info, cs),
            backwards_check(name, info, cs),
            dropped_check(name, info, cs),
        ]
    checks.append(non_finite_check(name, values, info, t_s=t_s))
    kind = STREAMS[name].kind if name in STREAMS else Kind.VECTOR
    if kind is Kind.VECTOR:
        sat = saturation_check(name, values, cs)
        if sat is not None:
            checks.append(sat)
    else:
        checks.append(quaternion_norm_check(name, None, info, cs))
    span = StreamSpan(
        name,
        float(t_s[0]),
        float(t_s[-1]),
        gaps,
        thr,
        histogram=interval_histogram(t_ns, nominal_hz, thr),
    )
    return checks, span


def compiled_stream_checks(
    name: str,
    info: StreamManifest | None,
    values: np.ndarray | None,
    dataset: str | None,
    nominal_hz: float | None,
    cs: CheckSettings,
    inside: Sequence[SplitPoint],
    outside: Sequence[SplitPoint],
    sync_known: bool,
    segment_start_ns: int | None = None,
    clocks: Mapping[str, Sequence[str]] | None = None,
    t_s: np.ndarray | None = None,
) -> list[Check]:
    """Per-stream checks of a compiled recording: source timing from the manifest copy, gaps
    from sync.json's split points, data checks on the written grid dataset."""
    src = "source "
    checks: list[Check] = []
    if info is not None:
        checks += timing_checks(name, info, nominal_hz, cs, clocks or {name: []}, source=src)
        thr = gap_threshold(name, cs)
        if inside:
            t0 = segment_start_ns if segment_start_ns is not None else inside[0].start_ns
            gaps = np.array([[(p.start_ns - t0) / 1e9, p.gap_s] for p in inside])
            checks.append(
                gaps_check(
                    name,
                    gaps,
                    cs,
                    longest_s=info.longest_gap_s,
                    note=" inside this compiled segment, bridged by the grid",
                )
            )
        elif not sync_known and info.longest_gap_s > thr:
            status: Status = "warn"
            checks.append(
                make_check(
                    "gaps",
                    status,
                    f"source has a {info.longest_gap_s:.3g} s gap and sync.json is "
                    "missing: cannot tell whether this segment contains it",
                    stream=name,
                    value=info.longest_gap_s,
                    threshold=thr,
                    unit="s",
                )
            )
        else:
            note = ""
            if outside:
                longest = max(p.gap_s for p in outside)
                note = (
                    f"; {len(outside)} source gap(s) up to {longest:.3g} s were split out "
                    "of the segments"
                )
            checks.append(
                make_check(
                    "gaps",
                    "pass",
                    f"no gap over {thr:g} s inside this segment{note}",
                    stream=name,
                    value=0.0,
                    threshold=thr,
                    unit="s",
                    source_longest_s=info.longest_gap_s,
                )
            )
        checks += [
            duplicates_check(name, info, cs),
            backwards_check(name, info, cs),
            dropped_check(name, info, cs),
        ]
    where = " in data.hdf5" if dataset else ""
    if values is not None:
        checks.append(non_finite_check(name, values, None, where=where, t_s=t_s))
        kind = STREAMS[name].kind if name in STREAMS else Kind.VECTOR
        if kind is Kind.VECTOR:
            sat = saturation_check(name, values, cs)
            if sat is not None:
                checks.append(sat)
        else:
            q = values[:, -4:]
            checks.append(quaternion_norm_check(name, q, info, cs))
    return checks


# --- IMU sanity ------------------------------------------------------------------------------


def imu_checks(
    still: Stillness,
    acce: np.ndarray,
    gyro: np.ndarray,
    gyro_name: str,
    cs: CheckSettings,
    *,
    info_bias: Sequence[float] | None = None,
) -> list[Check]:
    checks = []
    n_still = int(still.still.sum())
    if n_still:
        norms = np.linalg.norm(still.acce_mean[still.still], axis=1)
        g = float(np.nanmedian(norms))
        how = f"median over {n_still * still.window_s:.1f} s still"
    else:
        g = float(np.nanmedian(np.linalg.norm(acce, axis=1)))
        how = "no still moment found; median over the whole recording"
    status, tol = graded(
        abs(g - STANDARD_GRAVITY), cs.gravity_norm_tolerance, cs.gravity_norm_fail_tolerance
    )
    checks.append(
        make_check(
            "gravity_at_rest",
            status,
            f"|acce| at rest {g:.3f} m/s^2, expected {STANDARD_GRAVITY:.2f} +- {tol:g} ({how})",
            value=g,
            threshold=tol,
            unit="m/s^2",
            still_s=n_still * still.window_s,
        )
    )

    s0 = still.static_start_s
    # advice, not a defect: most real walks start moving, and the biases are then estimated
    # from the still moments found later (gyro_bias) or not at all
    status = "pass" if s0 >= cs.static_min_s else "info"
    msg = (
        f"phone still for the first {s0:.1f} s"
        if s0 > 0
        else "the phone moves from the first sample"
    )
    if status == "info":
        msg += (
            f"; holding it still for {cs.static_min_s:g} s at the start would let the biases "
            "be estimated there"
        )
    checks.append(
        make_check("static_start", status, msg, value=s0, threshold=cs.static_min_s, unit="s")
    )

    lead = round(s0 / still.window_s)
    use = np.zeros_like(still.still)
    if lead >= 1:
        use[:lead] = True
        where = f"first {s0:.1f} s"
    else:
        use = still.still.copy()
        where = f"{n_still * still.window_s:.1f} s of still windows"
    weights = still.gyro_weight[use].astype(float)
    if weights.sum() <= 0:
        checks.append(skip("gyro_bias", "no still moment to measure the gyro bias"))
    else:
        bias = (still.gyro_mean[use] * weights[:, None]).sum(axis=0) / weights.sum()
        mag = float(np.linalg.norm(bias))
        status = "warn" if mag > cs.gyro_bias_warn else "pass"
        msg = (
            f"{gyro_name} bias {mag:.4f} rad/s ({', '.join(f'{b:+.4f}' for b in bias)}) "
            f"over the {where}"
        )
        if info_bias is not None:
            msg += f"; info.json imu_init_gyro_bias |{np.linalg.norm(info_bias):.4f}|"
        checks.append(
            make_check(
                "gyro_bias",
                status,
                msg,
                value=mag,
                threshold=cs.gyro_bias_warn,
                unit="rad/s",
                bias=bias,
            )
        )
    return checks


# --- ground truth ----------------------------------------------------------------------------


def gt_source_check(source: str | None, layout: str | None) -> Check:
    if source is None:
        return skip("gt_source", "no ground-truth pose stream (IMU-only recording)")
    if source == "pose_sensor" or layout == "tango":
        return make_check("gt_source", "pass", f"ground truth from {source}", value=source)
    return make_check(
        "gt_source",
        "warn",
        f"ground truth from {source}: the sensor-frame pose "
        "(android_sensor_pose.txt) is missing, the camera-to-IMU rotation must be "
        "estimated",
        value=source,
    )


def ground_truth_checks(
    name: str,
    t_s: np.ndarray,
    pos: np.ndarray,
    up: str,
    imu_span: tuple[float, float],
    cs: CheckSettings,
    series: Series,
    *,
    split_gaps: Sequence[SplitPoint] = (),
) -> list[Check]:
    """Tracking gaps, jumps, speed and path of ground-truth positions ``pos`` at ``t_s``."""
    checks: list[Check] = []
    gaps = find_gaps(t_s, cs.pose_gap_warn_s)
    lost = float(gaps[:, 1].sum()) if len(gaps) else 0.0
    span = max(imu_span[1] - imu_span[0], 1e-9)
    covered = max(0.0, min(t_s[-1], imu_span[1]) - max(t_s[0], imu_span[0])) - lost
    coverage = covered / span
    status: Status = "warn" if len(gaps) or coverage < cs.gt_coverage_warn else "pass"
    if len(gaps):
        msg = (
            f"{len(gaps)} tracking gap(s) over {cs.pose_gap_warn_s:g} s, {lost:.1f} s lost, "
            f"longest {gaps[:, 1].max():.2f} s at {gaps[int(np.argmax(gaps[:, 1])), 0]:.1f} s"
        )
    else:
        msg = f"no tracking gap over {cs.pose_gap_warn_s:g} s"
    if split_gaps:
        msg += (
            f"; {len(split_gaps)} source tracking gap(s) up to "
            f"{max(p.gap_s for p in split_gaps):.2f} s split out of the segments"
        )
    msg += f"; ground truth covers {_pct(coverage)} of the IMU span"
    checks.append(
        make_check(
            "gt_tracking_gaps",
            status,
            msg,
            stream=name,
            value=float(gaps[:, 1].max()) if len(gaps) else 0.0,
            threshold=cs.pose_gap_warn_s,
            unit="s",
            coverage=coverage,
            count=len(gaps),
            where=gaps[:GAP_DETAIL_LIMIT],
        )
    )

    # jumps: speed over a short baseline, and across each gap
    short = speed_series(t_s, pos, cs.pose_gap_warn_s, cs.jump_window_s)
    fast = np.nan_to_num(short, nan=0.0) > cs.max_speed_mps
    starts, lengths = runs(fast)
    jump_t = list(t_s[starts])
    jump_v = [float(np.nanmax(short[s : s + n])) for s, n in zip(starts, lengths, strict=True)]
    if len(gaps):
        i = np.searchsorted(t_s, gaps[:, 0])
        across = np.linalg.norm(pos[i + 1] - pos[i], axis=1) / gaps[:, 1]
        for k in np.flatnonzero(across > cs.max_speed_mps):
            jump_t.append(float(gaps[k, 0]))
            jump_v.append(float(across[k]))
    n_j = len(jump_t)
    status = "warn" if n_j else "pass"
    if n_j:
        worst = int(np.argmax(jump_v))
        msg = (
            f"{n_j} jump(s) faster than {cs.max_speed_mps:g} m/s, worst {jump_v[worst]:.1f} m/s "
            f"at {jump_t[worst]:.1f} s (relocalisation?)"
        )
    else:
        msg = f"no step faster than {cs.max_speed_mps:g} m/s over {cs.jump_window_s:g} s"
    checks.append(
        make_check(
            "gt_jumps",
            status,
            msg,
            stream=name,
            value=n_j,
            threshold=cs.max_speed_mps,
            unit="jumps",
            where=[[t, v] for t, v in zip(jump_t, jump_v, strict=True)][:10],
        )
    )
    xy = horizontal(pos, up)
    if n_j:
        series.jumps_xy = xy[np.searchsorted(t_s, np.array(jump_t))]

    speed = speed_series(t_s, horizontal(pos, up), cs.pose_gap_warn_s, SPEED_BASELINE_S)
    finite = speed[np.isfinite(speed)]
    if len(finite):
        med, p95, top = (float(np.percentile(finite, q)) for q in (50, 95, 100))
        status = "warn" if p95 > cs.max_speed_mps else "pass"
        checks.append(
            make_check(
                "gt_speed",
                status,
                f"horizontal speed median {med:.2f} m/s, 95% {p95:.2f} m/s, max {top:.2f} m/s",
                stream=name,
                value=p95,
                threshold=cs.max_speed_mps,
                unit="m/s",
                median=med,
                max=top,
            )
        )
        dt = np.diff(t_s)
        ok = (dt <= cs.pose_gap_warn_s) & np.isfinite(speed[:-1])
        path = float(np.sum(speed[:-1][ok] * dt[ok]))
        status = "warn" if path < cs.min_path_length_m else "pass"
        extent = np.nanmax(xy, axis=0) - np.nanmin(xy, axis=0)
        checks.append(
            make_check(
                "gt_path_length",
                status,
                f"walked {path:.1f} m horizontally, extent {extent[0]:.0f} x {extent[1]:.0f} m",
                stream=name,
                value=path,
                threshold=cs.min_path_length_m,
                unit="m",
            )
        )
    else:
        checks += [
            skip("gt_speed", "too few ground-truth samples", name),
            skip("gt_path_length", "too few ground-truth samples", name),
        ]

    gap_xy = np.zeros((0, 2, 2))
    if len(gaps):
        i = np.searchsorted(t_s, gaps[:, 0])
        gap_xy = np.stack([xy[i], xy[i + 1]], axis=1)
    series.trajectory = {"t_s": t_s, "xy": xy, "speed": speed, "gap_xy": gap_xy}
    return checks


# --- synchronisation and world frame -------------------------------------------------------


def clock_model_series(sync: SyncDiagnostics) -> dict[str, Any]:
    """Chunk estimates (s since the first chunk) and the clock model through them, in ms."""
    chunks = sync.time_offset_chunks
    t0 = min(c.t_ns for c in chunks)
    ref = sync.time_offset_reference_ns or t0
    d0, drift = sync.time_offset_s, sync.time_drift
    if sync.time_offset_method != "xcorr" and sync.time_offset_estimate_s is not None:
        d0, drift = sync.time_offset_estimate_s, 0.0  # the data's own estimate, not applied

    def model_ms(t_ns: np.ndarray) -> np.ndarray:
        return (d0 + drift * ((t_ns - ref) / 1e9 + d0)) * 1e3

    est = [c for c in chunks if c.offset_s is not None]
    t_est = np.array([c.t_ns for c in est], dtype=np.int64)
    agree = np.array([c.status == "agrees" for c in est], dtype=bool)
    off = np.array([c.offset_s for c in est], dtype=float) * 1e3
    resid = off[agree] - model_ms(t_est[agree]) if agree.any() else np.zeros(0)
    sigma = float(np.std(resid, ddof=1)) if len(resid) >= 2 else float("nan")
    line_t = np.array([min(c.t_ns for c in chunks), max(c.t_ns for c in chunks)], np.int64)
    return {
        "t_s": (t_est - t0) / 1e9,
        "offset_ms": off,
        "agrees": agree,
        "sigma_ms": sigma,
        "skipped_t_s": np.array([(c.t_ns - t0) / 1e9 for c in chunks if c.offset_s is None]),
        "line_t_s": (line_t - t0) / 1e9,
        "line_ms": model_ms(line_t),
        "stderr_ms": (sync.time_offset_stderr_s or float("nan")) * 1e3,
        "drift_ms_per_min": sync.time_drift * 6e4,
        "method": sync.time_offset_method,
        "reliable": sync.time_offset_reliable,
        "segments_s": [((s.start_ns - t0) / 1e9, (s.end_ns - t0) / 1e9) for s in sync.segments],
    }


def _clock_offset_problems(sync: SyncDiagnostics, cs: CheckSettings) -> tuple[list[str], Status]:
    """What is wrong with the clock offset; an unreliable estimate without an override fails."""
    if sync.time_offset_method != "override" and not sync.time_offset_reliable:
        still = sync.rotation_std_rad_s is not None and sync.rotation_std_rad_s < MIN_ROTATION_STD
        fix = (
            "the walk is too still to align the clocks: record again turning the phone while "
            "walking, or pass --time-offset S when the clocks are known"
            if still
            else "pass --time-offset S when the clocks are known"
        )
        return [f"not estimated reliably, ground truth not aligned; {fix}"], "fail"
    problems = []
    low = sync.time_offset_confidence < cs.offset_confidence_warn
    if sync.time_offset_method == "xcorr" and low:
        problems.append(f"low confidence (< {cs.offset_confidence_warn:g})")
    for seg in sync.segments:
        r = seg.chunk_residual_s
        if r is not None and abs(r) > AGREE_S:
            problems.append(f"segment {seg.name} sits {r * 1e3:+.2f} ms off the clock model")
    return problems, "warn" if problems else "pass"


def acce_calibration_check(sync: SyncDiagnostics) -> Check:
    """The accelerometer calibration of sync.json, and world gravity before / after it."""
    if sync.ground_truth_source is None:
        return skip("acce_calibration", "no ground truth to calibrate against")
    before, after = sync.world_gravity_before_deg, sync.world_gravity_after_deg
    gravity = (
        f"; world gravity {before:.2f} deg off +Z before, {after:.2f} deg after"
        if before is not None and after is not None
        else ""
    )
    details: dict[str, Any] = {
        "before_deg": before,
        "after_deg": after,
        "bias": sync.acce_bias,
        "bias_stderr": sync.acce_bias_stderr,
        "scale": sync.acce_scale,
    }
    if sync.acce_bias is None:
        msg = f"not calibrated: {sync.acce_calibration_note}{gravity}"
        return make_check("acce_calibration", "info", msg, **details)
    se = sync.acce_bias_stderr or [float("nan")] * 3
    bias = ", ".join(f"{b:+.3f} +- {e:.3f}" for b, e in zip(sync.acce_bias, se, strict=True))
    scale = (
        "scale " + ", ".join(f"{v:.4f}" for v in sync.acce_scale) if sync.acce_scale else "scale 1"
    )
    msg = f"accelerometer bias ({bias}) m/s^2, {scale}, from {sync.acce_fit_seconds:.0f} s{gravity}"
    if sync.acce_calibration_note:
        msg += f" ({sync.acce_calibration_note})"
    return make_check("acce_calibration", "pass", msg, value=after, unit="deg", **details)


def sync_file_checks(
    sync: SyncDiagnostics | None, cs: CheckSettings, series: Series
) -> list[Check]:
    if sync is None:
        return [
            skip("clock_offset", NOT_COMPILED),
            skip("camera_to_imu", NOT_COMPILED),
            skip("resample_residual", NOT_COMPILED),
            skip("acce_calibration", NOT_COMPILED),
        ]
    checks: list[Check] = []
    off_ms = sync.time_offset_s * 1e3
    conf = sync.time_offset_confidence
    if sync.time_offset_method == "none":
        checks.append(skip("clock_offset", "no ground truth to align"))
    else:
        problems, status = _clock_offset_problems(sync, cs)
        msg = (
            f"pose clock - IMU clock {off_ms:+.1f} ms ({sync.time_offset_method}"
            + (
                f", +- {sync.time_offset_stderr_s * 1e3:.2f} ms"
                if sync.time_offset_stderr_s is not None
                else ""
            )
            + f"), confidence {conf:.2f}"
        )
        if problems:
            msg += ": " + "; ".join(problems)
        if sync.time_offset_note:
            msg += f" ({sync.time_offset_note})"
        lags = np.asarray(sync.xcorr_lags_s, float)
        checks.append(
            make_check(
                "clock_offset",
                status,
                msg,
                value=conf,
                threshold=cs.offset_confidence_warn,
                unit="confidence",
                offset_s=sync.time_offset_s,
                offset_stderr_s=sync.time_offset_stderr_s,
                method=sync.time_offset_method,
            )
        )
        if sync.time_offset_chunks:
            series.clock_model = clock_model_series(sync)
        if len(lags):
            series.xcorr = {
                "lags_s": lags,
                "values": np.asarray(sync.xcorr_values, float),
                "chosen_s": sync.time_offset_s,
                "confidence": conf,
            }
    if sync.camera_to_imu_residual_deg is None and sync.sensor_frame_check_deg is not None:
        r = sync.sensor_frame_check_deg
        status = "warn" if not r <= cs.camera_to_imu_warn_deg else "pass"
        checks.append(
            make_check(
                "camera_to_imu",
                status,
                f"sensor-frame pose used as the IMU frame: the gyro needs a "
                f"{r:.2f} deg rotation to match its rates",
                value=r,
                threshold=cs.camera_to_imu_warn_deg,
                unit="deg",
            )
        )
    elif sync.camera_to_imu_residual_deg is None:
        checks.append(
            skip(
                "camera_to_imu",
                "no camera-to-IMU rotation estimated"
                + (
                    f" (ground truth {sync.ground_truth_source})"
                    if sync.ground_truth_source
                    else ""
                ),
            )
        )
    else:
        r = sync.camera_to_imu_residual_deg
        status = "warn" if r > cs.camera_to_imu_warn_deg else "pass"
        q = sync.camera_to_imu_wxyz
        ang = f"rotation {float(quat.angle_deg(np.array(q), quat.IDENTITY)):.1f} deg, " if q else ""
        checks.append(
            make_check(
                "camera_to_imu",
                status,
                f"camera-to-IMU {ang}residual {r:.2f} deg",
                value=r,
                threshold=cs.camera_to_imu_warn_deg,
                unit="deg",
            )
        )
    if not sync.resample_residual:
        checks.append(skip("resample_residual", "sync.json lists no resampling residuals"))
    for key, res in sorted(sync.resample_residual.items()):
        stream, unit, thr = _residual_unit(key, cs)
        status = "warn" if not res <= thr else "pass"
        checks.append(
            make_check(
                "resample_residual",
                status,
                f"RMS {res:.3g} {unit} between the "
                "grid interpolated back to the input times and the input",
                stream=stream,
                value=res,
                threshold=thr,
                unit=unit,
                key=key,
            )
        )
    checks.append(acce_calibration_check(sync))
    return checks


def _residual_unit(key: str, cs: CheckSettings) -> tuple[str, str, float]:
    """sync.json residual key -> (stream, unit, warn threshold): ``game_rv_deg``, ``pose_pos_m``
    carry their unit; a bare stream name is in the stream's own unit."""
    if key.endswith("_deg"):
        return key[:-4], "deg", cs.resample_residual_warn_deg
    if key.endswith("_m"):
        return key[:-2], "m", cs.resample_residual_warn_m
    unit = STREAMS[key].unit if key in STREAMS else ""
    return key, unit, cs.resample_residual_warn


def grv_drift_check(
    t_s: np.ndarray, err_deg: np.ndarray, cs: CheckSettings, series: Series, *, note: str = ""
) -> Check:
    ok = np.isfinite(err_deg)
    t, e = t_s[ok], err_deg[ok]
    if len(t) < 10 or t[-1] - t[0] < 10.0:
        return skip("grv_drift", "ground truth too short to measure drift")
    a = np.vstack([np.ones_like(t), t - t[0]]).T
    coef, *_ = np.linalg.lstsq(a, e, rcond=None)
    slope = abs(float(coef[1])) * 60.0
    minutes = (t[-1] - t[0]) / 60.0
    status: Status = "warn" if slope > cs.grv_drift_warn_deg_per_min else "pass"
    series.ori_error = {"t_s": t, "err_deg": e, "fit_deg": a @ coef}
    msg = (
        f"game rotation vector drifts {slope:.2f} deg/min against the ground truth "
        f"(error {e[-1]:.1f} deg after {minutes:.1f} min, median {np.median(e):.1f} deg){note}"
    )
    return make_check(
        "grv_drift",
        status,
        msg,
        value=slope,
        threshold=cs.grv_drift_warn_deg_per_min,
        unit="deg/min",
        end_error_deg=float(e[-1]),
        median_deg=float(np.median(e)),
    )


def orientation_error_deg(q_est: np.ndarray, q_gt: np.ndarray) -> np.ndarray:
    return quat.angle_deg(q_est, q_gt)


def world_gravity_check(
    t_s: np.ndarray,
    acce_world: np.ndarray,
    up: str,
    cs: CheckSettings,
    series: Series,
    *,
    note: str = "",
) -> Check:
    upv = up_vector(up)
    usable = plausible(acce_world, "acce")
    mean = acce_world[usable].mean(axis=0) if usable.any() else np.full(3, np.nan)
    tilt = float(angle_between_deg(mean, upv))
    status, thr = graded(tilt, cs.world_gravity_warn_deg, cs.world_gravity_fail_deg)
    axis = "+Y" if up == "y" else "+Z"
    msg = (
        f"mean world-frame acce ({', '.join(f'{m:.2f}' for m in mean)}) m/s^2 is "
        f"{tilt:.2f} deg off {axis}{note}"
    )
    if not usable.all():
        msg += f"; {np.count_nonzero(~usable)} implausible samples left out"
    # what is judged, as it builds up: the angle of the mean from the start to each time
    total = np.cumsum(np.where(usable[:, None], acce_world, 0.0), axis=0)
    count = np.cumsum(usable)
    pick = decimate_index(len(t_s), 2000)
    pick = pick[t_s[pick] >= t_s[0] + min(1.0, 0.1 * (t_s[-1] - t_s[0]))]  # past the first second
    running = total[pick] / np.maximum(count[pick], 1)[:, None]
    # window means for the figure: 1 s, longer for long recordings (turns average out)
    span = float(t_s[-1] - t_s[0])
    win = float(np.clip(span / 300.0, 1.0, 10.0))
    edges = t_s[0] + win * np.arange(int(span // win) + 1)
    if len(edges) >= 2:
        counts, wmean, _ = window_stats(t_s, np.where(usable[:, None], acce_world, np.nan), edges)
        keep = counts >= 0.5 * np.median(counts)
        series.world = {
            "t_s": edges[:-1][keep] + win / 2,
            "acce": wmean[keep],
            "window_s": np.array(win),
            "running_t_s": t_s[pick],
            "running_tilt_deg": np.where(count[pick] > 0, angle_between_deg(running, upv), np.nan),
            "judged_deg": np.array(tilt),
        }
        series.world_up = up
    return make_check(
        "world_gravity",
        status,
        msg,
        value=tilt,
        threshold=thr,
        unit="deg",
        mean=mean,
        warn_deg=cs.world_gravity_warn_deg,
        fail_deg=cs.world_gravity_fail_deg,
    )


def world_gyro_check(
    t_s: np.ndarray, gyro_world: np.ndarray, q_gt: np.ndarray, cs: CheckSettings, series: Series
) -> Check:
    """RMS difference of the world-frame gyro and the ground truth's angular velocity, both
    averaged over the same :data:`WORLD_GYRO_WINDOW_S` windows (grid data)."""
    if len(t_s) < 3:
        return skip("world_gyro", "too few samples")
    dt = float(np.median(np.diff(t_s)))
    k = max(1, round(WORLD_GYRO_WINDOW_S / dt))
    idx = np.arange(0, len(t_s) - k, k)
    if len(idx) < 3:
        return skip("world_gyro", "recording too short")
    q = quat.unflip(quat.normalize(q_gt))
    rel = quat.multiply(q[idx + k], quat.conjugate(q[idx]))
    omega_gt = quat.to_rotvec(rel) / (t_s[idx + k] - t_s[idx])[:, None]
    cs_g = np.vstack([np.zeros((1, 3)), np.cumsum(np.nan_to_num(gyro_world), axis=0)])
    omega_imu = (cs_g[idx + k] - cs_g[idx]) / k
    diff = np.linalg.norm(omega_imu - omega_gt, axis=1)
    rms = float(np.sqrt(np.mean(diff**2)))
    ref = float(np.sqrt(np.mean(np.sum(omega_gt**2, axis=1))))
    status, thr = graded(rms, cs.world_gyro_warn_rad_s, cs.world_gyro_fail_rad_s)
    tc = t_s[idx] + k * dt / 2
    if series.world is not None:
        series.world["gyro_t_s"] = tc
        series.world["gyro_imu"] = omega_imu
        series.world["gyro_gt"] = omega_gt
    msg = (
        f"RMS world gyro - ground-truth angular velocity {rms:.3f} rad/s over "
        f"{WORLD_GYRO_WINDOW_S:g} s windows (signal RMS {ref:.2f} rad/s)"
    )
    return make_check(
        "world_gyro",
        status,
        msg,
        value=rms,
        threshold=thr,
        unit="rad/s",
        warn_rad_s=cs.world_gyro_warn_rad_s,
        fail_rad_s=cs.world_gyro_fail_rad_s,
    )


def status_counts(checks: Sequence[Check]) -> dict[str, int]:
    out = {"pass": 0, "info": 0, "warn": 0, "fail": 0, "skip": 0}
    for c in checks:
        out[c.status] += 1
    return out
