"""The canonical streams: their names, value columns and how their raw rows look."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Kind(StrEnum):
    VECTOR = "vector"  # t x y z
    QUATERNION = "quaternion"  # t x y z w [accuracy] -> w x y z
    POSE = "pose"  # t px py pz qx qy qz qw -> px py pz qw qx qy qz


@dataclass(frozen=True)
class StreamKind:
    kind: Kind
    columns: tuple[str, ...]
    #: Accepted numbers of values after the timestamp. Values past the first ``len(columns)``
    #: (a rotation vector's heading accuracy, an uncalibrated gyro's bias estimate) are ignored.
    value_counts: tuple[int, ...]
    unit: str
    nominal_hz: float  # a typical rate, used to decide the timestamp unit


VECTOR_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("w", "x", "y", "z")
POSE_COLUMNS = ("px", "py", "pz", "qw", "qx", "qy", "qz")

STREAMS: dict[str, StreamKind] = {
    "acce": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "m/s^2", 400.0),
    "gyro": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "rad/s", 400.0),
    "gyro_uncalib": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3, 6), "rad/s", 400.0),
    "linacce": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "m/s^2", 200.0),
    "gravity": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "m/s^2", 200.0),
    "magnet": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3, 6), "uT", 100.0),
    "game_rv": StreamKind(Kind.QUATERNION, QUATERNION_COLUMNS, (4, 5), "1", 200.0),
    "rv": StreamKind(Kind.QUATERNION, QUATERNION_COLUMNS, (4, 5), "1", 200.0),
    "pose": StreamKind(Kind.POSE, POSE_COLUMNS, (7,), "m, 1", 30.0),
    "pose_sensor": StreamKind(Kind.POSE, POSE_COLUMNS, (7,), "m, 1", 30.0),
    "pose_display": StreamKind(Kind.POSE, POSE_COLUMNS, (7,), "m, 1", 30.0),
}

IMU_REQUIRED = ("acce", "gyro")
POSE_STREAMS = ("pose_sensor", "pose", "pose_display")
