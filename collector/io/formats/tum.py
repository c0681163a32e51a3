"""``groundtruth.tum``: the ground-truth trajectory as a TUM file, which evo reads
(``evo_traj tum groundtruth.tum``) as do most SLAM evaluation tools (FORMATS.md section 6).

One pose a line, space-separated: ``t x y z qx qy qz qw`` (seconds on the IMU clock, metres in
the Z-up world, the IMU's unit orientation quaternion x y z w), after one ``#`` header line.
Floats are printed by pyarrow's CSV writer in their shortest round-trip form, so the file reads
back to the exact float64 poses.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from collector.core.errors import UsageError
from collector.core.timing import NS_PER_S
from collector.io.formats.base import Arrays, check_finite, check_unit
from collector.model.compiled import CompiledSegment

TUM_NAME = "groundtruth.tum"
COLUMNS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
HEADER = "# " + " ".join(COLUMNS) + "  (s on the IMU clock, m in the Z-up world, IMU orientation)\n"


class TumWriter:
    name: ClassVar[str] = "tum"
    description: ClassVar[str] = "Ground-truth trajectory for evo (t x y z qx qy qz qw)"
    files: ClassVar[tuple[str, ...]] = (TUM_NAME,)

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        if segment.position is None or segment.orientation is None:
            raise UsageError(
                f"{segment.name} has no ground-truth poses: format tum is a trajectory",
                hint="drop tum from --formats for IMU-only recordings",
            )
        t_s = segment.t_ns / NS_PER_S
        wxyz = segment.orientation
        check_unit(segment, TUM_NAME, wxyz, "qx qy qz qw")
        values = [t_s, *segment.position.T, *wxyz[:, 1:].T, wxyz[:, 0]]
        check_finite(segment, TUM_NAME, segment.position, COLUMNS[1:4])
        table = pa.table([pa.array(np.ascontiguousarray(v), pa.float64()) for v in values],
                         names=list(COLUMNS))  # fmt: skip
        path = folder / TUM_NAME
        with path.open("wb") as fh:
            fh.write(HEADER.encode())
            pacsv.write_csv(
                table,
                fh,
                pacsv.WriteOptions(include_header=False, delimiter=" ", quoting_style="none"),
            )
        return [path]

    def read(self, folder: Path) -> Arrays:
        rows = np.loadtxt(folder / TUM_NAME, comments="#", ndmin=2)
        return {
            "t_ns": np.round(rows[:, 0] * NS_PER_S).astype(np.int64),
            "position": rows[:, 1:4],
            "orientation": np.column_stack([rows[:, 7], rows[:, 4:7]]),
        }
