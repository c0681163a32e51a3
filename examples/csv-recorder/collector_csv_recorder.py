"""A collector input backend for a CSV walk recorder that collector does not ship.

Its recordings are folders of comma-separated files with a header row, stamped in seconds
(epoch, with microseconds): ``accel.csv`` (``time_s,ax_g,ay_g,az_g``, in g), ``gyro.csv``
(``time_s,gx,gy,gz``, rad/s), ``camera.csv`` (``time_s,px,py,pz,qw,qx,qy,qz``: the camera's
pose in a Y-up world) and, optionally, ``attitude.csv`` (``time_s,qw,qx,qy,qz``: the phone's
gravity-aligned orientation). The backend parses and declares; collector does the rest.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from collector.io.inputs.clean import RawStream, clean_recording
from collector.model.recipe import Recipe, StreamRates

#: file -> (collector's stream, the header the file starts with, the values' unit)
FILES = {
    "accel.csv": ("acce", "time_s,ax_g,ay_g,az_g", "g"),
    "gyro.csv": ("gyro", "time_s,gx,gy,gz", "rad/s"),
    "camera.csv": ("pose", "time_s,px,py,pz,qw,qx,qy,qz", None),
    "attitude.csv": ("game_rv", "time_s,qw,qx,qy,qz", None),
}
REQUIRED = ("accel.csv", "gyro.csv")


def _header(path: Path) -> str:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.readline().strip()
    except (OSError, UnicodeDecodeError):
        return ""


class CsvRecorder:
    name = "csv-recorder"
    description = "CSV walk recorder: accel (g), gyro, camera pose (Y-up), optional attitude"
    pose_world_up = "y"  # the camera pose's world points +Y up

    def can_open(self, path: Path) -> float:
        path = Path(path)
        ours = all(_header(path / f) == FILES[f][1] for f in REQUIRED)
        return 0.95 if path.is_dir() and ours else 0.0

    def inputs(self, path: Path) -> list[Path]:
        return sorted(Path(path) / f for f in FILES if (Path(path) / f).is_file())

    def open(self, path: Path):
        streams = {}
        for file in self.inputs(path):
            stream, _, unit = FILES[file.name]
            rows = np.loadtxt(file, delimiter=",", skiprows=1, ndmin=2)
            streams[stream] = RawStream(
                file, rows[:, 0], rows[:, 1:], time_unit="s", unit=unit, input_rows=len(rows)
            )
        absent = [FILES[f][0] for f in FILES if not (Path(path) / f).is_file()]
        return clean_recording(path, self.name, streams, absent=absent)

    def recipe(self) -> Recipe:
        rates = StreamRates(acce=100.0, gyro=100.0, game_rv=100.0, pose=60.0)
        return Recipe(name=self.name, layout=self.name, rates=rates)
