"""RoNIN compiled recording: ``data.hdf5`` (docs/reference/outputs.md); ``info.json`` sits beside
it.

Datasets are written whole and contiguous (no chunking, no compression), like RoNIN's own files.
``synced/gravity`` is a hard link to ``synced/grav`` (one dataset, both names RoNIN's writers
used). ``pose/ekf_ori`` is written because RoNIN's ``select_orientation_source`` opens it
unconditionally when ``grv_ori_error`` exceeds its threshold in training mode; we compute no EKF,
so it is a copy of ``synced/game_rv`` marked as a placeholder, and ``ekf_ori_error`` is set far
above any angle so the loader never selects it.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, NoReturn

import numpy as np

from collector.core.errors import CollectorError, RecordingError
from collector.core.quat import row_norm
from collector.core.timing import NS_PER_S
from collector.io.formats.base import (
    UNIT_NORM_TOLERANCE,
    Arrays,
    check_finite,
    check_unit,
    off_unit_norm,
)
from collector.io.formats.ronin import SYNCED_NAME, in_file_order
from collector.io.formats.ronin.info import INFO_NAME
from collector.io.fsutil import write_errno
from collector.model.compiled import CompiledSegment
from collector.model.streams import (
    GROUND_TRUTH,
    PLAUSIBLE_LIMIT,
    STREAMS,
    limit_key,
    plausible_rows,
)

if TYPE_CHECKING:
    import h5py

DATA_NAME = "data.hdf5"

#: Dataset -> its unit attribute, from the stream catalogue.
UNITS = {
    "time": "s",
    **{synced: STREAMS[name].unit_text for name, synced in SYNCED_NAME.items()},
    "tango_pos": GROUND_TRUTH["position"].unit_text,
    "tango_ori": GROUND_TRUTH["orientation"].unit_text,
    "ekf_ori": GROUND_TRUTH["orientation"].unit_text,
}
DESCRIPTIONS = {
    "time": "grid, seconds since info.json imu_reference_time (IMU clock)",
    "gyro_uncalib": "raw gyroscope, device frame",
    "gyro": "calibrated gyroscope (gyro_uncalib - imu_init_gyro_bias), device frame",
    "acce": "accelerometer including gravity, device frame",
    "linacce": "linear acceleration, device frame",
    "grav": "gravity, device frame",
    "magnet": "magnetic field, device frame",
    "game_rv": "game rotation vector (device to its own gravity-aligned world)",
    "rv": "rotation vector",
    "tango_pos": "ground-truth position of the device, Z-up world",
    "tango_ori": "ground-truth orientation of the IMU (device) frame, Z-up world",
    "ekf_ori": "placeholder: copy of synced/game_rv; no EKF orientation is computed "
    "(ekf_ori_error is set so the loader never selects it)",
}


class RoninHdf5Writer:
    name: ClassVar[str] = "ronin"
    description: ClassVar[str] = "RoNIN compiled recording (data.hdf5 + info.json)"
    files: ClassVar[tuple[str, ...]] = (DATA_NAME,)

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        import h5py  # on use, like every heavy import of a writer: `collector formats` lists them

        path = folder / DATA_NAME
        try:
            self._write(h5py.File(path, "w"), segment)
        except RuntimeError as exc:  # HDF5 reports a failed flush on close as one, errno in text
            code = write_errno(exc)
            if code is None:
                raise
            raise OSError(code, os.strerror(code), str(path)) from exc
        return [path]

    @staticmethod
    def _write(file: h5py.File, segment: CompiledSegment) -> None:
        with file as f:
            f.attrs["format"] = "collector-compiled RoNIN"
            f.attrs["recording"] = segment.meta.provenance.recording
            f.attrs["imu_reference_time_ns"] = int(segment.t_ns[0])  # info.json's
            for name, values in segment_datasets(segment).items():
                group, key = name.split("/")
                if name in HARD_LINKS:  # the same dataset, both names
                    f[group][key] = f[HARD_LINKS[name]]
                    continue
                if name in QUATERNION_DATASETS:
                    check_unit(segment, DATA_NAME, values, name)
                check_finite(segment, DATA_NAME, values, _columns(name, values))
                _put(f.require_group(group), key, values)
                if name == "pose/ekf_ori":
                    f[name].attrs["placeholder"] = True

    def read(self, folder: Path) -> Arrays:
        import json

        ref = int(json.loads((folder / INFO_NAME).read_text())["imu_reference_time"])
        arrays = read_arrays(folder)
        out: Arrays = {"t_ns": ref + np.round(arrays.pop("time") * NS_PER_S).astype(np.int64)}
        return out | arrays


#: ``synced/<name>`` -> the stream it holds (``synced/gravity`` is the hard link of ``grav``).
CANONICAL = {synced: name for name, synced in SYNCED_NAME.items()} | {"gravity": "gravity"}
#: Every dataset of a RoNIN ``data.hdf5`` that is read -> its columns, from the stream catalogue
#: (0: ``synced/time``, one value a row).
DATASETS: dict[str, int] = {
    "synced/time": 0,
    **{f"synced/{key}": len(STREAMS[name].columns) for key, name in CANONICAL.items()},
    "pose/tango_pos": len(GROUND_TRUTH["position"].columns),
    "pose/tango_ori": len(GROUND_TRUTH["orientation"].columns),
    "pose/ekf_ori": len(GROUND_TRUTH["orientation"].columns),
}

#: The datasets holding w x y z quaternions, one a row.
QUATERNION_DATASETS = ("synced/game_rv", "synced/rv", "pose/tango_ori", "pose/ekf_ori")

#: A dataset that our files write as a hard link to another (read once when both are asked for).
HARD_LINKS = {"synced/gravity": "synced/grav"}


@dataclass(frozen=True)
class Datasets:
    """What :func:`read_datasets` found: ``values`` (dataset path -> float64 array, one row per
    stamp of ``synced/time``), the requested datasets the file lacks, and one line per dataset
    left out because its shape is wrong."""

    values: dict[str, np.ndarray]
    absent: list[str]
    problems: list[str]


def segment_datasets(segment: CompiledSegment) -> dict[str, np.ndarray]:
    """Every dataset :class:`RoninHdf5Writer` writes for ``segment``, in the file's order: dataset
    path -> the segment's own array (no copies; ``synced/gravity`` is ``synced/grav``, the
    placeholder ``pose/ekf_ori`` is ``synced/game_rv``). The checks of ``collector run`` take
    these instead of reading the file back (:func:`matches_file` checks it holds them)."""
    reference = int(segment.t_ns[0])  # info.json's imu_reference_time
    out = {"synced/time": (segment.t_ns - reference).astype(np.float64) / NS_PER_S}
    for key in in_file_order(segment.imu):
        out[f"synced/{SYNCED_NAME[key]}"] = np.asarray(segment.imu[key], dtype=np.float64)
    for link, target in HARD_LINKS.items():
        if target in out:
            out[link] = out[target]
    if segment.position is not None and segment.orientation is not None:
        out["pose/tango_pos"] = np.asarray(segment.position, dtype=np.float64)
        out["pose/tango_ori"] = np.asarray(segment.orientation, dtype=np.float64)
        if "synced/game_rv" in out:
            out["pose/ekf_ori"] = out["synced/game_rv"]
    return out


#: About this many rows of each dataset :func:`matches_file` compares with the file (every k-th
#: row from the first, and the last).
SAMPLED_ROWS = 64


def matches_file(folder: Path, datasets: dict[str, np.ndarray]) -> str | None:
    """Whether ``folder``'s ``data.hdf5`` holds exactly ``datasets`` (:func:`segment_datasets`),
    checked cheaply: the same dataset names, each of the same shape and dtype (float64), the
    hard link in place, and about :data:`SAMPLED_ROWS` rows of each equal to the array's (the
    file is not read whole). ``None`` when it does, else what differs first."""
    import h5py

    path = Path(folder) / DATA_NAME
    try:
        with h5py.File(path, "r") as f:
            found = {}  # every name, hard links included
            for top, obj in f.items():
                members = obj.items() if isinstance(obj, h5py.Group) else [("", obj)]
                found.update({f"{top}/{key}".rstrip("/"): ds for key, ds in members})
            if set(found) != set(datasets):
                return f"datasets {sorted(found)}, expected {sorted(datasets)}"
            for name, values in datasets.items():
                ds = found[name]
                if not isinstance(ds, h5py.Dataset):
                    return f"{name} is a group, expected a dataset"
                if ds.shape != values.shape or ds.dtype != np.float64:
                    return f"{name} is {ds.dtype} {ds.shape}, expected float64 {values.shape}"
                every = slice(None, None, max(1, len(values) // SAMPLED_ROWS))  # a hyperslab
                last = slice(len(values) - 1, None)
                if not all(np.array_equal(ds[k], values[k]) for k in (every, last)):
                    return f"{name} holds other values than written"
            for link, target in HARD_LINKS.items():
                if link in datasets and f[link].id != f[target].id:
                    return f"{link} is not a link to {target}"
    except OSError as exc:
        return f"unreadable {DATA_NAME}: {exc}"
    return None


def read_datasets(
    folder: Path,
    names: Iterable[str] = DATASETS,
    *,
    thin_to: int | None = None,
    error: type[CollectorError] = RecordingError,
) -> Datasets:
    """The one reader of a RoNIN ``data.hdf5`` (ours or RoNIN's own): the datasets ``names``
    (keys of :data:`DATASETS`) that are present, each checked against ``synced/time``'s length
    and its column count before it is read; a :data:`HARD_LINKS` pair is read once.
    ``thin_to``: every k-th row only, k = rows // thin_to (at least 1), read from the file as a
    strided selection, never whole. A file that is no RoNIN recording raises ``error``."""
    import h5py

    path = Path(folder) / DATA_NAME
    values: dict[str, np.ndarray] = {}
    absent: list[str] = []
    problems: list[str] = []
    try:
        with h5py.File(path, "r") as f:
            time = f.get("synced/time")
            if not isinstance(time, h5py.Dataset) or time.ndim not in (1, 2):
                raise error(
                    "data.hdf5 has no synced/time",
                    path=path,
                    expected="a RoNIN compiled recording (synced/time, synced/acce, ...; see "
                    "docs/reference/outputs.md)",
                )
            n = time.shape[0]
            rows = slice(None, None, max(1, n // thin_to) if thin_to else 1)
            names = list(names)
            if "synced/time" in names:
                values["synced/time"] = np.asarray(time[rows], dtype=np.float64).ravel()
            for name in (n for n in names if n != "synced/time"):
                ds = f.get(name)
                link = HARD_LINKS.get(name)
                if ds is None:
                    absent.append(name)
                elif not isinstance(ds, h5py.Dataset) or ds.shape != (n, DATASETS[name]):
                    shape = ds.shape if isinstance(ds, h5py.Dataset) else "(a group)"
                    problems.append(f"{name} has shape {shape}, expected ({n}, {DATASETS[name]})")
                elif link in values and ds.id == f[link].id:
                    values[name] = values[link]  # the same dataset: read once
                else:
                    values[name] = np.asarray(ds[rows], dtype=np.float64)
    except OSError as exc:
        raise error(f"unreadable {DATA_NAME}: {exc}", path=path) from None
    return Datasets(values, absent, problems)


def read_arrays(folder: Path) -> Arrays:
    """``time`` (s), the streams under their catalogue names, and ``position`` / ``orientation``
    from a RoNIN ``data.hdf5``. Every dataset read is judged as ``collector validate`` judges it
    and an error otherwise: of the wrong shape, holding NaN or inf or values no sensor produces
    (which would reach a training loader through every format written from it; collector's own
    files hold none), or quaternions off unit norm (:data:`UNIT_NORM_TOLERANCE`)."""
    found = read_datasets(folder, [n for n in DATASETS if n != "pose/ekf_ori"])
    path = Path(folder) / DATA_NAME
    if found.problems:
        raise RecordingError(found.problems[0], path=path)
    values = found.values
    for name, column in values.items():
        _judge(path, name, column)
    out: Arrays = {"time": values["synced/time"]}
    for key, stream in CANONICAL.items():
        if f"synced/{key}" in values and stream not in out:
            out[stream] = values[f"synced/{key}"]
    if "pose/tango_pos" in values and "pose/tango_ori" in values:
        out["position"] = values["pose/tango_pos"]
        out["orientation"] = values["pose/tango_ori"]
    return out


def _judge(path: Path, name: str, values: np.ndarray) -> None:
    """Refuse a dataset read from ``path`` that a consumer cannot use (see :func:`read_arrays`)."""

    def refuse(bad: np.ndarray, what: str, detail: str, expected: str) -> NoReturn:
        raise RecordingError(
            f"{name} has {int(bad.sum())} {what} (the first is row {int(np.argmax(bad))}{detail})",
            path=path,
            expected=expected,
            hint="'collector validate' on the folder shows where; compile the recording again "
            "from its raw dump",
        )

    v = values.reshape(len(values), -1)
    kind = limit_key(name)
    ok = plausible_rows(v, kind)  # finite, and within the stream's limit
    if not ok.all():
        infinite = ~np.isfinite(v).all(axis=1)
        if infinite.any():
            refuse(infinite, "rows that are not finite numbers", "", "finite values in every row")
        largest = f", |value| up to {np.abs(v[int(np.argmax(~ok))]).max():.3g}"
        limit = f"|values| up to {PLAUSIBLE_LIMIT[kind]:g}"
        refuse(~ok, "rows with values no sensor produces", largest, limit)
    if name in QUATERNION_DATASETS:
        norm = row_norm(v)
        off = off_unit_norm(norm)
        if off.any():
            unit = f"unit w x y z quaternions (|norm - 1| <= {UNIT_NORM_TOLERANCE:g})"
            refuse(
                off, "quaternions off unit norm", f", norm {norm[int(np.argmax(off))]:.6g}", unit
            )


def _columns(name: str, values: np.ndarray) -> list[str]:
    """``name`` of a one-column dataset, else ``name[k]`` of each of its columns."""
    if values.ndim == 1:
        return [name]
    return [f"{name}[{k}]" for k in range(values.shape[1])]


def _put(group: h5py.Group, key: str, values: np.ndarray) -> None:
    ds = group.create_dataset(key, data=np.ascontiguousarray(values, dtype=np.float64))
    if key in UNITS:
        ds.attrs["unit"] = UNITS[key]
    if key in DESCRIPTIONS:
        ds.attrs["description"] = DESCRIPTIONS[key]
