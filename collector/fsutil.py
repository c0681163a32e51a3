"""Never destroy data: outputs appear atomically and are not overwritten without ``--force``."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from collector.errors import UsageError

#: Prefix of the temporary folders that outputs are built in, beside their final place.
TMP_PREFIX = ".collector-tmp-"
#: Permissions of an output folder once it is renamed into place.
OUTPUT_DIR_MODE = 0o755


def check_output(out: Path, *, force: bool) -> None:
    """Refuse an existing output unless ``force``; call before doing any work."""
    if out.exists() and not force:
        raise UsageError(
            "output already exists",
            path=out,
            hint="choose another -o, or pass --force to replace it",
        )


@contextmanager
def atomic_dir(out: Path, *, force: bool) -> Iterator[Path]:
    """Yield a temporary folder next to ``out``; on success it replaces ``out`` in one rename.

    On any error the temporary folder is removed and an existing ``out`` is left untouched.
    """
    check_output(out, force=force)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=TMP_PREFIX + out.name + "-", dir=out.parent))
    os.chmod(tmp, OUTPUT_DIR_MODE)  # mkdtemp makes it private; outputs are shared like any folder
    try:
        yield tmp
        replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def replace_dir(src: Path, dst: Path) -> None:
    """Move folder ``src`` to ``dst``, replacing ``dst`` if it exists.

    The old ``dst`` is first renamed aside, so ``dst`` is never a half-written folder: it is the
    old complete one or the new complete one (or, for an instant, absent).
    """
    if dst.exists():
        trash = dst.with_name(f"{TMP_PREFIX}old-{dst.name}-{os.getpid()}")
        os.replace(dst, trash)
        os.replace(src, dst)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(src, dst)


def write_text_atomic(path: Path, text: str, *, mode: int = 0o644) -> None:
    """Write a file under a temporary name and rename it into place.

    ``mode`` is applied before the rename (a temporary file is created private; outputs are
    shared like any file).
    """
    fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
