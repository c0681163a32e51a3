"""``sync.json``: what the synchronisation stage found, written beside each compiled recording.

The validation report reads it (offset curve, frame estimates, segments); RoNIN's loader does not.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, get_args

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

from collector.model.manifest import JsonFile
from collector.model.recipe import ResampleSettings

SYNC_NAME = "sync.json"


def _older_method(value: object) -> object:
    """Files of older versions say ``fallback_zero``: 0 substituted, no estimate applied."""
    return "none" if value == "fallback_zero" else value


#: How the pose clock was put onto the IMU clock: ``xcorr`` the data's reliable model,
#: ``xcorr_unreliable`` the data's own estimate that the chunks do not confirm (the clock_offset
#: check fails), ``override`` given by --time-offset, ``none`` no offset estimated or applied
#: (no ground truth; in files of older versions, a 0 substituted).
ClockMethodName = Literal["xcorr", "xcorr_unreliable", "override", "none"]
CLOCK_METHODS: tuple[str, ...] = get_args(ClockMethodName)
#: The same, read from files of any version.
ClockMethod = Annotated[ClockMethodName, BeforeValidator(_older_method)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SegmentSpan(Strict):
    name: str = Field(description="Output folder name: <recording> or <recording>_s<k>")
    start_ns: int = Field(description="First grid time, IMU clock")
    end_ns: int = Field(description="Last grid time, IMU clock")
    rows: int
    time_offset_s: float | None = Field(
        None, description="Clock model at the segment start (s): its info.json imu_time_offset"
    )
    chunk_residual_s: float | None = Field(
        None,
        description="Median of (chunk estimate - clock model) over the chunks inside the segment "
        "(s); null when no chunk lies inside",
    )


class ChunkOffset(Strict):
    t_ns: int = Field(description="Chunk centre, IMU clock")
    span_s: float = Field(description="Chunk length")
    status: Literal["agrees", "disagrees", "too_still", "too_short", "edge"] = Field(
        description="edge: a chunk whose peak lay at the search's edge (files of older versions)"
    )
    offset_s: float | None = Field(None, description="The chunk's own estimate of t_pose - t_imu")
    stderr_s: float | None = Field(
        None, description="Its standard error, from the chunk's own misfit curve"
    )
    peak: float | None = Field(None, description="Correlation peak of the chunk")


class ClockFitRecord(Strict):
    """One candidate clock model fitted to the chunks (weighted by their standard errors)."""

    model: Literal["constant", "drift"]
    offset_s: float = Field(description="At time_offset_reference_ns")
    offset_stderr_s: float
    drift: float = Field(description="s per s; 0 for the constant")
    drift_stderr: float
    chi2: float = Field(description="Of the chunks' residuals against their standard errors")
    dof: int


class BandPoint(Strict):
    t_ns: int = Field(description="IMU clock")
    stderr_s: float = Field(description="Standard error of the applied clock model here")


class DroppedSpan(Strict):
    start_ns: int
    end_ns: int
    reason: str = Field(description="e.g. shorter than min_segment_s")


class SplitPoint(Strict):
    stream: str
    start_ns: int = Field(description="Last sample before the gap, IMU clock")
    end_ns: int = Field(description="First sample after the gap, IMU clock")
    gap_s: float


class SyncDiagnostics(Strict, JsonFile):
    FILE_NAME: ClassVar[str] = SYNC_NAME

    recording: str
    segment: str | None = Field(None, description="The folder this file sits in (one segment)")
    grid_hz: float
    time_offset_s: float = Field(description="t_pose_clock - t_imu_clock for the same instant")
    time_offset_method: ClockMethod
    time_offset_confidence: float = Field(description="0 (none) .. 1 (sharp, unique peak)")
    time_offset_reliable: bool
    time_offset_note: str = ""
    time_offset_stderr_s: float | None = Field(
        None, description="Standard error of the offset, from the chunks' weighted fit"
    )
    time_offset_reference_ns: int | None = Field(
        None,
        description="Pose-clock stamp where time_offset_s holds: offset(t_pose) = time_offset_s "
        "+ time_drift * (t_pose - this) / 1e9",
    )
    time_drift: float = Field(0.0, description="Applied drift of the pose clock (s per s)")
    time_drift_fitted: float | None = Field(
        None, description="Drift fitted to the chunks (s per s), also when not significant"
    )
    time_drift_stderr: float | None = Field(None, description="Its standard error (s per s)")
    time_offset_model: Literal["constant", "drift"] | None = Field(
        None,
        description="The clock model applied: a drift only when 3 of its standard errors from 0",
    )
    time_offset_fits: list[ClockFitRecord] = Field(
        default_factory=list, description="Both candidate models, the chosen one first"
    )
    time_offset_band: list[BandPoint] = Field(
        default_factory=list, description="The applied model's standard error along the walk"
    )
    time_offset_model_error_s: float | None = Field(
        None, description="The band's largest value (s): 3 of these must be within the tolerance"
    )
    time_offset_tolerance_s: float | None = Field(
        None, description="resample.clock_tolerance_ms of the recipe, s"
    )
    time_offset_consistency_p: float | None = Field(
        None, description="p-value of the chunks' chi-square against the chosen model"
    )
    time_offset_chunks_used: int = Field(0, description="Chunks that gave an estimate")
    time_offset_chunks_agreeing: int = Field(
        0, description="Of those, within 3 standard errors of the model"
    )
    time_offset_chunks: list[ChunkOffset] = Field(
        default_factory=list, description="Per-chunk estimates (the clock-model figure)"
    )
    xcorr_lags_s: list[float] = Field(default_factory=list, description="Offset candidates")
    xcorr_values: list[float] = Field(default_factory=list, description="Correlation per lag")
    ground_truth_source: str | None = Field(description="pose_sensor, pose, pose_display or None")
    camera_to_imu_wxyz: list[float] | None = Field(
        None, description="Fixed rotation q_CS with q_world_imu = q_world_camera * q_CS"
    )
    camera_to_imu_residual_deg: float | None = Field(
        None, description="RMS angle between rotated camera and IMU angular velocities"
    )
    up_axis_pose_world: list[float] | None = Field(
        None, description="Unit up direction measured in the pose world (from gravity)"
    )
    up_axis_tilt_deg: float | None = Field(
        None, description="Angle between the measured up and the pose-world axis adopted"
    )
    pose_world_to_output_wxyz: list[float] | None = Field(
        None, description="Rotation from the pose world to the Z-up output world"
    )
    segments: list[SegmentSpan] = Field(default_factory=list)
    dropped_segments: list[DroppedSpan] = Field(default_factory=list)
    splits: list[SplitPoint] = Field(default_factory=list)
    resample_residual: dict[str, float] = Field(
        default_factory=dict,
        description="Per stream: RMS of (output grid interpolated back to the input times - input)",
    )
    time_offset_estimate_s: float | None = Field(
        None, description="What the data suggest (s), also when overridden or not trusted"
    )
    time_offset_estimate_reliable: bool | None = Field(
        None, description="Whether the data's own estimate passed the chunk test"
    )
    time_offset_peak: float | None = Field(None, description="Correlation at the chosen peak")
    time_offset_second_peak: float | None = Field(
        None, description="Best correlation outside the main lobe"
    )
    rotation_std_rad_s: float | None = Field(
        None, description="Std of the ground-truth angular speed (rotation energy for alignment)"
    )
    rate_fit_rms_rad_s: float | None = Field(
        None, description="RMS of ground-truth body rate - R (gyro - bias) at the chosen offset"
    )
    sensor_frame_check_deg: float | None = Field(
        None,
        description="pose_sensor only: rotation the gyro needs to match its rates (about 0 when "
        "the sensor-frame pose really is the IMU frame)",
    )
    gyro_bias: list[float] | None = Field(None, description="rad/s, imu_init_gyro_bias")
    gyro_bias_source: Literal["gyro_uncalib", "static", "ground_truth", "none"] = "none"
    gyro_bias_ground_truth: list[float] | None = Field(
        None, description="rad/s, bias fitted from gyro against the ground-truth rates"
    )
    static_stretch_ns: list[int] | None = Field(
        None, description="[start, end] of the static stretch used for the gyro bias"
    )
    acce_bias: list[float] | None = Field(
        None, description="m/s^2, imu_acce_bias fitted against the ground truth; null: not fitted"
    )
    acce_bias_stderr: list[float] | None = Field(None, description="m/s^2, per axis")
    acce_scale: list[float] | None = Field(None, description="imu_acce_scale; null: kept at 1")
    acce_scale_stderr: list[float] | None = None
    acce_fit_seconds: float | None = Field(None, description="Valid ground truth used, s")
    acce_fit_rms: float | None = Field(
        None, description="m/s^2, RMS residual of the low-passed world-frame fit"
    )
    acce_calibration_note: str = Field("", description="Why the bias or the scale was not fitted")
    world_gravity_before_deg: float | None = Field(
        None, description="Mean accelerometer rotated by the ground truth, angle off +Z, raw"
    )
    world_gravity_after_deg: float | None = Field(
        None, description="The same with the calibrated accelerometer"
    )
    dropped_streams: list[str] = Field(
        default_factory=list, description="Optional streams left out (too short, see notices)"
    )
    notices: list[str] = Field(default_factory=list)

    @property
    def clock_tolerance_s(self) -> float:
        """The clock tolerance the file was judged by; files of older versions record none and
        are judged by the recipes' default."""
        if self.time_offset_tolerance_s is not None:
            return self.time_offset_tolerance_s
        return ResampleSettings().clock_tolerance_ms * 1e-3

    def segments_off_model(self) -> list[tuple[SegmentSpan, float]]:
        """(segment, its chunks' residual) for the segments whose chunks sit further from the
        clock model than the tolerance."""
        tolerance = self.clock_tolerance_s
        return [
            (s, r)
            for s in self.segments
            if (r := s.chunk_residual_s) is not None and abs(r) > tolerance
        ]
