"""Finding the recordings to build: under RAW_ROOT, or named by a RoNIN-style list file; and
refusing names that cannot be dataset folders."""

from __future__ import annotations

import os
import posixpath
import re
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from collector.app.build.index import LIST_FILES, SUMMARY_TXT, TLIO_LIST_FILES
from collector.core.errors import BuildError
from collector.io.fsutil import shown
from collector.io.inputs.base import looks_like_dump, recording_name, registered
from collector.io.inputs.base import names as layout_names
from collector.io.store import FsspecStore, LocalStore, Store, contains, open_store, redact
from collector.model.dataset import DATASET_JSON

_BAD_NAME = re.compile(r"^$|^[.#]|[,\s]")
#: Names a recording cannot have: the files of the dataset folder (ours and the dataset report).
_RESERVED = {
    DATASET_JSON,
    SUMMARY_TXT,
    *LIST_FILES.values(),
    *TLIO_LIST_FILES.values(),
    "report.json",
    "report.html",
    "index.html",
}


@dataclass(frozen=True)
class Source:
    """One recording to build: where it is and how it was named."""

    name: str  # output name: the dump folder's resolved name (what run_pipeline uses)
    path: str  # as found (relative to the raw root) or as listed
    dump: Path
    list_type: str | None = None
    problem: str | None = None  # set when it cannot be built at all (missing, name clash, ...)
    #: On a remote file system: the dump's URL. ``dump`` is then only its name: the plan and
    #: the worker each copy it to local scratch (:func:`local_copy`) to read it.
    url: str | None = None

    @property
    def shown(self) -> str:
        """Where the dump is, as dataset.json records it (a URL without its secrets)."""
        return redact(self.url) if self.url is not None else shown(self.dump.resolve())


def find_recordings(raw_root: Path, *, exclude: Iterable[Path] = ()) -> list[Path]:
    """Every raw dump of a registered layout under ``raw_root``, sorted: a folder (or tree)
    that a backend recognises, or a single file one recognises (a ULog).

    A dump's own subfolders are not searched; hidden entries and ``exclude`` are skipped;
    symbolic links are followed once (a folder reached twice counts once).
    """
    backends = list(registered().values())
    excluded = {Path(p).resolve() for p in exclude}
    found: list[Path] = []
    seen: set[Path] = set()
    stack = [Path(raw_root)]
    while stack:
        folder = stack.pop()
        real = folder.resolve()
        if real in seen or real in excluded:
            continue
        seen.add(real)
        if looks_like_dump(folder, backends):
            found.append(folder)
            continue
        try:
            children = [p for p in folder.iterdir() if not p.name.startswith(".")]
        except OSError:
            continue
        files = [p for p in children if p.is_file() and p.resolve() not in excluded]
        found += [p for p in files if looks_like_dump(p, backends)]
        stack.extend(sorted((p for p in children if p.is_dir()), reverse=True))
    return sorted(found)


def find_remote_recordings(raw: FsspecStore, *, exclude: Store | None = None) -> list[str]:
    """Every raw dump under the remote folder ``raw``, as paths relative to it, sorted.

    A folder is recognised from a local copy of the files directly inside it (the dump's own
    subfolders are not searched, as on the local file system); a single file is recognised by
    itself. Hidden entries and ``exclude`` (the dataset, when it lies under ``raw``) are skipped.
    """
    backends = list(registered().values())
    skip = None
    if exclude is not None and contains(raw, exclude) and isinstance(exclude, FsspecStore):
        skip = exclude.root[len(raw.root) :].strip("/")
    by_folder: dict[str, list[str]] = {}
    for rel in raw.sizes(""):
        parts = rel.split("/")
        if any(p.startswith(".") for p in parts):
            continue
        folder = "/".join(parts[:-1])
        if skip is not None and (folder == skip or folder.startswith(skip + "/")):
            continue
        by_folder.setdefault(folder, []).append(parts[-1])
    found: list[str] = []
    for folder in sorted(by_folder, key=lambda f: (f.count("/") if f else -1, f)):
        if any(folder == d or folder.startswith(d + "/") for d in found if d):
            continue
        with tempfile.TemporaryDirectory(prefix="collector-probe-") as tmp:
            probe = Path(tmp) / (PurePosixPath(folder).name or "raw")
            probe.mkdir()
            names = by_folder[folder]
            raw.get_files([f"{folder}/{n}" if folder else n for n in names],
                          [probe / n for n in names])  # fmt: skip
            if looks_like_dump(probe, backends):
                found.append(folder)
                continue
            found += [
                f"{folder}/{n}" if folder else n
                for n in by_folder[folder]
                if looks_like_dump(probe / n, backends)
            ]
    return sorted(found)


@contextmanager
def local_copy(source: Source) -> Iterator[Path]:
    """The dump of ``source`` as a local path: itself, or for a remote dump a copy in a
    temporary folder (removed afterwards) under the dump's own name."""
    if source.url is None:
        yield source.dump
        return
    store, rel = split_url(source.url)
    with tempfile.TemporaryDirectory(prefix="collector-dump-") as tmp:
        local = Path(tmp) / PurePosixPath(rel).name
        store.get(rel, local)
        yield local


def split_url(url: str) -> tuple[Store, str]:
    """The store of a dump URL's parent folder, and the dump's name in it."""
    parent, _, name = url.rstrip("/").rpartition("/")
    return open_store(parent, flag="RAW_ROOT"), name


def read_list_file(path: Path) -> list[tuple[str, str | None]]:
    """``(name, type)`` per line of a RoNIN-style list: ``name[,type]``, ``#`` comments."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a BOM is not part of the first name
    except FileNotFoundError:
        raise BuildError("list file not found", path=path, hint="check --list") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BuildError(f"list file cannot be read ({exc})", path=path) from None
    items: list[tuple[str, str | None]] = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, _, kind = line.partition(",")
        kind = kind.strip()
        items.append((name.strip(), kind or None))
    if not items:
        raise BuildError(
            "list file names no recordings",
            path=path,
            expected="one recording folder per line: name[,type]; '#' starts a comment",
        )
    return items


def gather_sources(
    raw: Store, dataset: Store, list_file: Path | None
) -> tuple[list[Source], list[str]]:
    """The recordings to build (found, or listed) and notes for the user (duplicates)."""
    if isinstance(raw, FsspecStore):
        return _gather_remote(raw, dataset, list_file)
    assert isinstance(raw, LocalStore)
    raw_root = raw.root
    excluded = [dataset.root] if isinstance(dataset, LocalStore) else []
    notes: list[str] = []
    sources: list[Source] = []
    if list_file is None:
        for dump in find_recordings(raw_root, exclude=excluded):
            rel = dump.relative_to(raw_root).as_posix()
            sources.append(Source(recording_name(dump), rel or ".", dump))
        if not sources:
            raise BuildError(
                "no recordings found",
                path=raw_root,
                expected="raw dumps of one of the layouts " + ", ".join(layout_names()),
                hint="point RAW_ROOT at the folder of dump folders, or pass --list FILE",
            )
        return sources, notes
    seen: set[str] = set()
    for entry, kind in read_list_file(list_file):
        listed = os.path.normpath(entry)  # w1, w1/ and ./w1 are one folder
        if listed in seen:
            notes.append(f"{list_file}: {entry} listed twice; built once")
            continue
        seen.add(listed)
        dump = raw_root / listed
        if os.path.isabs(listed) or listed.split(os.sep)[0] == os.pardir:
            problem = (
                f"listed in {list_file} but outside RAW_ROOT: {entry} (entries are folders "
                "relative to RAW_ROOT); list it relative to RAW_ROOT, or pick another RAW_ROOT"
            )
            sources.append(Source(Path(listed).name, listed, dump, kind, problem))
        elif not dump.is_dir() and not (dump.is_file() and looks_like_dump(dump)):
            what = "no such folder" if not dump.exists() else "not a folder"
            problem = f"listed in {list_file} but {what}: {dump}"
            sources.append(Source(Path(listed).name, listed, dump, kind, problem))
        else:
            sources.append(Source(recording_name(dump), listed, dump, kind))
    return sources, notes


def _gather_remote(
    raw: FsspecStore, dataset: Store, list_file: Path | None
) -> tuple[list[Source], list[str]]:
    notes: list[str] = []
    if list_file is None:
        found = find_remote_recordings(raw, exclude=dataset)
        if not found:
            raise BuildError(
                f"no recordings found under {raw.shown}",
                expected="raw dumps of one of the layouts " + ", ".join(layout_names()),
                hint="point RAW_ROOT at the folder of dump folders, or pass --list FILE",
            )
        listed: list[tuple[str, str | None]] = [(rel, None) for rel in found]
    else:
        listed = read_list_file(list_file)
    sources: list[Source] = []
    seen: set[str] = set()
    for entry, kind in listed:
        rel = posixpath.normpath(entry).strip("/")
        if rel in seen:
            notes.append(f"{list_file}: {entry} listed twice; built once")
            continue
        seen.add(rel)
        name = PurePosixPath(rel).name
        if "." in name and not raw.is_folder(rel):
            name = PurePosixPath(rel).stem  # a single-file dump is named by its stem
        problem = None
        if rel.split("/")[0] == ".." or posixpath.isabs(entry):
            problem = f"listed in {list_file} but outside RAW_ROOT: {entry}"
        elif list_file is not None and not raw.exists(rel):
            problem = f"listed in {list_file} but not found: {redact(raw.url(rel))}"
        sources.append(Source(name, rel, Path(name), kind, problem, url=raw.url(rel)))
    return sources, notes


def name_problems(sources: list[Source]) -> list[Source]:
    """Mark recordings whose names cannot be outputs: unlistable, clashing, ambiguous."""
    by_name: dict[str, list[Source]] = {}
    for s in sources:
        if s.problem is None:
            by_name.setdefault(s.name, []).append(s)
    out = []
    for s in sources:
        problem = s.problem
        if problem is None and s.url is None and shown(s.dump.resolve()) != str(s.dump.resolve()):
            problem = (
                f"the path {shown(s.dump.resolve())} is not valid UTF-8 (it could not be "
                "recorded in dataset.json or the HDF5 files); rename it"
            )
        if problem is None and _BAD_NAME.search(s.name):
            problem = (
                f"recording name {s.name!r} cannot be a dataset folder listed in RoNIN's list "
                "format (no ',' or whitespace, no leading '#' or '.'); rename the dump folder"
            )
        if problem is None and s.name in _RESERVED:
            problem = f"recording name {s.name!r} is a file of the dataset folder; rename the dump"
        if problem is None and len(by_name[s.name]) > 1:
            others = ", ".join(o.path for o in by_name[s.name] if o is not s)
            problem = (
                f"name clash: {s.path} and {others} are both named {s.name!r}, their outputs "
                "would overwrite each other; rename one"
            )
        if problem is None:
            m = re.fullmatch(r"(.+)_s\d+", s.name)
            if m and m.group(1) in by_name:
                problem = (
                    f"name {s.name!r} is a segment folder name of recording {m.group(1)!r}; "
                    "rename the dump folder"
                )
        if problem != s.problem:  # names as printable text: the entry is written to JSON
            s = Source(shown(s.name), shown(s.path), s.dump, s.list_type, problem, s.url)
        out.append(s)
    return out
