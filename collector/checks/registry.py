"""The check registry: every check declared once, and the one evaluator that runs them.

A check is an id, a section, a title, and one function per kind of input it applies to. A function
takes the prepared input (a subject from :mod:`collector.checks.subjects`) and returns
an :class:`Outcome`: the typed results and the figure data they measured. Nothing is shared
and nothing is mutated; :func:`evaluate` runs the functions in report order (by section, then
as declared) and merges
the figure data into one :class:`~collector.checks.figures.Series`.

Adding a check is one function and one call::

    def my_check(s: CompiledSubject) -> Outcome:
        return outcome(make_check("my_check", "pass", "all good"))

    declare("my_check", "sync", "My check", compiled=my_check)

Per-stream checks (``per_stream=True``) run for each stream in the report's stream order, all
of them at the place of the first one declared. Where a check has no function for the input
kind of recording, it is reported as a ``skip`` with ``elsewhere`` as the reason, after every
check that ran (or left out, when ``elsewhere`` is ``None``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, get_args

import numpy as np

from collector.model.report import Check, Report, Section, Status

SubjectKind = Literal["raw_dump", "recording", "compiled", "dataset"]
SUBJECT_KINDS: tuple[SubjectKind, ...] = get_args(SubjectKind)
#: The kinds that are a recording read in full (a ``dataset`` subject is a member that was not).
RECORDING_KINDS: tuple[SubjectKind, ...] = ("raw_dump", "recording", "compiled")


@dataclass(frozen=True)
class Outcome:
    """What one check function found: its results (none when the check does not apply to this
    stream) and figure data, keyed by :class:`~collector.checks.figures.Series` field."""

    checks: tuple[Check, ...] = ()
    figures: Mapping[str, Any] = field(default_factory=dict)


def outcome(*checks: Check | None, **figures: Any) -> Outcome:
    """An :class:`Outcome` of ``checks`` (``None`` left out) and the figure data not ``None``."""
    return Outcome(
        tuple(c for c in checks if c is not None),
        {k: v for k, v in figures.items() if v is not None},
    )


CheckFunction = Callable[[Any], Outcome]


@dataclass(frozen=True)
class CheckSpec:
    id: str
    section: Section
    title: str  # what the report page calls it
    functions: Mapping[SubjectKind, CheckFunction]
    per_stream: bool = False
    elsewhere: str | None = None  # skip reason on a recording it has no function for

    @property
    def applies_to(self) -> tuple[SubjectKind, ...]:
        return tuple(k for k in SUBJECT_KINDS if k in self.functions)


SECTIONS: tuple[Section, ...] = get_args(Section)
_CHECKS: dict[str, CheckSpec] = {}
#: Every registered check by id, in report order: by section, then as declared.
CHECKS: Mapping[str, CheckSpec] = MappingProxyType(_CHECKS)


def declare(
    check_id: str,
    section: Section,
    title: str,
    *,
    raw: CheckFunction | None = None,
    compiled: CheckFunction | None = None,
    dataset: CheckFunction | None = None,
    per_stream: bool = False,
    elsewhere: str | None = None,
) -> CheckSpec:
    """Register a check. ``raw`` runs on raw dumps and ingested recordings (the same streams in
    memory), ``compiled`` on compiled recordings, ``dataset`` on a dataset member that could not
    be read."""
    if check_id in _CHECKS:
        raise ValueError(f"check {check_id!r} is already registered")
    functions: dict[SubjectKind, CheckFunction] = {}
    if raw is not None:
        functions["raw_dump"] = functions["recording"] = raw
    if compiled is not None:
        functions["compiled"] = compiled
    if dataset is not None:
        functions["dataset"] = dataset
    spec = CheckSpec(check_id, section, title, MappingProxyType(functions), per_stream, elsewhere)
    _CHECKS[check_id] = spec
    # by section, then in the order declared (stable sort): the order of the report
    by_section = sorted(_CHECKS.values(), key=lambda c: SECTIONS.index(c.section))
    _CHECKS.clear()
    _CHECKS.update((c.id, c) for c in by_section)
    return spec


def unregister(check_id: str) -> None:
    """Remove a check (for tests that register a toy one)."""
    del _CHECKS[check_id]


def evaluate(
    kind: SubjectKind, subject: Any, streams: Iterable[Any] = ()
) -> tuple[list[Check], dict[str, Any]]:
    """Run every check that applies to ``kind``: per-stream ones on each of ``streams``, the
    others on ``subject``. Returns the results in report order and the merged figure data."""
    checks: list[Check] = []
    figures: dict[str, Any] = {}

    def take(found: Outcome) -> None:
        checks.extend(found.checks)
        figures.update(found.figures)

    specs = list(_CHECKS.values())
    stream_specs = [s for s in specs if s.per_stream and kind in s.functions]
    for spec in specs:
        if kind not in spec.functions:
            continue
        if not spec.per_stream:
            take(spec.functions[kind](subject))
        elif spec is stream_specs[0]:
            for stream in streams:
                for each in stream_specs:
                    take(each.functions[kind](stream))
    for spec in specs:
        if kind in RECORDING_KINDS and kind not in spec.functions and spec.elsewhere is not None:
            checks.append(skip(spec.id, spec.elsewhere))
    return checks, figures


# --- building results ------------------------------------------------------------------------


def make_check(
    check_id: str,
    status: Status,
    message: str,
    *,
    stream: str | None = None,
    value: float | int | str | None = None,
    threshold: float | None = None,
    unit: str = "",
    **details: Any,
) -> Check:
    if check_id not in _CHECKS:
        raise ValueError(f"unknown check id {check_id!r}")
    if isinstance(value, float | np.floating):
        value = float(value) if np.isfinite(value) else None
    return Check(
        id=check_id,
        section=_CHECKS[check_id].section,
        stream=stream,
        status=status,
        value=value,
        threshold=None if threshold is None else float(threshold),
        unit=unit,
        message=message,
        details=_jsonable(details),
    )


def skip(check_id: str, message: str, stream: str | None = None) -> Check:
    return make_check(check_id, "skip", message, stream=stream)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return round(float(obj), 6) if np.isfinite(obj) else None
    return obj


def graded(value: float, warn: float | None, fail: float | None) -> tuple[Status, float | None]:
    """Status of ``value`` against a warn and a fail level (higher is worse), and the level the
    report shows: the fail level once failed, else the warn level (or the fail level alone)."""
    if fail is not None and not value <= fail:
        return "fail", fail
    if warn is not None and not value <= warn:
        return "warn", warn
    return "pass", warn if warn is not None else fail


def load_report(path: Path) -> Report:
    """A ``report.json``, every check of it one the registry knows (``ValueError`` if not)."""
    report = Report.load(path)
    unknown = [c.id for c in report.checks if c.id not in _CHECKS]
    if unknown:
        raise ValueError(f"unknown check id {unknown[0]!r}")
    return report
