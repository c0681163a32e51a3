"""Declared contracts of ``collector build``: ``dataset.json`` and the per-folder ``build.json``.

``dataset.json`` (:class:`DatasetIndex`) sits at the top of a dataset folder and says, for every
source recording found, whether it compiled, why not, which folders it produced, its split and
the settings and tool version it was built with. ``build.json`` (:class:`BuildStamp`) sits in
every compiled folder; it is written last, so a folder with a matching stamp is complete, and it
is what makes a rerun skip up-to-date recordings. Both are exported as JSON Schema.
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field

from collector.model.manifest import JsonFile
from collector.model.recipe import Recipe, ResampleSettings

DATASET_JSON = "dataset.json"
STAMP_NAME = "build.json"

Status = Literal["ok", "failed", "skipped", "pending"]
SplitName = Literal["train", "val", "test"]
SPLITS: tuple[SplitName, ...] = ("train", "val", "test")
Verdict = Literal["pass", "warn", "fail"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SegmentEntry(Strict):
    """One compiled folder of a recording."""

    name: str = Field(description="Folder name under the dataset folder: <name> or <name>_s<k>")
    hours: float = Field(description="Length of the segment's grid, hours")
    rows: int


class PipelineSettings(Strict):
    """What a recording was compiled with (part of its fingerprint, with the tool version)."""

    layout: str = Field(description="Layout the dump was read as (detected, or --layout)")
    recipe: str = Field(description="Recipe name; the full recipe is in DatasetIndex.recipes")
    recipe_sha256: str = Field(description="sha256 of the effective recipe's JSON")
    resample: ResampleSettings = Field(description="Effective resample settings (with overrides)")
    formats: list[str]
    validated: bool = Field(description="Whether 'collector validate' ran on each folder")


class RecordingEntry(Strict):
    """One source recording of the dataset."""

    name: str = Field(description="Recording name: the dump folder's name")
    path: str = Field(description="Dump folder, relative to the raw root (as found or listed)")
    source: str = Field(description="Absolute path of the dump folder")
    status: Status = Field(
        description="ok: compiled in this run; skipped: already up to date, not rewritten; "
        "failed: not compiled (see reason); pending: not processed yet (build interrupted)"
    )
    reason: str | None = Field(None, description="Why it failed, in one line")
    error_type: str | None = Field(
        None,
        description="Exception class when the failure was unexpected (a bug: traceback on "
        "stderr); null for bad input",
    )
    list_type: str | None = Field(None, description="Second column of the --list file line")
    layout: str | None = None
    device: str | None = None
    split: SplitName | None = Field(None, description="Split of all its segments; null if failed")
    hours: float = 0.0
    rows: int = 0
    segments: list[SegmentEntry] = Field(default_factory=list)
    dropped_segments: int = 0
    ground_truth_source: str | None = None
    time_offset_s: float | None = Field(None, description="Pose clock minus IMU clock, s")
    time_offset_reliable: bool | None = None
    time_offset_stderr_s: float | None = Field(None, description="Its standard error, s")
    time_drift: float | None = Field(None, description="Applied pose-clock drift, s per s")
    acce_bias: list[float] | None = Field(
        None, description="m/s^2, imu_acce_bias of its first folder; null when not fitted"
    )
    acce_bias_stderr: list[float] | None = None
    validation: Verdict | None = Field(None, description="Worst verdict of the folders' reports")
    validation_failed: list[str] = Field(
        default_factory=list, description="Failed checks, as '<folder>: <check>'"
    )
    warnings: list[str] = Field(default_factory=list, description="Ingest warnings, sync notices")
    input_files: int = 0
    input_bytes: int = 0
    input_sha256: str | None = Field(
        None, description="sha256 over the dump's top-level file names, sizes and contents"
    )
    fingerprint: str | None = Field(
        None, description="sha256 over input_sha256, the settings, the tool version and the name"
    )
    settings: PipelineSettings | None = None
    tool_version: str | None = Field(None, description="Version that compiled the outputs")
    built_at: str | None = Field(None, description="When the outputs were written (UTC, ISO 8601)")
    seconds: float | None = Field(None, description="Wall time of the build in this run")

    @property
    def compiled(self) -> bool:
        return self.status in ("ok", "skipped")


class Totals(Strict):
    recordings: int = 0
    segments: int = 0
    hours: float = 0.0


#: Recordings of a device from which the spread of their biases is computed.
BIAS_SPREAD_MIN_RECORDINGS = 3


class DeviceBias(Strict):
    """Accelerometer biases of one device's recordings (fitted ones only)."""

    recordings: int
    median: list[float] = Field(description="m/s^2, per axis")
    spread: list[float] | None = Field(
        description="m/s^2, per axis: 1.4826 * median absolute deviation; null below "
        f"{BIAS_SPREAD_MIN_RECORDINGS} recordings (not computed: never a measured zero)"
    )
    disagreeing: list[str] = Field(
        default_factory=list,
        description="Recordings whose bias is further than max(0.05 m/s^2, 3 spreads) from "
        "the median on some axis (with 3 or more recordings): a loose phone mount, a "
        "different phone under the same name, or a bad ground truth",
    )


class DatasetSummary(Strict):
    """Compiled recordings only (ok + skipped)."""

    total: Totals
    splits: dict[SplitName, Totals]
    devices: dict[str, Totals]
    layouts: dict[str, Totals]
    acce_bias: dict[str, DeviceBias] = Field(
        default_factory=dict, description="Per device: the accelerometer biases fitted"
    )


class SplitSettings(Strict):
    fractions: dict[SplitName, float]
    seed: int
    method: str = Field(
        description="How a recording is assigned: u = first 8 bytes of sha256('<seed>:<name>') "
        "/ 2**64, cut at the cumulative fractions (train, val, test). Adding recordings never "
        "moves existing ones; all segments of a recording share its split."
    )
    lists: dict[SplitName, str] = Field(description="List file of each split (RoNIN format)")


class DatasetIndex(Strict, JsonFile):
    """``dataset.json`` at the top of a dataset folder written by ``collector build``."""

    FILE_NAME: ClassVar[str] = DATASET_JSON
    format: Literal["collector-dataset"] = "collector-dataset"
    format_version: int = 1
    tool_version: str
    generated_at: str = Field(description="UTC, ISO 8601")
    complete: bool = Field(
        description="False while the build runs (rewritten after every recording) or when it "
        "was interrupted: entries still 'pending' were not processed"
    )
    raw_root: str = Field(description="Absolute path of RAW_ROOT")
    list_file: str | None = Field(None, description="The --list file, when recordings were listed")
    split: SplitSettings
    overrides: dict[str, float] = Field(
        default_factory=dict, description="Command-line resample overrides (--hz, --skip-*)"
    )
    recipes: dict[str, Recipe] = Field(description="Effective recipe of each layout, by name")
    counts: dict[Status, int]
    summary: DatasetSummary
    recordings: list[RecordingEntry]


class BuildStamp(Strict, JsonFile):
    """``build.json`` in each compiled folder; only written once the folder is complete."""

    FILE_NAME: ClassVar[str] = STAMP_NAME
    format: Literal["collector-build-stamp"] = "collector-build-stamp"
    format_version: int = 1
    recording: str
    folder: str = Field(description="Name of the folder holding this stamp")
    fingerprint: str
    segments: list[str] = Field(description="Every folder of the recording, all stamped alike")
    files: dict[str, int] = Field(
        description="Pipeline outputs of this folder (relative path -> bytes) at stamp time"
    )
    entry: RecordingEntry = Field(description="The recording's dataset.json entry when built")
