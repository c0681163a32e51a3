"""What a dataset folder already holds: whose folders are whose, which are up to date (resume),
and the repair of what a killed build left (stale segments, temporary folders)."""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path

from collector.core.files import TMP_PREFIX
from collector.io.inputs.base import looks_like_dump
from collector.io.store import LocalStore, Store
from collector.model.dataset import DATASET_JSON, STAMP_NAME, BuildStamp


def owner(store: Store, folder: str) -> str | None:
    """The recording a compiled folder belongs to (from its stamp, else its info.json)."""
    from collector.io.formats.ronin.info import RoninInfo

    for model in (BuildStamp, RoninInfo):
        try:
            return model.model_validate_json(
                store.read_text(f"{folder}/{model.FILE_NAME}")
            ).recording
        except (OSError, ValueError):
            continue
    return None


def _candidates(folders: Iterable[str], name: str) -> list[str]:
    """Folder names that may be outputs of recording ``name``: it, or ``<name>_s<k>``."""
    prefix = name + "_s"
    return sorted(
        f for f in folders if f == name or (f.startswith(prefix) and f[len(prefix) :].isdigit())
    )


def owned_outputs(store: Store, name: str, folders: Iterable[str] | None = None) -> list[str]:
    """Folders of the dataset that are outputs of recording ``name`` (any state)."""
    if folders is None:
        folders = store.dirs()
    return [f for f in _candidates(folders, name) if owner(store, f) == name]


def listing(folder: Path) -> dict[str, int]:
    """Size of every file of a compiled folder but its stamp (what the stamp records)."""
    sizes = LocalStore(folder).sizes("")
    sizes.pop(STAMP_NAME, None)
    return sizes


def _intact(store: Store, folder: str, name: str, fp: str, segments: list[str]) -> bool:
    try:
        stamp = BuildStamp.model_validate_json(store.read_text(f"{folder}/{STAMP_NAME}"))
        sizes = store.sizes(folder)
    except (OSError, ValueError):
        return False
    if (stamp.recording, stamp.folder, stamp.fingerprint, stamp.segments) != (
        name,
        folder,
        fp,
        segments,
    ):
        return False
    return all(sizes.get(rel) == size for rel, size in stamp.files.items())


def up_to_date(store: Store, name: str, fp: str, folders: Iterable[str]) -> BuildStamp | None:
    """The stamp of ``name``'s outputs when they are complete and built with fingerprint ``fp``."""
    for folder in _candidates(folders, name):
        try:
            stamp = BuildStamp.model_validate_json(store.read_text(f"{folder}/{STAMP_NAME}"))
        except (OSError, ValueError):
            continue
        if stamp.recording != name or stamp.fingerprint != fp:
            continue
        if all(_intact(store, s, name, fp, stamp.segments) for s in stamp.segments):
            return stamp
        return None
    return None


def remove_stale(store: Store, name: str, keep: Sequence[str]) -> None:
    """Remove the folders of recording ``name`` other than ``keep`` (segments it no longer has)."""
    for old in owned_outputs(store, name):
        if old not in keep:
            store.remove(old)


def remove_leftovers(dataset_dir: Path) -> int:
    """Remove the temporary items of interrupted builds and runs; how many there were."""
    store = LocalStore(dataset_dir)
    leftovers = [p.name for p in dataset_dir.iterdir() if p.name.startswith(TMP_PREFIX)]
    for name in leftovers:
        store.remove(name)
    return len(leftovers)


def is_complete(store: Store) -> bool:
    """Whether the dataset holds the ``dataset.json`` of a build that ran to its end."""
    try:
        return bool(json.loads(store.read_text(DATASET_JSON)).get("complete"))
    except (OSError, ValueError, AttributeError):
        return False


def is_foreign(store: Store, folder: str, name: str) -> bool:
    """Whether ``folder`` exists and is not an output of recording ``name`` (a raw dump there
    is never ours)."""
    if not store.exists(folder):
        return False
    if isinstance(store, LocalStore) and looks_like_dump(store.root / folder):
        return True
    return owner(store, folder) != name
