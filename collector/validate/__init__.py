"""``collector validate``: quality checks with reason codes, report.json and report.html.

Use :func:`validate_path` (any input kind) or :func:`evaluate` (in memory, no files).
"""

from collector.validate.api import detect_kind, evaluate, validate_dataset, validate_path
from collector.validate.models import CHECK_IDS, Check, DatasetReport, Report

__all__ = [
    "CHECK_IDS",
    "Check",
    "DatasetReport",
    "Report",
    "detect_kind",
    "evaluate",
    "validate_dataset",
    "validate_path",
]
