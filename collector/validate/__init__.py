"""``collector validate``: quality checks with reason codes, report.json and report.html.

Use :func:`validate_path` (any input kind) or :func:`evaluate` (in memory, no files).
"""

from collector.validate.api import detect_kind, evaluate, validate_dataset, validate_path
from collector.validate.checks import CHECKS
from collector.validate.models import Check, DatasetReport, Report

__all__ = [
    "CHECKS",
    "Check",
    "DatasetReport",
    "Report",
    "detect_kind",
    "evaluate",
    "validate_dataset",
    "validate_path",
]
