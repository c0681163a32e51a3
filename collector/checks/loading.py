"""Reading a compiled recording for the checks: data.hdf5, info.json, sync.json and
manifest.json fully in memory, with every problem of RoNIN's contract noted, not raised.

``collector run`` hands its checks the compiled segment it has just written instead of reading
a file back (a second copy of the recording while the other writers still hold theirs). Where
it wrote RoNIN's data.hdf5, the file is checked to hold those arrays
(:func:`collector.io.formats.ronin.hdf5.matches_file`: names, shapes, dtypes, sampled rows), and
read whole when it does not; where it wrote other formats only, the checks judge the segment
itself, and RoNIN's loader contract, which no file of that folder is read by, is not judged."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from collector.core.errors import ValidationError
from collector.io.formats.ronin.hdf5 import (
    DATA_NAME,
    DATASETS,
    Datasets,
    matches_file,
    read_datasets,
    segment_datasets,
)
from collector.io.formats.ronin.info import INFO_NAME, info_problems
from collector.model.diagnostics import SYNC_NAME, SegmentSpan, SyncDiagnostics
from collector.model.manifest import MANIFEST_NAME, Manifest

if TYPE_CHECKING:
    from collector.model.compiled import CompiledSegment

#: Datasets RoNIN's loader reads (their columns: :data:`collector.io.formats.ronin.hdf5.DATASETS`).
REQUIRED_DATASETS = (
    "synced/time",
    "synced/gyro_uncalib",
    "synced/gyro",
    "synced/acce",
    "synced/game_rv",
    "pose/tango_pos",
    "pose/tango_ori",
)
REQUIRED_INFO = (
    "imu_init_gyro_bias",
    "imu_acce_bias",
    "imu_acce_scale",
    "start_calibration",
    "gyro_integration_error",
    "grv_ori_error",
    "ekf_ori_error",
    "device",
)


@dataclass
class Compiled:
    path: Path
    time_s: np.ndarray
    arrays: dict[str, np.ndarray]
    #: info.json's keys that are of their type and shape (``problems`` names the others),
    #: without its nulls
    info: dict[str, Any]
    sync: SyncDiagnostics | None
    manifest: Manifest | None
    problems: list[str]
    notes: list[str]
    #: whether RoNIN's data.hdf5 was judged (False: the folder holds other formats only)
    ronin_files: bool = True

    def get(self, *names: str) -> np.ndarray | None:
        for n in names:
            if n in self.arrays:
                return self.arrays[n]
        return None


def load_compiled(folder: Path, written: CompiledSegment | None = None) -> Compiled:
    """Read a compiled recording fully into memory and note every contract problem.

    ``written``: the segment just written into ``folder``, whose arrays stand for data.hdf5's
    when the file holds them (see the module's docstring)."""
    folder = Path(folder)
    found = None
    ronin_files = written is None or (folder / DATA_NAME).is_file()
    if written is not None:
        handed = segment_datasets(written)
        if not ronin_files or matches_file(folder, handed) is None:
            absent = [name for name in DATASETS if name not in handed]
            found = Datasets(dict(handed), absent, [])
    if found is None:
        found = read_datasets(folder, error=ValidationError)  # every dataset, optional ones too
    time_s = found.values.pop("synced/time")
    arrays = found.values
    problems = [f"{name} missing" for name in found.absent if name in REQUIRED_DATASETS]
    problems += found.problems
    if "synced/grav" in found.absent and "synced/gravity" in found.absent:
        problems.append("synced/grav missing (write synced/grav and synced/gravity)")
    notes: list[str] = []
    if len(time_s) < 2:
        raise ValidationError("synced/time has fewer than 2 rows", path=folder / DATA_NAME)
    _check_grid(time_s, folder / DATA_NAME)
    try:
        info = json.loads((folder / INFO_NAME).read_text())
    except (OSError, ValueError) as exc:
        raise ValidationError(f"unreadable {INFO_NAME}: {exc}", path=folder / INFO_NAME) from None
    if not isinstance(info, dict):
        raise ValidationError(f"{INFO_NAME} is not a JSON object", path=folder / INFO_NAME)
    problems += [f"info.json key {k} missing" for k in REQUIRED_INFO if k not in info]
    unreadable = info_problems(info, REQUIRED_INFO, rows=len(time_s))
    problems += [f"info.json {p.line()} (expected {p.expected})" for p in unreadable]
    if not ronin_files:  # what RoNIN's loader would miss, for no RoNIN file is written
        problems = []
    # What compiled_contract fails is absent to every other check: none reads a value of the
    # wrong type or shape (a null too is what the folder does not say, as convert reads it).
    bad_keys = {p.key for p in unreadable}
    info = {k: v for k, v in info.items() if k not in bad_keys and v is not None}
    # A folder without sync.json or manifest.json (RoNIN's own) is validated without their
    # checks; a damaged one is refused, as skipping its checks would pass the folder unseen.
    sync = None
    if (folder / SYNC_NAME).is_file():
        try:
            sync = SyncDiagnostics.model_validate_json((folder / SYNC_NAME).read_text())
        except ValueError as exc:
            raise _damaged(folder / SYNC_NAME, exc, "the synchronisation checks") from None
    else:
        notes.append("no sync.json: synchronisation checks are skipped")
    manifest = None
    if (folder / MANIFEST_NAME).is_file():
        try:
            manifest = Manifest.load(folder)
        except ValueError as exc:
            raise _damaged(folder / MANIFEST_NAME, exc, "the source's stream timing") from None
    else:
        notes.append("no manifest.json: source stream timing is not checked")
    return Compiled(folder, time_s, arrays, info, sync, manifest, problems, notes, ronin_files)


def _check_grid(time_s: np.ndarray, path: Path) -> None:
    """Refuse a ``synced/time`` that places no sample: NaN or inf, or a step that is not
    forward. Every check reads the others on it; an uneven but increasing grid is judged by
    ``grid_uniform`` instead."""
    finite = np.isfinite(time_s)
    steps = np.diff(time_s) > 0  # NaN compares False
    if finite.all() and steps.all():
        return
    if not finite.all():
        row = int(np.argmin(finite))
        what = "not a finite number"
    else:
        row = int(np.argmin(steps)) + 1
        what = f"not after row {row - 1}'s {float(time_s[row - 1]):.9g} s"
    raise ValidationError(
        f"synced/time at row {row} is {float(time_s[row]):.9g} s, {what}: no time grid",
        path=path,
        expected="strictly increasing finite seconds",
        hint="compile the recording again from its raw dump",
    )


def _damaged(path: Path, exc: ValueError, checks: str) -> ValidationError:
    return ValidationError(
        f"{path.name} is damaged: {str(exc).splitlines()[0]}",
        path=path,
        expected=f"the {path.name} collector wrote",
        hint=f"compile the recording again, or remove {path.name} to validate without {checks}",
    )


def info_vec(info: dict[str, Any], key: str, n: int, default: float) -> np.ndarray:
    """A vector of info.json, or ``default`` when it is missing or not ``n`` finite numbers."""
    try:
        v = np.asarray(info.get(key, [default] * n), dtype=np.float64).reshape(n)
    except (TypeError, ValueError):
        v = np.full(n, default)
    return v if np.all(np.isfinite(v)) else np.full(n, default)


def segment_of(comp: Compiled) -> SegmentSpan | None:
    """The segment of sync.json this compiled recording holds."""
    if comp.sync is None:
        return None
    for want in (comp.sync.segment, comp.path.name):
        for seg in comp.sync.segments:
            if seg.name == want:
                return seg
    return comp.sync.segments[0] if len(comp.sync.segments) == 1 else None
