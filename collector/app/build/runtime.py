"""The local build's worker processes, all the process plumbing in one module: the worker
server, a forkserver that imports the pipeline once (:func:`preload`), so that no worker pays
for it, started as soon as a build is known to need workers; and each worker's own set-up
(:func:`init_worker`). The pool itself is :class:`concurrent.futures.ProcessPoolExecutor`
(:mod:`~collector.app.build.scheduler`); what is here is what it does not do, each with its
measured reason below. A Dask build (:mod:`~collector.app.build.cluster`) uses none of it.

This module imports little (no numpy, no pydantic), so that ``collector build`` can start the
server for a new dataset folder before its own imports (:func:`start_for_new_folder`, about
0.3 s of a core sooner); otherwise the build starts it once it has seen that the folder holds
no complete build (:func:`start_worker_server`).

Inside the server, this module is the preload's last import (no preloaded module imports it
with itself: the worker imports it on first use), and sets the server up:

* When the build ends, the server sees its pipe from the build close and exits. An ordinary
  exit tears down every module it preloaded (about 0.3 s of a core, seconds on a busy machine),
  and until that is done the server holds the build's stdout and stderr open, so whoever reads
  them (``subprocess.run(capture_output=True)``, a pipe into ``tee``) waits for it. The server
  has nothing to flush or release (its workers are processes of their own and end with the
  build), so it leaves without the teardown.
* It freezes the preloaded objects (``gc.freeze``): a worker forked from it then never has the
  garbage collector walk them, which would copy the pages they live on (about 0.09 s of a core
  per worker at its start, measured).

The server imports the build's own ``collector``, never one in the caller's working folder: it
starts as ``python -c``, which would put that folder first on ``sys.path`` (and Python 3.11's
forkserver does not apply the caller's ``sys.path`` before it preloads), so a ``collector/``
folder there (a clone's parent, an older checkout) would shadow the package. It starts with
``PYTHONSAFEPATH`` set, and with the folder holding the running package on ``PYTHONPATH``
(:func:`_server_environment`); its workers drop the caller's folder from ``sys.path`` too
(:func:`init_worker`).

Imported anywhere else, the module sets nothing up.
"""

from __future__ import annotations

import atexit
import gc
import multiprocessing
import os
import select
import signal
import site
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from multiprocessing import forkserver
from multiprocessing.context import BaseContext
from pathlib import Path
from types import FrameType
from typing import Any

from collector.app.build.stop import INTERRUPT_SIGNALS, outside_imports
from collector.core import forked
from collector.io.formats import BUILTIN, format_names

#: Modules the server imports once, so that no worker pays for them (the library imports them
#: lazily, on first use); a name that fails to import is skipped. Then the writers of the
#: build's formats, with validation the checks and the figures, and last this module.
WORKER_PRELOAD = [
    "collector.app.build.worker",
    "collector.app.pipeline",
    "collector.app.ingest",
    "collector.io.inputs.android",
    "collector.sync.compile",  # (the pipeline imports it once a dump is parsed)
    "scipy.ndimage",  # the start calibration's filters
]
VALIDATE_PRELOAD = [
    "collector.app.validate",
    "collector.report.page",
    "collector.report.plots",
]
#: What a format's writer imports only when it writes.
FORMAT_PRELOAD = {"ronin": ["h5py"], "tlio": ["scipy.signal"]}
#: The server's own exit and the freeze of what it preloaded: last.
SERVER_SETUP = __name__


def preload(formats: Sequence[str], validation: bool) -> list[str]:
    """The modules the worker server imports for a build of ``formats``, validated or not."""
    writers = [BUILTIN[f].partition(":")[0] for f in formats if f in BUILTIN]
    by_format = [m for f in formats for m in FORMAT_PRELOAD.get(f, [])]
    validate = VALIDATE_PRELOAD if validation else []
    return [*WORKER_PRELOAD, *writers, *by_format, *validate, SERVER_SETUP]


def worker_context(formats: Sequence[str], validation: bool) -> BaseContext:
    """forkserver: workers fork from a clean server that imported the pipeline once (no fork of
    a parent with threads, no per-worker import); spawn where there is no forkserver.

    The preload list only matters before the server starts (once per process)."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(preload(formats, validation))
        return ctx
    return multiprocessing.get_context("spawn")  # pragma: no cover - Windows


def start_worker_server(formats: Sequence[str], validation: bool) -> None:
    """Start the forkserver now, so that its imports (~1.5 s) overlap the build's own work; a
    no-op when it runs.

    It starts with Ctrl-C and the stop signals (SIGTERM, SIGHUP) ignored, inherited through
    exec, as does multiprocessing's resource tracker that it starts first: the two never handle
    them (they end when the build closes their pipes), and so neither dies while the build,
    told by the same signal to its process group, still stops its workers and releases its
    semaphores. The workers take their own handlers in
    :func:`init_worker`, so a signal while they start prints no
    traceback. (The signals are blocked meanwhile, so one sent to the build then is delivered
    to it afterwards, not lost.)
    """
    if worker_context(formats, validation).get_start_method() != "forkserver":
        return  # pragma: no cover - Windows
    with _server_environment():
        if threading.current_thread() is not threading.main_thread():
            forkserver.ensure_running()
            return
        signals = INTERRUPT_SIGNALS
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
        previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in signals}
        try:
            forkserver.ensure_running()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def package_root() -> str:
    """The folder holding the ``collector`` package that runs (site-packages, or a checkout)."""
    return str(Path(__file__).resolve().parents[2])


#: The -W option the resource tracker starts with (see :func:`_server_environment`).
TRACKER_WARNINGS = "ignore::UserWarning:multiprocessing.resource_tracker"


@contextmanager
def _server_environment() -> Iterator[None]:
    """``os.environ`` for the server's start: ``PYTHONSAFEPATH`` (no working folder on its
    ``sys.path``), and the running package's folder first on ``PYTHONPATH`` unless it is a
    site-packages folder (already on the path, and which must not come before the standard
    library). Restored afterwards."""
    saved = {k: os.environ.get(k) for k in ("PYTHONSAFEPATH", "PYTHONPATH")}
    root = package_root()
    os.environ["PYTHONSAFEPATH"] = "1"
    if root not in _site_folders():
        os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [root, saved["PYTHONPATH"]]))
    # The resource tracker (started here, with the server) takes the interpreter's -W options.
    # A build stopped by a signal while a worker's pool queue is torn down can leave the
    # tracker a registration of a semaphore its owner already unlinked; at exit the tracker
    # then prints "leaked semaphore objects" and "No such file" for what is gone: not ours to
    # print, the stop line says what happened.
    sys.warnoptions.append(TRACKER_WARNINGS)
    try:
        yield
    finally:
        sys.warnoptions.remove(TRACKER_WARNINGS)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _site_folders() -> set[str]:
    folders = [*site.getsitepackages(), site.getusersitepackages()]
    return {str(Path(f).resolve()) for f in folders}


def start_for_new_folder(
    raw_root: Path, dataset_dir: Path, formats_text: str, validation: bool
) -> None:
    """Start the server before the build's imports when the build will need workers: a new or
    empty dataset folder, an existing RAW_ROOT, built-in formats that validation can read.
    Anything else is left to the build, which starts the server once it knows more."""
    formats = format_names(formats_text)
    if not formats or any(f not in BUILTIN for f in formats):
        return
    if validation and "ronin" not in formats:
        return
    try:
        if not raw_root.is_dir() or (dataset_dir.exists() and any(dataset_dir.iterdir())):
            return
    except OSError:
        return
    start_worker_server(formats, validation)


# --- in each worker process ---------------------------------------------------------------


#: In a worker: whether it is building a recording (Ctrl-C then interrupts the build of it).
worker_busy = False


def init_worker(lock: object, threads: int, build_pid: int) -> None:
    """Size the thread pools, exit with the build process, and make Ctrl-C (or SIGTERM, SIGHUP)
    between recordings a quiet exit (outside the import machinery, as in the build process:
    :func:`~collector.app.build.stop.outside_imports`). ``lock`` is the build's locked descriptor
    (:class:`~collector.app.build.lock.SharedLock`): it stays open, so the dataset folder stays
    locked, until this worker ends."""
    for signum in INTERRUPT_SIGNALS:  # the build's process group gets them all
        signal.signal(signum, outside_imports(_on_worker_interrupt))
    signal.pthread_sigmask(signal.SIG_UNBLOCK, INTERRUPT_SIGNALS)  # (the server may block them)
    sys.unraisablehook = _interrupt_again_if_swallowed
    sys.path[:] = without_working_folder(sys.path)
    _exit_with(build_pid)
    # a worker given one core of a full pool gains nothing from a child process beside it
    forked.ENABLED = forked.ENABLED and threads > 1
    try:
        import pyarrow

        pyarrow.set_cpu_count(threads)
    except ImportError:  # pragma: no cover - pyarrow is a dependency
        pass


def without_working_folder(path: list[str]) -> list[str]:
    """``sys.path`` without the caller's working folder (``''``, or it by name: ``python -m``
    puts it first), where a stray ``collector/`` or ``numpy/`` would shadow the installed one.
    The worker's cwd is the build's, and the package itself is imported already (by the
    server, from the folder it runs from)."""
    cwd = os.getcwd()
    return [p for p in path if p and os.path.abspath(p) != cwd]


def _on_worker_interrupt(signum: int, frame: FrameType | None) -> None:
    if worker_busy:
        raise KeyboardInterrupt  # build_recording cleans its staging folder up
    os._exit(128 + signum)  # idle or starting up: nothing to clean, no traceback to print


def _interrupt_again_if_swallowed(unraisable: Any) -> None:
    """A Ctrl-C that lands in a weakref callback or ``__del__`` is swallowed there, and Python
    prints it as "Exception ignored" with a traceback. Deliver it again instead, from another
    thread a moment later (raised here, it would be swallowed again), so that the handler runs
    in ordinary code and the KeyboardInterrupt reaches build_recording."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt):
        threading.Timer(0.01, os.kill, (os.getpid(), signal.SIGINT)).start()
        return
    sys.__unraisablehook__(unraisable)


def _exit_with(build_pid: int) -> None:
    """End this worker as soon as the build process is gone (killed, out of memory).

    Otherwise it would block forever on the pool's pipes, which it holds open itself, keeping
    the dataset lock. multiprocessing's parent sentinel and PR_SET_PDEATHSIG both watch the
    forkserver, which outlives the build, so the worker watches the build's pid: through a
    pidfd (the kernel's notice of its exit, immune to pid reuse) where there is one, else by
    polling.
    """
    try:
        pidfd: int | None = os.pidfd_open(build_pid)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):  # pragma: no cover - not Linux >= 5.3
        pidfd = None

    def watch() -> None:
        if pidfd is not None:
            select.select([pidfd], [], [])
        else:  # pragma: no cover
            from collector.app.build.lock import alive

            while alive(build_pid):
                time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="collector-watch-build", daemon=True).start()


def _imported_by_worker_server() -> bool:
    """Whether this import runs inside the forkserver's preload."""
    frame: FrameType | None = sys._getframe()
    while frame is not None:
        if frame.f_code is forkserver.main.__code__:
            return True
        frame = frame.f_back
    return False


if _imported_by_worker_server():
    atexit.register(os._exit, 0)
    gc.freeze()
