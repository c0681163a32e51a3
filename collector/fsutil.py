"""Never destroy data: outputs appear atomically, are not overwritten without ``--force``, and
``--force`` replaces only a folder we wrote ourselves; an output never overlaps an input.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from collector.errors import UsageError, printable

#: Prefix of the temporary folders that outputs are built in, beside their final place.
TMP_PREFIX = ".collector-tmp-"
#: Permissions of an output folder once it is renamed into place.
OUTPUT_DIR_MODE = 0o755

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: temporaries are then never swept
    fcntl = None  # type: ignore[assignment]


def shown(path: Path | str) -> str:
    """``path`` as printable text (a name that is not UTF-8 shows its bytes as ``\\xNN``)."""
    return printable(str(path))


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


def check_not_input(
    source: Path, *, replaced: Iterable[Path] = (), written_into: Iterable[Path] = ()
) -> None:
    """Refuse outputs that overlap the input folder ``source`` (never destroy data).

    A ``replaced`` folder may be neither ``source``, inside it, nor hold it; a folder merely
    ``written_into`` may hold ``source`` (a dataset folder next to its dumps) but not be inside.
    """
    src = Path(source).resolve()
    for out, may_hold in [*((p, False) for p in replaced), *((p, True) for p in written_into)]:
        o = Path(out).resolve()
        if o == src or src in o.parents or (not may_hold and o in src.parents):
            raise UsageError(
                "the output would overwrite or write into the input",
                path=out,
                expected=f"an output outside {shown(source)}",
                hint="choose another -o",
            )


def check_output(out: Path, *, force: bool, ours: Callable[[Path], bool] | None = None) -> None:
    """Refuse an existing output unless ``force``; call before doing any work.

    With ``force`` only a real folder (not a file, not a symbolic link) for which ``ours`` is
    true may be replaced: ``--force`` never touches what we did not write.
    """
    require_utf8(out, "output")
    if not os.path.lexists(out):
        return
    if not force:
        raise UsageError(
            "output already exists",
            path=out,
            hint="choose another -o, or pass --force to replace it",
        )
    if out.is_symlink() or not out.is_dir():
        raise UsageError(
            "output exists and is not a folder; --force replaces only folders collector wrote",
            path=out,
            hint="choose another -o, or move it away",
        )
    if ours is not None and not ours(out):
        raise UsageError(
            "output exists and was not written by collector (or holds a raw dump); --force "
            "replaces only collector's own outputs",
            path=out,
            hint="choose another -o, or move it away",
        )


def output_error(exc: OSError, out: Path) -> UsageError:
    """One line for an output that cannot be written (read-only folder, disk full, ...)."""
    hint = {
        errno.ENOSPC: "free some space or choose another -o",
        errno.EDQUOT: "free some space or choose another -o",
        errno.EACCES: "check the permissions, or choose another -o",
        errno.EPERM: "check the permissions, or choose another -o",
        errno.EROFS: "choose an -o on a writable file system",
    }.get(exc.errno or 0, "choose another -o")
    return UsageError(
        f"cannot write the output ({exc.strerror or exc})",
        path=exc.filename or out,
        hint=hint,
    )


@contextmanager
def atomic_dir(
    out: Path, *, force: bool, ours: Callable[[Path], bool] | None = None
) -> Iterator[Path]:
    """Yield a temporary folder next to ``out``; on success it replaces ``out`` in one rename.

    On any error the temporary folder is removed and an existing ``out`` is left untouched; an
    operating-system error while writing becomes a one-line :class:`UsageError`. Temporaries
    left beside ``out`` by killed processes are removed first.
    """
    check_output(out, force=force, ours=ours)
    created = [p for p in [out.parent, *out.parent.parents] if not os.path.lexists(p)]
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        sweep_temporaries(out.parent)
        with temporary_folder(out.parent, TMP_PREFIX + out.name + "-") as tmp:
            os.chmod(tmp, OUTPUT_DIR_MODE)  # mkdtemp makes it private; outputs are shared
            yield tmp
            replace_dir(tmp, out)
    except BaseException as exc:
        _remove_empty(created)
        if isinstance(exc, OSError):
            raise output_error(exc, out) from None
        raise


@contextmanager
def temporary_folder(parent: Path, prefix: str) -> Iterator[Path]:
    """A new folder in ``parent``, locked while in use (:func:`sweep_temporaries` leaves it
    alone), removed at the end unless it was renamed away."""
    tmp, held = _locked_temporary(parent, prefix)
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        _release(held)


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders we created for an output that failed (deepest first, if empty)."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def replace_dir(src: Path, dst: Path) -> None:
    """Move folder ``src`` to ``dst``, replacing ``dst`` if it exists.

    The old ``dst`` is first renamed aside, so ``dst`` is never a half-written folder: it is the
    old complete one or the new complete one (or, for an instant, absent).
    """
    if dst.exists():
        trash = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}old-{dst.name}-", dir=dst.parent))
        os.replace(dst, trash / dst.name)
        os.replace(src, dst)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(src, dst)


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


def sweep_temporaries(folder: Path) -> int:
    """Remove the temporary folders in ``folder`` of processes that were killed.

    A live :func:`atomic_dir` holds an advisory lock on its folder; the kernel drops it when the
    process dies, so a temporary folder whose lock can be taken is abandoned. (Temporary files
    of :func:`write_text_atomic` live for an instant and are left alone.)
    """
    if fcntl is None:  # pragma: no cover - not POSIX
        return 0
    removed = 0
    for p in folder.iterdir():
        if not p.name.startswith(TMP_PREFIX) or p.is_symlink() or not p.is_dir():
            continue
        held = _hold(p, wait=False)
        if held is None:
            continue  # a live process is writing it
        try:
            shutil.rmtree(p, ignore_errors=True)
            removed += 1
        finally:
            _release(held)
    return removed


def _locked_temporary(parent: Path, prefix: str) -> tuple[Path, int | None]:
    while True:
        tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
        held = _hold(tmp)
        if held is None:
            return tmp, held
        try:
            if os.path.samestat(os.fstat(held), os.stat(tmp)):
                return tmp, held
        except FileNotFoundError:
            pass
        _release(held)  # swept by another process before we locked it: take another


def _hold(folder: Path, *, wait: bool = True) -> int | None:
    """An exclusive advisory lock on ``folder`` (``None`` if not taken without waiting)."""
    if fcntl is None:  # pragma: no cover - not POSIX
        return None
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except OSError:
        os.close(fd)
        return None
    return fd


def _release(fd: int | None) -> None:
    if fd is not None:
        os.close(fd)
