"""Run a pure function on the other core, in a forked child process, and get its result back.

The child inherits the parent's memory copy-on-write, so the arrays a function reads cross no
pipe: only its (picklable) result does. Work that holds the GIL (Python loops in scipy's
optimisers, matplotlib's drawing) then runs beside the parent's own instead of after it.

The result never depends on where the function ran: when fork is unavailable (not Linux) or
disabled, or when the child fails in any way (an exception, a crash, a result that does not
pickle, no answer before its deadline), the function runs inline in the parent when its result is
asked for, so a real error is raised there as if there had been no child. The function must
therefore be pure: no side effects but its return value, as it may run twice.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import sys
import time
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


def usable_cores() -> int:
    """The cores this process may run on (its affinity; every core where there is none)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


#: Off where fork is not a cheap copy-on-write copy of the process (or does not exist), and
#: where the process may use one core only: a child would then only wait for the parent.
ENABLED = sys.platform == "linux" and hasattr(os, "fork") and usable_cores() > 1


class Forked(Generic[T]):
    """``fn()`` started in a child process; :meth:`result` waits for it (see the module)."""

    def __init__(self, fn: Callable[[], T], timeout_s: float, fork: bool = True) -> None:
        self._fn = fn
        self._deadline = time.monotonic() + timeout_s
        self._pid: int | None = None
        self._fd: int | None = None
        self._forked = False
        if not (ENABLED and fork):
            return
        read_fd, write_fd = os.pipe()
        try:
            pid = os.fork()
        except OSError:  # no memory or process slots for a child: run inline
            os.close(read_fd)
            os.close(write_fd)
            return
        if pid == 0:  # the child: never returns
            os.close(read_fd)
            _child(fn, write_fd)
        os.close(write_fd)
        self._pid, self._fd = pid, read_fd
        self._forked = True

    def __enter__(self) -> Forked[T]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cancel()

    def cancel(self) -> None:
        """Kill and reap a child whose result was not asked for (the caller failed first); a
        no-op once :meth:`result` has run."""
        self._deadline = time.monotonic()
        self._collect()

    @property
    def in_child(self) -> bool:
        """Whether ``fn`` was started in a child (not whether the child succeeded)."""
        return self._forked

    def result(self) -> T:
        """The child's result, or ``fn()`` run here when there is none."""
        payload = self._collect()
        if payload is not None:
            try:
                return pickle.loads(payload)
            except Exception:  # a result that does not unpickle: compute it here
                pass
        return self._fn()

    def _collect(self) -> bytes | None:
        """Read the child's answer until it exits or the deadline passes; reap it."""
        if self._pid is None or self._fd is None:
            return None
        pid, fd = self._pid, self._fd
        self._pid = self._fd = None
        chunks: list[bytes] = []
        complete = False
        try:
            while True:
                left = self._deadline - time.monotonic()
                if left <= 0 or not select.select([fd], [], [], left)[0]:
                    break  # too late: the child is killed below
                chunk = os.read(fd, 1 << 20)
                if not chunk:
                    complete = True
                    break
                chunks.append(chunk)
        finally:
            os.close(fd)
            if not complete:
                os.kill(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
        if not complete or os.waitstatus_to_exitcode(status) != 0:
            return None
        return b"".join(chunks)


def start(fn: Callable[[], T], timeout_s: float, *, fork: bool = True) -> Forked[T]:
    """Start ``fn()`` in a child; its result is the child's if it answers within ``timeout_s``
    seconds of now, else ``fn()`` computed by :meth:`Forked.result` in the parent. Used as a
    context manager, the child is reaped even when the caller fails before asking for it.

    ``fork`` False runs ``fn`` inline when its result is asked for, for a caller whose job is
    too small to repay a child's start: one code path either way."""
    return Forked(fn, timeout_s, fork)


def _child(fn: Callable[[], object], write_fd: int) -> None:
    """Run ``fn`` and write its pickled result; leave without the parent's exit handlers or
    buffered output (``os._exit``). Exit code 1 says there is no result."""
    code = 1
    try:
        payload = pickle.dumps(fn(), protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(payload)
        while view:
            view = view[os.write(write_fd, view) :]
        code = 0
    except BaseException:  # any failure: the parent computes the result itself
        pass
    finally:
        os._exit(code)
