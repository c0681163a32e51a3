"""Pipeline recipes: one TOML file per input layout, shipped as package data.

A recipe holds every parameter a stage needs (expected rates, target rate, trims, gap thresholds,
validation thresholds). Stages take a :class:`Recipe`. The recipes of the registered layouts live
in the repository's ``pipelines/`` folder, installed as the package ``collector.pipelines`` and
read with :mod:`importlib.resources`, so an installed package and a source checkout run with the
same settings; a layout without a recipe is an error. ``--recipe FILE`` takes another one, and the
command-line overrides go on top (:mod:`collector.app.pipeline`). :meth:`Recipe.sha256` identifies
the effective recipe in ``info.json``, ``report.json`` and the build fingerprint.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Collection
from importlib import resources
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from collector.core.errors import UsageError
from collector.core.files import check_path
from collector.model.streams import IMU_REQUIRED, STREAMS

#: The package holding the shipped recipes (the repository's ``pipelines/`` folder).
RECIPES_PACKAGE = "collector.pipelines"
#: Bounds of the grid and trim settings: they size every allocation of the sync stage.
MAX_HZ = 1000.0
MAX_TRIM_S = 86_400.0
MAX_TIME_OFFSET_S = 86_400.0


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class StreamRates(Strict):
    """Nominal rates in Hz, per canonical stream; used to judge the measured rates.

    Only the recipe states them; a stream the layout does not record has none.
    """

    # The values stay in the recipe files, per recorder (an IMU at 200 or 500 Hz, a pose at 30
    # or 200 Hz: no catalogue default fits every recorder), so each shipped recipe says in full
    # what its recorder gives. The fields are one per input stream of the catalogue, spelled out
    # because their order is the recipe's identity (sha256: info.json, build fingerprints);
    # rate_fields_problem() checks them against the catalogue when this module is imported.

    acce: float = Field(gt=0)
    gyro: float = Field(gt=0)
    gyro_uncalib: float | None = Field(None, gt=0)
    linacce: float | None = Field(None, gt=0)
    gravity: float | None = Field(None, gt=0)
    magnet: float | None = Field(None, gt=0)
    game_rv: float | None = Field(None, gt=0)
    rv: float | None = Field(None, gt=0)
    pose: float | None = Field(None, gt=0)
    pose_sensor: float | None = Field(None, gt=0)
    pose_display: float | None = Field(None, gt=0)

    def of(self, stream: str) -> float | None:
        """The nominal rate of ``stream`` (None: the recipe states none, or not a rated stream)."""
        return getattr(self, stream) if stream in type(self).model_fields else None


def rate_fields_problem(
    streams: Collection[str] = tuple(STREAMS), required: Collection[str] = IMU_REQUIRED
) -> str | None:
    """Why :class:`StreamRates` is not one field per input stream of the catalogue, required
    exactly for the streams every recording needs; None when it is."""
    fields = StreamRates.model_fields
    missing = [n for n in streams if n not in fields]
    unknown = [n for n in fields if n not in streams]
    wrong = [n for n, f in fields.items() if n in streams and f.is_required() != (n in required)]
    parts = [
        f"{what}: {', '.join(names)}"
        for what, names in (
            ("catalogue streams without a [rates] field", missing),
            ("[rates] fields the catalogue does not define", unknown),
            ("[rates] fields required when the stream is optional or the reverse", wrong),
        )
        if names
    ]
    return "; ".join(parts) or None


if (_problem := rate_fields_problem()) is not None:
    raise TypeError(
        f"collector.model.recipe.StreamRates disagrees with collector.model.streams: {_problem}"
    )


class ResampleSettings(Strict):
    hz: float = Field(200.0, ge=1.0, le=MAX_HZ, description="Output grid rate, Hz")
    skip_front_s: float = Field(
        0.0, ge=0, le=MAX_TRIM_S, description="Trim at the start of each segment, s"
    )
    skip_end_s: float = Field(0.0, ge=0, le=MAX_TRIM_S, description="Trim at the end, s")
    margin_s: float = Field(
        0.05, ge=0, le=60, description="Kept away from the common span's edges, s"
    )
    pose_gap_s: float = Field(0.5, gt=0, le=3600, description="Ground-truth gap that splits, s")
    imu_gap_s: float = Field(0.1, gt=0, le=3600, description="IMU gap that splits a segment, s")
    min_segment_s: float = Field(10.0, ge=0, le=MAX_TRIM_S, description="Shorter are dropped, s")
    time_offset_search_s: float = Field(
        1.0, gt=0, le=60, description="Clock offset search half-range, s"
    )
    clock_tolerance_ms: float = Field(
        2.5,
        gt=0,
        le=1000,
        description="Largest clock-model error allowed along the walk, at 3 standard errors, "
        "ms. 2.5 ms is half a 200 Hz sample; shifting a walk's velocity target by it moves the "
        "target by 2.5-5 mm/s (walking accelerations of 1-2 m/s^2), a tenth of the pointwise "
        "velocity noise of 30 Hz ARCore poses (about 0.05 m/s). A walk whose clock the data "
        "pin less well is refused; tighten it for finer work",
    )
    time_offset_s: float | None = Field(
        None,
        ge=-MAX_TIME_OFFSET_S,
        le=MAX_TIME_OFFSET_S,
        description="Known pose-minus-IMU clock offset, s",
    )


class CheckSettings(Strict):
    """Thresholds of ``collector validate`` (see :mod:`collector.checks` for each id)."""

    rate_tolerance: float = Field(0.15, description="Relative rate deviation that warns")
    rate_fail_fraction: float = Field(
        0.5, description="An IMU stream slower than this fraction of its nominal rate fails"
    )
    jitter_warn_fraction: float = Field(
        0.25, description="Robust std of the sample interval, as a fraction of it, that warns"
    )
    imu_gap_fail_s: float = 0.1
    pose_gap_warn_s: float = 0.5
    duplicate_warn_fraction: float = 0.01
    duplicate_fail_fraction: float = Field(0.05, description="Duplicated input rows that fail")
    backwards_warn_fraction: float = Field(0.001, description="Backward time steps that warn")
    dropped_warn_fraction: float = 0.01
    saturation_min_run: int = Field(5, ge=1, description="Samples in a row at the extreme = stuck")
    saturation_fail_fraction: float = Field(0.01, description="Stuck samples that fail")
    quaternion_norm_tolerance: float = Field(1e-3, description="|norm - 1| of written quaternions")
    gravity_norm_tolerance: float = Field(0.3, description="m/s^2 off 9.81 at rest that warns")
    gravity_norm_fail_tolerance: float = Field(1.5, description="m/s^2 off 9.81 at rest: fail")
    static_window_s: float = Field(
        0.5, ge=0.01, le=60, description="Window of the still-phone detector, s"
    )
    static_gyro_std: float = Field(0.05, description="rad/s; steadier windows count as still")
    static_acce_std: float = Field(0.25, description="m/s^2 std of |acce| in a still window")
    static_min_s: float = Field(
        1.0, ge=0, le=3600, description="Static stretch at the start needed for biases, s"
    )
    gyro_bias_warn: float = Field(0.05, description="rad/s")
    gyro_calibration_tolerance: float = Field(
        0.05, description="rad/s RMS, synced/gyro off synced/gyro_uncalib - imu_init_gyro_bias"
    )
    gyro_calibration_fraction: float = Field(
        0.5, description="The same as a fraction of the gyro's RMS; over both fails"
    )
    max_speed_mps: float = Field(3.0, description="Faster ground truth is a jump (walking)")
    jump_window_s: float = Field(
        0.1, ge=0.001, le=60, description="Baseline over which jumps are measured, s"
    )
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
    rates: StreamRates
    resample: ResampleSettings = ResampleSettings()
    checks: CheckSettings = CheckSettings()

    def sha256(self) -> str:
        """Identity of the effective settings: sha256 of the recipe's canonical JSON."""
        return hashlib.sha256(self.model_dump_json().encode()).hexdigest()


def load_recipe(path: Path) -> Recipe:
    """A recipe TOML file; anything wrong with it is a one-line :class:`UsageError`."""
    path = Path(path)
    check_path(path, "--recipe")
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise UsageError("recipe file not found", path=path, hint="check --recipe") from None
    except IsADirectoryError:
        raise UsageError(
            "recipe is a folder, not a file", path=path, hint="pass a .toml file to --recipe"
        ) from None
    except UnicodeDecodeError:
        raise UsageError(
            "recipe is not a text file (not UTF-8)", path=path, hint="pass a .toml file"
        ) from None
    except OSError as exc:
        raise UsageError(
            f"recipe cannot be read ({exc.strerror or exc})", path=path, hint="check --recipe"
        ) from None
    return parse_recipe(text, path)


def parse_recipe(text: str, path: Path | str) -> Recipe:
    try:
        return Recipe.model_validate(tomllib.loads(text))
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"recipe is not valid TOML: {exc}", path=path) from None
    except ValidationError as exc:
        errors = exc.errors()
        missing = [".".join(str(x) for x in e["loc"]) for e in errors if e["type"] == "missing"]
        if missing:  # the input of a missing field is the whole table holding it: not shown
            raise UsageError(
                f"recipe lacks the required field{'s' if len(missing) > 1 else ''} "
                + ", ".join(missing),
                path=path,
                hint="start from a shipped recipe (pipelines/<layout>.toml)",
            ) from None
        first = errors[0]
        where = ".".join(str(x) for x in first["loc"])
        raise UsageError(
            f"recipe field {where} = {first.get('input')!r}: {first['msg']}", path=path
        ) from None


def packaged_recipes() -> dict[str, str]:
    """Layout name -> TOML text of every recipe shipped in :data:`RECIPES_PACKAGE`."""
    folder = resources.files(RECIPES_PACKAGE)
    return {
        entry.name.removesuffix(".toml"): entry.read_text(encoding="utf-8")
        for entry in folder.iterdir()
        if entry.name.endswith(".toml")
    }


def packaged_recipe(layout: str) -> Recipe:
    """The recipe shipped in :data:`RECIPES_PACKAGE` for ``layout``."""
    entry = resources.files(RECIPES_PACKAGE) / f"{layout}.toml"
    if not entry.is_file():
        raise UsageError(
            f"no recipe is shipped for layout {layout!r}",
            path=f"{RECIPES_PACKAGE}/{layout}.toml",
            expected="one of " + ", ".join(sorted(packaged_recipes())),
            hint="pass --recipe FILE",
        )
    return parse_recipe(entry.read_text(encoding="utf-8"), f"{RECIPES_PACKAGE}/{layout}.toml")
