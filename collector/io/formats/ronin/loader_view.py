"""What RoNIN's ``GlobSpeedSequence`` computes from a compiled recording
(docs/reference/outputs.md).

Used by the Parquet writer to store the world-frame IMU directly, and by the validation report
on the files it reads. The tests deliberately do not use this module: they re-read the written
files the way the loader does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector.core import quat
from collector.core.blocks import row_blocks
from collector.model.compiled import CompiledSegment


@dataclass
class LoaderView:
    ori: np.ndarray  # (N, 4) w x y z: init_rotor * game_rv
    gyro: np.ndarray  # (N, 3) world frame
    acce: np.ndarray  # (N, 3) world frame


def ronin_loader_view(segment: CompiledSegment) -> LoaderView | None:
    """``ori = tango_ori[0] * start_calibration * conj(game_rv[0]) * game_rv`` and the IMU rotated
    by it; ``None`` without ground truth or game rotation vector.

    Computed in blocks of :data:`~collector.core.blocks.BLOCK_ROWS` rows (every row depends only on
    itself and the first row) into column-major arrays, whose columns Parquet takes without
    copies.
    """
    if segment.orientation is None or "game_rv" not in segment.imu:
        return None
    start_calibration = np.asarray(segment.meta.frames.start_calibration_wxyz)
    game_rv = segment.imu["game_rv"]
    rotor = init_rotor(segment.orientation, start_calibration, game_rv)
    n = len(game_rv)
    view = LoaderView(*(np.empty((n, width), order="F") for width in (4, 3, 3)))
    for rows in row_blocks(n):
        ori = quat.multiply(rotor, game_rv[rows])
        view.ori[rows] = ori
        view.gyro[rows] = quat.rotate(ori, segment.gyro_calibrated_rows(rows))
        view.acce[rows] = quat.rotate(ori, segment.acce_calibrated_rows(rows))
    return view


def init_rotor(
    tango_ori: np.ndarray, start_calibration: np.ndarray, game_rv: np.ndarray
) -> np.ndarray:
    """RoNIN's ``init_rotor = tango_ori[0] * start_calibration * conj(game_rv[0])``."""
    return quat.multiply(quat.multiply(tango_ori[0], start_calibration), quat.conjugate(game_rv[0]))
