"""Blocks of rows: a long recording computed a block at a time where each row depends only on
itself (and a few neighbours or running sums), so that temporaries are a block's length and not
the recording's. Every such loop reads :data:`BLOCK_ROWS` when it starts: a test patching it
to a few rows runs the many-block path on small data.
"""

from __future__ import annotations

from collections.abc import Iterator

#: Rows computed at a time: a block's temporaries (1.5 MiB for three float64 columns) are small
#: beside an hour's arrays, and an hour is a dozen or a few dozen blocks (the loop costs nothing).
BLOCK_ROWS = 65_536


def row_blocks(n: int, size: int | None = None) -> Iterator[slice]:
    """Consecutive slices covering rows ``0..n`` in order, ``size`` rows each (default
    :data:`BLOCK_ROWS`, read at the call), the last one shorter."""
    step = BLOCK_ROWS if size is None else size
    for start in range(0, n, step):
        yield slice(start, min(start + step, n))
