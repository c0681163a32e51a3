"""The writer protocol and the registry of output formats (``--formats``, ``collector --help``).

A writer is any class with a ``name``, a one-line ``description``, the ``files`` it writes and
``write(segment, folder)``; it reads only the format-neutral :class:`CompiledSegment`. The
registry holds the built-in writers and every entry point of the group :data:`ENTRY_POINT_GROUP`
of the installed distributions, so a third-party package adds a format with one line of its
``pyproject.toml``::

    [project.entry-points."collector.writers"]
    tlio = "my_package.tlio:TlioWriter"
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np

from collector.core.errors import RecordingError, UsageError
from collector.core.quat import row_norm
from collector.io.formats import BUILTIN, DEFAULT_FORMATS
from collector.io.registry import Registry
from collector.model.compiled import CompiledSegment
from collector.model.recipe import CheckSettings

#: What :meth:`ReadableWriter.read` returns: ``t_ns`` plus arrays named like
#: ``CompiledSegment.imu``, and ``position`` / ``orientation`` when the format holds ground truth.
Arrays = dict[str, np.ndarray]

ENTRY_POINT_GROUP = "collector.writers"
_DEFAULT_ORDER = {name: i for i, name in enumerate(DEFAULT_FORMATS)}
#: How far off unit norm a quaternion a consumer reads may be (read by ``collector convert``,
#: written by every format): the level at which ``collector validate`` fails ``quaternion_norm``.
UNIT_NORM_TOLERANCE: float = CheckSettings.model_fields["quaternion_norm_tolerance"].default


class Writer(Protocol):
    """Writes one compiled segment into a folder in one output format."""

    name: ClassVar[str]
    description: ClassVar[str]  # one line, shown by --help
    files: ClassVar[tuple[str, ...]]  # paths relative to the folder that write creates

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        """Write ``segment`` into the existing ``folder``; return the files written."""
        ...


class ReadableWriter(Writer, Protocol):
    """A writer that also reads its files back (the built-in ones: round-trip tests, tools)."""

    def read(self, folder: Path) -> Arrays: ...


#: The output formats: the default ones first, in their order, then the other built-ins, then
#: the plug-ins (each by name).
FORMATS = Registry[type[Writer]](
    ENTRY_POINT_GROUP, BUILTIN, "writer", ("name", "description", "files", "write"), lambda c: c,
    order=lambda n: (_DEFAULT_ORDER.get(n, len(_DEFAULT_ORDER)), n not in BUILTIN, n),
)  # fmt: skip


def registered() -> dict[str, type[Writer]]:
    """Name -> writer class, in :data:`FORMATS` order (a broken plug-in warns and is left out)."""
    return FORMATS.all()


def get_writer(name: str) -> Writer:
    cls = FORMATS.find(name)
    if cls is None:
        raise UsageError(
            f"unknown output format {name!r}",
            expected="one of " + ", ".join(FORMATS.names()),
            hint="choose a registered output format",
        )
    return cls()


def vector_columns(prefix: str, width: int) -> list[str]:
    """``prefix_x..z`` for vectors, ``prefix_w..z`` for quaternions."""
    axes = "wxyz" if width == 4 else "xyz"
    return [f"{prefix}_{a}" for a in axes]


class OutputError(RecordingError):
    """A segment whose output would not hold what a consumer can read (a non-finite value, a
    quaternion off unit norm), though its input was read: nothing is written."""


def check_finite(
    segment: CompiledSegment,
    file: str,
    values: np.ndarray,
    columns: Sequence[str],
    *,
    first_row: int = 0,
) -> None:
    """Refuse to write ``values`` (rows of ``columns``, the first being row ``first_row`` of
    ``file``) when any is NaN or inf: arithmetic on finite input can overflow (1e308 rounded,
    rotated, differentiated), and a writer checks what it writes, not only what it read."""
    v = np.asarray(values)
    if v.dtype.kind != "f":
        return
    finite = np.isfinite(v.reshape(len(v), -1))
    if finite.all():
        return
    row = int(np.argmax(~finite.all(axis=1)))
    col = int(np.argmax(~finite[row]))
    raise OutputError(
        f"not written: it would hold {v.reshape(len(v), -1)[row, col]} in column {columns[col]} "
        f"(the first at row {first_row + row}), the format's arithmetic on the input's values "
        "overflowing float64 or the input holding it",
        path=f"{segment.name}/{file}",
        expected="finite values in every row of every output",
        hint="'collector validate' on the input names the implausible values; fix or drop them",
    )


def off_unit_norm(norm: np.ndarray | float) -> np.ndarray:
    """Where a quaternion's ``norm`` is off 1 by more than :data:`UNIT_NORM_TOLERANCE` (NaN
    included): what no consumer can use as a rotation."""
    return ~(np.abs(np.asarray(norm) - 1.0) <= UNIT_NORM_TOLERANCE)


def check_unit(segment: CompiledSegment, file: str, q_wxyz: np.ndarray, name: str) -> None:
    """Refuse to write the quaternions ``q_wxyz`` (one a row, w x y z, stored as ``name`` of
    ``file``) unless every one is of unit norm within :data:`UNIT_NORM_TOLERANCE`: a zero or
    scaled quaternion rotates every vector a consumer computes into a wrong one."""
    norm = row_norm(q_wxyz)
    bad = off_unit_norm(norm)
    if not bad.any():
        return
    row = int(np.argmax(bad))
    raise OutputError(
        f"not written: {int(bad.sum())} quaternions of {name} would be off unit norm (the first "
        f"at row {row}, norm {norm[row]:.6g})",
        path=f"{segment.name}/{file}",
        expected=f"unit quaternions (|norm - 1| <= {UNIT_NORM_TOLERANCE:g})",
        hint="'collector validate' on the input fails its quaternion_norm; fix the orientations",
    )
