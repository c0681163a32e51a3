"""IMUNet / RIDI processed CSV: ``processed/data.csv`` (docs/outputs.md).

Read by IMUNet's loader with ``pandas.read_csv`` (the first, unnamed column is the row index):
``time`` in nanoseconds (IMU clock), ``gyro_*`` the calibrated gyro and ``acce_*`` the
*calibrated* accelerometer ``imu_acce_scale * (acce - imu_acce_bias)`` (device frame; IMUNet
rotates it into the world without calibrating it), ``linacce_*``, ``grav_*``, ``magnet_*``,
``pos_*`` and ``ori_*`` (ground truth, Z-up world) and ``rv_*`` (the *game* rotation vector,
which IMUNet aligns to ``ori`` at the first row). Written with pyarrow's CSV writer (several
times faster than pandas); floats are rounded to :data:`DECIMALS` decimals first so they print
short.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from collector.compiled import CompiledSegment
from collector.writers.base import Arrays, vector_columns

CSV_NAME = "processed/data.csv"
#: Decimals kept: 1e-9 in SI units is far below every sensor's noise.
DECIMALS = 9

#: CSV column group -> canonical stream of ``CompiledSegment.imu`` (or the ground truth), in
#: IMUNet order.
GROUPS: dict[str, str] = {
    "gyro": "gyro",
    "acce": "acce",
    "linacce": "linacce",
    "grav": "gravity",
    "magnet": "magnet",
    "pos": "position",
    "ori": "orientation",
    "rv": "game_rv",
}


class ImunetCsvWriter:
    name: ClassVar[str] = "imunet"
    description: ClassVar[str] = "IMUNet / RIDI processed/data.csv"
    files: ClassVar[tuple[str, ...]] = (CSV_NAME,)

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        sources = dict(segment.imu)
        sources["acce"] = segment.acce_calibrated
        if segment.position is not None and segment.orientation is not None:
            sources["position"] = segment.position
            sources["orientation"] = segment.orientation
        n = len(segment.t_ns)
        names = ["", "time"]
        arrays = [pa.array(np.arange(n, dtype=np.int64)), pa.array(segment.t_ns, pa.int64())]
        for group, key in GROUPS.items():
            if key not in sources:
                continue
            values = sources[key]
            for i, col in enumerate(vector_columns(group, values.shape[1])):
                names.append(col)
                arrays.append(pa.array(np.round(values[:, i], DECIMALS), pa.float64()))
        path = folder / CSV_NAME
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as fh:
            fh.write((",".join(names) + "\n").encode())  # pandas' own header: index unnamed
            pacsv.write_csv(
                pa.table(arrays, names=[n or "index" for n in names]),
                fh,
                pacsv.WriteOptions(include_header=False, quoting_style="none"),
            )
        return [path]

    def read(self, folder: Path) -> Arrays:
        import pandas as pd

        df = pd.read_csv(folder / CSV_NAME, index_col=0)
        out: Arrays = {"t_ns": df["time"].to_numpy(dtype=np.int64)}
        for group, key in GROUPS.items():
            width = 4 if group in ("ori", "rv") else 3
            cols = vector_columns(group, width)
            if all(c in df.columns for c in cols):
                out[key] = df[cols].to_numpy(dtype=np.float64)
        return out
