"""The compiled recording, in no output format's terms: what the sync stage hands the writers.

A :class:`CompiledSegment` holds the arrays on the exact grid, named by the project's canonical
streams (``collector.model.streams``), and a :class:`SegmentMetadata`: clock model, calibration,
frames, provenance and ground-truth source. Each writer derives its own files from it (RoNIN's
``info.json`` is built in ``collector.io.formats.ronin``); nothing here knows a file format.

Conventions:

* ``t_ns``: the grid, exact int64 multiples of the period on the IMU clock;
* ``imu``: canonical stream -> (N, C) in the device frame, in a fixed order (``gyro_uncalib`` the
  raw gyro, ``gyro`` the bias-corrected one, ``gravity`` the gravity sensor or its derivation);
* ``position`` / ``orientation``: the ground truth in the Z-up output world, the orientation
  being the IMU's own (w x y z), so ``frames.start_calibration`` is identity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from collector.core.timing import NS_PER_S
from collector.model.diagnostics import ClockMethod, SyncDiagnostics
from collector.model.manifest import Manifest

Vec3 = list[float]
BiasSource = Literal["gyro_uncalib", "static", "ground_truth", "none"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ClockModel(_Model):
    """How pose stamps were put onto the IMU clock for this segment."""

    offset_s: float = Field(
        description="t_pose_clock - t_imu_clock for the same instant at the segment start"
    )
    offset_stderr_s: float | None = Field(description="From the spread of the chunk estimates")
    drift: float = Field(description="s per s; drift of the pose clock applied (0: none)")
    drift_stderr: float | None
    chunks_used: int = Field(description="Chunks that gave an estimate")
    chunks_agreeing: int
    estimate_s: float | None = Field(description="The data's own estimate, also when overridden")
    confidence: float = Field(description="0 (none or overridden) .. 1")
    method: ClockMethod
    reliable: bool


class Calibration(_Model):
    """IMU calibration applied (gyro) or estimated (accelerometer), and the camera-IMU rotation."""

    gyro_bias: Vec3 = Field(description="rad/s; gyro = gyro_uncalib - gyro_bias")
    gyro_bias_source: BiasSource
    acce_bias: Vec3 | None = Field(description="m/s^2; null: not fitted")
    acce_bias_stderr: Vec3 | None
    acce_scale: Vec3 | None = Field(description="calibrated = scale * (acce - bias); null: 1")
    acce_scale_stderr: Vec3 | None
    camera_to_imu_wxyz: list[float] | None = Field(
        description="q_CS with q_world_imu = q_world_camera * q_CS; null unless a camera pose"
    )


class Frames(_Model):
    world: Literal["z-up"] = Field("z-up", description="Ground truth world: Z up, gravity -Z")
    start_calibration_wxyz: list[float] = Field(
        description="IMU frame -> frame whose orientation `orientation` holds (identity)"
    )
    pose_world_to_output_wxyz: list[float] | None
    up_axis_tilt_deg: float | None


class Provenance(_Model):
    tool_version: str
    recipe: str | None
    recipe_sha256: str | None
    layout: str = Field(description="Input layout the recording came from")
    device: str
    date: str | None = Field(description="Recording start (UTC, ISO 8601) when known")
    recording: str
    segment: int
    segments: int
    input_files: list[str] = Field(description="Files of the dump the streams were read from")


class Quality(_Model):
    """End orientation errors against the ground truth (deg); null without it."""

    gyro_integration_error_deg: float | None
    game_rv_error_deg: float | None


class SegmentMetadata(_Model):
    grid_hz: float = Field(description="Exact rate of the grid: 1e9 / period in ns")
    clock: ClockModel
    calibration: Calibration
    frames: Frames
    provenance: Provenance
    quality: Quality
    ground_truth_source: str | None = Field(description="Pose stream used; null: IMU only")
    derived_streams: list[str] = Field(description="Streams computed from others")
    notices: list[str]


@dataclass
class CompiledSegment:
    name: str
    t_ns: np.ndarray
    imu: dict[str, np.ndarray]
    position: np.ndarray | None
    orientation: np.ndarray | None
    meta: SegmentMetadata
    sync: SyncDiagnostics
    manifest: Manifest

    @property
    def length_s(self) -> float:
        return (int(self.t_ns[-1]) - int(self.t_ns[0])) / NS_PER_S

    @property
    def gyro_calibrated(self) -> np.ndarray:
        return self.gyro_calibrated_rows(slice(None))

    @property
    def acce_calibrated(self) -> np.ndarray:
        """``acce_scale * (acce - acce_bias)`` (identity when not fitted)."""
        return self.acce_calibrated_rows(slice(None))

    def gyro_calibrated_rows(self, rows: slice) -> np.ndarray:
        """:attr:`gyro_calibrated` of ``rows`` only (writers working in row blocks)."""
        return self.imu["gyro_uncalib"][rows] - np.asarray(self.meta.calibration.gyro_bias)

    def acce_calibrated_rows(self, rows: slice) -> np.ndarray:
        """:attr:`acce_calibrated` of ``rows`` only (writers working in row blocks)."""
        cal = self.meta.calibration
        scale = np.asarray(cal.acce_scale or [1.0, 1.0, 1.0])
        bias = np.asarray(cal.acce_bias or [0.0, 0.0, 0.0])
        return scale * (self.imu["acce"][rows] - bias)


@dataclass
class CompiledRecording:
    name: str
    segments: list[CompiledSegment]
    sync: SyncDiagnostics
    notices: list[str] = field(default_factory=list)

    @property
    def hours(self) -> float:
        return sum(s.length_s for s in self.segments) / 3600.0
