"""``report.json``: the typed result of ``collector validate``, exported as JSON Schema.

A :class:`Report` covers one recording (raw dump, ingested or compiled); a :class:`DatasetReport`
summarises a dataset folder of compiled recordings and links each recording's own report.
Check ids form a closed set: the registry of :mod:`collector.checks` (the schema lists
the ids registered when it is written).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal, Self

from pydantic import BaseModel, ConfigDict, Field, JsonValue, PrivateAttr

REPORT_JSON = "report.json"
REPORT_HTML = "report.html"
#: The dataset page (collector build, collector validate DATASET).
INDEX_HTML = "index.html"

#: ``info`` is advice, not a defect: it never changes the verdict.
Status = Literal["pass", "info", "warn", "fail", "skip"]
Verdict = Literal["pass", "warn", "fail"]
InputKind = Literal["raw_dump", "recording", "compiled"]
Section = Literal["input", "stream", "imu", "ground_truth", "sync"]

STATUS_ORDER: dict[str, int] = {"fail": 0, "warn": 1, "info": 2, "pass": 3, "skip": 4}


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ReportFile(Strict):
    """A report saved as ``report.json`` in its folder."""

    def json_text(self) -> str:
        """The text of ``report.json``."""
        return self.model_dump_json(indent=2) + "\n"

    @classmethod
    def load(cls, path: Path) -> Self:
        return cls.model_validate_json(Path(path).read_text())


class Check(Strict):
    """One quality check: what was measured, against what, and the verdict in one line."""

    id: str = Field(description="A registered check (collector.checks.CHECKS)")
    section: Section
    stream: str | None = Field(None, description="Canonical stream name for per-stream checks")
    status: Status
    value: float | int | str | None = Field(None, description="The measured value")
    threshold: float | None = Field(None, description="The limit the value was judged against")
    unit: str = ""
    message: str = Field(description="One line for a person")
    details: dict[str, JsonValue] = Field(
        default_factory=dict, description="Extra figures, e.g. gap locations [[start_s, len_s]]"
    )

    @property
    def label(self) -> str:
        return f"{self.stream} {self.id}" if self.stream else self.id


class Report(ReportFile):
    """``report.json`` of one recording."""

    format: Literal["collector-validation-report"] = "collector-validation-report"
    format_version: int = 1
    status: Verdict = Field(
        description="fail if any check failed, else warn if any warned (info never counts)"
    )
    recording: str = Field(description="Recording name")
    input_kind: InputKind
    input_path: str = Field(description="Absolute path of the validated input")
    layout: str | None = None
    recipe: str = Field(description="Name of the recipe whose thresholds were applied")
    recipe_sha256: str | None = Field(
        None, description="sha256 of that recipe's JSON (as in info.json and the build stamp)"
    )
    generated_at: str = Field(description="UTC time, ISO 8601")
    tool_version: str
    duration_s: float | None = Field(None, description="IMU span of the input")
    counts: dict[Status, int] = Field(description="Number of checks per status")
    checks: list[Check]
    notes: list[str] = Field(default_factory=list, description="Ingest warnings and remarks")
    figures: list[str] = Field(default_factory=list, description="Figures in report.html")

    def failed(self) -> list[Check]:
        return [c for c in self.checks if c.status == "fail"]

    def warned(self) -> list[Check]:
        return [c for c in self.checks if c.status == "warn"]

    def advised(self) -> list[Check]:
        """Informational notes: advice that is not a defect."""
        return [c for c in self.checks if c.status == "info"]


class RecordingSummary(Strict):
    name: str
    status: Verdict
    report: str = Field(
        description="Path of the recording's report.html, relative to the dataset report"
    )
    duration_s: float | None = None
    failed: list[str] = Field(default_factory=list, description="Labels of failed checks")
    warned: list[str] = Field(default_factory=list, description="Labels of warned checks")


class DatasetReport(ReportFile):
    """``report.json`` of a dataset folder: one row per compiled recording."""

    format: Literal["collector-dataset-report"] = "collector-dataset-report"
    format_version: int = 1
    status: Verdict
    dataset: str = Field(description="Absolute path of the dataset folder")
    generated_at: str
    tool_version: str
    counts: dict[Verdict, int] = Field(description="Number of recordings per status")
    recordings: list[RecordingSummary]
    _reports: list[Report] = PrivateAttr(default_factory=list)  # in memory only

    @property
    def reports(self) -> list[Report]:
        """The full report of each recording (not serialised; read each recording's file)."""
        return self._reports


def status_counts(checks: Sequence[Check]) -> dict[str, int]:
    out = {"pass": 0, "info": 0, "warn": 0, "fail": 0, "skip": 0}
    for c in checks:
        out[c.status] += 1
    return out


def verdict(statuses: Sequence[str]) -> Verdict:
    if "fail" in statuses:
        return "fail"
    if "warn" in statuses:
        return "warn"
    return "pass"
