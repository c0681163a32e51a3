"""The writer interface and the name -> class registry of output formats."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

import numpy as np

from collector.errors import UsageError
from collector.sync.compile import CompiledSegment

#: What :meth:`Writer.read` returns: ``t_ns`` plus arrays named like ``CompiledSegment.synced``,
#: and ``tango_pos`` / ``tango_ori`` when the format holds ground truth.
Arrays = dict[str, np.ndarray]


class Writer(ABC):
    """Writes one compiled segment into a folder in one output format, and reads it back."""

    name: ClassVar[str]
    description: ClassVar[str]
    files: ClassVar[tuple[str, ...]]  # relative paths this writer creates

    @abstractmethod
    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        """Write ``segment`` into the existing ``folder``; return the files written."""

    @abstractmethod
    def read(self, folder: Path) -> Arrays:
        """Read back what :meth:`write` wrote, as arrays (for round-trip tests and tools)."""


_REGISTRY: dict[str, type[Writer]] = {}


def register(cls: type[Writer]) -> type[Writer]:
    _REGISTRY[cls.name] = cls
    return cls


def registered() -> dict[str, type[Writer]]:
    """Name -> writer class: the default formats first, in their order, then any others."""
    from collector.writers import DEFAULT_FORMATS, imunet_csv, parquet, ronin_hdf5  # noqa: F401

    order = {name: i for i, name in enumerate(DEFAULT_FORMATS)}
    names = sorted(_REGISTRY, key=lambda n: (order.get(n, len(order)), n))
    return {name: _REGISTRY[name] for name in names}


def get_writer(name: str) -> Writer:
    writers = registered()
    try:
        return writers[name]()
    except KeyError:
        raise UsageError(
            f"unknown output format {name!r}",
            expected="one of " + ", ".join(writers),
            hint="choose a registered output format",
        ) from None


def vector_columns(prefix: str, width: int) -> list[str]:
    """``prefix_x..z`` for vectors, ``prefix_w..z`` for quaternions."""
    axes = "wxyz" if width == 4 else "xyz"
    return [f"{prefix}_{a}" for a in axes]
