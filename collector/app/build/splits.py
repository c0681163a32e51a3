"""Train / val / test splits drawn per source recording, stable under additions and reruns."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence

from collector.core.errors import UsageError
from collector.model.dataset import SPLITS, RecordingEntry, SplitName

DEFAULT_SPLIT = (0.8, 0.1, 0.1)
SPLIT_SUM_TOLERANCE = 1e-6
SPLIT_METHOD = (
    "u = int(sha256(f'{seed}:{name}')[:8]) / 2**64; train if u < f_train, val if u < f_train + "
    "f_val, else test"
)


def parse_split(text: str) -> tuple[float, float, float]:
    """``"0.8,0.1,0.1"`` -> fractions of train, val, test (non-negative, summing to 1)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    return check_split(values, shown=text)


def check_split(values: Sequence[float], *, shown: str | None = None) -> tuple[float, float, float]:
    shown = shown if shown is not None else ",".join(f"{v:g}" for v in values)
    if (
        len(values) != 3
        or any(not (v >= 0.0) for v in values)  # also rejects NaN
        or abs(sum(values) - 1.0) > SPLIT_SUM_TOLERANCE
    ):
        raise UsageError(
            f"--split {shown!r} is not three fractions",
            expected="train,val,test fractions >= 0 summing to 1, e.g. 0.8,0.1,0.1",
            hint="check --split",
        )
    return (float(values[0]), float(values[1]), float(values[2]))


def assign_split(name: str, seed: int, fractions: Sequence[float]) -> SplitName:
    """The split of recording ``name``: depends on nothing but the seed, the name and the cuts."""
    digest = hashlib.sha256(f"{seed}:{name}".encode()).digest()
    u = int.from_bytes(digest[:8], "big") / 2.0**64
    cumulative = 0.0
    for split, frac in zip(SPLITS, fractions, strict=True):
        cumulative += frac
        if u < cumulative:
            return split
    return [s for s, f in zip(SPLITS, fractions, strict=True) if f > 0][-1]  # rounding at 1


def assign_splits(
    entries: Iterable[RecordingEntry], seed: int, fractions: Sequence[float]
) -> list[RecordingEntry]:
    """Entries sorted by name, each compiled one with its split (all its segments share it)."""
    out = []
    for e in sorted(entries, key=lambda e: (e.name, e.path)):
        split = assign_split(e.name, seed, fractions) if e.compiled else None
        out.append(e.model_copy(update={"split": split}) if e.split != split else e)
    return out
