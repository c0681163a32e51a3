"""Files, at the lowest level: paths refused in one line before any work, and text written
under a temporary name and renamed into place (no reader ever sees half a file).

:mod:`collector.io.fsutil` builds the outputs' folders on these.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from collector.core.errors import UsageError

#: Prefix of the temporary folders that outputs are built in, beside their final place.
TMP_PREFIX = ".collector-tmp-"


def require_utf8(path: Path, what: str) -> None:
    """Refuse a path that is not valid UTF-8: it could not be recorded in our JSON and HDF5."""
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        raise UsageError(
            f"the {what} name is not valid UTF-8",
            path=path,
            hint="rename it with UTF-8 characters only",
        ) from None


#: The problems of a path that cannot be resolved (``os.stat`` fails on the way to it).
PATH_PROBLEMS = {
    errno.ELOOP: "a symbolic link loop on the path (a link that leads back to itself)",
    errno.ENAMETOOLONG: "the path is too long (at most 255 bytes a name, 4096 the whole path)",
    errno.EACCES: "a folder on the path cannot be entered (permission denied)",
    errno.ENOTDIR: "a file stands where a folder is expected on the path",
}


def check_path(path: Path | str | None, flag: str) -> None:
    """Refuse, in one line, a path that cannot be resolved: a symbolic link loop, a name too
    long, a folder on the way without permission, a file where a folder should be.

    ``flag`` names the argument or option the path came from (``DUMP``, ``-o``, ...). A path
    that merely does not exist (yet) passes: the caller says what it expected there.
    """
    if path is None:
        return
    try:
        os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        problem = PATH_PROBLEMS.get(exc.errno or 0)
        if problem is None:
            raise
        fix = "check the permissions" if exc.errno == errno.EACCES else "fix the path"
        raise UsageError(problem, path=path, hint=f"{fix}, or pass another {flag}") from None
    except ValueError as exc:  # an embedded NUL byte
        raise UsageError(f"not a usable path ({exc})", path=path, hint=f"check {flag}") from None


def write_text_atomic(path: Path, text: str, *, mode: int = 0o644) -> None:
    """Write a file under a temporary name and rename it into place.

    ``mode`` is applied before the rename (a temporary file is created private; outputs are
    shared like any file).
    """
    tmp = write_text_temporary(path, text, mode=mode)
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_temporary(path: Path, text: str, *, mode: int = 0o644) -> Path:
    """Write ``text`` to a new temporary file beside ``path`` (for the caller to rename)."""
    fd, name = tempfile.mkstemp(prefix=TMP_PREFIX, dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(name, mode)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    return Path(name)
