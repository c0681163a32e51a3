"""``info.json`` of a compiled recording: what RoNIN's loader reads, plus our provenance.

Every key RoNIN's ``GlobSpeedSequence`` and ``select_orientation_source`` read is present. The
model is exported as JSON Schema (``schemas/info.schema.json``).
"""

from __future__ import annotations

import json
import math
import types
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Union, get_args, get_origin

from annotated_types import Ge, Gt, Le, MaxLen, MinLen
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, create_model

from collector.io.formats.base import UNIT_NORM_TOLERANCE, off_unit_norm
from collector.io.formats.ronin import SYNCED_NAME, in_file_order
from collector.model.compiled import CompiledSegment
from collector.model.diagnostics import ClockMethod
from collector.model.manifest import JsonFile

INFO_NAME = "info.json"
#: Written as ``ekf_ori_error`` when no EKF orientation exists: far above any real angle, so
#: RoNIN's loader (argmin over the three errors) never selects the EKF source.
EKF_ABSENT_ERROR_DEG = 1.0e6

Vec3 = list[float]


class RoninInfo(JsonFile):
    """``info.json`` beside ``data.hdf5`` (RoNIN compiled-recording contract)."""

    FILE_NAME: ClassVar[str] = INFO_NAME
    model_config = ConfigDict(extra="forbid")

    # --- read by RoNIN's loader ---------------------------------------------------------------
    imu_init_gyro_bias: Vec3 = Field(
        min_length=3,
        max_length=3,
        description="rad/s; the loader computes gyro = synced/gyro_uncalib - this",
    )
    imu_acce_bias: Vec3 = Field(
        min_length=3, max_length=3, description="m/s^2; acce = scale * (synced/acce - bias)"
    )
    imu_acce_scale: Vec3 = Field(min_length=3, max_length=3, description="unitless")
    imu_acce_bias_stderr: Vec3 | None = Field(
        None,
        description="m/s^2; standard error of imu_acce_bias fitted against the ground truth; "
        "null when not fitted (bias 0, scale 1; sync.json says why)",
    )
    start_calibration: list[float] = Field(
        min_length=4,
        max_length=4,
        description="w x y z rotation from the IMU frame to the frame whose orientation "
        "pose/tango_ori holds; identity because tango_ori is the IMU's own orientation",
    )
    gyro_integration_error: float | None = Field(
        description="deg; end orientation error of the integrated calibrated gyro aligned at the "
        "start; null without ground truth"
    )
    grv_ori_error: float | None = Field(
        description="deg; end orientation error of synced/game_rv aligned at the start; null "
        "without ground truth or game rotation vector"
    )
    ekf_ori_error: float = Field(
        description="deg; no EKF orientation is computed, so a value far above any angle: the "
        "loader never selects pose/ekf_ori"
    )
    device: str = Field(description="Phone model (from the recipe), printed by the loader")
    start_frame: int = Field(0, description="First row the loader uses")
    # --- metadata RoNIN also kept --------------------------------------------------------------
    imu_reference_time: int = Field(
        description="IMU-clock nanoseconds of synced/time == 0: "
        "t_ns = imu_reference_time + round(synced/time * 1e9)"
    )
    imu_time_offset: float = Field(
        description="s; t_pose_clock - t_imu_clock for the same instant at the segment start "
        "(positive when pose stamps run ahead); poses were shifted onto the IMU clock by it "
        "(plus imu_time_drift * elapsed time). Kalibr's timeshift_cam_imu is -imu_time_offset"
    )
    imu_time_offset_stderr: float | None = Field(
        None, description="s; standard error from the spread of the chunk estimates"
    )
    imu_time_drift: float = Field(
        0.0, description="s per s; drift of the pose clock applied along the segment (0: none)"
    )
    imu_time_drift_stderr: float | None = Field(
        None, description="s per s; standard error of the fitted drift"
    )
    imu_time_offset_chunks_used: int = Field(0, description="Chunks that gave an estimate")
    imu_time_offset_chunks_agreeing: int = Field(0, description="Of those, agreeing")
    imu_time_offset_estimate: float | None = Field(
        None, description="s; the data's own estimate, also when --time-offset overrides it"
    )
    imu_time_offset_confidence: float = Field(
        description="0 (none or overridden) .. 1 (every chunk agrees, sharp peak)"
    )
    imu_time_offset_method: ClockMethod
    imu_time_offset_reliable: bool
    length: float = Field(description="s; last grid time - first grid time")
    date: str | None = Field(None, description="Recording start (UTC, ISO 8601) when known")
    type: str = Field(description="Input layout the recording came from")
    # --- ours ----------------------------------------------------------------------------------
    format: Literal["collector-compiled"] = "collector-compiled"
    format_version: int = 1
    tool_version: str
    recording: str = Field(description="Name of the source recording (the dump folder)")
    segment: int = Field(description="Index of this segment among the recording's kept ones")
    segments: int = Field(description="Number of kept segments of the recording")
    grid_hz: float = Field(description="Exact rate of the grid: 1e9 / period in ns")
    rows: int
    ground_truth_source: str | None = Field(
        description="Pose stream used: pose_sensor (Android sensor frame), pose (camera), "
        "pose_display; null for IMU-only recordings"
    )
    camera_to_imu_rotation: list[float] | None = Field(
        None,
        description="w x y z q_CS, estimated from angular velocities when the ground truth is a "
        "camera pose: q_world_imu = q_world_camera * q_CS",
    )
    pose_world_to_output: list[float] | None = Field(
        None, description="w x y z rotation from the pose world to the Z-up output world"
    )
    up_axis_tilt_deg: float | None = Field(
        None, description="Angle between the measured up and the pose-world axis adopted as up"
    )
    gyro_bias_source: Literal["gyro_uncalib", "static", "ground_truth", "none"] = Field(
        description="Where imu_init_gyro_bias comes from"
    )
    synced_streams: list[str] = Field(description="Datasets written under synced/")
    derived_streams: dict[str, str] = Field(
        default_factory=dict, description="Synced streams computed from others, and how"
    )
    notices: list[str] = Field(default_factory=list)
    recipe: str | None = Field(None, description="Name of the effective recipe (provenance)")
    recipe_sha256: str | None = Field(
        None, description="sha256 of the effective recipe's JSON, command-line overrides included"
    )


#: How each derived stream was computed, by its ``synced/`` name.
DERIVED_TEXT = {
    "grav": "gravity rotated from the game rotation vector: conj(game_rv) * (0, 0, g)",
    "gyro": "gyro_uncalib - imu_init_gyro_bias (the recorder wrote one gyro only)",
    "game_rv": "computed from gyro and acce by an attitude filter (the notices name it): the "
    "recorder logged no orientation; grv_ori_error is its error against the ground truth",
}


def ronin_info(segment: CompiledSegment) -> RoninInfo:
    """RoNIN's ``info.json`` of a compiled segment."""
    m = segment.meta
    clock, cal, prov = m.clock, m.calibration, m.provenance
    derived = [SYNCED_NAME[name] for name in m.derived_streams]
    return RoninInfo(
        imu_init_gyro_bias=cal.gyro_bias,
        imu_acce_bias=cal.acce_bias or [0.0, 0.0, 0.0],
        imu_acce_scale=cal.acce_scale or [1.0, 1.0, 1.0],
        imu_acce_bias_stderr=cal.acce_bias_stderr,
        start_calibration=m.frames.start_calibration_wxyz,
        gyro_integration_error=m.quality.gyro_integration_error_deg,
        grv_ori_error=m.quality.game_rv_error_deg,
        ekf_ori_error=EKF_ABSENT_ERROR_DEG,
        device=prov.device,
        start_frame=0,
        imu_reference_time=int(segment.t_ns[0]),
        imu_time_offset=clock.offset_s,
        imu_time_offset_stderr=clock.offset_stderr_s,
        imu_time_drift=clock.drift,
        imu_time_drift_stderr=clock.drift_stderr,
        imu_time_offset_chunks_used=clock.chunks_used,
        imu_time_offset_chunks_agreeing=clock.chunks_agreeing,
        imu_time_offset_estimate=clock.estimate_s,
        imu_time_offset_confidence=clock.confidence,
        imu_time_offset_method=clock.method,
        imu_time_offset_reliable=clock.reliable,
        length=segment.length_s,
        date=prov.date,
        type=prov.layout,
        tool_version=prov.tool_version,
        recording=prov.recording,
        segment=prov.segment,
        segments=prov.segments,
        grid_hz=m.grid_hz,
        rows=len(segment.t_ns),
        ground_truth_source=m.ground_truth_source,
        camera_to_imu_rotation=cal.camera_to_imu_wxyz,
        pose_world_to_output=m.frames.pose_world_to_output_wxyz,
        up_axis_tilt_deg=m.frames.up_axis_tilt_deg,
        gyro_bias_source=cal.gyro_bias_source,
        synced_streams=["time", *(SYNCED_NAME[name] for name in in_file_order(segment.imu))],
        derived_streams={name: DERIVED_TEXT[name] for name in derived},
        notices=list(m.notices),
        recipe=prov.recipe,
        recipe_sha256=prov.recipe_sha256,
    )


def write_info(segment: CompiledSegment, folder: Path) -> Path:
    """Write ``info.json`` into ``folder``: every compiled folder carries it (validate and build
    read it), whatever the formats."""
    return ronin_info(segment).save(folder)


# --- reading an info.json written by anyone ----------------------------------------------------


def _unit_quaternion(q: list[float]) -> list[float]:
    norm = math.hypot(*q)
    if off_unit_norm(norm):
        raise ValueError(f"norm {norm:.6g}, not a unit quaternion")
    return q


def _positive(v: list[float]) -> list[float]:
    if not all(x > 0 for x in v):  # three values, not samples
        raise ValueError("a scale of 0 or less erases or mirrors the accelerometer")
    return v


Quaternion = Annotated[list[float], MinLen(4), MaxLen(4), AfterValidator(_unit_quaternion)]
#: The type a reader accepts for a key, where it differs from (is stricter or looser than) what
#: :class:`RoninInfo` writes: quaternions of unit norm, a positive scale, a RoNIN-era
#: ``imu_reference_time`` that is a float, a method or format of another version.
READ_TYPES: dict[str, Any] = {
    "start_calibration": Quaternion,
    "camera_to_imu_rotation": Quaternion,
    "pose_world_to_output": Quaternion,
    "imu_acce_scale": Annotated[list[float], MinLen(3), MaxLen(3), AfterValidator(_positive)],
    "imu_reference_time": Annotated[int | float, Ge(-(2**62)), Le(2**62)],
    "start_frame": Annotated[int, Ge(0)],
    "segment": Annotated[int, Ge(0)],
    "segments": Annotated[int, Ge(1)],
    "grid_hz": Annotated[float, Gt(0)],
    "imu_time_offset_method": str,  # an older method's name reads as "none"
    "format": str,  # RoNIN's own files: any, or none
}


def _read_type(name: str) -> Any:
    field = RoninInfo.model_fields[name]
    if name in READ_TYPES:
        return READ_TYPES[name]
    return Annotated[field.annotation, *field.metadata] if field.metadata else field.annotation


#: Every key of :class:`RoninInfo`, of its type (or :data:`READ_TYPES`'), each optional and
#: nullable (what a reader does without it is its own business), numbers strict and finite (no
#: string, bool, NaN or inf for a number), other keys allowed: RoNIN's own info.json read
#: key by key.
RoninInfoRead: type[BaseModel] = create_model(
    "RoninInfoRead",
    __config__=ConfigDict(strict=True, allow_inf_nan=False, extra="allow"),
    **{name: (_read_type(name) | None, None) for name in RoninInfo.model_fields},  # type: ignore[call-overload]
)


@dataclass(frozen=True)
class InfoProblem:
    """A key of an info.json that a consumer cannot read as it is."""

    key: str
    value: str  # as found, in JSON
    problem: str
    expected: str

    def line(self) -> str:
        return f"{self.key} is {self.value}: {self.problem}"


def info_problems(
    info: Mapping[str, Any], required: Collection[str] = (), rows: int | None = None
) -> list[InfoProblem]:
    """Every key of ``info`` (an info.json's object) whose value is not what
    :class:`RoninInfo` (with :data:`READ_TYPES`) declares, in the model's order; a key of
    ``required`` that is null where the model allows no null is one too (an absent one is the
    caller's to report). ``rows``: the rows of ``synced/time``, when known, which
    ``start_frame`` must stay below (:func:`start_frame_problem`)."""
    problems: dict[str, InfoProblem] = {}
    try:
        RoninInfoRead.model_validate(dict(info))
    except ValidationError as exc:
        for err in exc.errors():
            key = str(err["loc"][0])
            if key in problems:
                continue
            msg = str(err["msg"]).removeprefix("Value error, ").replace(" after validation", "")
            msg = msg[:1].lower() + msg[1:]
            if len(err["loc"]) > 1:
                msg = f"item {err['loc'][1]}: {msg}"
            problems[key] = InfoProblem(key, _shown(info[key]), msg, _expected(key))
    for key in required:
        if key in info and info[key] is None and key not in problems:
            field = RoninInfo.model_fields.get(key)
            if field is not None and not _nullable(field.annotation):
                problems[key] = InfoProblem(key, "null", "RoNIN's loader reads it", _expected(key))
    if rows is not None and "start_frame" not in problems:
        late = start_frame_problem(info, rows)
        if late is not None:
            problems[late.key] = late
    order = list(RoninInfo.model_fields)
    return sorted(problems.values(), key=lambda p: order.index(p.key))


def start_frame_problem(info: Mapping[str, Any], rows: int) -> InfoProblem | None:
    """``start_frame`` at or past the ``rows`` rows of ``synced/time``: RoNIN's loader slices
    ``[start_frame:]`` and reads no row at all. ``None`` when it is below, absent, or not an
    integer (which :func:`info_problems` reports as such)."""
    value = info.get("start_frame")
    if isinstance(value, bool) or not isinstance(value, int) or value < rows:
        return None
    return InfoProblem(
        "start_frame",
        _shown(value),
        f"not below the {rows} rows of synced/time (RoNIN's loader reads rows [start_frame:], "
        "so none)",
        f"an integer of at least 0 and below {rows}",
    )


def _shown(value: Any, width: int = 60) -> str:
    text = json.dumps(value, allow_nan=True, default=str)
    return text if len(text) <= width else text[: width - 3] + "..."


def _nullable(annotation: Any) -> bool:
    return get_origin(annotation) in (Union, types.UnionType) and type(None) in get_args(annotation)


def _expected(key: str) -> str:
    """What a reader accepts for ``key``, in words."""
    text = _describe(_read_type(key))
    if key in ("start_calibration", "camera_to_imu_rotation", "pose_world_to_output"):
        text += f": a w x y z unit quaternion, |norm - 1| <= {UNIT_NORM_TOLERANCE:g}"
    elif key == "imu_acce_scale":
        text += ", each above 0"
    if _nullable(RoninInfo.model_fields[key].annotation):
        text += ", or null"
    return text


def _describe(tp: Any) -> str:
    meta: list[Any] = []
    if get_origin(tp) is Annotated:
        tp, *meta = get_args(tp)
    args = [a for a in get_args(tp) if a is not type(None)]
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        text = " or ".join(_describe(a) for a in args) if len(args) > 1 else _describe(args[0])
    elif origin is Literal:
        text = "one of " + ", ".join(json.dumps(a) for a in get_args(tp))
    elif origin is list:
        n = next((m.min_length for m in meta if isinstance(m, MinLen)), None)
        item = _describe(args[0]).removeprefix("a ").removeprefix("an ")
        text = f"a list of {n} {item}s" if n is not None else f"a list of {item}s"
    elif origin is dict:
        text = "an object of strings"
    else:
        text = {bool: "true or false", int: "an integer", float: "a finite number",
                str: "a string"}.get(tp, str(tp))  # fmt: skip
    for m in meta:
        if isinstance(m, Gt):
            text += f" above {m.gt}"
        elif isinstance(m, Ge) and not isinstance(m, Le):
            text += f" of at least {m.ge}"
    return text
