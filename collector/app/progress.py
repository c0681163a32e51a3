"""Progress of a dataset build: rich's bar on a terminal, plain lines otherwise.

:func:`collector.app.build.build_dataset` calls a :class:`Progress`; the library default says
nothing. :func:`make_progress` picks the bar when the stream is a terminal and ``quiet`` is off,
else one line per event (what a log file or CI wants). Both print a line per finished recording
(with its verdict) and a final line: counts, wall time, recordings per minute and how many times
faster than real time the data was compiled.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from rich.progress import TaskID

    from collector.model.dataset import RecordingEntry

BAR_WIDTH = 24
#: Seconds between redraws of the bar while nothing finishes.
REDRAW_S = 0.5


class Progress:
    """Receives the build's events; this base class ignores them."""

    def begin(self, total: int, to_build: int) -> None:
        """``total`` recordings found, ``to_build`` of them are not up to date."""

    def started(self, name: str) -> None:
        """A worker took ``name``."""

    def finished(self, entry: RecordingEntry) -> None:
        """``entry`` reached its final status (ok, failed or skipped)."""

    def tick(self, running: Mapping[str, float]) -> None:
        """Called every :data:`REDRAW_S` or so: running names -> ``time.monotonic()`` at start."""

    def message(self, text: str) -> None:
        """Free text for the user (a traceback of an unexpected error, a notice)."""

    def end(self) -> None:
        """The build is over (completed or interrupted)."""


def describe(entry: RecordingEntry) -> str:
    """One line about a finished recording: what was written, how long it took, its verdict."""
    if entry.status == "failed":
        return f"failed  {entry.name}: {entry.reason}"
    n = len(entry.segments)
    text = (
        f"{entry.status:<7} {entry.name}: {n} segment{'s' if n != 1 else ''}, "
        f"{entry.hours * 60:.2f} min"
    )
    if entry.status == "skipped":
        text += " (up to date)"
    elif entry.seconds is not None:
        text += f" in {entry.seconds:.1f} s"
    if entry.validation == "fail":
        text += f"; validation FAILED ({', '.join(entry.validation_failed)})"
    elif entry.validation is not None:
        text += f"; validation {entry.validation.upper()}"
    return text


class LineProgress(Progress):
    """One line per event, no control characters (a log file, CI, ``--quiet``)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.total = 0
        self.done = 0
        self.counts = {"ok": 0, "failed": 0, "skipped": 0}
        self.hours_built = 0.0
        self.t0 = time.monotonic()

    def begin(self, total: int, to_build: int) -> None:
        self.total = total
        self.t0 = time.monotonic()
        self._write(
            f"build: {total} recording(s), {to_build} to build, "
            f"{total - to_build} up to date or not buildable"
        )

    def started(self, name: str) -> None:
        self._write(f"[{self.done}/{self.total}] start   {name}")

    def finished(self, entry: RecordingEntry) -> None:
        self._count(entry)
        self._write(f"[{self.done}/{self.total}] {describe(entry)}")

    def message(self, text: str) -> None:
        self._write(text.rstrip("\n"))

    def end(self) -> None:
        if self.done >= self.total:  # an interrupted build is reported by the command itself
            self._write(self.final_line())

    def final_line(self) -> str:
        """The build in one line: counts, wall time and how fast data was compiled."""
        elapsed = time.monotonic() - self.t0
        c = self.counts
        line = (
            f"build: {self.total} recording(s) done in {_duration(elapsed)}: {c['ok']} built, "
            f"{c['skipped']} up to date, {c['failed']} failed"
        )
        if c["ok"] and elapsed > 0:
            line += f" ({c['ok'] / elapsed * 60:.1f} recordings/min, "
            line += f"{self.hours_built * 3600 / elapsed:.0f}x real time)"
        return line

    def _count(self, entry: RecordingEntry) -> None:
        self.done += 1
        self.counts[entry.status] = self.counts.get(entry.status, 0) + 1
        if entry.status == "ok":
            self.hours_built += entry.hours

    def _write(self, line: str) -> None:
        self.stream.write(line + "\n")
        self.stream.flush()


def _duration(seconds: float) -> str:
    return f"{seconds:.1f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


class BarProgress(LineProgress):
    """rich's progress bar (rate, elapsed, time left, the recordings running), redrawn in place;
    each finished recording's line scrolls above it."""

    def __init__(self, stream: TextIO) -> None:
        super().__init__(stream)
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as RichProgress

        self.console = Console(file=stream, highlight=False, soft_wrap=False)
        self.bar = RichProgress(
            SpinnerColumn(),
            TextColumn("build"),
            BarColumn(bar_width=BAR_WIDTH),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            TextColumn("{task.fields[running]}"),
            console=self.console,
            transient=True,
            refresh_per_second=1 / REDRAW_S,
        )
        self.task: TaskID | None = None
        self.building: set[str] = set()

    def begin(self, total: int, to_build: int) -> None:
        self.total = total
        self.t0 = time.monotonic()
        self.console.print(
            f"build: {total} recording(s), {to_build} to build, "
            f"{total - to_build} up to date or not buildable",
            markup=False,
        )
        self.bar.start()
        # only recordings that are built move the bar: skipped ones would fake the rate
        self.task = self.bar.add_task("build", total=max(to_build, 1), rate="", running="")

    def started(self, name: str) -> None:
        self.building.add(name)

    def finished(self, entry: RecordingEntry) -> None:
        self._count(entry)
        if self.task is not None and entry.name in self.building:
            self.building.discard(entry.name)
            self.bar.advance(self.task)
            elapsed = time.monotonic() - self.t0
            rate = f"{self.counts['ok'] / elapsed * 60:.1f} rec/min" if elapsed > 0 else ""
            self.bar.update(self.task, rate=rate)
        self.console.print(f"[{self.done}/{self.total}] {describe(entry)}", markup=False)

    def tick(self, running: Mapping[str, float]) -> None:
        if self.task is None:
            return
        now = time.monotonic()
        busy = ", ".join(f"{n} {now - t:.0f}s" for n, t in sorted(running.items()))
        self.bar.update(self.task, running=busy)

    def message(self, text: str) -> None:
        self.console.print(text.rstrip("\n"), markup=False)

    def end(self) -> None:
        self.bar.stop()
        if self.done >= self.total:
            self.console.print(self.final_line(), markup=False)


def make_progress(stream: TextIO, *, quiet: bool = False) -> Progress:
    """The bar on a terminal, plain lines with ``quiet`` or when ``stream`` is not a terminal."""
    isatty = getattr(stream, "isatty", None)
    if not quiet and isatty is not None and isatty():
        return BarProgress(stream)
    return LineProgress(stream)
