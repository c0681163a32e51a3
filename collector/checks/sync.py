"""Synchronisation and frames: the clock offset, camera-to-IMU, resampling, calibration and
the world frame, as a consumer's loader computes its features (one result each per input;
``resample_residual`` one per resampled stream).

    ``clock_offset``       not estimated reliably (chunk estimates too few or disagreeing:
                           aligned at the data's own estimate) or not estimated at all (too
                           still, peak at the edge of the search: no dataset written, the
                           check runs on the raw recording) and no ``--time-offset`` fails;
                           confidence < ``offset_confidence_warn`` or a segment whose chunks
                           sit off the clock model warns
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
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from collector.checks.derived import to_z_up
from collector.checks.measure import angle_between_deg, decimate_index
from collector.checks.registry import Outcome, declare, graded, make_check, outcome, skip
from collector.core import quat
from collector.core.blocks import row_blocks
from collector.core.timing import NS_PER_S
from collector.model.diagnostics import SyncDiagnostics
from collector.model.recipe import CheckSettings
from collector.model.report import Check, Status
from collector.model.streams import STREAMS, plausible
from collector.sync.clock import MIN_ROTATION_STD
from collector.sync.frames import Z_UP, unsnapped_up_deg
from collector.sync.stillness import continued_cumsum, window_stats

if TYPE_CHECKING:
    from collector.checks.subjects import CompiledSubject, RecordingSubject

WORLD_GYRO_WINDOW_S = 0.2
NOT_COMPILED = (
    "needs a compiled recording (sync.json), which 'collector run' writes once the clocks "
    "are aligned"
)


def clock_model_series(sync: SyncDiagnostics) -> dict[str, Any]:
    """Chunk estimates with their standard errors (s since the first chunk), the applied clock
    model with its band and the candidate it was chosen over, in ms."""
    chunks = sync.time_offset_chunks
    t0 = min(c.t_ns for c in chunks)
    ref = sync.time_offset_reference_ns or t0

    def line_ms(d0: float, drift: float, t_ns: np.ndarray) -> np.ndarray:
        return (d0 + drift * ((t_ns - ref) / NS_PER_S + d0)) * 1e3

    d0, drift = sync.time_offset_s, sync.time_drift
    if sync.time_offset_method == "override" and sync.time_offset_estimate_s is not None:
        d0, drift = sync.time_offset_estimate_s, 0.0  # the data's own estimate, not applied
    est = [c for c in chunks if c.offset_s is not None]
    t_est = np.array([c.t_ns for c in est], dtype=np.int64)
    line_t = np.array([min(c.t_ns for c in chunks), max(c.t_ns for c in chunks)], np.int64)
    if sync.time_offset_band:
        line_t = np.array([p.t_ns for p in sync.time_offset_band], np.int64)
    rejected = None
    if len(sync.time_offset_fits) > 1:
        other = sync.time_offset_fits[1]
        rejected = {"model": other.model, "line_ms": line_ms(other.offset_s, other.drift, line_t)}
    return {
        "t_s": (t_est - t0) / NS_PER_S,
        "offset_ms": np.array([c.offset_s for c in est], dtype=float) * 1e3,
        "stderr_ms": np.array(
            [np.nan if c.stderr_s is None else c.stderr_s * 1e3 for c in est], dtype=float
        ),
        "agrees": np.array([c.status == "agrees" for c in est], dtype=bool),
        "skipped_t_s": np.array([(c.t_ns - t0) / NS_PER_S for c in chunks if c.offset_s is None]),
        "line_t_s": (line_t - t0) / NS_PER_S,
        "line_ms": line_ms(d0, drift, line_t),
        "band_ms": np.array([p.stderr_s * 1e3 for p in sync.time_offset_band], dtype=float),
        "rejected": rejected,
        "model": sync.time_offset_model,
        "offset_stderr_ms": (sync.time_offset_stderr_s or float("nan")) * 1e3,
        "drift_ms_per_min": sync.time_drift * 6e4,
        "tolerance_ms": sync.clock_tolerance_s * 1e3,
        "method": sync.time_offset_method,
        "reliable": sync.time_offset_reliable,
        "segments_s": [
            ((s.start_ns - t0) / NS_PER_S, (s.end_ns - t0) / NS_PER_S) for s in sync.segments
        ],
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
        if sync.time_offset_method == "xcorr_unreliable":
            what = (
                "not reliable: aligned at the data's own estimate, which the chunks do not confirm"
            )
        else:
            what = "not estimated from the data, ground truth not aligned"
        return [f"{what}; {fix}"], "fail"
    problems = []
    low = sync.time_offset_confidence < cs.offset_confidence_warn
    if sync.time_offset_method == "xcorr" and low:
        problems.append(f"low confidence (< {cs.offset_confidence_warn:g})")
    for seg, residual in sync.segments_off_model():
        problems.append(f"segment {seg.name} sits {residual * 1e3:+.2f} ms off the clock model")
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
    t_s: np.ndarray, err_deg: np.ndarray, cs: CheckSettings, *, note: str = ""
) -> Outcome:
    """The slope of the game rotation vector's error against the ground truth over time."""
    ok = np.isfinite(err_deg)
    t, e = t_s[ok], err_deg[ok]
    if len(t) < 10 or t[-1] - t[0] < 10.0:
        return outcome(skip("grv_drift", "ground truth too short to measure drift"))
    a = np.vstack([np.ones_like(t), t - t[0]]).T
    coef, *_ = np.linalg.lstsq(a, e, rcond=None)
    slope = abs(float(coef[1])) * 60.0
    minutes = (t[-1] - t[0]) / 60.0
    status: Status = "warn" if slope > cs.grv_drift_warn_deg_per_min else "pass"
    msg = (
        f"game rotation vector drifts {slope:.2f} deg/min against the ground truth "
        f"(error {e[-1]:.1f} deg after {minutes:.1f} min, median {np.median(e):.1f} deg){note}"
    )
    check = make_check(
        "grv_drift",
        status,
        msg,
        value=slope,
        threshold=cs.grv_drift_warn_deg_per_min,
        unit="deg/min",
        end_error_deg=float(e[-1]),
        median_deg=float(np.median(e)),
    )
    return outcome(check, ori_error={"t_s": t, "err_deg": e, "fit_deg": a @ coef})


def orientation_error_deg(q_est: np.ndarray, q_gt: np.ndarray) -> np.ndarray:
    return quat.angle_deg(q_est, q_gt)


def world_gravity_check(
    t_s: np.ndarray,
    acce_world: np.ndarray,
    cs: CheckSettings,
    *,
    note: str = "",
    off_pose_axes_deg: float | None = None,
) -> Outcome:
    """The angle of the mean world-frame acce (Z-up) from +Z; its figure shows window means
    and the judged angle as it builds up. ``off_pose_axes_deg``: how far the compile found the
    accelerometer's up from every axis of the pose world, when it did not snap it to one (then
    the output world's vertical was taken from the accelerometer itself, and fails)."""
    usable = plausible(acce_world, "acce")
    every = bool(usable.all())
    if every and acce_world.flags.c_contiguous:
        mean = acce_world.mean(axis=0)  # what acce_world[usable] (a C-ordered copy) would give
    else:
        mean = acce_world[usable].mean(axis=0) if usable.any() else np.full(3, np.nan)
    tilt = float(angle_between_deg(mean, Z_UP))
    status, thr = graded(tilt, cs.world_gravity_warn_deg, cs.world_gravity_fail_deg)
    msg = (
        f"mean world-frame acce ({', '.join(f'{m:.2f}' for m in mean)}) m/s^2 is "
        f"{tilt:.2f} deg off +Z{note}"
    )
    if not every:
        msg += f"; {np.count_nonzero(~usable)} implausible samples left out"
    if off_pose_axes_deg is not None:
        status = "fail"
        msg += (
            f"; but only as the output world's vertical was measured from this accelerometer, "
            f"{off_pose_axes_deg:.1f} deg from every axis of the pose world, whose vertical is "
            "an axis: acce.txt's axes do not match the gyroscope and the poses (swapped or "
            "flipped axes, or pose files of another device)"
        )
    # what is judged, as it builds up: the angle of the mean from the start to each time
    pick = decimate_index(len(t_s), 2000)
    pick = pick[t_s[pick] >= t_s[0] + min(1.0, 0.1 * (t_s[-1] - t_s[0]))]  # past the first second
    count = np.cumsum(usable)[pick]
    total = sums_before(acce_world, pick + 1, usable)
    running = total / np.maximum(count, 1)[:, None]
    # window means for the figure: 1 s, longer for long recordings (turns average out)
    span = float(t_s[-1] - t_s[0])
    win = float(np.clip(span / 300.0, 1.0, 10.0))
    edges = t_s[0] + win * np.arange(int(span // win) + 1)
    world = None
    if len(edges) >= 2:
        judged = acce_world if every else np.where(usable[:, None], acce_world, np.nan)
        counts, wmean, _ = window_stats(t_s, judged, edges)
        keep = counts >= 0.5 * np.median(counts)
        world = {
            "t_s": edges[:-1][keep] + win / 2,
            "acce": wmean[keep],
            "window_s": np.array(win),
            "running_t_s": t_s[pick],
            "running_tilt_deg": np.where(count > 0, angle_between_deg(running, Z_UP), np.nan),
            "judged_deg": np.array(tilt),
        }
    check = make_check(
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
    return outcome(check, world=world, world_up="z" if world is not None else None)


def unflip_signs(q: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The signs :func:`quat.unflip` gives the rows ``at`` of ``quat.normalize(q)``, to the bit,
    normalising :data:`~collector.core.blocks.BLOCK_ROWS` rows at a time."""
    flips = np.zeros(len(q), bool)
    for rows in row_blocks(len(q)):
        first = max(rows.start - 1, 0)  # a block's first row follows the previous block's last
        unit = quat.normalize(q[first : rows.stop])
        flips[first + 1 : rows.stop] = np.einsum("ij,ij->i", unit[1:], unit[:-1]) < 0
    return np.where(np.logical_xor.accumulate(flips)[at], -1.0, 1.0)


def sums_before(v: np.ndarray, at: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
    """The sum of the rows of ``v`` before each of the rows ``at`` (``at`` may be ``len(v)``),
    the rows outside ``keep`` as zeros and NaN as zero (:func:`numpy.nan_to_num`):
    ``np.cumsum`` along the rows read at ``at - 1`` and 0 at row 0, to the bit, summed a block
    of :data:`~collector.core.blocks.BLOCK_ROWS` rows at a time (each continued from the last
    sum)."""
    sums = np.zeros((len(at), v.shape[1]))
    last = None
    for rows in row_blocks(len(v)):
        block = v[rows] if keep is None else np.where(keep[rows, None], v[rows], 0.0)
        block = np.nan_to_num(block, copy=keep is None)
        running = continued_cumsum(block, last)
        here = (at > rows.start) & (at <= rows.stop)
        sums[here] = running[at[here] - rows.start - 1]
        last = running[-1:]
    return sums


def world_gyro_check(
    t_s: np.ndarray, gyro_world: np.ndarray, q_gt: np.ndarray, cs: CheckSettings
) -> Outcome:
    """RMS difference of the world-frame gyro and the ground truth's angular velocity, both
    averaged over the same :data:`WORLD_GYRO_WINDOW_S` windows (grid data)."""
    if len(t_s) < 3:
        return outcome(skip("world_gyro", "too few samples"))
    dt = float(np.median(np.diff(t_s)))
    k = max(1, round(WORLD_GYRO_WINDOW_S / dt))
    idx = np.arange(0, len(t_s) - k, k)
    if len(idx) < 3:
        return outcome(skip("world_gyro", "recording too short"))
    ends = np.append(idx, idx[-1] + k)  # the windows' first rows, and the last one's end
    q = quat.normalize(q_gt[ends]) * unflip_signs(q_gt, ends)[:, None]
    omega_gt = quat.mean_angular_velocity(q[:-1], q[1:], t_s[ends[1:]] - t_s[ends[:-1]], "world")
    omega_imu = np.diff(sums_before(gyro_world, ends), axis=0) / k
    diff = np.linalg.norm(omega_imu - omega_gt, axis=1)
    rms = float(np.sqrt(np.mean(diff**2)))
    ref = float(np.sqrt(np.mean(np.sum(omega_gt**2, axis=1))))
    status, thr = graded(rms, cs.world_gyro_warn_rad_s, cs.world_gyro_fail_rad_s)
    tc = t_s[idx] + k * dt / 2
    msg = (
        f"RMS world gyro - ground-truth angular velocity {rms:.3f} rad/s over "
        f"{WORLD_GYRO_WINDOW_S:g} s windows (signal RMS {ref:.2f} rad/s)"
    )
    check = make_check(
        "world_gyro",
        status,
        msg,
        value=rms,
        threshold=thr,
        unit=STREAMS["gyro"].unit,
        warn_rad_s=cs.world_gyro_warn_rad_s,
        fail_rad_s=cs.world_gyro_fail_rad_s,
    )
    figure = {"gyro_t_s": tc, "gyro_imu": omega_imu, "gyro_gt": omega_gt}
    return outcome(check, world_gyro=figure)


# --- the registered checks -------------------------------------------------------------------


def clock_offset(s: CompiledSubject) -> Outcome:
    """The pose clock against the IMU clock, from sync.json; its figures are the chunk estimates
    with the clock model through them and the cross-correlation."""
    if s.sync is None:
        return outcome(skip("clock_offset", NOT_COMPILED))
    if s.sync.ground_truth_source is None:
        return outcome(skip("clock_offset", "no ground truth to align"))
    return _clock_offset_outcome(s.sync, s.cs)


def clock_offset_unaligned(s: RecordingSubject) -> Outcome:
    """A raw recording's clock offset as the sync stage judges it (``s.sync``: what that stage
    found of this recording's clocks), so that ``validate`` of a raw folder and ``run`` give the
    same verdict."""
    if s.sync is None:
        return outcome(skip("clock_offset", NOT_COMPILED))
    return _clock_offset_outcome(s.sync, s.cs)


def _clock_offset_outcome(sync: SyncDiagnostics, cs: CheckSettings) -> Outcome:
    off_ms = sync.time_offset_s * 1e3
    conf = sync.time_offset_confidence
    problems, status = _clock_offset_problems(sync, cs)
    msg = (
        f"pose clock - IMU clock {off_ms:+.1f} ms ({sync.time_offset_method}"
        + (
            f", +- {sync.time_offset_stderr_s * 1e3:.2f} ms"
            if sync.time_offset_stderr_s is not None
            else ""
        )
        + f"), confidence {conf:.2f}"
        if sync.time_offset_method != "none"
        else "clock offset"
    )
    if problems:
        msg += ": " + "; ".join(problems)
    if sync.time_offset_note:
        msg += f" ({sync.time_offset_note})"
    check = make_check(
        "clock_offset",
        status,
        msg,
        value=conf,
        threshold=cs.offset_confidence_warn,
        unit="confidence",
        offset_s=sync.time_offset_s if sync.time_offset_method != "none" else None,
        offset_stderr_s=sync.time_offset_stderr_s,
        method=sync.time_offset_method,
    )
    lags = np.asarray(sync.xcorr_lags_s, float)
    xcorr = None
    if len(lags):
        values = np.asarray(sync.xcorr_values, float)
        used = sync.time_offset_method != "none"
        xcorr = {
            "lags_s": lags,
            "values": values,
            "chosen_s": sync.time_offset_s if used else float(lags[np.argmax(values)]),
            "used": used,
            "confidence": conf,
        }
    clock_model = clock_model_series(sync) if sync.time_offset_chunks else None
    return outcome(check, clock_model=clock_model, xcorr=xcorr)


def camera_to_imu(s: CompiledSubject) -> Outcome:
    sync, cs = s.sync, s.cs
    if sync is None:
        return outcome(skip("camera_to_imu", NOT_COMPILED))
    if sync.camera_to_imu_residual_deg is None and sync.sensor_frame_check_deg is not None:
        r = sync.sensor_frame_check_deg
        status: Status = "warn" if not r <= cs.camera_to_imu_warn_deg else "pass"
        msg = (
            f"sensor-frame pose used as the IMU frame: the gyro needs a "
            f"{r:.2f} deg rotation to match its rates"
        )
    elif sync.camera_to_imu_residual_deg is None:
        source = sync.ground_truth_source
        return outcome(
            skip(
                "camera_to_imu",
                "no camera-to-IMU rotation estimated"
                + (f" (ground truth {source})" if source else ""),
            )
        )
    else:
        r = sync.camera_to_imu_residual_deg
        status = "warn" if r > cs.camera_to_imu_warn_deg else "pass"
        q = sync.camera_to_imu_wxyz
        ang = f"rotation {float(quat.angle_deg(np.array(q), quat.IDENTITY)):.1f} deg, " if q else ""
        msg = f"camera-to-IMU {ang}residual {r:.2f} deg"
    return outcome(
        make_check(
            "camera_to_imu", status, msg, value=r, threshold=cs.camera_to_imu_warn_deg, unit="deg"
        )
    )


def resample_residual(s: CompiledSubject) -> Outcome:
    """One result per resampled stream of sync.json."""
    sync, cs = s.sync, s.cs
    if sync is None:
        return outcome(skip("resample_residual", NOT_COMPILED))
    if not sync.resample_residual:
        return outcome(skip("resample_residual", "sync.json lists no resampling residuals"))
    from collector.model.streams import in_stream_order

    checks = []
    by_stream = {
        _residual_unit(key, cs)[0]: (key, res) for key, res in sync.resample_residual.items()
    }
    for stream in in_stream_order(by_stream):
        key, res = by_stream[stream]
        _, unit, thr = _residual_unit(key, cs)
        status: Status = "warn" if not res <= thr else "pass"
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
    return outcome(*checks)


def acce_calibration(s: CompiledSubject) -> Outcome:
    if s.sync is None:
        return outcome(skip("acce_calibration", NOT_COMPILED))
    return outcome(acce_calibration_check(s.sync))


RAW_NOTE = " (raw input: clock offset not corrected)"


def _raw_not_imu_frame(s: RecordingSubject, check_id: str) -> Check | None:
    """Why a raw input's orientation check cannot run: no ground truth, or one that is not in
    the IMU's frame (the camera-to-IMU rotation is estimated only when compiling)."""
    if s.gt_source is None:
        return skip(check_id, "no ground truth")
    if s.gt_source != "pose_sensor":
        return skip(check_id, f"ground truth {s.gt_source} is not the IMU's frame; {NOT_COMPILED}")
    return None


def grv_drift_of_raw(s: RecordingSubject) -> Outcome:
    """The game rotation vector, aligned to the sensor-frame pose at its first sample."""
    why = _raw_not_imu_frame(s, "grv_drift")
    if why is not None:
        return outcome(why)
    gt, grv = s.streams[s.gt_source or ""], s.streams.get("game_rv")
    if grv is None:
        return outcome(skip("grv_drift", "no game rotation vector"))
    ok = (gt.t_ns >= grv.t_ns[0]) & (gt.t_ns <= grv.t_ns[-1])
    if ok.sum() < 10:
        return outcome(skip("grv_drift", "game rotation vector and ground truth do not overlap"))
    q_grv = quat.slerp(grv.t_ns, grv.values, gt.t_ns[ok])
    q_ref = gt.values[:, 3:7][ok]
    init = quat.multiply(q_ref[0], quat.conjugate(q_grv[0]))
    err = orientation_error_deg(quat.multiply(init, q_grv), q_ref)
    return grv_drift_check(s.rel(gt.t_ns[ok]), err, s.cs, note=RAW_NOTE)


def grv_drift_of_compiled(s: CompiledSubject) -> Outcome:
    fr = s.frames
    if fr is None:
        return outcome(skip("grv_drift", s.no_frames))
    idx = decimate_index(len(fr.t_s), 20_000)
    err = orientation_error_deg(fr.q_est(idx), fr.q_gt(idx))
    return grv_drift_check(fr.t_s[idx], err, s.cs)


def world_gravity_of_raw(s: RecordingSubject) -> Outcome:
    """The acce at the pose stamps rotated by the sensor-frame pose, in the Z-up world the
    compiled recording uses, so both reports read the same."""
    why = _raw_not_imu_frame(s, "world_gravity")
    if why is not None:
        return outcome(why)
    gt, acce = s.streams[s.gt_source or ""], s.streams["acce"]
    inside = (gt.t_ns >= acce.t_ns[0]) & (gt.t_ns <= acce.t_ns[-1])
    if inside.sum() < 10:
        return outcome(skip("world_gravity", "IMU and ground truth do not overlap"))
    a = np.column_stack(
        [np.interp(gt.t_ns[inside], acce.t_ns, acce.values[:, k]) for k in range(3)]
    )
    world = to_z_up(quat.rotate(gt.values[:, 3:7][inside], a), s.up)
    note = " (raw input: rotated by the ground-truth orientation" + (
        ", ARCore's Y-up world turned Z-up)" if s.up == "y" else ")"
    )
    return world_gravity_check(s.rel(gt.t_ns[inside]), world, s.cs, note=note)


def world_gravity_of_compiled(s: CompiledSubject) -> Outcome:
    """The calibrated acce rotated by the orientation RoNIN's loader computes."""
    fr = s.frames
    if fr is None:
        return outcome(skip("world_gravity", s.no_frames))
    return world_gravity_check(
        fr.t_s, fr.world_acce(), s.cs, note=" (RoNIN features)",
        off_pose_axes_deg=unsnapped_up_deg(s.comp.sync.up_axis_pose_world if s.comp.sync else None),
    )  # fmt: skip


def world_gyro_of_raw(s: RecordingSubject) -> Outcome:
    """Reported in its place, as the world-frame checks before it: it needs the ground-truth
    orientation on the IMU clock, which only a compiled recording has."""
    return outcome(skip("world_gyro", NOT_COMPILED))


def world_gyro_of_compiled(s: CompiledSubject) -> Outcome:
    """Rotated with the ground truth itself, so the game rotation vector's slow yaw drift
    (judged by grv_drift) does not hide or fake a clock or frame error."""
    fr = s.frames
    if fr is None:
        return outcome(skip("world_gyro", s.no_frames))
    gyro_world, q_gt = fr.world_gyro()
    return world_gyro_check(fr.t_s, gyro_world, q_gt, s.cs)


declare("clock_offset", "sync", "Clock offset", raw=clock_offset_unaligned, compiled=clock_offset)
declare(
    "camera_to_imu",
    "sync",
    "Camera-to-IMU rotation",
    compiled=camera_to_imu,
    elsewhere=NOT_COMPILED,
)
declare(
    "resample_residual",
    "sync",
    "Resampling residual",
    compiled=resample_residual,
    elsewhere=NOT_COMPILED,
)
declare(
    "acce_calibration",
    "sync",
    "Accelerometer calibration",
    compiled=acce_calibration,
    elsewhere=NOT_COMPILED,
)
declare(
    "grv_drift",
    "sync",
    "Game rotation vector drift",
    raw=grv_drift_of_raw,
    compiled=grv_drift_of_compiled,
)
declare(
    "world_gravity",
    "sync",
    "World-frame gravity",
    raw=world_gravity_of_raw,
    compiled=world_gravity_of_compiled,
)
declare(
    "world_gyro", "sync", "World-frame gyro", raw=world_gyro_of_raw, compiled=world_gyro_of_compiled
)
