"""Compile a recording in memory: clock offset, frames, gaps, exact grid, calibration figures.

:func:`compile_recording` takes an ingested (or freshly parsed) recording and a recipe and
returns one :class:`CompiledSegment` per continuous span, ready for the writers. Nothing here
touches the file system.

The result is format-neutral (:mod:`collector.model.compiled` states its conventions); the writers
derive their files from it.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from collector import __version__
from collector.core import quat
from collector.core.errors import ClockOffsetError, SyncError
from collector.core.timing import NS_PER_MS, NS_PER_S
from collector.model.compiled import (
    BiasSource,
    Calibration,
    ClockModel,
    CompiledRecording,
    CompiledSegment,
    Frames,
    Provenance,
    Quality,
    SegmentMetadata,
)
from collector.model.diagnostics import (
    BandPoint,
    ChunkOffset,
    ClockFitRecord,
    DroppedSpan,
    SegmentSpan,
    SplitPoint,
    SyncDiagnostics,
)
from collector.model.recipe import Recipe
from collector.model.recording import Recording, Stream
from collector.model.streams import (
    IMU_REQUIRED,
    IMU_STREAMS,
    OPTIONAL_IMU,
    POSE_STREAMS,
    QUATERNION_STREAMS,
    STANDARD_GRAVITY,
)
from collector.sync import attitude, calibration, clock, frames
from collector.sync.resample import (
    grid,
    interp_linear,
    interp_slerp,
    period_ns,
    residual_linear,
    residual_slerp_deg,
)
from collector.sync.segments import Plan, plan_segments

#: An optional stream covering less than this fraction of the span of the required streams is
#: left out (with a notice) rather than allowed to cut the recording short.
OPTIONAL_MIN_COVERAGE = 0.9
#: A camera pose needs at least this many rate windows to fit its rotation to the IMU.
MIN_CAMERA_FIT_WINDOWS = 50
#: Static-stretch and ground-truth gyro biases further apart than this (rad/s) get a notice.
GYRO_BIAS_DISAGREE = 0.01
#: Resampling residuals are evaluated on at most this many source samples per stream.
RESIDUAL_MAX_SAMPLES = 100_000
IDENTITY = [1.0, 0.0, 0.0, 0.0]


@dataclass
class _Piece:
    """One span resampled onto the grid, before the writers' conventions are applied."""

    t: np.ndarray
    values: dict[str, np.ndarray]  # canonical stream -> (N, C), device frame
    residual: dict[str, float]
    pos: np.ndarray | None = None  # pose world, then output world
    q_ws: np.ndarray | None = None  # IMU orientation, pose world
    q_out: np.ndarray | None = None  # IMU orientation, Z-up output world
    gravity_derived: bool = False
    attitude_derived: bool = False


@dataclass
class _GroundTruth:
    source: str
    t_ns: np.ndarray  # IMU clock
    pos: np.ndarray  # pose world
    q_ws: np.ndarray  # IMU orientation in the pose world
    fit: clock.RateFit | None


def ground_truth_source(rec: Recording) -> str | None:
    """The preferred pose stream present: the sensor-frame pose, else the camera pose."""
    for name in POSE_STREAMS:
        s = rec.get(name)
        if s is not None and len(s) >= 3:
            return name
    return None


def clock_gyro(rec: Recording) -> str:
    """The gyro the ground truth is aligned with: the raw sensor's where the recorder logged it
    (RoNIN's loader reads ``gyro_uncalib``; a fused, calibrated gyro may be delivered later: on
    the shared iPhone recording Core Motion's by about 6 ms), else the one gyro."""
    raw = rec.get("gyro_uncalib")
    return "gyro_uncalib" if raw is not None and len(raw) >= 2 else "gyro"


def clock_diagnostics(rec: Recording, recipe: Recipe) -> SyncDiagnostics | None:
    """What the sync stage finds of the clocks of ``rec``, without compiling it: the verdict
    ``collector run`` gives (``validate`` of a raw folder judges the same walk the same way);
    None without a gyro or a ground truth. Where ``run`` refuses the clocks (a ground truth that
    never overlaps the IMU, stamps that cannot define rates), no offset is estimated and the
    note is ``run``'s line."""
    gyro, source = rec.get(clock_gyro(rec)), ground_truth_source(rec)
    if gyro is None or len(gyro) < 2 or source is None:
        return None
    diag = _new_diagnostics(rec, source, period_ns(recipe.resample.hz))
    try:
        _synchronise(rec, source, gyro, recipe, diag, diag.notices)
    except ClockOffsetError:
        pass  # diag holds what the stage found
    except SyncError as e:
        diag = _new_diagnostics(rec, source, period_ns(recipe.resample.hz))
        diag.time_offset_note = e.one_line()
    return diag


def _clock_resolution_s(rec: Recording, names: tuple[str, ...]) -> float:
    """The coarsest clock resolution among the streams ``names`` (s), from the manifest."""
    res = [m.clock_resolution_ns for n in names if (m := rec.manifest.streams.get(n)) is not None]
    return max(res, default=0) / NS_PER_S


def _new_diagnostics(rec: Recording, source: str | None, step: int) -> SyncDiagnostics:
    return SyncDiagnostics(
        recording=rec.name,
        grid_hz=NS_PER_S / step,
        time_offset_s=0.0,
        time_offset_method="none",
        time_offset_confidence=0.0,
        time_offset_reliable=False,
        ground_truth_source=source,
    )


def compile_recording(
    rec: Recording, recipe: Recipe, *, release_streams: bool = False
) -> CompiledRecording:
    """Synchronise, split and resample ``rec`` into compiled segments (in memory).

    ``release_streams``: the caller hands ``rec`` over, and each raw stream is dropped from
    ``rec.streams`` as soon as it is resampled, so the raw and the resampled arrays of the whole
    recording are never all held at once (the peak memory of ``collector run``).
    """
    rs = recipe.resample
    step = period_ns(rs.hz)
    for name in IMU_REQUIRED:
        if rec.get(name) is None or len(rec.streams[name]) < 2:
            raise SyncError(f"stream {name} is missing or empty", path=rec.path)
    gyro = rec.streams[clock_gyro(rec)]
    source = ground_truth_source(rec)
    diag = _new_diagnostics(rec, source, step)
    notices: list[str] = []
    gt = None
    if source is None:
        notices.append(
            "no ground-truth pose in this recording: wrote an IMU-only compiled recording "
            "(no pose/ datasets; RoNIN's GlobSpeedSequence needs pose/tango_pos to train)"
        )
    else:
        gt = _synchronise(rec, source, gyro, recipe, diag, notices)

    del gyro  # a reference to a raw stream, which may be released below
    plan, used = _plan(rec, gt, recipe, step, notices, diag)
    static = _static_stretch(rec, used, recipe)  # needs the raw gyro and accelerometer
    pieces = _resample_spans(rec, used, gt, plan, step, release=release_streams)

    if gt is not None:
        total = np.zeros(3)
        count = 0
        for p in pieces:
            assert p.q_ws is not None
            total += frames.world_acce_sum(p.q_ws, p.values["acce"])
            count += len(p.t)
        try:
            up = frames.find_up(total, count)
        except SyncError as e:  # about the accelerometer: name its file
            raise SyncError(e.message, path=_input_file(rec, "acce"), expected=e.expected,
                            hint=e.hint) from None  # fmt: skip
        diag.up_axis_pose_world = [round(float(x), 6) for x in up.measured]
        diag.up_axis_tilt_deg = round(up.tilt_deg, 4)
        diag.pose_world_to_output_wxyz = [float(x) for x in up.q_out_from_pose]
        if not up.snapped:
            notices.append(
                "measured up direction is more than "
                f"{frames.AXIS_SNAP_DEG:g} deg from every pose-world axis; used it as measured, "
                "but the pose world is level: acce.txt's axes do not match the ground truth"
            )
        for p in pieces:
            assert p.pos is not None and p.q_ws is not None  # every piece has ground truth here
            p.pos = quat.rotate(up.q_out_from_pose, p.pos)
            p.q_out = quat.unflip(quat.multiply(up.q_out_from_pose, p.q_ws))
            p.q_ws = None  # the pose-world copy is no longer needed

    if gt is not None:
        spans = [
            calibration.AcceSpan(diag.grid_hz, p.values["acce"], p.q_out, p.pos)
            for p in pieces
            if p.q_out is not None and p.pos is not None
        ]
        cs = recipe.checks
        cal = calibration.fit_acce_calibration(spans, cs.max_speed_mps, cs.jump_window_s)
        _record_acce(diag, cal)
        del spans  # they hold the pieces' arrays, which _finish hands over column-major
    bias, bias_source = _gyro_bias(static, used, gt, diag, notices)
    _derive_attitude(pieces, used, bias, diag, notices)
    _derive_gravity(pieces, used, notices)

    names = [rec.name] if len(pieces) == 1 else [f"{rec.name}_s{k}" for k in range(len(pieces))]
    diag.segments = [
        SegmentSpan(name=n, start_ns=int(p.t[0]), end_ns=int(p.t[-1]), rows=len(p.t))
        for n, p in zip(names, pieces, strict=True)
    ]
    if gt is not None:
        _check_segment_clocks(diag, notices)
    diag.dropped_segments = [
        DroppedSpan(start_ns=s.start_ns, end_ns=s.end_ns, reason=r) for s, r in plan.dropped
    ]
    diag.splits = [
        SplitPoint(stream=g.stream, start_ns=g.start_ns, end_ns=g.end_ns, gap_s=round(g.gap_s, 6))
        for g in plan.splits
    ]
    for g in plan.splits:
        notices.append(
            f"{g.stream} gap of {g.gap_s:.2f} s ([{g.start_ns}, {g.end_ns}] ns, IMU clock) "
            "not bridged: the recording is split there"
        )
    for cut in plan.stranded:  # (the ground truth is planned as "pose")
        source = gt.source if gt is not None and cut.stream == "pose" else cut.stream
        notices.append(cut.notice(str(_input_file(rec, source))))
    for span, reason in plan.dropped:
        notices.append(
            f"dropped {span.duration_s:.2f} s at [{span.start_ns}, {span.end_ns}] ns: {reason}"
        )
    diag.notices = notices
    date = _recording_date(rec)
    segments = [
        _finish(rec, recipe, n, k, len(pieces), p, bias, bias_source, diag, date)
        for k, (n, p) in enumerate(zip(names, pieces, strict=True))
    ]
    return CompiledRecording(rec.name, segments, diag, notices)


# --- synchronisation ---------------------------------------------------------------------------


def _synchronise(
    rec: Recording,
    source: str,
    gyro: Stream,
    recipe: Recipe,
    diag: SyncDiagnostics,
    notices: list[str],
) -> _GroundTruth:
    rs = recipe.resample
    pose = rec.streams[source]
    for name in ("gyro", source):
        try:
            clock.check_stamps(rec.streams[name].t_ns, name)
        except SyncError as e:
            raise SyncError(e.message, path=_input_file(rec, name), expected=e.expected,
                            hint=e.hint) from None  # fmt: skip
    q_raw = quat.unflip(quat.normalize(pose.values[:, 3:7]))
    est = clock.estimate_offset(
        gyro.t_ns, gyro.values, pose.t_ns, q_raw, search_s=rs.time_offset_search_s,
        imu_gap_s=rs.imu_gap_s, tolerance_s=rs.clock_tolerance_ms * 1e-3,
        resolution_s=_clock_resolution_s(rec, ("gyro", source)),
    )  # fmt: skip
    diag.time_offset_chunks = [
        ChunkOffset(
            t_ns=c.t_ns,
            span_s=round(c.span_s, 4),
            status=c.status,
            offset_s=c.offset_s,
            stderr_s=_finite_or_none(c.stderr_s),
            peak=_finite_or_none(c.peak),
        )
        for c in est.chunks
    ]
    diag.time_offset_tolerance_s = rs.clock_tolerance_ms * 1e-3
    if est.fits:
        diag.time_offset_model = est.model
        diag.time_offset_fits = [
            ClockFitRecord(
                model=f.name,
                offset_s=f.offset_s,
                offset_stderr_s=f.offset_stderr_s,
                drift=f.drift,
                drift_stderr=f.drift_stderr,
                chi2=round(f.chi2, 4),
                dof=f.dof,
            )
            for f in est.fits
        ]
        diag.time_offset_band = [
            BandPoint(t_ns=est.reference_ns + round(t * NS_PER_S), stderr_s=sigma)
            for t, sigma in est.band
        ]
        diag.time_offset_model_error_s = _finite_or_none(est.model_error_s)
        diag.time_offset_consistency_p = _finite_or_none(est.consistency_p)
    diag.time_offset_chunks_used = est.chunks_used
    diag.time_offset_chunks_agreeing = est.chunks_agreeing
    diag.time_drift_fitted = _finite_or_none(est.drift) if est.chunks else None
    diag.time_drift_stderr = _finite_or_none(est.drift_stderr)
    diag.time_offset_reference_ns = est.reference_ns or int(gyro.t_ns[0])
    if est.estimate_ns is not None:
        diag.time_offset_estimate_s = est.estimate_ns / NS_PER_S
        diag.time_offset_estimate_reliable = est.reliable
    drift = 0.0
    if rs.time_offset_s is not None:
        offset_ns = round(rs.time_offset_s * NS_PER_S)
        suggested = (
            f"; the data suggest {est.estimate_ns / NS_PER_MS:+.2f} ms"
            f"{_pm_ms(est.stderr_s)} ({'reliable' if est.reliable else 'not reliable'})"
            if est.estimate_ns is not None
            else "; the data gave no estimate"
        )
        diag.time_offset_method = "override"
        diag.time_offset_confidence = 0.0
        diag.time_offset_reliable = True
        diag.time_offset_note = f"given by --time-offset {rs.time_offset_s:g} s{suggested}"
    else:
        offset_ns = est.offset_ns
        drift = est.applied_drift
        diag.time_offset_method = est.method
        diag.time_offset_confidence = round(est.confidence, 4)
        diag.time_offset_reliable = est.reliable
        diag.time_offset_note = est.note
        diag.time_offset_stderr_s = _finite_or_none(est.stderr_s)
    diag.time_drift = drift
    diag.time_offset_s = offset_ns / NS_PER_S
    diag.xcorr_lags_s = est.lags_s
    diag.xcorr_values = est.values
    diag.time_offset_peak = _finite_or_none(est.peak)
    diag.time_offset_second_peak = _finite_or_none(est.second_peak)
    diag.rotation_std_rad_s = _finite_or_none(est.rotation_std)
    if diag.time_offset_method == "none":  # no estimate, no override: nothing to align with
        reach = round(clock.OUTER_FACTOR * rs.time_offset_search_s * NS_PER_S)
        _refuse_disjoint(pose.t_ns, gyro, source, rec, reach, "no offset estimated")
        raise ClockOffsetError(
            f"clock offset not estimated, no dataset written: {est.note}", path=rec.path,
            sync=diag,
        )  # fmt: skip
    if not diag.time_offset_reliable:
        notices.append(
            f"{est.note}; the ground truth is aligned at the data's own estimate "
            f"({offset_ns / NS_PER_MS:+.2f}{_pm_ms(est.stderr_s)} ms), which the chunks do not "
            "confirm"
        )

    t_imu = _pose_to_imu(pose.t_ns, offset_ns, drift, diag.time_offset_reference_ns)
    _refuse_disjoint(t_imu, gyro, source, rec, 0, f"offset {offset_ns / NS_PER_MS:+.1f} ms")

    fit: clock.RateFit | None
    reuse = offset_ns == est.estimate_ns and not drift
    if source == "pose_sensor" and est.fit is not None and reuse:
        fit = est.fit  # fitted at this very offset by the estimator
    else:
        fit, g_rates, gt_rates = _rate_fit(gyro, t_imu, q_raw, 0, rs.imu_gap_s)
    if fit is not None:
        diag.rate_fit_rms_rad_s = round(fit.rms, 6)
        diag.gyro_bias_ground_truth = [float(x) for x in fit.bias]
    if source == "pose_sensor":
        q_cs = quat.IDENTITY.copy()
        if fit is not None:
            check = float(quat.angle_deg(quat.from_matrix(fit.rotation), quat.IDENTITY))
            diag.sensor_frame_check_deg = round(check, 4)
            if check > frames.SENSOR_FRAME_WARN_DEG:
                notices.append(
                    f"the sensor-frame pose needs a {check:.1f} deg rotation to match the gyro; "
                    "it may not be the IMU frame"
                )
    else:
        if fit is None or fit.windows < MIN_CAMERA_FIT_WINDOWS:
            raise SyncError(
                f"cannot estimate the camera-to-IMU rotation of {source}: too little "
                "overlapping rotation",
                path=rec.path,
                expected=f"at least {MIN_CAMERA_FIT_WINDOWS} pose windows with rotation",
            )
        cam = frames.camera_to_imu(fit, g_rates, gt_rates)
        q_cs = cam.q_cs_wxyz
        diag.camera_to_imu_wxyz = [float(x) for x in q_cs]
        diag.camera_to_imu_residual_deg = _finite_or_none(round(cam.residual_deg, 4))
        if cam.residual_deg > frames.CAMERA_RESIDUAL_WARN_DEG:
            notices.append(
                f"the camera pose's rates match the rotated gyro only to {cam.residual_deg:.1f} "
                "deg RMS: the camera-to-IMU rotation may not be fixed (display rotation?)"
            )
        notices.append(
            f"ground truth is the camera pose (stream {source}): IMU orientation = camera "
            "orientation * q_CS, q_CS estimated from angular velocities "
            f"({float(quat.angle_deg(q_cs, quat.IDENTITY)):.1f} deg)"
        )
    q_ws = quat.unflip(quat.multiply(q_raw, q_cs))
    return _GroundTruth(source, t_imu, pose.values[:, :3], q_ws, fit)


def _refuse_disjoint(
    t_imu: np.ndarray, gyro: Stream, source: str, rec: Recording, reach_ns: int, offset: str
) -> None:
    """Bad input: poses (on the IMU clock) that no shift within ``reach_ns`` brings onto the IMU."""
    lo, hi = max(int(t_imu[0]), int(gyro.t_ns[0])), min(int(t_imu[-1]), int(gyro.t_ns[-1]))
    if hi + reach_ns <= lo:
        raise SyncError(
            f"ground truth {source} never overlaps the IMU: poses span "
            f"[{int(t_imu[0])}, {int(t_imu[-1])}] ns, gyro [{int(gyro.t_ns[0])}, "
            f"{int(gyro.t_ns[-1])}] ns on the IMU clock ({offset})",
            path=rec.path,
            expected="poses recorded while the IMU was running",
            hint="check that the files belong to one recording, or pass --time-offset",
        )


def _check_segment_clocks(diag: SyncDiagnostics, notices: list[str]) -> None:
    """Each segment against the recording's one clock model: its offset and the chunks inside."""
    for seg in diag.segments:
        seg.time_offset_s = _offset_at(diag, seg.start_ns)
        inside = [
            c.offset_s - _offset_at(diag, c.t_ns)
            for c in diag.time_offset_chunks
            if c.offset_s is not None and seg.start_ns <= c.t_ns <= seg.end_ns
        ]
        if not inside or diag.time_offset_method not in ("xcorr", "xcorr_unreliable"):
            continue
        seg.chunk_residual_s = float(np.median(inside))
    for seg, residual in diag.segments_off_model():
        notices.append(
            f"segment {seg.name}: its chunks sit {residual * 1e3:+.2f} ms from "
            "the recording's clock model"
        )


def _pose_to_imu(t_pose: np.ndarray, offset_ns: int, drift: float, ref_ns: int) -> np.ndarray:
    """``t_imu = t_pose - (offset + drift * (t_pose - ref))``, in int64 ns."""
    if not drift:
        return t_pose - np.int64(offset_ns)
    rel = (t_pose - np.int64(ref_ns)).astype(np.float64)
    return t_pose - np.int64(offset_ns) - np.round(drift * rel).astype(np.int64)


def _offset_at(diag: SyncDiagnostics, t_imu_ns: int) -> float:
    """The clock model (s) at an IMU-clock instant."""
    ref = diag.time_offset_reference_ns or t_imu_ns
    elapsed_s = (t_imu_ns - ref) / NS_PER_S + diag.time_offset_s
    return diag.time_offset_s + diag.time_drift * elapsed_s


def _pm_ms(stderr_s: float) -> str:
    return f" +- {stderr_s * 1e3:.2f}" if np.isfinite(stderr_s) else ""


def _input_file(rec: Recording, stream: str) -> Path:
    info = rec.manifest.streams.get(stream)
    return Path(rec.manifest.source) / info.file if info is not None else rec.path


def _rate_fit(
    gyro: Stream, pose_t_ns: np.ndarray, q: np.ndarray, offset_ns: int, imu_gap_s: float
) -> tuple[clock.RateFit | None, np.ndarray, np.ndarray]:
    windows = clock.pose_rate_windows(pose_t_ns, q)
    gi = clock.GyroIntegral(gyro.t_ns, gyro.values, imu_gap_s)
    d = offset_ns / NS_PER_S
    a, b = gi.rel_s(windows.a_ns) - d, gi.rel_s(windows.b_ns) - d
    ok = gi.covered(a, b)
    if np.count_nonzero(ok) < 10:
        return None, np.zeros((0, 3)), np.zeros((0, 3))
    fit = clock.fit_rates(gi, a[ok] + d, b[ok] + d, windows.w[ok], d)
    return fit, gi.mean(a[ok], b[ok]), windows.w[ok]


# --- segments ----------------------------------------------------------------------------------


def _plan(
    rec: Recording,
    gt: _GroundTruth | None,
    recipe: Recipe,
    step: int,
    notices: list[str],
    diag: SyncDiagnostics,
) -> tuple[Plan, list[str]]:
    rs = recipe.resample
    imu_gap = round(rs.imu_gap_s * NS_PER_S)
    times = {name: rec.streams[name].t_ns for name in IMU_REQUIRED}
    gaps = dict.fromkeys(IMU_REQUIRED, imu_gap)
    if gt is not None:
        times["pose"] = gt.t_ns
        gaps["pose"] = round(rs.pose_gap_s * NS_PER_S)
    lo = max(int(t[0]) for t in times.values())
    hi = min(int(t[-1]) for t in times.values())
    if hi <= lo:
        raise SyncError(
            "the ground truth and the IMU streams share no time span", path=rec.path,
            hint="check that the files belong to one recording",
        )  # fmt: skip
    used = list(IMU_REQUIRED)
    for name in OPTIONAL_IMU:
        s = rec.get(name)
        if s is None or len(s) < 2:
            continue
        cover = (min(int(s.t_ns[-1]), hi) - max(int(s.t_ns[0]), lo)) / (hi - lo)
        if cover < OPTIONAL_MIN_COVERAGE:
            diag.dropped_streams.append(name)
            notices.append(
                f"stream {name} covers only {max(cover, 0.0):.0%} of the recording; left out"
            )
            continue
        times[name] = s.t_ns
        gaps[name] = imu_gap
        used.append(name)
    plan = plan_segments(
        times,
        gaps,
        step_ns=step,
        margin_ns=round(rs.margin_s * NS_PER_S),
        skip_front_ns=round(rs.skip_front_s * NS_PER_S),
        skip_end_ns=round(rs.skip_end_s * NS_PER_S),
        min_length_ns=round(rs.min_segment_s * NS_PER_S),
    )
    if plan.common is None:
        raise SyncError("the streams share no time span", path=rec.path)
    if not plan.kept:
        longest = max((s.duration_s for s, _ in plan.dropped), default=0.0)
        raise SyncError(
            f"no segment of at least {rs.min_segment_s:g} s: the longest continuous span of all "
            f"needed streams is {longest:.2f} s ({len(plan.splits)} gaps split the recording) "
            f"before the trims of each segment ({rs.margin_s:g} s margins, {rs.skip_front_s:g} s "
            f"skipped at the front, {rs.skip_end_s:g} s at the end)",
            path=rec.path,
            expected=f"a continuous span of {rs.min_segment_s:g} s after trims",
            hint="lower --skip-front / --skip-end, or resample.min_segment_s in a recipe "
            "(--recipe)",
        )
    return plan, used


def _resample_spans(
    rec: Recording,
    used: list[str],
    gt: _GroundTruth | None,
    plan: Plan,
    step: int,
    *,
    release: bool,
) -> list[_Piece]:
    """Every kept span of ``plan`` on its grid. Stream by stream (each one over all the spans),
    so that with ``release`` each raw stream is dropped from ``rec`` once it is resampled."""
    grids = [grid(span.start_ns, span.end_ns, step) for span in plan.kept]
    names = [*used, *(("pose_pos_m", "pose_ori_deg") if gt is not None else ())]

    def resample(name: str) -> list[tuple[np.ndarray, float]]:
        if name.startswith("pose_"):
            assert gt is not None
            what, ts = gt.source, gt.t_ns
            vs = gt.pos if name == "pose_pos_m" else gt.q_ws
        else:
            what, ts, vs = name, rec.streams[name].t_ns, rec.streams[name].values
        slerp = name in QUATERNION_STREAMS or name == "pose_ori_deg"
        done = []
        for t in grids:
            sub_t, sub_v = _subsample(ts, vs, t)
            if slerp:
                out = interp_slerp(ts, vs, t, what=what)
                done.append((out, residual_slerp_deg(sub_t, sub_v, t, out)))
            else:
                # the IMU's vectors column-major, as the writers take them (the position is
                # rotated into the output world first)
                out = interp_linear(
                    ts, vs, t, what=what, order="C" if name == "pose_pos_m" else "F"
                )
                done.append((out, residual_linear(sub_t, sub_v, t, out)))
        return done

    # The streams are independent and numpy releases the GIL in their searches and arithmetic,
    # so two threads resample them side by side.
    with ThreadPoolExecutor(max_workers=2) as pool:
        jobs = {pool.submit(resample, name): name for name in names}
        results: dict[str, list[tuple[np.ndarray, float]]] = {}
        for job in as_completed(jobs):
            name = jobs[job]
            results[name] = job.result()
            if release:
                rec.streams.pop(name, None)
    if release:
        rec.streams.clear()  # the poses and the streams left out: nothing reads them from here
    pieces = []
    for k, t in enumerate(grids):
        piece = _Piece(t, {}, {})
        res: dict[str, float] = {}
        for name in names:
            out, residual = results[name][k]
            if name == "pose_pos_m":
                piece.pos = out
            elif name == "pose_ori_deg":
                piece.q_ws = out
            else:
                piece.values[name] = out
            res[f"{name}_deg" if name in QUATERNION_STREAMS else name] = residual
        piece.residual = {k: round(v, 8) for k, v in res.items() if np.isfinite(v)}
        pieces.append(piece)
    return pieces


def _subsample(t: np.ndarray, v: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i0, i1 = np.searchsorted(t, [grid[0], grid[-1]], side="left")
    stride = max(1, (i1 - i0) // RESIDUAL_MAX_SAMPLES)
    return t[i0:i1:stride], v[i0:i1:stride]


# --- calibration -------------------------------------------------------------------------------


def _static_stretch(
    rec: Recording, used: list[str], recipe: Recipe
) -> calibration.StaticStretch | None:
    """The still stretch the gyro bias is taken from (none needed with gyro_uncalib)."""
    if "gyro_uncalib" in used:
        return None
    gyro, acce = rec.streams["gyro"], rec.streams["acce"]
    return calibration.find_static_stretch(
        gyro.t_ns, gyro.values, acce.t_ns, acce.values, recipe.checks.static_min_s
    )


def _gyro_bias(
    static: calibration.StaticStretch | None,
    used: list[str],
    gt: _GroundTruth | None,
    diag: SyncDiagnostics,
    notices: list[str],
) -> tuple[np.ndarray | None, BiasSource]:
    """The recording's gyro bias (``None`` when each segment takes it from gyro_uncalib)."""
    if "gyro_uncalib" in used:
        diag.gyro_bias_source = "gyro_uncalib"
        return None, "gyro_uncalib"
    gt_bias = gt.fit.bias if gt is not None and gt.fit is not None else None
    source: BiasSource
    if static is not None:
        bias, source = static.gyro_mean, "static"
        diag.static_stretch_ns = [static.start_ns, static.end_ns]
        if gt_bias is not None and np.max(np.abs(gt_bias - bias)) > GYRO_BIAS_DISAGREE:
            notices.append(
                "gyro bias from the static stretch and from the ground truth differ by "
                f"{np.max(np.abs(gt_bias - bias)):.4f} rad/s"
            )
    elif gt_bias is not None:
        bias, source = gt_bias, "ground_truth"
    else:
        bias, source = np.zeros(3), "none"
        notices.append(
            "no gyro_uncalib, no static stretch and no ground truth: imu_init_gyro_bias is zero"
        )
    diag.gyro_bias = [float(x) for x in bias]
    diag.gyro_bias_source = source
    return bias, source


def _record_acce(diag: SyncDiagnostics, cal: calibration.AcceCalibration) -> None:
    def r6(v: np.ndarray | None) -> list[float] | None:
        return None if v is None else [round(float(x), 6) for x in v]

    diag.acce_bias = r6(cal.bias) if cal.fitted else None
    diag.acce_bias_stderr = r6(cal.bias_stderr)
    diag.acce_scale = r6(cal.scale) if cal.scale_fitted else None
    diag.acce_scale_stderr = r6(cal.scale_stderr)
    diag.acce_fit_seconds = round(cal.data_s, 3)
    diag.acce_fit_rms = _finite_or_none(round(cal.rms, 6))
    diag.acce_calibration_note = cal.note
    diag.world_gravity_before_deg = _finite_or_none(round(cal.gravity_before_deg, 4))
    diag.world_gravity_after_deg = _finite_or_none(round(cal.gravity_after_deg, 4))


def _derive_attitude(
    pieces: list[_Piece],
    used: list[str],
    bias: np.ndarray | None,
    diag: SyncDiagnostics,
    notices: list[str],
) -> None:
    """A game rotation vector computed from the calibrated gyro and the accelerometer where the
    recorder logged none (see :mod:`collector.sync.attitude`)."""
    if "game_rv" in used or not pieces:
        return
    hz = diag.grid_hz
    fitted = diag.gyro_bias_ground_truth
    gt_bias = None if fitted is None else np.asarray(fitted)
    acce_bias = None if diag.acce_bias is None else np.asarray(diag.acce_bias)
    acce_scale = np.asarray(diag.acce_scale or [1.0, 1.0, 1.0])
    for p in pieces:
        # the best bias known: the ground truth's fit over the whole walk (of the gyro aligned
        # with it, the raw one where there are two), else the one the segments apply
        if gt_bias is not None:
            gyro = p.values["gyro_uncalib" if "gyro_uncalib" in used else "gyro"] - gt_bias
        else:
            gyro = p.values["gyro"] - (bias if bias is not None else 0.0)
        acce = p.values["acce"]
        if acce_bias is not None:  # the accelerometer's tilt as RoNIN's loader calibrates it
            acce = acce_scale * (acce - acce_bias)
        p.values["game_rv"] = attitude.estimate_attitude(gyro, acce, hz)
        p.attitude_derived = True
    used.append("game_rv")
    notices.append(
        f"no game rotation vector in the recording: synced/game_rv computed by {attitude.SOURCE}, "
        "not logged; its error against the ground truth is grv_ori_error"
    )


def _derive_gravity(pieces: list[_Piece], used: list[str], notices: list[str]) -> None:
    if "gravity" in used or not pieces:
        return
    if "game_rv" in used:
        for p in pieces:
            g = np.array([0.0, 0.0, STANDARD_GRAVITY])
            p.values["gravity"] = quat.rotate(quat.conjugate(p.values["game_rv"]), g)
            p.gravity_derived = True
        notices.append("no gravity stream: synced/grav derived from the game rotation vector")
    else:
        notices.append("no gravity stream and no game rotation vector: synced/grav not written")


def _finish(
    rec: Recording,
    recipe: Recipe,
    name: str,
    index: int,
    count: int,
    p: _Piece,
    bias: np.ndarray | None,
    bias_source: BiasSource,
    diag: SyncDiagnostics,
    date: str | None,
) -> CompiledSegment:
    t, v = p.t, p.values
    if bias is None:  # gyro_uncalib present: RoNIN's own definition, at the segment start
        seg_bias = calibration.uncalib_bias(t, v["gyro_uncalib"], v["gyro"])
        gyro = {"gyro_uncalib": v["gyro_uncalib"], "gyro": v["gyro"]}
    else:
        seg_bias = bias
        gyro = {"gyro_uncalib": v["gyro"], "gyro": v["gyro"] - bias}
    sources = v | gyro
    imu = {name: sources[name] for name in IMU_STREAMS if name in sources}
    derived = [name for name, made in (("game_rv", p.attitude_derived),
                                       ("gravity", p.gravity_derived)) if made]  # fmt: skip
    if bias is not None:
        derived.append("gyro")

    orientation = p.q_out
    position = p.pos if orientation is not None else None
    grv_err = gyro_err = None
    if orientation is not None:
        calib = np.array(IDENTITY)
        if "game_rv" in imu:
            grv_err = round(calibration.grv_ori_error(orientation, imu["game_rv"], calib), 4)
        gyro_cal = imu["gyro_uncalib"] - seg_bias
        gyro_err = round(calibration.gyro_integration_error(t, gyro_cal, orientation, calib), 4)

    # Column-major from here on: every column is contiguous, so the column writers (Parquet, CSV)
    # take them without copies. The piece lets go of each array as it is converted.
    p.values.clear()
    p.pos = p.q_out = None
    for key in imu:
        imu[key] = np.asfortranarray(imu[key])
    if orientation is not None and position is not None:
        orientation, position = np.asfortranarray(orientation), np.asfortranarray(position)

    seg_diag = diag.model_copy(deep=True)
    seg_diag.segment = name
    seg_diag.resample_residual = dict(p.residual)
    meta = SegmentMetadata(
        grid_hz=diag.grid_hz,
        clock=ClockModel(
            offset_s=_offset_at(diag, int(t[0])),
            offset_stderr_s=diag.time_offset_stderr_s,
            drift=diag.time_drift,
            drift_stderr=diag.time_drift_stderr,
            chunks_used=diag.time_offset_chunks_used,
            chunks_agreeing=diag.time_offset_chunks_agreeing,
            estimate_s=diag.time_offset_estimate_s,
            confidence=diag.time_offset_confidence,
            method=diag.time_offset_method,
            reliable=diag.time_offset_reliable,
        ),
        calibration=Calibration(
            gyro_bias=[float(x) for x in seg_bias],
            gyro_bias_source=bias_source,
            acce_bias=diag.acce_bias,
            acce_bias_stderr=diag.acce_bias_stderr if diag.acce_bias else None,
            acce_scale=diag.acce_scale,
            acce_scale_stderr=diag.acce_scale_stderr if diag.acce_scale else None,
            camera_to_imu_wxyz=diag.camera_to_imu_wxyz,
        ),
        frames=Frames(
            start_calibration_wxyz=IDENTITY,
            pose_world_to_output_wxyz=diag.pose_world_to_output_wxyz,
            up_axis_tilt_deg=diag.up_axis_tilt_deg,
        ),
        provenance=Provenance(
            tool_version=__version__,
            recipe=recipe.name,
            recipe_sha256=recipe.sha256(),
            layout=rec.manifest.layout,
            device=recipe.device,
            date=date,
            recording=rec.name,
            segment=index,
            segments=count,
            input_files=sorted({s.file for s in rec.manifest.streams.values()}),
        ),
        quality=Quality(gyro_integration_error_deg=gyro_err, game_rv_error_deg=grv_err),
        ground_truth_source=diag.ground_truth_source,
        derived_streams=derived,
        notices=list(diag.notices),
    )
    return CompiledSegment(name, t, imu, position, orientation, meta, seg_diag, rec.manifest)


def _finite_or_none(x: float | None) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def _recording_date(rec: Recording) -> str | None:
    """UTC start from the recorder's ``# Created at <epoch ms>`` header, when the dump is there."""
    info = rec.manifest.streams.get("acce")
    if info is None:
        return None
    # A raw recording's own folder (which may be a local copy of the dump the manifest names),
    # else the dump an ingested recording came from.
    for folder in (rec.path, Path(rec.manifest.source)):
        try:
            with (folder / info.file).open("rb") as fh:
                first = fh.readline(200).decode("ascii", "replace").strip()
            break
        except OSError:
            continue
    else:
        return None
    prefix = "# Created at "
    if not first.startswith(prefix):
        return None
    try:
        ms = int(first[len(prefix) :].split()[0])
        return datetime.fromtimestamp(ms / 1000.0, tz=UTC).isoformat()
    except (ValueError, OverflowError, OSError, IndexError):
        return None
