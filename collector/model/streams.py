"""The stream catalogue: every canonical stream once, with its kind, value columns, unit, the
short name the output formats give it, and how its raw rows look, in the one stream order.

The parsers (:mod:`collector.app.ingest`, :mod:`collector.io.inputs`), the recipes' ``[rates]``
(:class:`collector.model.recipe.StreamRates`, one field per input stream, checked against
:data:`STREAMS` on import), the sync stage, the writers and the checks take names, columns,
units and the order of the streams from here; ``tests/test_stream_catalogue.py`` fails when one
of them names a stream or column the catalogue does not define. The nominal rate of a stream
on a given recorder is the recipe's; :attr:`StreamKind.typical_hz` is only an order of
magnitude, to tell a file's timestamp unit.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from collector.core.blocks import row_blocks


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
    typical_hz: float  # an order of magnitude of its rate, to tell the timestamp unit
    #: The name the output formats give it (RoNIN's ``synced/`` dataset, the column prefix of
    #: Parquet and IMUNet's CSV); empty: the stream's own name.
    short: str = ""
    #: |value| a sensor must reach before a flat top counts as saturation; None: not judged.
    saturation_floor: float | None = None

    @property
    def unit_text(self) -> str:
        """The unit with a quaternion's component order, as the files' attributes state it."""
        if self.kind is Kind.QUATERNION:
            return f"{self.unit} ({' '.join(self.columns)})"
        return self.unit


VECTOR_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("w", "x", "y", "z")
POSE_COLUMNS = ("px", "py", "pz", "qw", "qx", "qy", "qz")

#: The input streams (saturation floors: 2 g, 4 rad/s, 200 uT), in the one stream order: the
#: sync stage resamples them, a compiled segment holds them and the report lists them in this
#: order (the poses in their order of preference as ground truth). The files' column orders are
#: their formats' (RoNIN's ``synced/`` order, IMUNet's CSV), part of their bytes.
STREAMS: dict[str, StreamKind] = {
    "acce": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "m/s^2", 400.0, saturation_floor=19.0),
    "gyro": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "rad/s", 400.0, saturation_floor=4.0),
    "gyro_uncalib": StreamKind(
        Kind.VECTOR, VECTOR_COLUMNS, (3, 6), "rad/s", 400.0, saturation_floor=4.0
    ),
    "game_rv": StreamKind(Kind.QUATERNION, QUATERNION_COLUMNS, (4, 5), "1", 200.0),
    "rv": StreamKind(Kind.QUATERNION, QUATERNION_COLUMNS, (4, 5), "1", 200.0),
    "linacce": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "m/s^2", 200.0, saturation_floor=19.0),
    "gravity": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "m/s^2", 200.0, short="grav"),
    "magnet": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3, 6), "uT", 100.0, saturation_floor=200.0),
    "pose_sensor": StreamKind(Kind.POSE, POSE_COLUMNS, (7,), "m, 1", 30.0),
    "pose": StreamKind(Kind.POSE, POSE_COLUMNS, (7,), "m, 1", 30.0),
    "pose_display": StreamKind(Kind.POSE, POSE_COLUMNS, (7,), "m, 1", 30.0),
}
#: The ground truth of a compiled segment (Z-up world), as the output formats carry it.
GROUND_TRUTH: dict[str, StreamKind] = {
    "position": StreamKind(Kind.VECTOR, VECTOR_COLUMNS, (3,), "m", 30.0, short="pos"),
    "orientation": StreamKind(Kind.QUATERNION, QUATERNION_COLUMNS, (4,), "1", 30.0, short="ori"),
}
#: Every stream a compiled segment may hold, by name.
CATALOGUE: dict[str, StreamKind] = {**STREAMS, **GROUND_TRUTH}


def short_name(stream: str) -> str:
    """The name the output formats give ``stream`` (``grav`` for ``gravity``)."""
    return CATALOGUE[stream].short or stream


def by_short_name(short: str) -> str:
    """The stream an output format's name stands for (``grav`` -> ``gravity``)."""
    return next((n for n in CATALOGUE if short_name(n) == short), short)


#: The streams every recording needs (the first of the catalogue's order).
IMU_REQUIRED = ("acce", "gyro")
#: The ground-truth streams, in their order of preference.
POSE_STREAMS = tuple(n for n, s in STREAMS.items() if s.kind is Kind.POSE)
#: The input streams resampled onto the grid (every one but the poses).
IMU_STREAMS = tuple(n for n, s in STREAMS.items() if s.kind is not Kind.POSE)
#: The IMU streams a recording may lack, in the catalogue's order.
OPTIONAL_IMU = tuple(n for n in IMU_STREAMS if n not in IMU_REQUIRED)


def in_stream_order(names: Iterable[str]) -> list[str]:
    """``names`` in the catalogue's order; names it does not define last, as given."""
    names = list(names)
    return [n for n in CATALOGUE if n in names] + [n for n in names if n not in CATALOGUE]


QUATERNION_STREAMS = tuple(n for n, s in STREAMS.items() if s.kind is Kind.QUATERNION)

#: Standard gravity (m/s^2): what an accelerometer at rest reads, and what the ground truth
#: adds to its acceleration to compare with one.
STANDARD_GRAVITY = 9.80665

#: Magnitudes no phone sensor or walk produces: a finite value beyond its stream's limit is a
#: corrupt sample, dropped at ingest as ``implausible`` and named by the validator's
#: ``non_finite``. Android's widest ranges are about 16 g (157 m/s^2) and 35 rad/s; the limits
#: leave a wide margin: 200 g, 100 rad/s, 10 mT, and 100 km for a position. Keys are stream
#: names, and ``position`` for the position columns of a pose.
PLAUSIBLE_LIMIT = {
    "acce": 2000.0,
    "linacce": 2000.0,
    "gravity": 2000.0,
    "gyro": 100.0,
    "gyro_uncalib": 100.0,
    "magnet": 1e4,
    "position": 1e5,
}


#: Rows :func:`plausible` judges at a time, fewer than :data:`~collector.core.blocks.BLOCK_ROWS`:
#: its temporaries stay in the cache instead of making memory traffic (30 % of its time at 720 000
#: rows).
PLAUSIBLE_BLOCK_ROWS = 16_384


def plausible(values: np.ndarray, kind: str) -> np.ndarray:
    """Rows whose values are all finite and within :data:`PLAUSIBLE_LIMIT` of ``kind`` (any
    other ``kind``: finite only)."""
    if len(values) == 0:
        return np.zeros(0, dtype=bool)
    v = np.asarray(values, np.float64).reshape(len(values), -1)
    limit = PLAUSIBLE_LIMIT.get(kind, np.inf)
    ok = np.ones(len(v), dtype=bool)
    size = min(PLAUSIBLE_BLOCK_ROWS, len(v))
    magnitude, fits = np.empty(size), np.empty(size, dtype=bool)
    for rows in row_blocks(len(v), size):
        block = v[rows]
        n = len(block)
        for k in range(v.shape[1]):  # column by column: a reduce over 3 values a row is slower
            if np.isfinite(limit):  # NaN compares False and inf exceeds any finite limit
                np.less_equal(np.abs(block[:, k], out=magnitude[:n]), limit, out=fits[:n])
            else:
                np.isfinite(block[:, k], out=fits[:n])
            ok[rows] &= fits[:n]
    return ok


def limit_kind(stream: str) -> str:
    """The :data:`PLAUSIBLE_LIMIT` key of a canonical stream: ``position`` for a pose."""
    known = STREAMS.get(stream)
    return "position" if known is not None and known.kind is Kind.POSE else stream


def limit_key(stream: str) -> str:
    """The :data:`PLAUSIBLE_LIMIT` key of a stream or a compiled dataset (``synced/grav``,
    ``pose/tango_pos``); a dataset of no catalogue stream is judged finite only."""
    name = stream.rsplit("/", 1)[-1]
    return limit_kind("pose" if name == "tango_pos" else by_short_name(name))


def plausible_rows(values: np.ndarray, kind: str) -> np.ndarray:
    """Rows fit to use: finite, and within the limit of ``kind`` (a :data:`PLAUSIBLE_LIMIT`
    key); a ``position`` limit applies to the first three columns (a pose's position)."""
    if len(values) == 0:
        return np.zeros(0, dtype=bool)
    v = np.asarray(values, np.float64).reshape(len(values), -1)
    if kind == "position":
        return plausible(v[:, :3], kind) & plausible(v[:, 3:], "finite")
    return plausible(v, kind)
