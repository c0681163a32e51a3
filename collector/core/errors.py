"""One error tree for every stage.

Known errors are *bad input or usage*: the CLI prints them as one line and exits with code 2
(:class:`ClockOffsetError` and :class:`CheckFailedError`, data that fail a check, with 1).
Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path

#: Exit status of a command interrupted by Ctrl-C (the shell convention, 128 + SIGINT).
EXIT_INTERRUPTED = 130


def printable(text: str) -> str:
    """``text`` safe to print: bytes of a name that is not UTF-8 are shown as ``\\xNN``."""
    try:
        raw = text.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError:
        raw = text.encode("utf-8", "backslashreplace")
    return raw.decode("utf-8", "backslashreplace")


def described(exc: BaseException) -> str:
    """``Type: message`` of an exception not our own, on one line (a plug-in's, a file
    system's, a bug's), for the one-line answers."""
    return f"{type(exc).__name__}: {exc}".replace("\n", " ")


class CollectorError(Exception):
    """A problem with the user's input or request, explained in one line.

    ``path`` names the file or folder at fault; ``expected`` says what would have been right;
    ``hint`` names the flag or action that fixes it.
    """

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        path: Path | str | None = None,
        expected: str | None = None,
        hint: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.path = Path(path) if path is not None else None
        #: What the line shows: a URL as given (a Path would fold its ``//``).
        self.shown_path = str(path) if path is not None else None
        self.expected = expected
        self.hint = hint

    def one_line(self) -> str:
        parts = []
        if self.shown_path is not None:
            parts.append(f"{self.shown_path}: ")
        parts.append(self.message)
        if self.expected:
            parts.append(f" (expected {self.expected})")
        if self.hint:
            parts.append(f"; {self.hint}")
        return printable("".join(parts).replace("\n", " "))

    def __str__(self) -> str:
        return self.one_line()


class UsageError(CollectorError):
    """Bad command-line usage: an option value out of range, an output that exists, ..."""


class NoSpaceError(UsageError):
    """An output that cannot be written for want of space (a full disk, or a quota): the
    environment's problem, not the input's (:func:`collector.io.fsutil.output_error`)."""


class IngestError(CollectorError):
    """A raw dump that cannot be ingested."""


class RecordingError(CollectorError):
    """An ingested or compiled recording that cannot be read."""


class SyncError(CollectorError):
    """Ground truth and IMU that cannot be synchronised or resampled."""


class ClockOffsetError(SyncError):
    """The data give no clock offset and no ``--time-offset`` was given: there is no alignment,
    so no dataset is written. The data failed the ``clock_offset`` check (exit code 1, not 2);
    ``sync`` holds what the sync stage found (its :class:`~collector.model.diagnostics.
    SyncDiagnostics`) for the report."""

    exit_code = 1

    def __init__(self, message: str, *, path: Path | str | None = None, sync: object = None):
        super().__init__(message, path=path)
        self.sync = sync


class CheckFailedError(CollectorError):
    """Data that a quality check fails, refused by a command that would pass them on as they are
    (``collector convert``): exit code 1, as ``collector validate`` gives for the same data."""

    exit_code = 1


class ValidationError(CollectorError):
    """A path that cannot be validated (not a recording, unreadable report inputs)."""


class BuildError(CollectorError):
    """A dataset build that cannot start (bad raw root, bad list file)."""
