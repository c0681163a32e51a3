"""``info.json`` of a compiled recording: what RoNIN's loader reads, plus our provenance.

Every key RoNIN's ``GlobSpeedSequence`` and ``select_orientation_source`` read is present. The
model is exported as JSON Schema (``schemas/info.schema.json``).
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import ConfigDict, Field

from collector.models import JsonFile

INFO_NAME = "info.json"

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
    imu_time_offset_method: Literal["xcorr", "override", "fallback_zero", "none"]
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
