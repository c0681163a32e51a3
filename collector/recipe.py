"""Pipeline recipes: one TOML file per input layout under ``pipelines/``.

A recipe holds every parameter a stage needs (expected rates, target rate, trims, gap thresholds,
validation thresholds). Stages take a :class:`Recipe`; the CLI loads the layout's default recipe
or a ``--recipe FILE`` and applies command-line overrides on top.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from collector.errors import UsageError

PIPELINES_DIR = Path(__file__).resolve().parent.parent / "pipelines"


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class StreamRates(Strict):
    """Nominal rates in Hz, per canonical stream; used to judge the measured rates."""

    acce: float = 400.0
    gyro: float = 400.0
    gyro_uncalib: float = 400.0
    linacce: float = 200.0
    gravity: float = 200.0
    magnet: float = 100.0
    game_rv: float = 200.0
    rv: float = 200.0
    pose: float = 30.0
    pose_sensor: float = 30.0
    pose_display: float = 30.0


class ResampleSettings(Strict):
    hz: float = Field(200.0, gt=0, description="Output grid rate")
    skip_front_s: float = Field(0.0, ge=0, description="Trim at the start of each segment")
    skip_end_s: float = Field(0.0, ge=0, description="Trim at the end of each segment")
    margin_s: float = Field(0.05, ge=0, description="Kept away from the common span's edges")
    pose_gap_s: float = Field(0.5, gt=0, description="Ground-truth gap that splits a segment")
    imu_gap_s: float = Field(0.1, gt=0, description="IMU gap that splits a segment")
    min_segment_s: float = Field(10.0, ge=0, description="Shorter segments are dropped")
    time_offset_search_s: float = Field(0.5, gt=0, description="Clock offset search half-range")
    time_offset_s: float | None = Field(None, description="Known pose-minus-IMU clock offset")


class CheckSettings(Strict):
    """Thresholds of ``collector validate`` (see :mod:`collector.validate.checks` for each id)."""

    rate_tolerance: float = Field(0.15, description="Relative rate deviation that warns")
    rate_fail_fraction: float = Field(
        0.5, description="An IMU stream slower than this fraction of its nominal rate fails"
    )
    jitter_warn_ms: float = 2.0
    imu_gap_fail_s: float = 0.1
    pose_gap_warn_s: float = 0.5
    duplicate_warn_fraction: float = 0.01
    duplicate_fail_fraction: float = Field(0.05, description="Duplicated input rows that fail")
    backwards_warn_fraction: float = Field(0.001, description="Backward time steps that warn")
    dropped_warn_fraction: float = 0.01
    saturation_min_run: int = Field(5, description="Samples in a row at the extreme = stuck")
    saturation_fail_fraction: float = Field(0.01, description="Stuck samples that fail")
    quaternion_norm_tolerance: float = Field(1e-3, description="|norm - 1| of written quaternions")
    gravity_norm_tolerance: float = Field(0.3, description="m/s^2 off 9.81 at rest that warns")
    gravity_norm_fail_tolerance: float = Field(1.5, description="m/s^2 off 9.81 at rest: fail")
    static_window_s: float = Field(0.5, gt=0, description="Window of the still-phone detector")
    static_gyro_std: float = Field(0.05, description="rad/s; steadier windows count as still")
    static_acce_std: float = Field(0.25, description="m/s^2 std of |acce| in a still window")
    static_min_s: float = Field(1.0, description="Static stretch at the start needed for biases")
    gyro_bias_warn: float = Field(0.05, description="rad/s")
    max_speed_mps: float = Field(3.0, description="Faster ground truth is a jump (walking)")
    jump_window_s: float = Field(0.1, gt=0, description="Baseline over which jumps are measured")
    gt_coverage_warn: float = Field(0.9, description="Fraction of the IMU span with ground truth")
    min_path_length_m: float = Field(5.0, description="Shorter ground-truth paths warn")
    world_gravity_warn_deg: float = 2.5
    world_gravity_fail_deg: float = 5.0
    world_gyro_warn_rad_s: float = Field(0.1, description="RMS world gyro - GT angular velocity")
    world_gyro_fail_rad_s: float = 0.3
    offset_confidence_warn: float = 0.5
    camera_to_imu_warn_deg: float = Field(10.0, description="Camera-to-IMU rotation residual")
    grv_drift_warn_deg_per_min: float = 5.0
    resample_residual_warn: float = Field(
        0.5, description="RMS resampling residual that warns (stream units)"
    )
    resample_residual_warn_deg: float = Field(1.0, description="Same, for orientations (deg)")
    resample_residual_warn_m: float = Field(0.02, description="Same, for positions (m)")


class Recipe(Strict):
    name: str
    layout: str
    description: str = ""
    device: str = "unknown"
    rates: StreamRates = StreamRates()
    resample: ResampleSettings = ResampleSettings()
    checks: CheckSettings = CheckSettings()


def load_recipe(path: Path) -> Recipe:
    try:
        data = tomllib.loads(Path(path).read_text())
        return Recipe.model_validate(data)
    except FileNotFoundError:
        raise UsageError("recipe file not found", path=path, hint="check --recipe") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"recipe is not valid TOML: {exc}", path=path) from None
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        raise UsageError(f"recipe field {where}: {first['msg']}", path=path) from None


def default_recipe(layout: str) -> Recipe:
    """The checked-in recipe for ``layout``, or built-in defaults when none is shipped."""
    path = PIPELINES_DIR / f"{layout}.toml"
    if path.is_file():
        return load_recipe(path)
    return Recipe(name=layout, layout=layout)
