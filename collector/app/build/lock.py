"""The dataset folder's lock: one build at a time, also while a killed build's workers finish.

The build takes an exclusive lock on ``.collector-build.lock`` with filelock's
:func:`~filelock.lock_descriptor` (``flock`` on POSIX, ``LockFileEx`` on Windows) and writes its
pid into the file. Each worker receives a duplicate of the locked descriptor (:class:`SharedLock`,
passed through multiprocessing's own fd passing): on POSIX a lock belongs to the open file, so
the folder stays locked until the build *and* all its workers are gone. A build that finds the
lock held by a dead build waits a little for those workers to exit, then refuses.
"""

from __future__ import annotations

import os
import time
from multiprocessing import reduction
from pathlib import Path

from filelock import lock_descriptor, unlock_descriptor

from collector.core.errors import BuildError

LOCK_NAME = ".collector-build.lock"
#: Seconds a build waits for the workers of a killed build to notice and release the lock.
STALE_LOCK_WAIT_S = 10.0


class DatasetLock:
    """Exclusive advisory lock of a dataset folder, held by the build and its workers."""

    def __init__(self, dataset_dir: Path) -> None:
        self.path = dataset_dir / LOCK_NAME
        self.fd: int | None = None

    def acquire(self) -> None:
        """Take the lock, or raise :class:`BuildError` when another build holds it."""
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        deadline = time.monotonic() + STALE_LOCK_WAIT_S
        while not lock_descriptor(self.fd, blocking=False):
            holder = self._holder()
            dead = holder is not None and not alive(holder)
            if dead and time.monotonic() < deadline:  # its workers notice and exit at once
                time.sleep(0.1)
                continue
            self.release()
            raise BuildError(
                f"workers of a killed build (pid {holder}) still hold this dataset folder"
                if dead
                else "another build is writing into this dataset folder",
                path=self.path.parent,
                hint="wait for it to end, or choose another -o",
            )
        os.ftruncate(self.fd, 0)
        os.lseek(self.fd, 0, os.SEEK_SET)
        os.write(self.fd, f"{os.getpid()}\n".encode())

    def _holder(self) -> int | None:
        """The pid of the build that took the lock, as it wrote it."""
        try:
            return int(self.path.read_text() or "x")
        except (OSError, ValueError):
            return None

    def for_workers(self) -> SharedLock | None:
        """What each worker holds (None on Windows: no fd passing; workers exit with the build)."""
        if self.fd is None or not hasattr(reduction, "DupFd"):
            return None
        return SharedLock(self.fd)

    def release(self) -> None:
        if self.fd is not None:
            try:
                unlock_descriptor(self.fd)
            except OSError:  # not locked (acquire failed)
                pass
            os.close(self.fd)
            self.fd = None


class SharedLock:
    """The build's locked descriptor, as a worker receives it (a duplicate of the same file)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def __reduce__(self) -> tuple[object, tuple[object]]:
        # Only while a worker process is being started: multiprocessing sends the descriptor.
        return (_adopt, (reduction.DupFd(self.fd),))


def _adopt(dup: object) -> int:
    """In the worker: the descriptor, kept open (and so the lock held) until the worker ends."""
    return dup.detach()  # type: ignore[attr-defined]


def alive(pid: int) -> bool:
    """Whether process ``pid`` exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # exists, owned by someone else
    return True
