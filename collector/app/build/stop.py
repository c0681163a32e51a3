"""How a build is asked to stop: Ctrl-C (SIGINT), and SIGTERM or SIGHUP (a service manager, a
closed terminal), which :func:`stopping_on_signals` turns into :class:`Stopped`.

:class:`Stopped` is a :class:`KeyboardInterrupt`, so every path that cleans up after Ctrl-C
(the workers interrupted and reaped, their staging folders removed, the pool's semaphores
released, ``dataset.json`` saved as incomplete) cleans up after it too; the command line then
says which signal stopped the build and exits ``128 + signum`` (143 for SIGTERM).

This module imports nothing heavy: the command line takes the signals before its other imports.
"""

from __future__ import annotations

import _thread
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

#: Signals that stop a build like Ctrl-C does (the worker processes take them too).
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
#: Ctrl-C and the stop signals: all that interrupt a build (its process group gets them all).
INTERRUPT_SIGNALS = frozenset({signal.SIGINT, *STOP_SIGNALS})


class Stopped(KeyboardInterrupt):
    """The build was stopped by ``signum`` (one of :data:`STOP_SIGNALS`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """What a shell shows for a process its signal ended: ``128 + signum``."""
        return 128 + self.signum


#: A signal that lands inside the import machinery is sent again this much later (s), ...
RESEND_S = 0.02
#: ... for at most this long; then it is raised where it lands (an import that hangs).
RESEND_FOR_S = 2.0

SignalHandler = Callable[[int, FrameType | None], None]


def outside_imports(handler: SignalHandler) -> SignalHandler:
    """``handler`` (one that raises) for a signal that lands outside the import machinery.

    Raised inside it, the exception can land in a module lock's weakref callback, where Python
    prints it as ignored and leaves the lock held: the next import of that module waits for
    ever (seen with CPython 3.11 when Ctrl-C came while a command imported its modules). There
    the signal is sent again :data:`RESEND_S` later, until the import is done.
    """

    waited = 0.0

    def wrapped(signum: int, frame: FrameType | None) -> None:
        nonlocal waited
        if waited < RESEND_FOR_S and _importing(frame):
            waited += RESEND_S
            _thread.start_new_thread(_send_again, (signum,))
            return
        waited = 0.0
        handler(signum, frame)

    return wrapped


def interrupts_kept(hook: Callable[[Any], None]) -> Callable[[Any], None]:
    """A ``sys.unraisablehook`` under which an interrupt Python could not raise is not lost.

    A ``KeyboardInterrupt`` (or :class:`Stopped`) that lands in a finalizer or a callback is
    printed as "Exception ignored in ..." with a traceback, and the command runs on as if no
    signal had come (seen with a ``Path`` finalizer at a Ctrl-C 0.2 s into ``collector run``).
    Here the signal is sent again :data:`RESEND_S` later instead, to be raised where it can be;
    every other unraisable exception goes to ``hook``."""

    def unraisable(info: Any) -> None:
        if info.exc_type is not None and issubclass(info.exc_type, KeyboardInterrupt):
            signum = getattr(info.exc_value, "signum", signal.SIGINT)
            _thread.start_new_thread(_send_again, (signum,))
            return
        hook(info)

    return unraisable


def _importing(frame: FrameType | None) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _send_again(signum: int) -> None:
    time.sleep(RESEND_S)
    os.kill(os.getpid(), signum)


@contextmanager
def stopping_on_signals() -> Iterator[None]:
    """Within the block, the first of :data:`STOP_SIGNALS` raises :class:`Stopped` in the main
    thread; later ones are ignored, so that the clean-up it starts (bounded) is not cut short.
    The previous handlers are restored afterwards. Outside the main thread: a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, frame: FrameType | None) -> None:
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        raise Stopped(signum)

    previous = {sig: signal.signal(sig, outside_imports(stop)) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold Ctrl-C and the stop signals back until the block is done, then raise the first.

    (Blocking them would not do: the kernel hands them to another thread of ours.) Signals
    whose handler is not Python's (ignored, default) are left alone. Outside the main thread:
    a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous: dict[int, Callable[[int, FrameType | None], object]] = {}
    for sig in INTERRUPT_SIGNALS:
        handler = signal.getsignal(sig)
        if callable(handler):
            previous[sig] = handler
            signal.signal(sig, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for signum, held in previous.items():
            signal.signal(signum, held)
    if caught:  # the handler it was held back from runs now (it raises)
        previous[caught[0]](caught[0], None)
