"""RoNIN compiled recording: ``data.hdf5`` (docs/outputs.md); ``info.json`` sits beside it.

Datasets are written whole and contiguous (no chunking, no compression), like RoNIN's own files.
``synced/gravity`` is a hard link to ``synced/grav`` (one dataset, both names RoNIN's writers
used). ``pose/ekf_ori`` is written because RoNIN's ``select_orientation_source`` opens it
unconditionally when ``grv_ori_error`` exceeds its threshold in training mode; we compute no EKF,
so it is a copy of ``synced/game_rv`` marked as a placeholder, and ``ekf_ori_error`` is set far
above any angle so the loader never selects it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from collector.compiled import CompiledSegment
from collector.errors import RecordingError
from collector.streams import GROUND_TRUTH, STREAMS
from collector.timing import NS_PER_S
from collector.writers.base import Arrays
from collector.writers.ronin import SYNCED_NAME
from collector.writers.ronin.info import INFO_NAME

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
        with h5py.File(path, "w") as f:
            f.attrs["format"] = "collector-compiled RoNIN"
            f.attrs["recording"] = segment.meta.provenance.recording
            reference = int(segment.t_ns[0])  # info.json's imu_reference_time
            f.attrs["imu_reference_time_ns"] = reference
            synced = f.create_group("synced")
            _put(synced, "time", (segment.t_ns - reference).astype(np.float64) / NS_PER_S)
            for key, values in segment.imu.items():
                _put(synced, SYNCED_NAME[key], values)
            if "grav" in synced:
                synced["gravity"] = synced["grav"]  # hard link: the same dataset, both names
            if segment.position is not None and segment.orientation is not None:
                pose = f.create_group("pose")
                _put(pose, "tango_pos", segment.position)
                _put(pose, "tango_ori", segment.orientation)
                if "game_rv" in segment.imu:
                    _put(pose, "ekf_ori", segment.imu["game_rv"])
                    pose["ekf_ori"].attrs["placeholder"] = True
        return [path]

    def read(self, folder: Path) -> Arrays:
        import json

        ref = int(json.loads((folder / INFO_NAME).read_text())["imu_reference_time"])
        arrays = read_arrays(folder)
        out: Arrays = {"t_ns": ref + np.round(arrays.pop("time") * NS_PER_S).astype(np.int64)}
        return out | arrays


#: ``synced/<name>`` -> the stream it holds (``synced/gravity`` is the hard link of ``grav``).
CANONICAL = {synced: name for name, synced in SYNCED_NAME.items()} | {"gravity": "gravity"}


def read_arrays(folder: Path) -> Arrays:
    """``time`` (s), the streams under their catalogue names, and ``position`` / ``orientation``
    from a RoNIN ``data.hdf5`` (ours or RoNIN's own), each checked to have one row per stamp."""
    import h5py

    path = folder / DATA_NAME
    out: Arrays = {}
    try:
        with h5py.File(path, "r") as f:
            if "synced/time" not in f:
                raise RecordingError(
                    "data.hdf5 has no synced/time",
                    path=path,
                    expected="a RoNIN compiled recording (synced/time, synced/acce, ...)",
                )
            out["time"] = np.asarray(f["synced/time"][()], dtype=np.float64).ravel()
            n = len(out["time"])
            for key, stream in CANONICAL.items():
                if f"synced/{key}" in f and stream not in out:
                    out[stream] = _column_block(f[f"synced/{key}"], n, path, key)
            if "pose/tango_pos" in f and "pose/tango_ori" in f:
                out["position"] = _column_block(f["pose/tango_pos"], n, path, "tango_pos")
                out["orientation"] = _column_block(f["pose/tango_ori"], n, path, "tango_ori")
    except OSError as exc:
        raise RecordingError(f"unreadable {DATA_NAME}: {exc}", path=path) from None
    return out


def _column_block(dataset: Any, n: int, path: Path, key: str) -> np.ndarray:
    values = np.asarray(dataset[()], dtype=np.float64)
    if values.ndim != 2 or values.shape[0] != n:
        raise RecordingError(
            f"{key} has shape {values.shape}, expected ({n}, columns) like synced/time",
            path=path,
        )
    return values


def _put(group: h5py.Group, key: str, values: np.ndarray) -> None:
    ds = group.create_dataset(key, data=np.ascontiguousarray(values, dtype=np.float64))
    if key in UNITS:
        ds.attrs["unit"] = UNITS[key]
    if key in DESCRIPTIONS:
        ds.attrs["description"] = DESCRIPTIONS[key]
