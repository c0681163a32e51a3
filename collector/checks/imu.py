"""IMU sanity: gravity at rest, a still start, the gyro bias (one result each per input).

``gravity_at_rest``    |acce| while still, off 9.81 by > ``gravity_norm_tolerance`` warns,
                       by > ``gravity_norm_fail_tolerance`` fails
``static_start``       still stretch at the start shorter than ``static_min_s``: an ``info``
                       note (advice, not a defect; skipped for a compiled segment that starts
                       mid-recording)
``gyro_bias``          |mean gyro| while still > ``gyro_bias_warn`` warns
``gyro_calibrated``    compiled: synced/gyro, which RoNIN's heading code reads, off
                       synced/gyro_uncalib - imu_init_gyro_bias, which its loader computes, by
                       more than ``gyro_calibration_tolerance`` RMS and more than
                       ``gyro_calibration_fraction`` of the gyro's RMS fails
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from collector.checks.loading import info_vec
from collector.checks.registry import Outcome, declare, graded, make_check, outcome, skip
from collector.model.report import Status
from collector.model.streams import STANDARD_GRAVITY

if TYPE_CHECKING:
    from collector.checks.subjects import CompiledSubject, RecordingSubject


def gravity_at_rest(s: RecordingSubject | CompiledSubject) -> Outcome:
    imu, cs = s.imu, s.cs
    if imu is None:
        return outcome(skip("gravity_at_rest", s.no_imu))
    still = imu.still
    n_still = int(still.still.sum())
    if n_still:
        norms = np.linalg.norm(still.acce_mean[still.still], axis=1)
        g = float(np.nanmedian(norms))
        how = f"median over {n_still * still.window_s:.1f} s still"
    else:
        g = float(np.nanmedian(np.linalg.norm(imu.acce, axis=1)))
        how = "no still moment found; median over the whole recording"
    status, tol = graded(
        abs(g - STANDARD_GRAVITY), cs.gravity_norm_tolerance, cs.gravity_norm_fail_tolerance
    )
    return outcome(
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


def static_start(s: RecordingSubject | CompiledSubject) -> Outcome:
    imu, cs = s.imu, s.cs
    if imu is None:
        return outcome(skip("static_start", s.no_imu))
    if imu.late_start is not None:
        return outcome(skip("static_start", imu.late_start))
    s0 = imu.still.static_start_s
    # advice, not a defect: most real walks start moving, and the biases are then estimated
    # from the still moments found later (gyro_bias) or not at all
    status: Status = "pass" if s0 >= cs.static_min_s else "info"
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
    return outcome(
        make_check("static_start", status, msg, value=s0, threshold=cs.static_min_s, unit="s")
    )


def gyro_bias(s: RecordingSubject | CompiledSubject) -> Outcome:
    """The mean gyro over the still start, or over every still window when it starts moving."""
    imu, cs = s.imu, s.cs
    if imu is None:
        return outcome(skip("gyro_bias", s.no_imu))
    still = imu.still
    s0 = still.static_start_s
    n_still = int(still.still.sum())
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
        return outcome(skip("gyro_bias", "no still moment to measure the gyro bias"))
    bias = (still.gyro_mean[use] * weights[:, None]).sum(axis=0) / weights.sum()
    mag = float(np.linalg.norm(bias))
    status: Status = "warn" if mag > cs.gyro_bias_warn else "pass"
    msg = (
        f"{imu.gyro_name} bias {mag:.4f} rad/s ({', '.join(f'{b:+.4f}' for b in bias)}) "
        f"over the {where}"
    )
    if imu.info_bias is not None:
        msg += f"; info.json imu_init_gyro_bias |{np.linalg.norm(imu.info_bias):.4f}|"
    return outcome(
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


def gyro_calibrated(s: CompiledSubject) -> Outcome:
    """The two gyros a RoNIN folder holds describe one motion: ``synced/gyro`` is
    ``synced/gyro_uncalib - imu_init_gyro_bias`` up to the slow change of an online bias
    estimate and the few milliseconds between two sensor streams (RoNIN's own writer, and
    recorders that log both, take the phone's calibrated gyro: Core Motion's lags its raw gyro by
    5 ms on the shared iPhone recording, 7 % of the gyro's RMS). It fails when the RMS
    difference exceeds ``gyro_calibration_tolerance`` and ``gyro_calibration_fraction`` of the
    gyro's own RMS: a zeroed gyro differs by 100 %, a negated one by 200 %; a still phone's two
    noise streams differ by little in rad/s."""
    calibrated, raw = s.get("synced/gyro"), s.get("synced/gyro_uncalib")
    if calibrated is None or raw is None:
        return outcome(skip("gyro_calibrated", "needs synced/gyro and synced/gyro_uncalib"))
    loader = raw - info_vec(s.comp.info, "imu_init_gyro_bias", 3, 0.0)
    off = np.sum((loader - calibrated) ** 2, axis=1)
    rows = np.isfinite(off)
    if not rows.any():
        return outcome(skip("gyro_calibrated", "no finite row in synced/gyro"))
    rms_off = float(np.sqrt(np.mean(off[rows])))
    rms_gyro = float(np.sqrt(np.mean(np.sum(loader[rows] ** 2, axis=1))))
    cs = s.cs
    fraction = rms_off / rms_gyro if rms_gyro > 0 else math.inf
    bad = rms_off > cs.gyro_calibration_tolerance and fraction > cs.gyro_calibration_fraction
    status: Status = "fail" if bad else "pass"
    msg = (
        f"synced/gyro is {rms_off:.4f} rad/s RMS off synced/gyro_uncalib - imu_init_gyro_bias "
        f"({fraction:.0%} of the gyro's {rms_gyro:.3f} rad/s RMS)"
    )
    if bad:
        msg += (
            f", over {cs.gyro_calibration_tolerance:g} rad/s and "
            f"{cs.gyro_calibration_fraction:.0%}: the loader's gyro and the heading code's "
            "describe different motions"
        )
    return outcome(
        make_check(
            "gyro_calibrated",
            status,
            msg,
            value=rms_off,
            threshold=cs.gyro_calibration_tolerance,
            unit="rad/s",
            fraction=fraction,
        )
    )


declare("gravity_at_rest", "imu", "Gravity at rest", raw=gravity_at_rest, compiled=gravity_at_rest)
declare("static_start", "imu", "Still start", raw=static_start, compiled=static_start)
declare("gyro_bias", "imu", "Gyro bias", raw=gyro_bias, compiled=gyro_bias)
declare("gyro_calibrated", "imu", "Calibrated gyro", compiled=gyro_calibrated)
