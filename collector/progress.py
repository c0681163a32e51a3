"""Progress of a dataset build: an in-place bar on a terminal, plain lines otherwise.

:func:`collector.build.build_dataset` calls a :class:`Progress`; the library default says
nothing. :func:`make_progress` picks the bar when the stream is a terminal and ``quiet`` is off,
else one line per event (what a log file or CI wants).
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from collector.build_models import RecordingEntry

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
    """One line about a finished recording."""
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
    return text


class LineProgress(Progress):
    """One line per event, no control characters."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.total = 0
        self.done = 0

    def begin(self, total: int, to_build: int) -> None:
        self.total = total
        self._write(
            f"build: {total} recording(s), {to_build} to build, "
            f"{total - to_build} up to date or not buildable"
        )

    def started(self, name: str) -> None:
        self._write(f"[{self.done}/{self.total}] start   {name}")

    def finished(self, entry: RecordingEntry) -> None:
        self.done += 1
        self._write(f"[{self.done}/{self.total}] {describe(entry)}")

    def message(self, text: str) -> None:
        self._write(text.rstrip("\n"))

    def _write(self, line: str) -> None:
        self.stream.write(line + "\n")
        self.stream.flush()


class BarProgress(LineProgress):
    """Finished recordings scroll above a bar redrawn in place: counts and the running ones."""

    def __init__(self, stream: TextIO) -> None:
        super().__init__(stream)
        self.counts = {"ok": 0, "failed": 0, "skipped": 0}
        self.running: dict[str, float] = {}
        self.t0 = time.monotonic()
        self.begun = False

    def begin(self, total: int, to_build: int) -> None:
        self.t0 = time.monotonic()
        super().begin(total, to_build)
        self.begun = True
        self._draw()

    def started(self, name: str) -> None:
        self.running[name] = time.monotonic()
        self._draw()

    def finished(self, entry: RecordingEntry) -> None:
        self.running.pop(entry.name, None)
        self.counts[entry.status] = self.counts.get(entry.status, 0) + 1
        self.done += 1
        self._write(f"[{self.done}/{self.total}] {describe(entry)}")

    def tick(self, running: Mapping[str, float]) -> None:
        self.running = dict(running)
        self._draw()

    def end(self) -> None:
        self.stream.write("\r\x1b[2K")
        self.stream.flush()

    def _write(self, line: str) -> None:
        self.stream.write("\r\x1b[2K" + line + "\n")
        self._draw()

    def _draw(self) -> None:
        if not self.begun:
            return
        width = shutil.get_terminal_size((100, 20)).columns
        frac = self.done / self.total if self.total else 1.0
        filled = round(frac * BAR_WIDTH)
        now = time.monotonic()
        head = (
            f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {self.done}/{self.total} "
            f"ok {self.counts['ok']} skipped {self.counts['skipped']} "
            f"failed {self.counts['failed']}  {now - self.t0:.0f} s"
        )
        busy = ", ".join(f"{n} {now - t:.0f}s" for n, t in sorted(self.running.items()))
        line = head + (f" | {busy}" if busy else "")
        if len(line) > width - 1:
            line = line[: max(width - 4, 0)] + "..."
        self.stream.write("\r\x1b[2K" + line)
        self.stream.flush()


def make_progress(stream: TextIO, *, quiet: bool = False) -> Progress:
    """The bar on a terminal, plain lines with ``quiet`` or when ``stream`` is not a terminal."""
    isatty = getattr(stream, "isatty", None)
    if not quiet and isatty is not None and isatty():
        return BarProgress(stream)
    return LineProgress(stream)
