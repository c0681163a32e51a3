"""Gaps and segments: the spans of a recording where every needed stream is continuous.

A gap longer than its stream's threshold is never bridged: the recording is split there. Each
piece is shrunk by the margin and the requested trims, snapped inward to the grid, and dropped
when shorter than the minimum segment length. Everything works on whole arrays; the only loops
run over streams.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collector.core.timing import NS_PER_S, find_gaps
from collector.sync.resample import snap_inward


@dataclass(frozen=True)
class Gap:
    stream: str
    start_ns: int  # last sample before the gap
    end_ns: int  # first sample after the gap

    @property
    def gap_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S


@dataclass(frozen=True)
class Span:
    start_ns: int  # first grid time
    end_ns: int  # last grid time

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S


@dataclass(frozen=True)
class Stranded:
    """Rows of a stream cut off from the span every stream shares by a gap of their own: a
    recorder that paused before the others started (or after they stopped), or rows stamped on
    another clock or in another unit. They are left out of every segment."""

    rows: int
    gap: Gap  # the gap between them and the shared span
    before: bool  # before the shared span, else after it

    @property
    def stream(self) -> str:
        return self.gap.stream

    def notice(self, file: str) -> str:
        """One line naming the stream's ``file``."""
        where = "before" if self.before else "after"
        return (
            f"{file}: {self.rows} rows lie {where} the span every stream shares, "
            f"beyond a gap of {self.gap.gap_s:.6g} s of their own ([{self.gap.start_ns}, "
            f"{self.gap.end_ns}] ns, IMU clock), and are left out: a recorder that paused, or "
            "stamps on another clock or in another unit"
        )


@dataclass
class Plan:
    common: Span | None  # the span shared by every stream, before gaps and trims
    kept: list[Span] = field(default_factory=list)
    dropped: list[tuple[Span, str]] = field(default_factory=list)
    splits: list[Gap] = field(default_factory=list)
    stranded: list[Stranded] = field(default_factory=list)


def plan_segments(
    streams: dict[str, np.ndarray],
    max_gap_ns: dict[str, int],
    *,
    step_ns: int,
    margin_ns: int,
    skip_front_ns: int,
    skip_end_ns: int,
    min_length_ns: int,
) -> Plan:
    """Split the common span of ``streams`` (name -> sorted int64 stamps) at their gaps."""
    if not streams or any(len(t) == 0 for t in streams.values()):
        return Plan(None)
    start = max(int(t[0]) for t in streams.values())
    end = min(int(t[-1]) for t in streams.values())
    if end <= start:
        return Plan(None)
    common = Span(start, end)
    gaps: list[Gap] = []
    stranded: list[Stranded] = []
    for name, t in streams.items():
        found = find_gaps(t, max_gap_ns[name])
        gaps += [Gap(name, int(a), int(a + length)) for a, length in found]
        stranded += _stranded(name, t, found, start, end)
    gaps = [g for g in gaps if g.end_ns > start and g.start_ns < end]
    gaps.sort(key=lambda g: (g.start_ns, g.end_ns))
    plan = Plan(common, splits=gaps, stranded=stranded)

    # merge overlapping gaps (vectorised running maximum of the ends)
    if gaps:
        a = np.array([g.start_ns for g in gaps], dtype=np.int64)
        b = np.maximum.accumulate(np.array([g.end_ns for g in gaps], dtype=np.int64))
        new = np.concatenate([[True], a[1:] > b[:-1]])
        group = np.cumsum(new) - 1
        ga = a[new]
        gb = np.zeros(len(ga), dtype=np.int64)
        np.maximum.at(gb, group, b)
        piece_a = np.concatenate([[start], gb])
        piece_b = np.concatenate([ga, [end]])
    else:
        piece_a = np.array([start], dtype=np.int64)
        piece_b = np.array([end], dtype=np.int64)

    # A gap across an end of the common span (a stream resuming after the others began, or
    # pausing before they end) leaves no piece there, not one running backwards. (Every piece
    # already lies within the span: the gaps kept end after its start and begin before its end.)
    forward = piece_b > piece_a
    piece_a, piece_b = piece_a[forward], piece_b[forward]
    lo = piece_a + margin_ns + skip_front_ns
    hi = piece_b - margin_ns - skip_end_ns
    first, last = snap_inward(lo, hi, step_ns)
    for p0, p1, f, la in zip(piece_a, piece_b, first, last, strict=True):
        length = int(la - f)
        if length >= max(min_length_ns, 0) and la >= f:
            plan.kept.append(Span(int(f), int(la)))
        else:
            reason = (
                f"shorter than min_segment_s ({max(length, 0) / NS_PER_S:.2f} s of "
                f"{(p1 - p0) / NS_PER_S:.2f} s left after margin and trims, minimum "
                f"{min_length_ns / NS_PER_S:g} s)"
            )
            plan.dropped.append((Span(int(p0), int(p1)), reason))
    return plan


def _stranded(name: str, t: np.ndarray, gaps: np.ndarray, start: int, end: int) -> list[Stranded]:
    """The rows of stream ``name`` (stamps ``t``, its ``gaps`` as :func:`find_gaps` gives them,
    in order) beyond its last gap that begins before the shared span ``[start, end]`` and its
    first that ends after it: none of them lies in the span."""
    out = []
    a, b = gaps[:, 0], gaps[:, 0] + gaps[:, 1]
    ahead = int(np.searchsorted(a, start))  # gaps [0, ahead) begin before the span
    if ahead:
        k = ahead - 1  # the latest of them ends last: the gaps of one stream do not overlap
        rows = int(np.searchsorted(t, a[k], "right"))
        out.append(Stranded(rows, Gap(name, int(a[k]), int(b[k])), True))
    behind = int(np.searchsorted(b, end, "right"))  # gaps [behind, ...) end after it
    if behind < len(b):
        rows = len(t) - int(np.searchsorted(t, b[behind], "left"))
        out.append(Stranded(rows, Gap(name, int(a[behind]), int(b[behind])), False))
    return out
