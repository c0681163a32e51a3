"""A RoNIN-layout compiled folder (``data.hdf5`` + ``info.json``) as an input: ours or RoNIN's own.

This is the compiled-input backend ``collector convert`` reads: the arrays are already on their
grid, so they become a :class:`~collector.model.compiled.CompiledSegment` directly, without sync.
What the folder does not say is never invented: each absent ``info.json`` key (RoNIN's own
files lack most of ours), an absent ``sync.json`` or ``manifest.json``, is listed with what it
means for the output (no calibration applied, no clock model, ...) in
:attr:`ReadBack.absent` and in the segment's notices, which every writer's metadata
carries.

From RoNIN's ``info.json`` contract (FORMATS.md section 3): ``start_calibration`` rotates the
IMU frame into the frame whose orientation ``pose/tango_ori`` holds, so the IMU's own
orientation, which our compiled model holds, is ``tango_ori * start_calibration``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from collector import __version__
from collector.core import quat
from collector.core.errors import RecordingError
from collector.core.timing import NS_PER_S
from collector.io.formats.ronin import SYNCED_NAME
from collector.io.formats.ronin.hdf5 import CANONICAL, DATA_NAME, read_arrays
from collector.io.formats.ronin.info import (
    INFO_NAME,
    InfoProblem,
    info_problems,
    start_frame_problem,
)
from collector.model.compiled import (
    Calibration,
    ClockModel,
    CompiledSegment,
    Frames,
    Provenance,
    Quality,
    SegmentMetadata,
)
from collector.model.diagnostics import CLOCK_METHODS, SYNC_NAME, SyncDiagnostics
from collector.model.manifest import MANIFEST_NAME, Manifest

#: Canonical stream of each ``synced/`` dataset; ``gravity`` is the name RoNIN's own writer
#: sometimes used for ``grav``.
IDENTITY = [1.0, 0.0, 0.0, 0.0]
#: What each absent info.json key (or file) means for the converted output.
ABSENT_MEANS = {
    "imu_init_gyro_bias": "no gyro bias removed (calibrated gyro = synced/gyro_uncalib)",
    "imu_acce_bias": "no accelerometer bias removed",
    "imu_acce_scale": "no accelerometer scale applied",
    "start_calibration": "pose/tango_ori taken as the IMU's own orientation",
    "imu_reference_time": "t_ns counts from synced/time = 0, not on the device clock",
    "imu_time_offset": "no clock model: the poses are used on the file's time axis as they are",
    "device": "device unknown",
    "grid_hz": "grid rate measured from synced/time",
    SYNC_NAME: "no sync diagnostics (clock chunks, calibration errors) carried over",
    MANIFEST_NAME: "source stream rates unknown: TLIO's velocity window assumes poses at the "
    "grid rate",
}


def is_compiled_folder(path: Path) -> bool:
    return (Path(path) / DATA_NAME).is_file() and (Path(path) / INFO_NAME).is_file()


@dataclass
class ReadBack:
    """One compiled segment read back, and what its folder did not say."""

    segment: CompiledSegment
    source: Path
    ours: bool  # written by collector (info.json format collector-compiled)
    absent: dict[str, str] = field(default_factory=dict)  # key or file -> what it means
    sync: SyncDiagnostics | None = None  # sync.json as found
    manifest: Manifest | None = None  # manifest.json as found


class RoninDataset:
    """Compiled input: one RoNIN-layout folder (``data.hdf5`` + ``info.json``)."""

    name: ClassVar[str] = "ronin-dataset"
    description: ClassVar[str] = (
        "RoNIN compiled recording: data.hdf5 + info.json (collector's or RoNIN's own)"
    )

    def can_open(self, path: Path) -> float:
        return 1.0 if is_compiled_folder(path) else 0.0

    def inputs(self, path: Path) -> list[Path]:
        names = (DATA_NAME, INFO_NAME, SYNC_NAME, MANIFEST_NAME)
        return [Path(path) / n for n in names if (Path(path) / n).is_file()]

    def read(self, path: Path) -> ReadBack:
        folder = Path(path)
        info = _load_info(folder)
        arrays = read_arrays(folder)
        ours = info.get("format") == "collector-compiled"
        absent: dict[str, str] = {}

        def given(key: str, default: Any) -> Any:
            if key in info and info[key] is not None:
                return info[key]
            if key in ABSENT_MEANS:
                absent[key] = ABSENT_MEANS[key]
            return default

        time_s = arrays.pop("time")
        t_ns = int(given("imu_reference_time", 0)) + np.round(time_s * NS_PER_S).astype(np.int64)
        if len(t_ns) < 2 or np.any(np.diff(t_ns) <= 0):
            raise RecordingError(
                "synced/time is not strictly increasing (or has fewer than 2 rows)",
                path=folder / DATA_NAME,
                expected="a RoNIN compiled recording on one uniform grid",
            )
        late = start_frame_problem(info, len(time_s))
        if late is not None:
            raise _refused(late, folder / INFO_NAME)
        position, tango_ori = arrays.pop("position", None), arrays.pop("orientation", None)
        start_cal = [float(x) for x in given("start_calibration", IDENTITY)]
        orientation = tango_ori
        if tango_ori is not None and start_cal != IDENTITY:
            orientation = quat.multiply(tango_ori, np.asarray(start_cal))
        if "gyro_uncalib" not in arrays and "gyro" in arrays:
            arrays["gyro_uncalib"] = arrays["gyro"]
            absent["synced/gyro_uncalib"] = "synced/gyro taken as the raw gyro"
        for stream in ("gyro_uncalib", "acce"):
            if stream not in arrays:
                raise RecordingError(
                    f"data.hdf5 has no synced/{stream}",
                    path=folder / DATA_NAME,
                    expected="a RoNIN compiled recording (synced/gyro_uncalib or synced/gyro, "
                    "and synced/acce)",
                )
        imu = {name: arrays[name] for name in SYNCED_NAME if name in arrays}

        sync = _load_model(folder / SYNC_NAME, SyncDiagnostics)
        manifest = _load_model(folder / MANIFEST_NAME, Manifest)
        for missing, loaded in ((SYNC_NAME, sync), (MANIFEST_NAME, manifest)):
            if loaded is None:
                absent[missing] = ABSENT_MEANS[missing]
        gt_source = info.get("ground_truth_source") if ours else None
        if position is not None and orientation is not None and gt_source is None:
            gt_source = "pose"  # RoNIN's pose/ group: the recorder's VIO pose
        if "grid_hz" in info:
            grid_hz = float(info["grid_hz"])
        else:
            grid_hz = NS_PER_S / float(np.median(np.diff(t_ns)))
            absent["grid_hz"] = ABSENT_MEANS["grid_hz"]
        meta = SegmentMetadata(
            grid_hz=grid_hz,
            clock=_clock(info, given),
            calibration=_calibration(info, sync, given),
            frames=Frames(
                start_calibration_wxyz=IDENTITY,
                pose_world_to_output_wxyz=info.get("pose_world_to_output"),
                up_axis_tilt_deg=info.get("up_axis_tilt_deg"),
            ),
            provenance=Provenance(
                tool_version=__version__,
                recipe=info.get("recipe"),
                recipe_sha256=info.get("recipe_sha256"),
                layout=str(info.get("type") or "ronin-dataset"),
                device=str(given("device", "unknown")),
                date=info.get("date"),
                recording=str(info.get("recording") or folder.resolve().name),
                segment=int(info.get("segment", 0)),
                segments=int(info.get("segments", 1)),
                input_files=sorted(manifest_files(manifest)),
            ),
            quality=Quality(
                gyro_integration_error_deg=info.get("gyro_integration_error"),
                game_rv_error_deg=info.get("grv_ori_error"),
            ),
            ground_truth_source=gt_source,
            derived_streams=[
                CANONICAL[k] for k in info.get("derived_streams", {}) if k in CANONICAL
            ],
            notices=list(info.get("notices", [])) + _absent_notices(absent),
        )
        name = folder.resolve().name
        segment = CompiledSegment(
            name=name,
            t_ns=t_ns,
            imu=imu,
            position=position,
            orientation=orientation,
            meta=meta,
            sync=sync or _bare_sync(name, meta),
            manifest=manifest or _bare_manifest(name, folder),
        )
        return ReadBack(segment, folder, ours, absent, sync, manifest)


def manifest_files(manifest: Manifest | None) -> set[str]:
    return {s.file for s in manifest.streams.values()} if manifest is not None else set()


def _absent_notices(absent: dict[str, str]) -> list[str]:
    return [f"converted from a folder without {key}: {means}" for key, means in absent.items()]


def _clock(info: dict[str, Any], given: Any) -> ClockModel:
    offset = given("imu_time_offset", None)
    if offset is None:
        return ClockModel(
            offset_s=0.0,
            offset_stderr_s=None,
            drift=0.0,
            drift_stderr=None,
            chunks_used=0,
            chunks_agreeing=0,
            estimate_s=None,
            confidence=0.0,
            method="none",
            reliable=False,
        )
    method = info.get("imu_time_offset_method", "none")
    return ClockModel(
        offset_s=float(offset),
        offset_stderr_s=info.get("imu_time_offset_stderr"),
        drift=float(info.get("imu_time_drift", 0.0)),
        drift_stderr=info.get("imu_time_drift_stderr"),
        chunks_used=int(info.get("imu_time_offset_chunks_used", 0)),
        chunks_agreeing=int(info.get("imu_time_offset_chunks_agreeing", 0)),
        estimate_s=info.get("imu_time_offset_estimate"),
        confidence=float(info.get("imu_time_offset_confidence", 0.0)),
        method=method if method in CLOCK_METHODS else "none",  # older fallback_zero: none
        reliable=bool(info.get("imu_time_offset_reliable", False)),
    )


def _calibration(info: dict[str, Any], sync: SyncDiagnostics | None, given: Any) -> Calibration:
    bias = given("imu_init_gyro_bias", None)
    source = info.get("gyro_bias_source") or ("gyro_uncalib" if bias is not None else "none")
    if sync is not None:  # ours: null when not fitted, and the standard errors
        acce_bias, acce_scale = sync.acce_bias, sync.acce_scale
        bias_stderr = sync.acce_bias_stderr if acce_bias else None
        scale_stderr = sync.acce_scale_stderr if acce_scale else None
    else:
        acce_bias, acce_scale = given("imu_acce_bias", None), given("imu_acce_scale", None)
        bias_stderr, scale_stderr = info.get("imu_acce_bias_stderr"), None
    return Calibration(
        gyro_bias=[float(x) for x in (bias if bias is not None else [0.0, 0.0, 0.0])],
        gyro_bias_source=source,
        acce_bias=acce_bias,
        acce_bias_stderr=bias_stderr,
        acce_scale=acce_scale,
        acce_scale_stderr=scale_stderr,
        camera_to_imu_wxyz=info.get("camera_to_imu_rotation"),
    )


def _bare_sync(name: str, meta: SegmentMetadata) -> SyncDiagnostics:
    """In-memory diagnostics for a folder without sync.json (never written out)."""
    return SyncDiagnostics(
        recording=name,
        grid_hz=meta.grid_hz,
        time_offset_s=meta.clock.offset_s,
        time_offset_method=meta.clock.method,
        time_offset_confidence=meta.clock.confidence,
        time_offset_reliable=meta.clock.reliable,
        ground_truth_source=meta.ground_truth_source,
    )


def _bare_manifest(name: str, folder: Path) -> Manifest:
    """In-memory manifest for a folder without manifest.json: no source streams known."""
    return Manifest(
        tool_version=__version__,
        name=name,
        source=str(folder.resolve()),
        layout=RoninDataset.name,
        layout_detected=True,
        streams={},
    )


def _load_info(folder: Path) -> dict[str, Any]:
    path = folder / INFO_NAME
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise RecordingError(f"unreadable {INFO_NAME}: {exc}", path=path) from None
    if not isinstance(info, dict):
        raise RecordingError(f"{INFO_NAME} is not a JSON object", path=path)
    for problem in info_problems(info):
        raise _refused(problem, path)
    # a null is an absent key: what the folder does not say is never invented
    return {key: value for key, value in info.items() if value is not None}


def _refused(problem: InfoProblem, path: Path) -> RecordingError:
    return RecordingError(
        problem.line(),
        path=path,
        expected=problem.expected,
        hint=f"correct {problem.key}, or remove it to convert without it (convert.json "
        "then states what its absence means)",
    )


def _load_model(path: Path, model: Any) -> Any:
    if not path.is_file():
        return None
    try:
        return model.model_validate_json(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RecordingError(
            f"unreadable {path.name}: {str(exc).splitlines()[0]}",
            path=path,
            hint=f"remove {path.name} to convert without it",
        ) from None
