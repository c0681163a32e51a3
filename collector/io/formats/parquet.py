"""``data.parquet``: one table per compiled segment, every synced stream plus the ground truth.

Columns (see ``schemas/compiled_parquet.schema.json``): ``t_ns`` (int64, IMU clock), each synced
stream as ``<name>_x..z`` (quaternions ``_w..z``) in the device frame, the ground truth as
``pos_*`` / ``ori_*`` (Z-up world), and the IMU rotated into the world the way RoNIN's loader
computes it (``world_gyro_*``, ``world_acce_*`` with its orientation ``world_ori_*``). The
device-frame ``acce_*`` are raw (RoNIN's ``synced/acce``); ``world_acce_*`` are calibrated with
``imu_acce_bias`` / ``imu_acce_scale``, like ``world_gyro_*`` with the gyro bias. The
``info.json`` content is stored in the file's metadata under ``collector.info``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field, create_model

from collector.io.formats.base import Arrays, check_finite, check_unit, vector_columns
from collector.io.formats.ronin import in_file_order
from collector.io.formats.ronin.info import ronin_info
from collector.io.formats.ronin.loader_view import ronin_loader_view
from collector.model.compiled import CompiledSegment
from collector.model.streams import CATALOGUE, QUATERNION_COLUMNS, by_short_name, short_name

PARQUET_NAME = "data.parquet"
INFO_KEY = b"collector.info"
FORMAT_KEY = b"collector.format"

_WXYZ = " ".join(QUATERNION_COLUMNS)
#: Catalogue stream -> (description, required); its column group is the stream's short name.
STREAM_GROUPS: dict[str, tuple[str, bool]] = {
    "gyro_uncalib": ("raw gyroscope, device frame", True),
    "gyro": ("calibrated gyroscope (gyro_uncalib - imu_init_gyro_bias)", True),
    "acce": ("accelerometer including gravity, device frame", True),
    "game_rv": (f"game rotation vector, {_WXYZ}", False),
    "rv": (f"rotation vector, {_WXYZ}", False),
    "linacce": ("linear acceleration, device frame", False),
    "magnet": ("magnetic field, device frame", False),
    "gravity": ("gravity, device frame", False),
    "position": ("ground-truth position, Z-up world (RoNIN pose/tango_pos)", False),
    "orientation": (f"ground-truth IMU orientation, Z-up world, {_WXYZ} (pose/tango_ori)", False),
}
#: RoNIN's features: column group -> (the catalogue stream it is a world-frame copy of, text).
WORLD_GROUPS: dict[str, tuple[str, str]] = {
    "world_ori": ("orientation", "RoNIN loader orientation tango_ori[0] conj(game_rv[0]) game_rv"),
    "world_gyro": ("gyro", "calibrated gyroscope rotated by world_ori (RoNIN feature)"),
    "world_acce": ("acce", "calibrated accelerometer imu_acce_scale * (acce - "
                   "imu_acce_bias) rotated by world_ori (RoNIN feature)"),
}  # fmt: skip
#: group -> (width, unit, description, required). Column names are ``<group>_<axis>``.
GROUPS: dict[str, tuple[int, str, str, bool]] = {
    **{
        short_name(name): (len(CATALOGUE[name].columns), CATALOGUE[name].unit, text, required)
        for name, (text, required) in STREAM_GROUPS.items()
    },
    **{
        group: (len(CATALOGUE[name].columns), CATALOGUE[name].unit, text, False)
        for group, (name, text) in WORLD_GROUPS.items()
    },
}


def _row_model() -> type[BaseModel]:
    fields: dict[str, Any] = {
        "t_ns": (int, Field(description="int64 nanoseconds, IMU clock; the exact grid"))
    }
    for group, (width, unit, text, required) in GROUPS.items():
        for col in vector_columns(group, width):
            desc = f"{text} [{unit}]"
            if required:
                fields[col] = (float, Field(description=desc))
            else:
                fields[col] = (float | None, Field(None, description=desc))
    return create_model(
        "CompiledParquetRow",
        __config__=ConfigDict(extra="forbid"),
        __doc__="One row of data.parquet (all float64 but t_ns). Optional columns are absent, "
        "not null, when a recording lacks the stream or the ground truth.",
        **fields,
    )


CompiledParquetRow = _row_model()


class ParquetWriter:
    name: ClassVar[str] = "parquet"
    description: ClassVar[str] = "One Parquet table per segment (t_ns, synced, truth, world IMU)"
    files: ClassVar[tuple[str, ...]] = (PARQUET_NAME,)

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        names, arrays = ["t_ns"], [pa.array(segment.t_ns, pa.int64())]

        def add(group: str, values: np.ndarray) -> None:
            columns = vector_columns(group, values.shape[1])
            if values.shape[1] == len(QUATERNION_COLUMNS):
                check_unit(segment, PARQUET_NAME, values, f"{group}_w..z")
            check_finite(segment, PARQUET_NAME, values, columns)
            for i, col in enumerate(columns):
                names.append(col)
                arrays.append(pa.array(np.ascontiguousarray(values[:, i]), pa.float64()))

        for key in in_file_order(segment.imu):
            add(short_name(key), segment.imu[key])
        if segment.position is not None and segment.orientation is not None:
            add(short_name("position"), segment.position)
            add(short_name("orientation"), segment.orientation)
            view = ronin_loader_view(segment)
            if view is not None:
                add("world_ori", view.ori)
                add("world_gyro", view.gyro)
                add("world_acce", view.acce)
        table = pa.table(arrays, names=names)
        table = table.replace_schema_metadata(
            {
                FORMAT_KEY: b"collector-compiled parquet 1",
                INFO_KEY: ronin_info(segment).model_dump_json().encode(),
            }
        )
        path = folder / PARQUET_NAME
        # no dictionary encoding: it never pays off for float signals and doubles the time
        pq.write_table(table, path, compression="zstd", compression_level=1, use_dictionary=False)
        return [path]

    def read(self, folder: Path) -> Arrays:
        table = pq.read_table(folder / PARQUET_NAME)
        out: Arrays = {"t_ns": table.column("t_ns").to_numpy()}
        for group, (width, *_rest) in GROUPS.items():
            cols = vector_columns(group, width)
            if all(c in table.column_names for c in cols):
                out[by_short_name(group)] = np.column_stack(
                    [table.column(c).to_numpy() for c in cols]
                )
        return out


def read_info(path: Path) -> dict[str, Any]:
    """The ``info.json`` content stored in a data.parquet's metadata."""
    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta[INFO_KEY])
