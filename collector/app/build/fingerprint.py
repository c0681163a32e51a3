"""What a recording's outputs depend on: a digest of its input files, and its fingerprint; and
whether the input files are still those that were hashed (:func:`changed_input`)."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from collector.core.errors import IngestError
from collector.io.inputs.base import InputBackend, detect
from collector.model.dataset import PipelineSettings

HASH_CHUNK = 1 << 20


@dataclass(frozen=True)
class FileState:
    """An input file as it was hashed: its ``os.fstat`` before the read, and its content's sha256.

    The change time is the kernel's: no write or ``utime`` leaves it as it was, so a file that
    was modified and then restored (same bytes, same mtime) still shows."""

    size: int
    mtime_ns: int
    ctime_ns: int
    inode: tuple[int, int]  # (st_dev, st_ino): a file replaced by a rename is another file
    sha256: str

    @classmethod
    def of(cls, st: os.stat_result, sha256: str) -> FileState:
        return cls(st.st_size, st.st_mtime_ns, st.st_ctime_ns, (st.st_dev, st.st_ino), sha256)


@dataclass(frozen=True)
class InputDigest:
    """``sha256`` over a dump's inputs (:func:`input_digest`); ``entries`` holds each entry's
    state by relative path (None for a folder), which equality ignores: a digest is of content,
    not of times."""

    sha256: str
    files: int
    bytes: int
    entries: Mapping[str, FileState | None] = field(default_factory=dict, compare=False)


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
    states: dict[str, FileState | None] = {}
    for rel, p in sorted(entries.items()):
        name = rel.encode("utf-8", "surrogateescape")
        if p.is_dir():
            h.update(b"d %d " % len(name) + name + b"\n")
            states[rel] = None
            continue
        if not p.is_file():
            continue
        inner = hashlib.sha256()
        size = 0
        try:
            with p.open("rb") as fh:
                st = os.fstat(fh.fileno())  # before the read: a write during it shows later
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
        states[rel] = FileState.of(st, inner.hexdigest())
        files += 1
        total += size
    return InputDigest(h.hexdigest(), files, total, states)


def changed_input(dump: Path, backend: InputBackend, hashed: InputDigest) -> Path | None:
    """The first entry of ``dump`` that is not as it was when ``hashed`` was taken: changed
    (content, size, times or identity), removed or new; None when every entry is as it was, so
    that whatever read the dump between the two read the bytes that were hashed.

    Cost: a hash of the inputs again (~0.5 s per 300 MB, from the page cache mostly)."""
    dump = Path(dump)
    root = dump if dump.is_dir() else dump.parent
    try:
        now = input_digest(dump, backend)
    except IngestError as exc:  # a file that became unreadable
        return exc.path or dump
    except OSError as exc:  # the dump went away
        return Path(exc.filename) if exc.filename else dump
    before, after = hashed.entries, now.entries
    for rel in sorted(before.keys() | after.keys()):
        if before.get(rel, ...) != after.get(rel, ...):
            return root / rel
    return None if now.sha256 == hashed.sha256 else dump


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
