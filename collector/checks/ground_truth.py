"""Ground truth: its source, tracking gaps, jumps, speed and path (one result each per input).

``gt_source``          which pose stream is the ground truth; a camera pose on ARCore warns
``gt_tracking_gaps``   tracking gaps > ``pose_gap_warn_s`` or coverage of the IMU span below
                       ``gt_coverage_warn`` warn
``gt_jumps``           speed over ``jump_window_s`` (or across a gap) > ``max_speed_mps`` warns
``gt_speed``           95th percentile of the 1 s speed > ``max_speed_mps`` warns; a median
                       over :data:`IMPOSSIBLE_SPEED_FACTOR` times it (not metres), or a
                       position that never changes (no positions at all), fails
``gt_path_length``     horizontal path shorter than ``min_path_length_m`` warns
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from collector.checks.derived import Track, speed_series
from collector.checks.measure import column_ranges, pct
from collector.checks.registry import Outcome, declare, make_check, outcome, skip
from collector.checks.streams import GAP_DETAIL_LIMIT
from collector.model.report import Check, Status
from collector.model.streams import IMU_REQUIRED
from collector.sync.stillness import runs

if TYPE_CHECKING:
    from collector.checks.subjects import CompiledSubject, RecordingSubject

#: A median ground-truth speed this many times ``max_speed_mps`` is no walk at all: the positions
#: are not in metres (millimetres, centimetres) or the pose file holds something else.
IMPOSSIBLE_SPEED_FACTOR = 10.0


def gt_source_check(source: str | None, absent: Sequence[str]) -> Check:
    """Which pose is the ground truth. A camera pose where the recorder's layout also has the
    IMU's own pose (``pose_sensor``), absent from this recording, is a warning: the rotation
    between the two is estimated instead of known."""
    if source is None:
        return skip("gt_source", "no ground-truth pose stream (IMU-only recording)")
    if source == "pose_sensor" or "pose_sensor" not in absent:
        return make_check("gt_source", "pass", f"ground truth from {source}", value=source)
    return make_check(
        "gt_source",
        "warn",
        f"ground truth from {source}: the IMU's own pose (stream pose_sensor) is absent, "
        "the camera-to-IMU rotation must be estimated",
        value=source,
    )


def gt_source(s: RecordingSubject | CompiledSubject) -> Outcome:
    return outcome(gt_source_check(s.gt_source, s.absent_streams))


def gt_tracking_gaps(s: RecordingSubject | CompiledSubject) -> Outcome:
    tr, cs = s.track, s.cs
    if tr is None:
        return outcome(skip("gt_tracking_gaps", s.no_track))
    t_s, gaps = tr.t_s, tr.gaps
    lost = float(gaps[:, 1].sum()) if len(gaps) else 0.0
    span = max(tr.imu_span[1] - tr.imu_span[0], 1e-9)
    covered = max(0.0, min(t_s[-1], tr.imu_span[1]) - max(t_s[0], tr.imu_span[0])) - lost
    coverage = covered / span
    status: Status = "warn" if len(gaps) or coverage < cs.gt_coverage_warn else "pass"
    if len(gaps):
        msg = (
            f"{len(gaps)} tracking gap(s) over {cs.pose_gap_warn_s:g} s, {lost:.1f} s lost, "
            f"longest {gaps[:, 1].max():.2f} s at {gaps[int(np.argmax(gaps[:, 1])), 0]:.1f} s"
        )
    else:
        msg = f"no tracking gap over {cs.pose_gap_warn_s:g} s"
    if tr.split_gaps:
        msg += (
            f"; {len(tr.split_gaps)} source tracking gap(s) up to "
            f"{max(p.gap_s for p in tr.split_gaps):.2f} s split out of the segments"
        )
    msg += f"; ground truth covers {pct(coverage)} of the IMU span"
    imu_share = _imu_share_of_track(s, tr.name)
    if imu_share is not None and imu_share < cs.gt_coverage_warn:  # the walk outlasts the IMU
        status = "warn"
        msg += (
            f"; the IMU (acce, gyro) covers only {pct(imu_share)} of the ground truth's span: the "
            "rest of the walk has no IMU data and is in no output (a file cut short?)"
        )
    return outcome(
        make_check(
            "gt_tracking_gaps",
            status,
            msg,
            stream=tr.name,
            value=float(gaps[:, 1].max()) if len(gaps) else 0.0,
            threshold=cs.pose_gap_warn_s,
            unit="s",
            coverage=coverage,
            count=len(gaps),
            where=gaps[:GAP_DETAIL_LIMIT],
        )
    )


def _imu_share_of_track(s: RecordingSubject | CompiledSubject, track: str) -> float | None:
    """The fraction of the ground truth's span (its source stream, from the manifest) that the
    source accelerometer and gyroscope both cover; None without those manifest entries."""
    streams = s.mstreams
    if track not in streams or not all(n in streams for n in IMU_REQUIRED):
        return None
    gt = streams[track]
    start = max(gt.start_ns, *(streams[n].start_ns for n in IMU_REQUIRED))
    end = min(gt.end_ns, *(streams[n].end_ns for n in IMU_REQUIRED))
    return max(0, end - start) / max(gt.end_ns - gt.start_ns, 1)


def gt_jumps(s: RecordingSubject | CompiledSubject) -> Outcome:
    """Speed over a short baseline, and across each tracking gap."""
    tr, cs = s.track, s.cs
    if tr is None:
        return outcome(skip("gt_jumps", s.no_track))
    t_s, pos, gaps = tr.t_s, tr.pos, tr.gaps
    short = speed_series(t_s, pos, cs.pose_gap_warn_s, cs.jump_window_s)
    fast = np.nan_to_num(short, nan=0.0) > cs.max_speed_mps
    starts, lengths = runs(fast)
    jump_t = list(t_s[starts])
    jump_v = [float(np.nanmax(short[s0 : s0 + n])) for s0, n in zip(starts, lengths, strict=True)]
    if len(gaps):
        i = np.searchsorted(t_s, gaps[:, 0])
        across = np.linalg.norm(pos[i + 1] - pos[i], axis=1) / gaps[:, 1]
        for k in np.flatnonzero(across > cs.max_speed_mps):
            jump_t.append(float(gaps[k, 0]))
            jump_v.append(float(across[k]))
    n_j = len(jump_t)
    status: Status = "warn" if n_j else "pass"
    if n_j:
        worst = int(np.argmax(jump_v))
        msg = (
            f"{n_j} jump(s) faster than {cs.max_speed_mps:g} m/s, worst {jump_v[worst]:.1f} m/s "
            f"at {jump_t[worst]:.1f} s (relocalisation?)"
        )
    else:
        msg = f"no step faster than {cs.max_speed_mps:g} m/s over {cs.jump_window_s:g} s"
    check = make_check(
        "gt_jumps",
        status,
        msg,
        stream=tr.name,
        value=n_j,
        threshold=cs.max_speed_mps,
        unit="jumps",
        where=[[t, v] for t, v in zip(jump_t, jump_v, strict=True)][:10],
    )
    jumps_xy = tr.xy[np.searchsorted(t_s, np.array(jump_t))] if n_j else None
    return outcome(check, jumps_xy=jumps_xy)


def _too_few(check_id: str, tr: Track) -> Check | None:
    if np.isfinite(tr.speed).any():
        return None
    return skip(check_id, "too few ground-truth samples", tr.name)


def gt_speed(s: RecordingSubject | CompiledSubject) -> Outcome:
    tr, cs = s.track, s.cs
    if tr is None:
        return outcome(skip("gt_speed", s.no_track))
    few = _too_few("gt_speed", tr)
    if few is not None:
        return outcome(few)
    finite = tr.speed[np.isfinite(tr.speed)]
    med, p95, top = (float(np.percentile(finite, q)) for q in (50, 95, 100))
    impossible = IMPOSSIBLE_SPEED_FACTOR * cs.max_speed_mps
    status: Status = "warn" if p95 > cs.max_speed_mps else "pass"
    message = f"horizontal speed median {med:.2f} m/s, 95% {p95:.2f} m/s, max {top:.2f} m/s"
    if med > impossible:
        status = "fail"
        message += f"; a median over {impossible:g} m/s is no walk: are the positions in metres?"
    elif top == 0.0:  # even a phone lying still shows the tracker's jitter
        status = "fail"
        message += "; the position never changes: the pose file holds no positions"
    return outcome(
        make_check(
            "gt_speed",
            status,
            message,
            stream=tr.name,
            value=p95,
            threshold=cs.max_speed_mps,
            unit="m/s",
            median=med,
            max=top,
        )
    )


def gt_path_length(s: RecordingSubject | CompiledSubject) -> Outcome:
    """The horizontal path walked; its figure is the top view of the track."""
    tr, cs = s.track, s.cs
    if tr is None:
        return outcome(skip("gt_path_length", s.no_track))
    t_s, xy, speed, gaps = tr.t_s, tr.xy, tr.speed, tr.gaps
    gap_xy = np.zeros((0, 2, 2))
    if len(gaps):
        i = np.searchsorted(t_s, gaps[:, 0])
        gap_xy = np.stack([xy[i], xy[i + 1]], axis=1)
    trajectory = {"t_s": t_s, "xy": xy, "speed": speed, "gap_xy": gap_xy}
    few = _too_few("gt_path_length", tr)
    if few is not None:
        return outcome(few, trajectory=trajectory)
    dt = np.diff(t_s)
    ok = (dt <= cs.pose_gap_warn_s) & np.isfinite(speed[:-1])
    path = float(np.sum(speed[:-1][ok] * dt[ok]))
    status: Status = "warn" if path < cs.min_path_length_m else "pass"
    extent = column_ranges(xy)
    check = make_check(
        "gt_path_length",
        status,
        f"walked {path:.1f} m horizontally, extent {extent[0]:.0f} x {extent[1]:.0f} m",
        stream=tr.name,
        value=path,
        threshold=cs.min_path_length_m,
        unit="m",
    )
    return outcome(check, trajectory=trajectory)


declare("gt_source", "ground_truth", "Ground-truth source", raw=gt_source, compiled=gt_source)
declare(
    "gt_tracking_gaps",
    "ground_truth",
    "Tracking gaps",
    raw=gt_tracking_gaps,
    compiled=gt_tracking_gaps,
)
declare("gt_jumps", "ground_truth", "Ground-truth jumps", raw=gt_jumps, compiled=gt_jumps)
declare("gt_speed", "ground_truth", "Walking speed", raw=gt_speed, compiled=gt_speed)
declare(
    "gt_path_length", "ground_truth", "Path length", raw=gt_path_length, compiled=gt_path_length
)
