"""``sync.json``: what the synchronisation stage found, written beside each compiled recording.

The validation report reads it (offset curve, frame estimates, segments); RoNIN's loader does not.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

SYNC_NAME = "sync.json"


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SegmentSpan(Strict):
    name: str = Field(description="Output folder name: <recording> or <recording>_s<k>")
    start_ns: int = Field(description="First grid time, IMU clock")
    end_ns: int = Field(description="Last grid time, IMU clock")
    rows: int


class DroppedSpan(Strict):
    start_ns: int
    end_ns: int
    reason: str = Field(description="e.g. shorter than min_segment_s")


class SplitPoint(Strict):
    stream: str
    start_ns: int = Field(description="Last sample before the gap, IMU clock")
    end_ns: int = Field(description="First sample after the gap, IMU clock")
    gap_s: float


class SyncDiagnostics(Strict):
    recording: str
    grid_hz: float
    time_offset_s: float = Field(description="t_pose_clock - t_imu_clock for the same instant")
    time_offset_method: Literal["xcorr", "override", "fallback_zero", "none"]
    time_offset_confidence: float = Field(description="0 (none) .. 1 (sharp, unique peak)")
    time_offset_reliable: bool
    time_offset_note: str = ""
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
    notices: list[str] = Field(default_factory=list)
