"""What a recording's outputs depend on: a digest of its input files, and its fingerprint."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from collector.build.models import PipelineSettings
from collector.errors import IngestError
from collector.inputs.base import InputBackend, detect

HASH_CHUNK = 1 << 20


@dataclass(frozen=True)
class InputDigest:
    sha256: str
    files: int
    bytes: int


def input_digest(dump: Path, backend: InputBackend | None = None) -> InputDigest:
    """sha256 over every file the dump's backend reads (relative path, size, content; in
    subfolders too), and for a dump folder its top-level files and subfolder names.

    These are everything the pipeline reads or records (the top-level entries appear in the
    manifest's ignored files). ``backend`` defaults to the detected one. Cost: ~0.5 s per
    300 MB.
    """
    dump = Path(dump)
    backend = backend or detect(dump)
    root = dump if dump.is_dir() else dump.parent
    entries = {p.relative_to(root).as_posix(): p for p in backend.inputs(dump)}
    if dump.is_dir():
        entries.update({p.name: p for p in dump.iterdir()})
    h = hashlib.sha256(b"collector-input-v1\n")
    files = total = 0
    for rel, p in sorted(entries.items()):
        name = rel.encode("utf-8", "surrogateescape")
        if p.is_dir():
            h.update(b"d %d " % len(name) + name + b"\n")
            continue
        if not p.is_file():
            continue
        inner = hashlib.sha256()
        size = 0
        try:
            with p.open("rb") as fh:
                while chunk := fh.read(HASH_CHUNK):
                    inner.update(chunk)
                    size += len(chunk)
        except OSError as exc:
            raise IngestError(
                f"cannot be read ({exc.strerror or exc})",
                path=p,
                hint="check the file's permissions and the disk",
            ) from None
        h.update(b"f %d " % len(name) + name + b" %d " % size + inner.digest() + b"\n")
        files += 1
        total += size
    return InputDigest(h.hexdigest(), files, total)


def fingerprint(name: str, input_sha: str, settings: PipelineSettings, version: str) -> str:
    """What a recording's outputs depend on: its input, its settings, the tool version, its name."""
    payload = json.dumps(
        {
            "name": name,
            "input_sha256": input_sha,
            "settings": settings.model_dump(mode="json"),
            "tool_version": version,
        },
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()
