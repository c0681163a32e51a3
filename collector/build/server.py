"""The worker server's own set-up: the last module its preload imports (:func:`~collector.
build.scheduler.preload`); imported anywhere else it does nothing.

When the build ends, the server sees its pipe from the build close and exits. An ordinary exit
tears down every module it preloaded (about 0.3 s of a core, seconds on a busy machine), and
until that is done the server holds the build's stdout and stderr open, so whoever reads them
(``subprocess.run(capture_output=True)``, a pipe into ``tee``) waits for it. The server has
nothing to flush or release (its workers are processes of their own and end with the build),
so it leaves without the teardown.

It also freezes the preloaded objects (``gc.freeze``): a worker forked from it then never has
the garbage collector walk them, which would copy the pages they live on (about 0.09 s of a
core per worker at its start, measured).
"""

from __future__ import annotations

import atexit
import gc
import os
import sys
from multiprocessing import forkserver
from types import FrameType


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
