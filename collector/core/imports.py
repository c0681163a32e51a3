"""Keeping optional imports of third-party packages out of a process that never uses them.

Two packages import a heavy optional dependency on their first use and carry on without it when
it cannot be imported: numpy-quaternion tries ``scipy.interpolate`` for its spline calculus, and
pyarrow's pandas shim imports pandas the first time any array is built (to recognise a pandas
object). Neither is used by collector's jobs; on the 2-core machine they cost 0.3-0.7 s each of a
one-minute job's start-up. :func:`without` makes a module unimportable for the span of such a
first use, and importable again after it: the package that looked goes on without it
(numpy-quaternion's spline functions stay missing in that process), anyone else can import it.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import ModuleType
from typing import Any


class _Refuse:
    """A meta-path finder that refuses the names it holds (and their submodules)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names

    def find_spec(self, fullname: str, path: object = None, target: object = None) -> None:
        if any(fullname == n or fullname.startswith(n + ".") for n in self.names):
            raise ImportError(f"{fullname} is not imported here", name=fullname)


@contextmanager
def without(*modules: str) -> Iterator[None]:
    """``import`` of each of ``modules`` not imported yet raises ImportError inside the block.

    A finder first on ``sys.meta_path`` rather than a ``None`` in ``sys.modules``: Cython's
    import (pyarrow's) takes a ``None`` found there for the module itself.
    """
    refuse = _Refuse(tuple(m for m in modules if m not in sys.modules))
    sys.meta_path.insert(0, refuse)
    try:
        yield
    finally:
        sys.meta_path.remove(refuse)


#: Whether :func:`arrow_without_pandas` has had pyarrow's shim look (once per process).
_arrow_done = False


def arrow_without_pandas() -> None:
    """Let pyarrow's pandas shim find no pandas on its first look (building any array), and
    look again as soon as pandas is imported.

    Until then arrays are built without pandas, which collector's readers and writers never
    pass. Once something imports pandas, the shim is asked for it (a private attribute of
    pyarrow, ``pyarrow.lib._pandas_api``, whose ``pd`` imports pandas' side of the shim), so
    pandas objects given to pyarrow are recognised again. Before pyarrow is imported this only
    arranges to run when it is (a command refused for its options never imports it). Once per
    process; nothing happens when pandas is imported already, or when pyarrow has no such shim.
    """
    global _arrow_done
    if _arrow_done:
        return
    if "pyarrow" not in sys.modules:
        if not any(isinstance(f, _After) and f.name == "pyarrow" for f in sys.meta_path):
            sys.meta_path.insert(0, _After("pyarrow", arrow_without_pandas))
        return
    _arrow_done = True
    import pyarrow as pa

    shim = getattr(pa.lib, "_pandas_api", None)
    if "pandas" in sys.modules or shim is None:
        return
    with without("pandas"):
        pa.array([0])

    def look_again() -> None:
        try:
            _ = shim.pd  # the property imports pandas' side of the shim
        except ImportError:  # a pandas pyarrow does not support: pyarrow works without it
            pass

    sys.meta_path.insert(0, _After("pandas", look_again))


class _After:
    """A meta-path finder that runs ``then`` once ``name`` has been imported (once)."""

    def __init__(self, name: str, then: Callable[[], object]) -> None:
        self.name, self.then = name, then

    def find_spec(self, fullname: str, path: object = None, target: object = None) -> Any:
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module
        then = self.then

        def exec_then(module: ModuleType) -> None:
            exec_module(module)
            then()

        spec.loader.exec_module = exec_then  # type: ignore[method-assign]
        return spec
