"""``python -m collector`` and the ``collector`` script: the same command line.

Ctrl-C before the command line is loaded (importing it takes ~0.1 s) ends the process with exit
code 130 and no output, as later: the handler is installed before any heavy import, and
:func:`collector.cli.main` hands SIGINT back to Python's ``KeyboardInterrupt`` once its own
handling is in place. (A signal that comes before the interpreter runs any of our code ends the
process by the signal, which a shell shows as 130 too.)
"""

import _signal  # the C module: `signal` builds its enums first, a window a Ctrl-C lands in
import os
import sys

import collector


def _interrupted_while_loading(signum: int, frame: object) -> None:
    # 128 + SIGINT, collector.core.errors.EXIT_INTERRUPTED, which is not imported before this
    # handler is in place (every import widens the window a Ctrl-C gives a traceback in); nothing is
    # written yet, nothing to clean up or flush
    os._exit(128 + signum)


def main() -> None:
    """Console-script entry point: the early Ctrl-C handling, then :func:`collector.cli.main`.

    A SIGINT the process was started ignoring (a background job of a script) stays ignored.
    """
    if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
        _signal.signal(_signal.SIGINT, _interrupted_while_loading)
    from collector.cli import main as cli_main

    cli_main()


if __name__ == "__main__":
    if getattr(collector, "__file__", None) is None:
        # ``-m`` put the working folder first on sys.path, and a folder named collector/ there
        # without an __init__.py (a clone's parent, say) became the package. Import the
        # installed one instead: nothing of that folder has run.
        _cwd = os.getcwd()
        sys.path[:] = [p for p in sys.path if p and os.path.abspath(p) != _cwd]
        del sys.modules["collector"]
        import collector
    main()
