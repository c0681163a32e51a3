"""Declared contracts of the files we write, as pydantic models.

Each model is exported as JSON Schema into ``schemas/`` (see :mod:`collector.app.schemas`); a test
keeps those files in sync with the models.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Literal, Self

from pydantic import BaseModel, ConfigDict, Field

from collector.core.files import write_text_atomic

TimeUnit = Literal["ns", "us", "ms", "s"]

MANIFEST_NAME = "manifest.json"


class JsonFile(BaseModel):
    """A model stored as one JSON file of a fixed name inside a folder."""

    FILE_NAME: ClassVar[str]

    def save(self, folder: Path) -> Path:
        path = Path(folder) / self.FILE_NAME
        write_text_atomic(path, self.text())
        return path

    def text(self) -> str:
        """The file's content."""
        return self.model_dump_json(indent=2) + "\n"

    @classmethod
    def load(cls, folder: Path) -> Self:
        return cls.model_validate_json((Path(folder) / cls.FILE_NAME).read_text())


class StreamManifest(BaseModel):
    """One canonical stream of an ingested recording."""

    model_config = ConfigDict(extra="forbid")

    file: str = Field(description="Source file, relative to the dump folder")
    parquet: str = Field(description="Canonical Parquet file, relative to the recording folder")
    kind: Literal["vector", "quaternion", "pose"]
    columns: list[str] = Field(description="Value columns after t_ns (quaternions w x y z)")
    unit: str
    rows: int = Field(description="Rows kept")
    input_rows: int = Field(description="Data rows found in the file (comments excluded)")
    dropped: dict[str, int] = Field(
        default_factory=dict,
        description="Rows dropped, by reason: wrong_column_count, unparseable, non_finite, "
        "implausible, bad_norm, bad_timestamp, duplicate, duplicate_timestamp, truncated_line",
    )
    time_unit: TimeUnit = Field(description="Timestamp unit of the input file")
    reordered: int = Field(description="Backward steps in the input, fixed by a stable sort")
    clock_resolution_ns: int = Field(description="Smallest timestamp step the clock resolves")
    coarse_clock: bool = Field(
        description="Clock too coarse for the rate: repeated stamps are real samples"
    )
    timestamps_reconstructed: int = Field(
        description="Samples whose stamp was reconstructed from sample order and local rate"
    )
    start_ns: int
    end_ns: int
    duration_s: float
    rate_hz: float = Field(description="Measured rate: 1 / median sampling interval")
    jitter_ms: float = Field(description="Robust std of the sampling interval, milliseconds")
    longest_gap_s: float
    binary_from_byte: int | None = Field(
        None,
        description="Byte where the file's text gave way to binary bytes (NUL, no text): reading "
        "stopped there; null when the file is text to its end",
    )


class Manifest(JsonFile):
    """``manifest.json`` of an ingested (canonical) recording."""

    FILE_NAME: ClassVar[str] = MANIFEST_NAME
    model_config = ConfigDict(extra="forbid")

    format: Literal["collector-recording"] = "collector-recording"
    format_version: int = 1
    tool_version: str
    name: str = Field(description="Recording name: the dump folder's name")
    source: str = Field(description="Absolute path of the dump folder at ingest time")
    layout: str
    layout_detected: bool = Field(description="False when --layout was given")
    streams: dict[str, StreamManifest]
    ignored_files: list[str] = Field(default_factory=list)
    absent_streams: list[str] = Field(
        default_factory=list, description="Streams of the layout with no usable rows"
    )
    warnings: list[str] = Field(default_factory=list)
