"""The one registry type of the plug-in points: input backends, compiled inputs and formats.

A registry holds the built-ins (``name -> "module:attr"``) and every entry point of its group
in the installed distributions; a plug-in does not replace a built-in of the same name. Only
what is asked for is imported. A plug-in that cannot be loaded (it fails to import, or is not
what the group holds) is skipped with a :class:`PluginWarning` when the registry is listed, so
one broken package never stops the others; asked for by name, it is a one-line
:class:`~collector.core.errors.UsageError` naming the package to fix. With
``COLLECTOR_NO_PLUGINS`` set, only the built-ins are registered.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from importlib import import_module
from importlib.metadata import entry_points
from typing import Any, Generic, TypeVar

from collector.core.errors import UsageError, described

T = TypeVar("T")
#: Set (to anything) in the environment: the built-ins only, no plug-in is looked for (to rule
#: one out, or to describe collector itself).
NO_PLUGINS = "COLLECTOR_NO_PLUGINS"


class PluginWarning(UserWarning):
    """A registered plug-in that cannot be used, skipped."""


class Registry(Generic[T]):
    """``what`` is what the group holds, as messages name it (``"input backend"``);
    ``members``: the attributes a loaded class must have (callables or not); ``make``: the
    object served for a loaded class (an instance, or the class itself)."""

    def __init__(
        self,
        group: str,
        builtin: dict[str, str],
        what: str,
        members: tuple[str, ...],
        make: Callable[[type], T],
        order: Callable[[str], Any] | None = None,
    ) -> None:
        self.group, self.builtin, self.what = group, builtin, what
        self.members, self.make, self.order = members, make, order

    def specs(self) -> dict[str, str]:
        """Name -> ``module:attr``: the built-ins first (in ``order`` when given), nothing
        imported."""
        specs = (
            {}
            if os.environ.get(NO_PLUGINS)
            else {ep.name: ep.value for ep in entry_points(group=self.group)}
        )
        specs.update(self.builtin)
        key = self.order or (lambda n: n not in self.builtin)
        return {name: specs[name] for name in sorted(specs, key=key)}

    def names(self) -> list[str]:
        return list(self.specs())

    def find(self, name: str) -> T | None:
        """The entry ``name`` (only it is imported), ``None`` when none is registered."""
        spec = self.specs().get(name)
        return None if spec is None else self._load(name, spec)

    def all(self) -> dict[str, T]:
        """Every entry that loads, in :meth:`specs` order; the others warn and are skipped."""
        loaded: dict[str, T] = {}
        for name, spec in self.specs().items():
            try:
                loaded[name] = self._load(name, spec)
            except UsageError as exc:
                if name in self.builtin:
                    raise
                warnings.warn(f"skipped: {exc.one_line()}", PluginWarning, stacklevel=2)
        return loaded

    def _load(self, name: str, spec: str) -> T:
        module, _, attr = spec.partition(":")
        hint = f"fix or uninstall the package that declares it in {self.group}"
        try:
            cls: object = getattr(import_module(module), attr, None)
        except Exception as exc:  # a plug-in's own import error: its message, one line
            if name in self.builtin:
                raise
            raise UsageError(
                f"{self.what} {name!r} ({spec}) cannot be imported: {described(exc)}",
                hint=hint,
            ) from None
        usable = isinstance(cls, type) and all(hasattr(cls, m) for m in self.members)
        if not usable or getattr(cls, "name", None) != name:
            article = "an" if self.what[0] in "aeiou" else "a"
            raise UsageError(
                f"{self.what} {name!r} ({spec}) is not {article} {self.what}",
                expected=f"a class named {name!r} with " + ", ".join(self.members),
                hint=hint,
            )
        assert isinstance(cls, type)
        return self.make(cls)
