"""What a dataset folder already holds: whose folders are whose, which are up to date (resume),
and the repair of what a killed build left (stale segments, temporary folders)."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path

from collector.core.files import TMP_PREFIX
from collector.io.inputs.base import looks_like_dump
from collector.model.dataset import DATASET_JSON, STAMP_NAME, BuildStamp


def owner(folder: Path) -> str | None:
    """The recording a compiled folder belongs to (from its stamp, else its info.json)."""
    from collector.io.formats.ronin.info import RoninInfo

    for load in (BuildStamp.load, RoninInfo.load):
        try:
            return load(folder).recording
        except (OSError, ValueError):
            continue
    return None


def _candidates(folders: Iterable[str], name: str) -> list[str]:
    """Folder names that may be outputs of recording ``name``: it, or ``<name>_s<k>``."""
    prefix = name + "_s"
    return sorted(
        f for f in folders if f == name or (f.startswith(prefix) and f[len(prefix) :].isdigit())
    )


def owned_outputs(dataset_dir: Path, name: str, folders: Iterable[str] | None = None) -> list[Path]:
    """Folders of ``dataset_dir`` that are outputs of recording ``name`` (any state)."""
    if folders is None:
        folders = [p.name for p in dataset_dir.iterdir() if p.is_dir()]
    return [dataset_dir / f for f in _candidates(folders, name) if owner(dataset_dir / f) == name]


def listing(folder: Path) -> dict[str, int]:
    """Size of every file of a compiled folder but its stamp (what the stamp records)."""
    return {
        p.relative_to(folder).as_posix(): p.stat().st_size
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != STAMP_NAME
    }


def _intact(folder: Path, name: str, fp: str, segments: list[str]) -> bool:
    try:
        stamp = BuildStamp.load(folder)
    except (OSError, ValueError):
        return False
    if (stamp.recording, stamp.folder, stamp.fingerprint, stamp.segments) != (
        name,
        folder.name,
        fp,
        segments,
    ):
        return False
    for rel, size in stamp.files.items():
        try:
            if (folder / rel).stat().st_size != size:
                return False
        except OSError:
            return False
    return True


def up_to_date(dataset_dir: Path, name: str, fp: str, folders: Iterable[str]) -> BuildStamp | None:
    """The stamp of ``name``'s outputs when they are complete and built with fingerprint ``fp``."""
    for folder in _candidates(folders, name):
        try:
            stamp = BuildStamp.load(dataset_dir / folder)
        except (OSError, ValueError):
            continue
        if stamp.recording != name or stamp.fingerprint != fp:
            continue
        if all(_intact(dataset_dir / s, name, fp, stamp.segments) for s in stamp.segments):
            return stamp
        return None
    return None


def remove_stale(dataset_dir: Path, name: str, keep: Sequence[str]) -> None:
    """Remove the folders of recording ``name`` other than ``keep`` (segments it no longer has)."""
    for old in owned_outputs(dataset_dir, name):
        if old.name not in keep:
            shutil.rmtree(old, ignore_errors=True)


def remove_leftovers(dataset_dir: Path) -> int:
    """Remove the temporary items of interrupted builds and runs; how many there were."""
    removed = 0
    for p in dataset_dir.iterdir():
        if p.name.startswith(TMP_PREFIX):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            removed += 1
    return removed


def is_complete(dataset_dir: Path) -> bool:
    """Whether ``dataset_dir`` holds the ``dataset.json`` of a build that ran to its end."""
    try:
        return bool(json.loads((dataset_dir / DATASET_JSON).read_text()).get("complete"))
    except (OSError, ValueError, AttributeError):
        return False


def is_foreign(folder: Path, name: str) -> bool:
    """Whether ``folder`` exists and is not an output of recording ``name``."""
    return os.path.lexists(folder) and (looks_like_dump(folder) or owner(folder) != name)
