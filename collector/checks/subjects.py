"""The inputs the checks read, prepared once: a raw dump or ingested recording
(:class:`RecordingSubject`), a compiled recording (:class:`CompiledSubject`) and, for the
per-stream checks, each of their streams (:class:`RawStream`, :class:`CompiledStream`).

What several checks share (the stillness of the IMU, the ground-truth track, the orientations
RoNIN's loader computes) is computed here, so every check stays a function of its subject.
Implausible samples are masked (set to NaN) for every check but the per-stream ones, which
name them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np

from collector.checks.derived import ImuData, Track, shared_pose_clocks
from collector.checks.figures import StreamSpan, interval_histogram
from collector.checks.loading import Compiled, info_vec, segment_of
from collector.checks.measure import gap_threshold, masked, no_rotation_masked
from collector.core import quat
from collector.core.blocks import row_blocks
from collector.core.timing import NS_PER_S, TimingStats, find_gaps, timing_stats
from collector.io.formats.ronin import SYNCED_NAME
from collector.io.formats.ronin.hdf5 import HARD_LINKS, QUATERNION_DATASETS
from collector.io.formats.ronin.loader_view import init_rotor
from collector.model.diagnostics import SplitPoint, SyncDiagnostics
from collector.model.manifest import StreamManifest
from collector.model.recipe import CheckSettings, Recipe
from collector.model.recording import Recording, Stream
from collector.model.streams import IMU_REQUIRED, POSE_STREAMS, in_stream_order
from collector.sync import stillness

#: Canonical source stream -> compiled dataset holding it (first present wins): RoNIN's
#: ``synced/`` name, and ``synced/gravity`` beside ``synced/grav``; the source gyro is judged
#: on the uncalibrated gyro when there is one.
STREAM_DATASETS = {
    name: (f"synced/{synced}",) + ((f"synced/{name}",) if synced != name else ())
    for name, synced in SYNCED_NAME.items()
} | {"gyro": ("synced/gyro_uncalib", "synced/gyro")}
# --- streams ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RawStream:
    """One stream of a raw dump or ingested recording, ``t_s`` from the first IMU sample."""

    name: str
    t_s: np.ndarray
    values: np.ndarray
    info: StreamManifest | None
    nominal_hz: float | None
    cs: CheckSettings
    clocks: Mapping[str, Sequence[str]]  # pose streams sharing one clock, timed once

    @cached_property
    def t_ns(self) -> np.ndarray:
        return np.round(self.t_s * NS_PER_S).astype(np.int64)

    @cached_property
    def stats(self) -> TimingStats:
        return timing_stats(self.t_ns)

    @cached_property
    def gaps(self) -> np.ndarray:
        return find_gaps(self.t_s, gap_threshold(self.name, self.cs))

    def span(self) -> StreamSpan:
        thr = gap_threshold(self.name, self.cs)
        return StreamSpan(
            self.name,
            float(self.t_s[0]),
            float(self.t_s[-1]),
            self.gaps,
            thr,
            histogram=interval_histogram(self.t_ns, self.nominal_hz, thr),
        )


@dataclass(frozen=True)
class CompiledStream:
    """One source stream of a compiled recording: its timing from the manifest copy, its gaps
    from sync.json's split points, its values from the written grid dataset."""

    name: str
    info: StreamManifest | None
    parts: tuple[np.ndarray, ...]  # the dataset(s) holding its values, side by side
    dataset: str | None
    nominal_hz: float | None
    cs: CheckSettings
    inside: Sequence[SplitPoint]  # gaps inside this segment
    outside: Sequence[SplitPoint]  # gaps split out of the segments
    sync_known: bool
    segment_start_ns: int | None
    clocks: Mapping[str, Sequence[str]]
    t_s: np.ndarray

    @property
    def values(self) -> np.ndarray | None:
        """Its values; the ground truth's position and orientation are joined on each use, not
        held while the other checks run."""
        if not self.parts:
            return None
        return self.parts[0] if len(self.parts) == 1 else np.hstack(self.parts)


# --- a raw dump or ingested recording --------------------------------------------------------


class RecordingSubject:
    """A recording in memory: streams on one time axis from the first IMU sample."""

    no_imu = "no acce or gyro"
    no_track = "no ground truth"

    def __init__(self, rec: Recording, recipe: Recipe, sync: SyncDiagnostics | None = None) -> None:
        self.rec, self.recipe, self.cs = rec, recipe, recipe.checks
        #: what the sync stage found when it could not align the clocks (nothing was compiled)
        self.sync = sync
        #: the manifest entry of each source stream
        self.mstreams: dict[str, StreamManifest] = rec.manifest.streams
        self.layout: str | None = rec.manifest.layout
        self.absent_streams: list[str] = rec.manifest.absent_streams
        streams = rec.streams
        self.t0 = min(int(streams[n].t_ns[0]) for n in IMU_REQUIRED if n in streams)
        self.t_end = max(int(streams[n].t_ns[-1]) for n in IMU_REQUIRED if n in streams)
        clocks = shared_pose_clocks(rec.manifest.streams)
        self.stream_subjects = [
            RawStream(
                name,
                self.rel(streams[name].t_ns),
                streams[name].values,
                rec.manifest.streams.get(name),
                recipe.rates.of(name),
                self.cs,
                clocks or {name: []},
            )
            for name in in_stream_order(streams)
        ]
        #: the streams with implausible samples masked
        self.streams: dict[str, Stream] = {
            n: replace(s, values=masked(s.values, n)) for n, s in streams.items()
        }
        acce, gyro = self.streams["acce"], self.streams["gyro"]
        gyro_src = self.streams.get("gyro_uncalib") or gyro
        still = recipe_stillness(
            self.rel(acce.t_ns), acce.values, self.rel(gyro_src.t_ns), gyro_src.values, self.cs
        )
        self.imu: ImuData | None = ImuData(still, acce.values, gyro_src.values, gyro_src.name)
        self.gt_source = next((n for n in POSE_STREAMS if n in self.streams), None)
        self.up = pose_up_axis(self.layout, self.streams)
        self.track: Track | None = None
        if self.gt_source is not None:
            gt = self.streams[self.gt_source]
            imu_span = (0.0, (self.t_end - self.t0) / NS_PER_S)
            self.track = Track(
                self.gt_source, self.rel(gt.t_ns), gt.values[:, :3], self.up, imu_span, self.cs
            )

    def rel(self, t_ns: np.ndarray) -> np.ndarray:
        return (t_ns - self.t0).astype(np.float64) / NS_PER_S

    def timeline(self) -> dict[str, Any]:
        """Figure data of the input itself: each stream's coverage, and the still start."""
        spans = [s.span() for s in self.stream_subjects]
        return {"spans": spans, "static_s": self.imu.still.static_start_s if self.imu else None}


def pose_up_axis(layout: str | None, streams: Mapping[str, Stream]) -> str:
    """The pose world's up axis as its input backend declares it (``pose_world_up``: ARCore's
    and ARKit's are +Y by definition); for a backend declaring none, the axis along which a
    walk's positions vary least (Z or Y), when the walk is long enough to tell.

    Declared, not measured like the sync stage's :func:`collector.sync.frames.find_up`: the raw
    world-gravity check judges the pose world against it, and a measured up would pass it by
    construction (a raw camera-frame pose cannot rotate the accelerometer either)."""
    declared = declared_world_up(layout)
    if declared is not None:
        return declared
    gt = next((streams[n] for n in POSE_STREAMS if n in streams), None)
    if gt is None or len(gt) < 10:
        return "z"
    spread = np.ptp(gt.values[:, :3], axis=0)
    if max(spread[0], spread[1], spread[2]) < 3.0:
        return "z"
    return "y" if spread[1] < spread[2] else "z"


def declared_world_up(layout: str | None) -> str | None:
    """The ``pose_world_up`` the backend of ``layout`` declares, if any (and it is installed)."""
    from collector.core.errors import UsageError
    from collector.io.inputs.base import find_backend

    try:
        backend = find_backend(layout) if layout else None
    except UsageError:
        return None
    up = getattr(backend, "pose_world_up", None)
    return up if up in ("y", "z") else None


def recipe_stillness(
    acce_t: np.ndarray, acce: np.ndarray, gyro_t: np.ndarray, gyro: np.ndarray, cs: CheckSettings
) -> stillness.Stillness:
    """The phone at rest as the checks judge it: the recipe's window and thresholds."""
    return stillness.find_stillness(
        acce_t, acce, gyro_t, gyro, window_s=cs.static_window_s, gyro_std=cs.static_gyro_std,
        acce_std=cs.static_acce_std, min_s=cs.static_min_s,
    )  # fmt: skip


# --- a compiled recording --------------------------------------------------------------------


@dataclass(frozen=True)
class RoninFrames:
    """What RoNIN's loader computes from a compiled recording, for the rows asked: the
    ground-truth orientation, the game rotation vector aligned to it at the start (RoNIN's
    orientation) and the calibrated IMU.

    Every row depends only on itself and the first row, so a check asks for the few rows it reads
    or for a full-length world-frame array, built :data:`~collector.core.blocks.BLOCK_ROWS` rows
    at a time; no full-length orientation or calibrated copy is kept between checks."""

    t_s: np.ndarray
    tango_ori: np.ndarray
    game_rv: np.ndarray
    acce: np.ndarray
    gyro: np.ndarray  # synced/gyro_uncalib, or synced/gyro (calibrated: its bias is zero)
    start_calibration: np.ndarray  # unit
    rotor: np.ndarray  # RoNIN's init_rotor, from the normalised first rows
    gyro_bias: np.ndarray
    acce_bias: np.ndarray
    acce_scale: np.ndarray

    def q_gt(self, rows: slice | np.ndarray) -> np.ndarray:
        return quat.multiply(quat.normalize(self.tango_ori[rows]), self.start_calibration)

    def q_est(self, rows: slice | np.ndarray) -> np.ndarray:
        return quat.multiply(self.rotor, quat.normalize(self.game_rv[rows]))

    def acce_cal(self, rows: slice | np.ndarray) -> np.ndarray:
        return self.acce_scale * (self.acce[rows] - self.acce_bias)

    def gyro_cal(self, rows: slice | np.ndarray) -> np.ndarray:
        return self.gyro[rows] - self.gyro_bias

    def world_acce(self) -> np.ndarray:
        """The calibrated acce rotated by RoNIN's orientation, every row."""
        world = np.empty((len(self.t_s), 3))
        for rows in row_blocks(len(self.t_s)):
            world[rows] = quat.rotate(self.q_est(rows), self.acce_cal(rows))
        return world

    def world_gyro(self) -> tuple[np.ndarray, np.ndarray]:
        """The calibrated gyro rotated by the ground-truth orientation, and that orientation,
        every row."""
        n = len(self.t_s)
        world, q_gt = np.empty((n, 3)), np.empty((n, 4))
        for rows in row_blocks(n):
            q_gt[rows] = self.q_gt(rows)
            world[rows] = quat.rotate(q_gt[rows], self.gyro_cal(rows))
        return world, q_gt


def unjudged_datasets(
    arrays: Mapping[str, np.ndarray], streams: Sequence[CompiledStream]
) -> list[str]:
    """The datasets of ``arrays`` that hold none of the source ``streams`` (the gyro that
    recorders do not write but RoNIN's loader reads, the poses without a manifest naming their
    stream, RoNIN's EKF orientation): each is judged as a stream of its own, under its name,
    since a consumer reads it. A hard link (``synced/gravity`` of ours, read once) is its
    target's dataset; RoNIN's files may hold two datasets under the two names."""
    judged = {name for s in streams if s.dataset for name in s.dataset.split(", ")}
    judged |= {
        link
        for link, target in HARD_LINKS.items()
        if link in arrays and target in arrays and arrays[link] is arrays[target]
    }
    return [name for name in arrays if name not in judged]


def split_applies(split_stream: str, name: str) -> bool:
    """Pose streams come from the same tracked frames: a ground-truth split (the sync stage names
    it after any pose stream) is a gap of all of them."""
    return split_stream == name or (split_stream in POSE_STREAMS and name in POSE_STREAMS)


class CompiledSubject:
    """A compiled recording: the grid (``t_s`` from its first row), its datasets, sync.json and
    the manifest copy."""

    no_imu = "no synced/acce or synced/gyro_uncalib"
    no_track = "no pose/tango_pos"
    no_frames = "needs pose/tango_ori, synced/game_rv, synced/acce and gyro"

    def __init__(self, comp: Compiled, recipe: Recipe) -> None:
        self.comp, self.recipe, self.cs = comp, recipe, recipe.checks
        self.sync = comp.sync
        self.layout: str | None = comp.manifest.layout if comp.manifest else None
        self.absent_streams: list[str] = comp.manifest.absent_streams if comp.manifest else []
        self.t_s = t = comp.time_s - comp.time_s[0]
        n = len(t)
        self.seg = seg = segment_of(comp)
        self.splits = splits = comp.sync.splits if comp.sync is not None else []
        self.mstreams: dict[str, StreamManifest] = comp.manifest.streams if comp.manifest else {}
        gt_stream = comp.sync.ground_truth_source if comp.sync is not None else None
        if gt_stream is None and self.mstreams:
            gt_stream = next((p for p in POSE_STREAMS if p in self.mstreams), None)
        names = list(self.mstreams) or [
            s for s, ds in STREAM_DATASETS.items() if any(d in comp.arrays for d in ds)
        ]
        clocks = shared_pose_clocks(self.mstreams)
        self.stream_subjects = []
        # a dataset named for one of the streams is that stream's, never another's
        owner = {f"synced/{SYNCED_NAME[n]}": n for n in names if n in SYNCED_NAME}
        for name in in_stream_order(names):
            candidates = [d for d in STREAM_DATASETS.get(name, ()) if owner.get(d, name) == name]
            ds = next((d for d in candidates if d in comp.arrays), None)
            parts: tuple[np.ndarray, ...] = (comp.arrays[ds],) if ds else ()
            if name in POSE_STREAMS and name == gt_stream and "pose/tango_ori" in comp.arrays:
                ds = "pose/tango_pos, pose/tango_ori"
                pos = comp.arrays.get("pose/tango_pos", np.zeros((n, 3)))
                parts = (pos, comp.arrays["pose/tango_ori"])
            mine = [p for p in splits if split_applies(p.stream, name)]
            if seg is not None:
                inside = [p for p in mine if p.end_ns > seg.start_ns and p.start_ns < seg.end_ns]
            else:
                inside = []
            self.stream_subjects.append(
                CompiledStream(
                    name,
                    self.mstreams.get(name),
                    parts,
                    ds,
                    recipe.rates.of(name),
                    self.cs,
                    inside,
                    [p for p in mine if p not in inside],
                    comp.sync is not None,
                    seg.start_ns if seg is not None else None,
                    clocks or {name: []},
                    t,
                )
            )
        self.stream_subjects += [
            CompiledStream(
                name, None, (comp.arrays[name],), name, None, self.cs, [], [], False, None, {}, t
            )
            for name in unjudged_datasets(comp.arrays, self.stream_subjects)
        ]
        #: the datasets with implausible samples masked
        self.arrays = {k: masked(v, k) for k, v in comp.arrays.items()}
        for name in QUATERNION_DATASETS:
            if name in self.arrays:
                self.arrays[name] = no_rotation_masked(self.arrays[name])
        acce = self.get("synced/acce")
        gyro_raw = self.get("synced/gyro_uncalib", "synced/gyro")
        self.imu: ImuData | None = None
        if acce is not None and gyro_raw is not None:
            info_bias = comp.info.get("imu_init_gyro_bias")
            late_start = None
            if seg is not None and comp.sync is not None and comp.sync.segments[0] != seg:
                late_start = (
                    f"segment {seg.name} starts mid-recording, after a gap; the still start "
                    f"belongs to {comp.sync.segments[0].name}"
                )
            self.imu = ImuData(
                recipe_stillness(t, acce, t, gyro_raw, self.cs),
                acce,
                gyro_raw,
                "gyro_uncalib",
                info_bias if isinstance(info_bias, list) else None,
                late_start,
            )
        gt_pos = self.get("pose/tango_pos")
        self.gt_source = gt_stream if gt_pos is not None else None
        self.track: Track | None = None
        if gt_pos is not None:
            self.track = Track(
                gt_stream or "pose",
                t,
                gt_pos,
                "z",
                (0.0, float(t[-1])),
                self.cs,
                split_gaps=[p for p in splits if p.stream in POSE_STREAMS],
            )

    def get(self, *names: str) -> np.ndarray | None:
        """The first of ``names`` present among the (masked) datasets."""
        return next((self.arrays[n] for n in names if n in self.arrays), None)

    @cached_property
    def frames(self) -> RoninFrames | None:
        ori, grv = self.get("pose/tango_ori"), self.get("synced/game_rv")
        acce = self.get("synced/acce")
        if ori is None or grv is None or acce is None or self.imu is None:
            return None
        info = self.comp.info
        start_cal = info_vec(info, "start_calibration", 4, 0.0)
        if not np.any(start_cal):
            start_cal = quat.IDENTITY.copy()
        start_cal = quat.normalize(start_cal)
        gyro_u = self.get("synced/gyro_uncalib")
        return RoninFrames(
            self.t_s,
            ori,
            grv,
            acce,
            self.imu.gyro if gyro_u is None else gyro_u,
            start_cal,
            init_rotor(quat.normalize(ori[:1]), start_cal, quat.normalize(grv[:1])),
            np.zeros(3) if gyro_u is None else info_vec(info, "imu_init_gyro_bias", 3, 0.0),
            info_vec(info, "imu_acce_bias", 3, 0.0),
            info_vec(info, "imu_acce_scale", 3, 1.0),
        )

    def timeline(self) -> dict[str, Any]:
        """Source coverage per stream (IMU clock, from the first IMU sample), this segment's span
        in it, and the still start."""
        static_s = self.imu.still.static_start_s if self.imu else None
        mstreams, seg = self.mstreams, self.seg
        if not mstreams:
            end = float(self.t_s[-1])
            spans = [StreamSpan("grid", 0.0, end, np.zeros((0, 2)), 0.0)]
            return {"spans": spans, "segment": (0.0, end), "static_s": static_s}
        offset_ns = round(self.sync.time_offset_s * NS_PER_S) if self.sync is not None else 0
        imu = [mstreams[n].start_ns for n in IMU_REQUIRED if n in mstreams]
        ref = min(imu) if imu else min(s.start_ns for s in mstreams.values())
        spans = []
        for name in in_stream_order(mstreams):
            s = mstreams[name]
            shift = offset_ns if name in POSE_STREAMS else 0
            gaps = np.array(
                [
                    [(p.start_ns - ref) / NS_PER_S, p.gap_s]
                    for p in self.splits
                    if split_applies(p.stream, name)
                ]
            )
            spans.append(
                StreamSpan(
                    name,
                    (s.start_ns - shift - ref) / NS_PER_S,
                    (s.end_ns - shift - ref) / NS_PER_S,
                    gaps.reshape(-1, 2),
                    gap_threshold(name, self.cs),
                )
            )
        segment = None
        if seg is not None:
            segment = ((seg.start_ns - ref) / NS_PER_S, (seg.end_ns - ref) / NS_PER_S)
        return {"spans": spans, "segment": segment, "static_s": static_s}
