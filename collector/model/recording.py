"""The canonical recording: one Parquet file per stream plus ``manifest.json``.

Every stream is int64 ``t_ns`` plus float64 value columns (quaternions w x y z, poses
``px py pz qw qx qy qz``). This is what ingest writes and what every later stage reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from collector.core.errors import RecordingError
from collector.model.manifest import MANIFEST_NAME, Manifest
from collector.model.streams import IMU_REQUIRED


@dataclass
class Stream:
    name: str
    t_ns: np.ndarray  # (N,) int64, strictly increasing
    values: np.ndarray  # (N, C) float64
    columns: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.t_ns)

    def to_table(self, unit: str) -> pa.Table:
        arrays = [pa.array(self.t_ns, pa.int64())]
        arrays += [pa.array(self.values[:, i], pa.float64()) for i in range(self.values.shape[1])]
        table = pa.table(arrays, names=["t_ns", *self.columns])
        return table.replace_schema_metadata({"stream": self.name, "unit": unit})

    @classmethod
    def from_table(cls, name: str, table: pa.Table) -> Stream:
        columns = tuple(c for c in table.column_names if c != "t_ns")
        t_ns = table.column("t_ns").to_numpy().astype(np.int64, copy=False)
        values = np.column_stack([table.column(c).to_numpy() for c in columns])
        return cls(name, t_ns, values.reshape(len(t_ns), len(columns)), columns)


@dataclass
class Recording:
    path: Path
    manifest: Manifest
    streams: dict[str, Stream]

    @property
    def name(self) -> str:
        return self.manifest.name

    def get(self, name: str) -> Stream | None:
        return self.streams.get(name)


def write_stream(folder: Path, stream: Stream, unit: str) -> str:
    file = f"{stream.name}.parquet"
    pq.write_table(stream.to_table(unit), folder / file, compression="snappy", use_dictionary=False)
    return file


def is_recording(folder: Path) -> bool:
    return (folder / MANIFEST_NAME).is_file()


def load_recording(folder: Path, streams: tuple[str, ...] | None = None) -> Recording:
    """Read an ingested recording (all streams, or only ``streams`` when given)."""
    if not folder.is_dir() or not is_recording(folder):
        raise RecordingError(
            "not an ingested recording",
            path=folder,
            expected=f"a folder with {MANIFEST_NAME} written by 'collector ingest'",
            hint="run 'collector ingest DUMP -o FOLDER' first",
        )
    try:
        manifest = Manifest.load(folder)
    except ValueError as exc:
        raise RecordingError(
            f"unreadable {MANIFEST_NAME}: {str(exc).splitlines()[0]}",
            path=folder / MANIFEST_NAME,
            hint="re-run 'collector ingest' with --force",
        ) from None
    missing = [n for n in IMU_REQUIRED if n not in manifest.streams]
    if missing:
        raise RecordingError(
            f"{MANIFEST_NAME} lists no {' and no '.join(missing)} stream",
            path=folder / MANIFEST_NAME,
            expected="the manifest 'collector ingest' wrote",
            hint="re-run 'collector ingest' with --force",
        )
    listed = [info.parquet for info in manifest.streams.values()]
    if not any((folder / name).is_file() for name in listed):
        raise RecordingError(
            f"holds none of the stream files its {MANIFEST_NAME} lists ({', '.join(listed[:2])}"
            f"{', ...' if len(listed) > 2 else ''}): not an ingested recording",
            path=folder,
            expected="the output of 'collector ingest'",
            hint=f"a compiled folder's {MANIFEST_NAME} only records its source: pass the raw "
            "dump to 'collector run', or a folder with data.hdf5 and info.json to validate",
        )
    loaded = {}
    for name, info in manifest.streams.items():
        if streams is not None and name not in streams:
            continue
        file = folder / info.parquet
        try:
            table = pq.read_table(file)
        except (OSError, pa.ArrowException) as exc:
            raise RecordingError(
                f"unreadable stream file: {exc}",
                path=file,
                hint="re-run 'collector ingest' with --force",
            ) from None
        _check_table(table, name, info.columns, file)
        loaded[name] = Stream.from_table(name, table)
    return Recording(folder, manifest, loaded)


def _check_table(table: pa.Table, name: str, columns: list[str], file: Path) -> None:
    """Refuse a stream file that is not the one ingest wrote for ``name`` (tampered, swapped)."""
    meta = table.schema.metadata or {}
    stream = meta.get(b"stream", b"").decode("utf-8", "replace")
    expected = ["t_ns", *columns]
    problem = None
    if table.column_names != expected:
        problem = f"columns {', '.join(table.column_names) or 'none'}"
    elif not pa.types.is_int64(table.schema.field("t_ns").type):
        problem = f"t_ns of type {table.schema.field('t_ns').type}"
    elif not all(pa.types.is_floating(table.schema.field(c).type) for c in columns):
        problem = "value columns that are not floating point"
    elif stream != name:
        problem = f"the data of stream {stream or 'unknown'}"
    if problem is not None:
        raise RecordingError(
            f"stream file of {name} holds {problem}",
            path=file,
            expected=f"columns {', '.join(expected)} of stream {name}",
            hint="re-run 'collector ingest' with --force",
        )
