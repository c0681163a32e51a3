"""IMUNet / RIDI processed CSV: ``processed/data.csv`` (docs/reference/outputs.md).

Read by IMUNet's loader with ``pandas.read_csv`` (the first, unnamed column is the row index):
``time`` in nanoseconds (IMU clock), ``gyro_*`` the calibrated gyro and ``acce_*`` the
*calibrated* accelerometer ``imu_acce_scale * (acce - imu_acce_bias)`` (device frame; IMUNet
rotates it into the world without calibrating it), ``linacce_*``, ``grav_*``, ``magnet_*``,
``pos_*`` and ``ori_*`` (ground truth, Z-up world) and ``rv_*`` (the *game* rotation vector,
which IMUNet aligns to ``ori`` at the first row). Written with pyarrow's CSV writer (several
times faster than pandas) in blocks, two at a time on two threads; floats are rounded to
:data:`DECIMALS` decimals first so they print short.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import ClassVar

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from collector.core.blocks import row_blocks
from collector.io.formats.base import Arrays, check_finite, check_unit, vector_columns
from collector.model.compiled import CompiledSegment
from collector.model.streams import CATALOGUE, short_name

CSV_NAME = "processed/data.csv"
#: Decimals kept: 1e-9 in SI units is far below every sensor's noise.
DECIMALS = 9
#: A stream's rows for a slice of the grid, ``(rows, columns)``.
Column = Callable[[slice], np.ndarray]
#: CSV column group -> catalogue stream of ``CompiledSegment.imu`` (or the ground truth), in
#: IMUNet order: each stream's short name, but ``rv``, which holds the *game* rotation vector.
GROUPS: dict[str, str] = {
    **{
        short_name(name): name
        for name in ("gyro", "acce", "linacce", "gravity", "magnet", "position", "orientation")
    },
    "rv": "game_rv",
}


class ImunetCsvWriter:
    name: ClassVar[str] = "imunet"
    description: ClassVar[str] = "IMUNet / RIDI processed/data.csv"
    files: ClassVar[tuple[str, ...]] = (CSV_NAME,)

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        sources: dict[str, Column] = {k: _rows_of(v) for k, v in segment.imu.items()}
        sources["acce"] = segment.acce_calibrated_rows  # calibrated block by block
        if segment.position is not None and segment.orientation is not None:
            check_unit(segment, CSV_NAME, segment.orientation, "ori_w..z")
            sources["position"] = _rows_of(segment.position)
            sources["orientation"] = _rows_of(segment.orientation)
        if "game_rv" in segment.imu:
            check_unit(segment, CSV_NAME, segment.imu["game_rv"], "rv_w..z")
        columns: list[tuple[str, Column, int]] = []
        for group, key in GROUPS.items():
            if key in sources:
                names = vector_columns(group, len(CATALOGUE[key].columns))
                columns += [(col, sources[key], i) for i, col in enumerate(names)]
        path = folder / CSV_NAME
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as fh, ThreadPoolExecutor(max_workers=2) as pool:
            # pandas' own header: the index column unnamed
            fh.write((",".join(["", "time", *(name for name, _, _ in columns)]) + "\n").encode())
            # Two blocks are encoded at a time (pyarrow's encoder is single-threaded and
            # releases the GIL), so the text in memory is two blocks', and written in order;
            # the rows do not depend on the blocks.
            pending: deque[Future[pa.Buffer]] = deque()
            for rows in row_blocks(len(segment.t_ns)):
                pending.append(pool.submit(_encode, segment, columns, rows))
                if len(pending) == 2:
                    fh.write(pending.popleft().result())
            while pending:
                fh.write(pending.popleft().result())
        return [path]

    def read(self, folder: Path) -> Arrays:
        import pandas as pd

        df = pd.read_csv(folder / CSV_NAME, index_col=0)
        out: Arrays = {"t_ns": df["time"].to_numpy(dtype=np.int64)}
        for group, key in GROUPS.items():
            width = len(CATALOGUE[key].columns)
            cols = vector_columns(group, width)
            if all(c in df.columns for c in cols):
                out[key] = df[cols].to_numpy(dtype=np.float64)
        return out


def _rows_of(values: np.ndarray) -> Column:
    return lambda rows: values[rows]


def _encode(
    segment: CompiledSegment, columns: list[tuple[str, Column, int]], rows: slice
) -> pa.Buffer:
    """The ``rows`` as CSV text: the row index, the integer time, the rounded floats (each
    checked finite: rounding a huge finite value overflows)."""
    blocks: dict[int, np.ndarray] = {}  # id of a source -> its rows (one call per source)
    index = np.arange(rows.start, rows.stop, dtype=np.int64)
    arrays = [pa.array(index), pa.array(segment.t_ns[rows])]
    for name, source, i in columns:
        block = blocks.setdefault(id(source), source(rows))
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused next
            values = np.round(block[:, i], DECIMALS)
        check_finite(segment, CSV_NAME, values, [name], first_row=rows.start)
        arrays.append(pa.array(values, pa.float64()))
    sink = pa.BufferOutputStream()
    pacsv.write_csv(
        pa.table(arrays, names=["index", "time"] + [name for name, _, _ in columns]),
        sink,
        pacsv.WriteOptions(include_header=False, quoting_style="none"),
    )
    return sink.getvalue()
