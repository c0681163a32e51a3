"""The options of one job, shared by ``collector run``, ``resample`` and ``build``.

:class:`JobOptions` is the one model of them: the CLI builds it from its flags, the library
functions take it, and ``collector build`` hands it to each worker. Every value is checked when
the model is built, before any work: a bad one is a :class:`UsageError` naming the flag, the value
and the accepted range. The bounds of the resample settings are declared once, on
:class:`collector.model.recipe.ResampleSettings`. This module stays light (no numerical stack), so
building the options costs nothing before ``collector build`` starts its workers.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import annotated_types
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

from collector.core.errors import UsageError
from collector.io.formats import DEFAULT_FORMATS, format_names
from collector.io.inputs.base import default_recipe
from collector.io.inputs.base import names as layout_names
from collector.model.recipe import Recipe, ResampleSettings, load_recipe

#: Resample settings a job may override -> the command-line flag that sets them.
SYNC_FLAGS = {
    "hz": "--hz",
    "time_offset_s": "--time-offset",
    "skip_front_s": "--skip-front",
    "skip_end_s": "--skip-end",
}
#: The grid may be at most this much denser than the fastest IMU stream: every array of the
#: sync stage and the writers is sized by the grid, so this bounds them by the input's size.
MAX_UPSAMPLE = 4.0


class JobOptions(BaseModel):
    """Every setting of one job, shared by ``run``, ``resample`` and ``build``.

    Values are checked on construction; a bad one raises :class:`UsageError` naming the flag,
    the value and the accepted range. ``recipe`` accepts a TOML path (loaded here) or a
    :class:`Recipe`; ``None`` takes the shipped recipe of the recording's layout.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    layout: str = "auto"
    recipe: Recipe | None = None
    hz: float | None = None
    time_offset_s: float | None = None
    skip_front_s: float | None = None
    skip_end_s: float | None = None
    formats: tuple[str, ...] = DEFAULT_FORMATS
    validation: bool = True  # run the checks of 'collector validate' on each folder
    force: bool = False
    #: Where the dump is, as its manifest records it, when it is read from a local copy of it
    #: (a build's dump on object storage: its URL, without secrets). Not a setting: no output
    #: array depends on it.
    source_shown: str | None = None

    @field_validator("recipe", mode="before")
    @classmethod
    def _load_recipe(cls, value: Any) -> Any:
        return load_recipe(Path(value)) if isinstance(value, (str, Path)) else value

    @field_validator("layout")
    @classmethod
    def _known_layout(cls, value: str) -> str:
        known = layout_names()
        if value != "auto" and value not in known:
            raise UsageError(
                f"--layout {value!r}: unknown layout",
                expected="one of " + ", ".join(["auto", *known]),
                hint="check --layout",
            )
        return value

    @field_validator("formats", mode="before")
    @classmethod
    def _known_formats(cls, value: Any) -> tuple[str, ...]:
        if isinstance(value, str):
            names = format_names(value)
        else:
            names = [n.strip() for n in value if n.strip()]
        known: Any = DEFAULT_FORMATS  # the built-in writers; importing them costs ~0.7 s
        if not set(names) <= set(known):
            from collector.io.formats.base import registered

            known = registered()
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            raise UsageError(
                f"--formats {','.join(names)!r}: "
                + (f"unknown format {unknown[0]!r}" if unknown else "no format given"),
                expected="a comma-separated list of " + ", ".join(known),
                hint="check --formats",
            )
        return tuple(dict.fromkeys(names))

    @model_validator(mode="after")
    def _in_range(self) -> JobOptions:
        for key, value in self.overrides().items():
            check_override(key, value)
        return self

    def overrides(self) -> dict[str, float]:
        """The resample settings this job sets (by ``ResampleSettings`` field name)."""
        given = {key: getattr(self, key) for key in SYNC_FLAGS}
        return {k: v for k, v in given.items() if v is not None}

    def effective_recipe(self, layout: str) -> Recipe:
        """The recipe a recording of ``layout`` is compiled and validated with."""
        return with_overrides(self.recipe or default_recipe(layout), **self.overrides())


def check_override(key: str, value: float) -> None:
    """Refuse a resample override outside the bounds ``ResampleSettings`` declares."""
    flag = SYNC_FLAGS.get(key, key)
    try:
        ResampleSettings.model_validate({key: value})
    except ValidationError:
        problem = "out of range" if math.isfinite(value) else "not a finite number"
        raise UsageError(
            f"{flag} {value:g}: {problem} (accepted: {accepted_range(key)})",
            hint=f"check {flag}",
        ) from None


def accepted_range(key: str) -> str:
    """``ResampleSettings.<key>``'s bounds, e.g. ``1 <= x <= 1000`` (always finite)."""
    low = high = ""
    for bound in ResampleSettings.model_fields[key].metadata:
        if isinstance(bound, annotated_types.Ge):
            low = f"{bound.ge:g} <= "
        elif isinstance(bound, annotated_types.Gt):
            low = f"{bound.gt:g} < "
        elif isinstance(bound, annotated_types.Le):
            high = f" <= {bound.le:g}"
        elif isinstance(bound, annotated_types.Lt):
            high = f" < {bound.lt:g}"
    return f"{low}x{high}"


def with_overrides(recipe: Recipe, **overrides: float | None) -> Recipe:
    """``recipe`` with the given resample settings replaced (``None`` keeps the recipe's)."""
    given = {k: v for k, v in overrides.items() if v is not None}
    if not given:
        return recipe
    for key, value in given.items():
        check_override(key, value)
    settings = ResampleSettings.model_validate({**recipe.resample.model_dump(), **given})
    return recipe.model_copy(update={"resample": settings})
