"""``collector ingest``: a raw phone dump in, a canonical recording out.

:func:`read_dump` parses a dump into memory (used by ``collector run`` directly);
:func:`ingest` also writes it as a canonical recording folder, atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

from collector.core.errors import CollectorError, IngestError, described
from collector.core.files import check_path, require_utf8
from collector.io.fsutil import atomic_dir, check_not_input, check_output
from collector.io.inputs.base import BUILTIN, detect, get_backend, looks_like_dump
from collector.model.manifest import MANIFEST_NAME
from collector.model.recording import Recording, write_stream


def check_dump(dump: Path) -> None:
    """Refuse a dump path that is missing, unreadable or an empty folder (before detection)."""
    require_utf8(dump.resolve(), "dump")
    if not dump.exists():
        raise IngestError("no such file or folder", path=dump, expected="a raw dump")
    if not dump.is_dir():
        if not dump.is_file():
            raise IngestError("not a file or folder", path=dump, expected="a raw dump")
        return  # a single-file dump (a ULog): its backend reads it, detection names it
    try:
        empty = not any(dump.iterdir())
    except OSError as exc:
        raise IngestError(
            f"cannot be read ({exc.strerror or exc})",
            path=dump,
            hint="check the folder's permissions",
        ) from None
    if empty:
        raise IngestError(
            "empty folder", path=dump, expected="a raw dump folder holding acce.txt, gyro.txt, ..."
        )


def read_dump(dump: Path, layout: str = "auto") -> Recording:
    """Parse the raw dump ``dump`` into memory with the backend of ``layout`` (``auto``:
    detected); the manifest's ``parquet`` names are planned."""
    dump = Path(dump)
    check_dump(dump)
    if layout == "auto":
        backend = detect(dump)
    else:
        backend = get_backend(layout, dump)
        if dump.is_file() and not backend.can_open(dump):
            raise IngestError(
                f"layout {layout} does not read a single file",
                path=dump,
                expected="a raw dump folder",
                hint="pass the dump's folder, or another --layout",
            )
    try:
        rec = backend.open(dump)
    except CollectorError:
        raise
    except Exception as exc:  # a plug-in's failure on its input: one line; ours is a bug
        if backend.name in BUILTIN:
            raise
        raise IngestError(
            f"the {backend.name} input backend (a plug-in) cannot read it: {described(exc)}",
            path=dump,
            hint="check the recording's files, or report it to the plug-in's author",
        ) from None
    rec.manifest.layout_detected = layout == "auto"
    return rec


def ingest(dump: Path, out: Path, *, layout: str = "auto", force: bool = False) -> Recording:
    """Ingest ``dump`` into the canonical recording folder ``out``.

    ``out`` may not be, hold or sit inside the dump; ``force`` replaces only an ingested
    recording (checked before any work).
    """
    dump, out = Path(dump), Path(out)
    check_path(dump, "DUMP")
    check_path(out, "-o")
    check_dump(dump)
    check_not_input(dump, replaced=[out])
    check_output(out, force=force, ours=is_ingested_recording)
    rec = read_dump(dump, layout)
    with atomic_dir(out, force=force, ours=is_ingested_recording) as tmp:
        write_recording_files(rec, tmp)
    return Recording(out, rec.manifest, rec.streams)


def is_ingested_recording(folder: Path) -> bool:
    """Whether ``folder`` holds a recording written by ``collector ingest`` (and no raw dump)."""
    try:
        fmt = json.loads((folder / MANIFEST_NAME).read_text()).get("format")
    except (OSError, ValueError, AttributeError):
        return False
    return fmt == "collector-recording" and not looks_like_dump(folder)


def write_recording_files(rec: Recording, folder: Path) -> None:
    for name, stream in rec.streams.items():
        write_stream(folder, stream, rec.manifest.streams[name].unit)
    rec.manifest.save(folder)
