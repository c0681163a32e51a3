"""Never destroy data: outputs appear atomically, are not overwritten without ``--force``, and
``--force`` replaces only a folder we wrote ourselves; an output never overlaps an input.
"""

from __future__ import annotations

import ctypes
import errno
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path

from collector.core.errors import NoSpaceError, UsageError, printable
from collector.core.files import TMP_PREFIX, require_utf8, write_text_temporary

#: Permissions of an output folder once it is renamed into place.
OUTPUT_DIR_MODE = 0o755

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: temporaries are then never swept
    fcntl = None  # type: ignore[assignment]


def shown(path: Path | str) -> str:
    """``path`` as printable text (a name that is not UTF-8 shows its bytes as ``\\xNN``)."""
    return printable(str(path))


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


#: What a full disk is called in every line that reports one (a :class:`NoSpaceError`).
NO_SPACE = "no space left on device"
#: errno -> (the problem, the fix) of an output that cannot be written for want of a place.
_WRITE_PROBLEMS = {
    errno.ENOSPC: (NO_SPACE, "free space and run again"),
    errno.EDQUOT: (f"{NO_SPACE} (disk quota exceeded)", "free space and run again"),
    errno.EFBIG: ("file too large for the file-size limit", "raise the limit or choose another -o"),
    errno.EIO: ("input/output error", "check the disk, then run again"),
    errno.EROFS: ("read-only file system", "choose an -o on a writable file system"),
}
#: The errno values of a write that fails for want of a (writable) place.
WRITE_FAILURES = frozenset(_WRITE_PROBLEMS)
#: errno in the text of an error that carries none as a number (HDF5's, through h5py).
_ERRNO_IN_TEXT = re.compile(r"errno = (\d+)")
#: A write the file system took only part of, as numpy reports it (no errno).
_SHORT_WRITE = re.compile(r"\d+ requested and \d+ written")


def write_errno(exc: BaseException) -> int | None:
    """The errno of a failed write: the exception's, or the one HDF5 names in its message."""
    if isinstance(exc, OSError) and exc.errno:
        return exc.errno
    found = _ERRNO_IN_TEXT.search(str(exc))
    if found:
        return int(found.group(1))
    if _SHORT_WRITE.search(str(exc)):  # numpy's tofile / save: the disk took part of it
        return errno.ENOSPC
    return None


def output_error(exc: OSError, out: Path | str) -> UsageError:
    """One line for an output that cannot be written (disk full, read-only folder, ...).

    A full disk (or quota, a file-size limit, an I/O error, a read-only file system) names the
    output being written, not the temporary file that is already removed; a full disk or quota
    is a :class:`NoSpaceError`.
    """
    code = write_errno(exc) or 0
    if code in _WRITE_PROBLEMS:
        problem, fix = _WRITE_PROBLEMS[code]
        final: Path | str = out  # (a URL's parts would lose its //)
        if isinstance(out, Path):
            final = Path(*(part for part in out.parts if not part.startswith(TMP_PREFIX)))
        error = NoSpaceError if code in (errno.ENOSPC, errno.EDQUOT) else UsageError
        return error(f"{problem} writing {shown(final)}", hint=fix)
    hint = {
        errno.EACCES: "check the permissions, or choose another -o",
        errno.EPERM: "check the permissions, or choose another -o",
    }.get(code, "choose another -o")
    return UsageError(
        f"cannot write the output ({exc.strerror or exc})",
        path=exc.filename or out,
        hint=hint,
    )


@contextmanager
def atomic_dir(
    out: Path, *, force: bool, ours: Callable[[Path], bool] | None = None
) -> Iterator[Path]:
    """Yield a temporary folder next to ``out``; on success it becomes ``out`` in one rename.

    See :func:`atomic_dirs` (of which this is the one-folder case).
    """
    with atomic_dirs([out], force=force, ours=ours) as (tmp,):
        yield tmp


@contextmanager
def atomic_dirs(
    outs: Sequence[Path],
    *,
    force: bool,
    ours: Callable[[Path], bool] | None = None,
    before_placing: Callable[[], None] | None = None,
    after_placing: Callable[[], None] | None = None,
) -> Iterator[list[Path]]:
    """Yield a temporary folder next to each of ``outs``; on success they are placed together.

    Placing is atomic against another process writing the same output: without ``force`` a
    folder is renamed into place only if nothing is there (an output that appeared meanwhile is
    refused, exit 2, as if it had been there at the start); with ``force`` only a folder for
    which ``ours`` is true is replaced, checked again at the instant it is swapped out. If one
    folder cannot be placed, those already placed are taken back. ``before_placing`` and
    ``after_placing`` run under :func:`placement_lock` of the parent folders, just before and
    after (for checks and clean-ups that must not interleave with another writer's).

    On any error the temporary folders are removed and existing outputs are left untouched; an
    operating-system error while writing becomes a one-line :class:`UsageError`. Temporaries
    left beside the outputs by killed processes are removed first.
    """
    for out in outs:
        check_output(out, force=force, ours=ours)
    parents = list(dict.fromkeys(out.parent for out in outs))
    created = [p for parent in parents for p in missing_folders(parent)]
    try:
        with ExitStack() as stack:
            tmps = []
            for parent in parents:
                parent.mkdir(parents=True, exist_ok=True)
                sweep_temporaries(parent)
            for out in outs:
                tmp = stack.enter_context(temporary_folder(out.parent, TMP_PREFIX + out.name + "-"))
                os.chmod(tmp, OUTPUT_DIR_MODE)  # mkdtemp makes it private; outputs are shared
                tmps.append(tmp)
            yield tmps
            with ExitStack() as locks:
                for parent in parents:
                    locks.enter_context(placement_lock(parent))
                if before_placing is not None:
                    before_placing()
                place_dirs(list(zip(tmps, outs, strict=True)), force=force, ours=ours)
                if after_placing is not None:
                    after_placing()
    except BaseException as exc:
        remove_empty(created)
        if isinstance(exc, OSError):
            raise output_error(exc, outs[0]) from None
        raise


@contextmanager
def placement_lock(folder: Path) -> Iterator[None]:
    """Hold the placement lock of ``folder`` (an exclusive advisory lock on the folder itself):
    collector's processes check and place their outputs in it one at a time. A temporary
    folder of ours is private to its process and needs none."""
    held = None if folder.name.startswith(TMP_PREFIX) else _hold(folder)
    try:
        yield
    finally:
        _release(held)


def place_dirs(
    pairs: Sequence[tuple[Path, Path]], *, force: bool, ours: Callable[[Path], bool] | None
) -> None:
    """Rename each staged folder ``src`` to its ``dst``, all or none (see :func:`atomic_dirs`).

    A replaced folder ends up under its staged name (the caller removes it with the staging);
    it stays locked until it is removed or taken back, so no :func:`sweep_temporaries` of
    another process removes it meanwhile.
    """
    placed: list[tuple[Path, Path, bool]] = []
    held: list[int | None] = []
    try:
        try:
            for src, dst in pairs:
                swapped, lock = _place(src, dst, force=force, ours=ours)
                held.append(lock)
                placed.append((src, dst, swapped))
        except BaseException:
            for src, dst, swapped in reversed(placed):  # take back what was placed
                if swapped:
                    exchange(src, dst)
                else:
                    rename_no_replace(dst, src)
            raise
        for src, _, swapped in placed:
            if swapped:
                shutil.rmtree(src, ignore_errors=True)
    finally:
        for lock in held:
            _release(lock)


def _place(
    src: Path, dst: Path, *, force: bool, ours: Callable[[Path], bool] | None
) -> tuple[bool, int | None]:
    """Place ``src`` at ``dst``: whether an existing ``dst`` was swapped out (now at ``src``),
    and the lock held on that old folder (for the caller to release once it is done with it)."""
    try:
        rename_no_replace(src, dst)
        return False, None
    except FileExistsError:
        if not force:
            raise UsageError(
                "output already exists (written by another process while this one ran)",
                path=dst,
                hint="choose another -o, or pass --force to replace it",
            ) from None
    check_output(dst, force=True, ours=ours)
    held = _hold(dst, wait=False)  # the old folder, once swapped out, is not swept by others
    try:
        exchange(src, dst)
        if src.is_symlink() or not src.is_dir() or (ours is not None and not ours(src)):
            exchange(src, dst)  # swapped in meanwhile by someone else: never replaced
            check_output(dst, force=True, ours=lambda _: False)
    except BaseException:
        _release(held)
        raise
    return True, held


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


def missing_folders(path: Path) -> list[Path]:
    """``path`` and those of its parents that do not exist yet, deepest first: the folders an
    output creates (for :func:`remove_empty` when nothing is written into them)."""
    return [p for p in [path, *path.parents] if not os.path.lexists(p)]


def remove_empty(folders: Sequence[Path]) -> None:
    """Remove the folders we created for an output that failed, deepest first, as long as they
    are empty (another process may have written into one meanwhile)."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:  # not empty, or gone
            return


# --- atomic renames ----------------------------------------------------------------------------

#: ``renameat2`` flags (linux/fs.h).
RENAME_NOREPLACE, RENAME_EXCHANGE = 1, 2
_AT_FDCWD = -100


def _libc_renameat2() -> Callable[..., int] | None:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):  # not glibc >= 2.28, not Linux
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_RENAMEAT2 = _libc_renameat2()
#: errno values of a ``renameat2`` that the system or the file system does not support.
_UNSUPPORTED = {errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP}


def _renameat2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False if not supported here (the caller falls back)."""
    if _RENAMEAT2 is None:
        return False
    if _RENAMEAT2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in _UNSUPPORTED:
        return False
    raise OSError(err, os.strerror(err), str(src), None, str(dst))


def rename_no_replace(src: Path, dst: Path) -> None:
    """Rename ``src`` to ``dst`` in one step, only if ``dst`` does not exist: else
    :class:`FileExistsError`, and nothing changed.

    ``renameat2(RENAME_NOREPLACE)`` on Linux (ext4, xfs, btrfs, tmpfs); elsewhere a folder first
    claims its name with ``mkdir`` (which only one process can do) and then replaces that empty
    folder, and a file is hard-linked to its name (likewise) and unlinked from the old one.
    """
    if _renameat2(src, dst, RENAME_NOREPLACE):
        return
    if src.is_dir() and not src.is_symlink():
        os.mkdir(dst)  # FileExistsError if taken
        try:
            os.rename(src, dst)
        except BaseException:
            os.rmdir(dst)
            raise
    else:
        os.link(src, dst, follow_symlinks=False)  # FileExistsError if taken
        os.unlink(src)


def exchange(a: Path, b: Path) -> None:
    """Swap ``a`` and ``b`` (both exist): ``renameat2(RENAME_EXCHANGE)``, in one step; else by
    three renames (one of the two names is briefly absent)."""
    if _renameat2(a, b, RENAME_EXCHANGE):
        return
    with temporary_folder(b.parent, f"{TMP_PREFIX}swap-") as aside:
        os.rename(b, aside / "x")
        os.rename(a, b)
        os.rename(aside / "x", a)


def write_files_together(
    files: Sequence[tuple[Path, str]],
    *,
    before_placing: Callable[[], None] | None = None,
    mode: int = 0o644,
) -> None:
    """Write text files that belong together (a report's JSON and its page): all are written
    under temporary names first, then renamed into place in the order given, all or none.

    Nothing is placed when one cannot be written (a full disk: the temporaries are removed); a
    file that cannot be placed takes back those placed before it (the old files return).
    ``before_placing`` runs under :func:`placement_lock` of the folders, just before.
    """
    temps: list[Path] = []
    try:
        for path, text in files:
            temps.append(write_text_temporary(path, text, mode=mode))
        with ExitStack() as locks:
            for parent in dict.fromkeys(path.parent for path, _ in files):
                locks.enter_context(placement_lock(parent))
            if before_placing is not None:
                before_placing()
            place_files(list(zip(temps, [path for path, _ in files], strict=True)))
    finally:
        for tmp in temps:  # a temporary not placed, or the old file it replaced
            tmp.unlink(missing_ok=True)


def place_files(pairs: Sequence[tuple[Path, Path]]) -> None:
    """Rename each temporary file ``src`` to ``dst``, all or none; a replaced ``dst`` ends up
    under the name ``src`` (for the caller to remove)."""
    placed: list[tuple[Path, Path, bool]] = []
    try:
        for src, dst in pairs:
            try:
                rename_no_replace(src, dst)
                placed.append((src, dst, False))
                continue
            except FileExistsError:
                pass
            if dst.is_dir() and not dst.is_symlink():
                raise IsADirectoryError(errno.EISDIR, "a folder is in the way", str(dst))
            exchange(src, dst)
            placed.append((src, dst, True))
    except BaseException:
        for src, dst, swapped in reversed(placed):
            if swapped:
                exchange(src, dst)
            else:
                rename_no_replace(dst, src)
        raise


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
