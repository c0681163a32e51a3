"""``collector validate``: quality checks with reason codes, report.json and report.html.

Use :func:`validate_path` (any input kind) or :func:`evaluate` (in memory, no files).
The names below are imported on first use, so that a submodule (the models of
``report.json``) imports without the checks.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collector.validate.api import detect_kind, evaluate, validate_dataset, validate_path
    from collector.validate.checks import CHECKS
    from collector.validate.models import Check, DatasetReport, Report

#: Each name of the package -> the submodule that defines it.
_EXPORTS = {
    "CHECKS": "collector.validate.checks",
    "Check": "collector.validate.models",
    "DatasetReport": "collector.validate.models",
    "Report": "collector.validate.models",
    "detect_kind": "collector.validate.api",
    "evaluate": "collector.validate.api",
    "validate_dataset": "collector.validate.api",
    "validate_path": "collector.validate.api",
}


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_EXPORTS[name]), name)


__all__ = list(_EXPORTS)
