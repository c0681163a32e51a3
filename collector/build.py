"""``collector build``: every recording under a raw root -> one dataset folder, in parallel.

:func:`build_dataset` finds the dumps under RAW_ROOT (or reads a RoNIN-style list file), runs the
``collector run`` pipeline (and ``collector validate``) on each in worker processes, and writes

* ``DATASET_DIR/<name>/`` or ``<name>_s<k>/`` per recording, each with a ``build.json`` stamp;
* ``dataset.json`` (:class:`~collector.build_models.DatasetIndex`): one entry per recording with
  its status (ok / failed / skipped), reason, hours, segments, split, settings and tool version;
* ``list_train.txt``, ``list_val.txt``, ``list_test.txt``: compiled folder names, one per line
  (RoNIN's list format), split by source recording;
* ``dataset_summary.txt``: hours per split, device and layout.

Resume: a recording is skipped when each of its folders holds a ``build.json`` whose fingerprint
(sha256 over the input files' names, sizes and contents, the effective recipe, the formats and
the tool version) matches, whose segment list names exactly the folders present, and whose
recorded output files are all there. ``build.json`` is written only after the folders are in
place and validated, so a stamp implies complete outputs.

Crash safety: a recording is compiled into a private staging folder (``fsutil.TMP_PREFIX``)
inside DATASET_DIR, each complete folder is renamed into place, validated, stamped; stale folders
of the recording are removed last. A kill leaves only complete folders (possibly an unstamped or
partial set, which the next run rebuilds) and temporary folders, which the next run removes.
``dataset.json`` and the lists are rewritten atomically after every recording. An advisory lock
(``.collector-build.lock``, held by the build and its workers) keeps two builds apart.

Failure isolation: a recording that fails is recorded with its reason and the rest go on; a
worker process that dies (out of memory, a crash in native code) is replaced, and the recordings
it may have taken down are retried one at a time, so only the culprit is marked failed.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import re
import select
import shutil
import signal
import threading
import time
import traceback
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from multiprocessing.context import BaseContext
from pathlib import Path

from collector import __version__
from collector.build_models import (
    DATASET_JSON,
    SPLITS,
    STAMP_NAME,
    BuildStamp,
    DatasetIndex,
    DatasetSummary,
    DeviceBias,
    PipelineSettings,
    RecordingEntry,
    SegmentEntry,
    SplitName,
    SplitSettings,
    Status,
    Totals,
)
from collector.errors import BuildError, CollectorError, IngestError, SyncError, UsageError
from collector.fsutil import (
    TMP_PREFIX,
    output_error,
    replace_dir,
    require_utf8,
    shown,
    temporary_folder,
    write_text_temporary,
)
from collector.inputs.base import (
    InputBackend,
    detect,
    get_backend,
    looks_like_dump,
    recording_name,
    registered,
)
from collector.inputs.base import names as layout_names
from collector.options import JobOptions
from collector.progress import REDRAW_S, Progress
from collector.recipe import Recipe

DEFAULT_SPLIT = (0.8, 0.1, 0.1)
LIST_FILES: dict[SplitName, str] = {
    "train": "list_train.txt",
    "val": "list_val.txt",
    "test": "list_test.txt",
}
#: TLIO's names for the same lists, written beside RoNIN's when a recording has format tlio.
TLIO_LIST_FILES: dict[SplitName, str] = {
    "train": "train_list.txt",
    "val": "val_list.txt",
    "test": "test_list.txt",
}
SUMMARY_TXT = "dataset_summary.txt"
LOCK_NAME = ".collector-build.lock"
SPLIT_SUM_TOLERANCE = 1e-6
HASH_CHUNK = 1 << 20
#: Modules the forkserver imports once, so that each worker starts without paying for them
#: (about 1.5 s per worker otherwise); a name that fails to import is skipped.
WORKER_PRELOAD = ["collector.build", "collector.pipeline", "h5py"]
VALIDATE_PRELOAD = ["collector.validate.api", "collector.validate.report"]
#: Seconds given to running workers to finish after Ctrl-C before they are interrupted too.
INTERRUPT_GRACE_S = 2.0
#: Seconds a build waits for the workers of a killed build to notice and release the lock.
STALE_LOCK_WAIT_S = 10.0
SPLIT_METHOD = (
    "u = int(sha256(f'{seed}:{name}')[:8]) / 2**64; train if u < f_train, val if u < f_train + "
    "f_val, else test"
)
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


# --- results -----------------------------------------------------------------------------------


@dataclass
class BuildResult:
    """What :func:`build_dataset` did; ``index`` is what ``dataset.json`` holds."""

    dataset_dir: Path
    index: DatasetIndex

    @property
    def entries(self) -> list[RecordingEntry]:
        return self.index.recordings

    def with_status(self, *statuses: Status) -> list[RecordingEntry]:
        return [e for e in self.entries if e.status in statuses]

    @property
    def failed(self) -> list[RecordingEntry]:
        return self.with_status("failed")

    @property
    def compiled(self) -> list[RecordingEntry]:
        return self.with_status("ok", "skipped")

    @property
    def validation_failed(self) -> list[RecordingEntry]:
        return [e for e in self.compiled if e.validation == "fail"]

    @property
    def exit_code(self) -> int:
        """1 when a recording failed to build or its outputs failed validation, else 0."""
        return 1 if self.failed or self.validation_failed else 0

    def summary(self) -> str:
        page = self.dataset_dir / "index.html"
        return summary_text(self.index, self.dataset_dir) + (
            f"\ndataset page: {page}" if page.is_file() else ""
        )


# --- finding recordings ------------------------------------------------------------------------


@dataclass(frozen=True)
class Source:
    """One recording to build: where it is and how it was named."""

    name: str  # output name: the dump folder's resolved name (what run_pipeline uses)
    path: str  # as found (relative to the raw root) or as listed
    dump: Path
    list_type: str | None = None
    problem: str | None = None  # set when it cannot be built at all (missing, name clash, ...)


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


def _sources(
    raw_root: Path, dataset_dir: Path, list_file: Path | None
) -> tuple[list[Source], list[str]]:
    notes: list[str] = []
    sources: list[Source] = []
    if list_file is None:
        for dump in find_recordings(raw_root, exclude=[dataset_dir]):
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


def _name_problems(sources: list[Source]) -> list[Source]:
    """Mark recordings whose names cannot be outputs: unlistable, clashing, ambiguous."""
    by_name: dict[str, list[Source]] = {}
    for s in sources:
        if s.problem is None:
            by_name.setdefault(s.name, []).append(s)
    out = []
    for s in sources:
        problem = s.problem
        if problem is None and shown(s.dump.resolve()) != str(s.dump.resolve()):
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
            s = Source(shown(s.name), shown(s.path), s.dump, s.list_type, problem)
        out.append(s)
    return out


# --- fingerprints ------------------------------------------------------------------------------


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


# --- splits ------------------------------------------------------------------------------------


def parse_split(text: str) -> tuple[float, float, float]:
    """``"0.8,0.1,0.1"`` -> fractions of train, val, test (non-negative, summing to 1)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    return check_split(values, shown=text)


def check_split(values: Sequence[float], *, shown: str | None = None) -> tuple[float, float, float]:
    shown = shown if shown is not None else ",".join(f"{v:g}" for v in values)
    if (
        len(values) != 3
        or any(not (v >= 0.0) for v in values)  # also rejects NaN
        or abs(sum(values) - 1.0) > SPLIT_SUM_TOLERANCE
    ):
        raise UsageError(
            f"--split {shown!r} is not three fractions",
            expected="train,val,test fractions >= 0 summing to 1, e.g. 0.8,0.1,0.1",
            hint="check --split",
        )
    return (float(values[0]), float(values[1]), float(values[2]))


def assign_split(name: str, seed: int, fractions: Sequence[float]) -> SplitName:
    """The split of recording ``name``: depends on nothing but the seed, the name and the cuts."""
    digest = hashlib.sha256(f"{seed}:{name}".encode()).digest()
    u = int.from_bytes(digest[:8], "big") / 2.0**64
    cumulative = 0.0
    for split, frac in zip(SPLITS, fractions, strict=True):
        cumulative += frac
        if u < cumulative:
            return split
    return [s for s, f in zip(SPLITS, fractions, strict=True) if f > 0][-1]  # rounding at 1


# --- existing outputs --------------------------------------------------------------------------


def _owner(folder: Path) -> str | None:
    """The recording a compiled folder belongs to (from its stamp, else its info.json)."""
    from collector.writers.ronin.info import RoninInfo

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
    return [dataset_dir / f for f in _candidates(folders, name) if _owner(dataset_dir / f) == name]


def _listing(folder: Path) -> dict[str, int]:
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


def _remove_stale(dataset_dir: Path, name: str, keep: Sequence[str]) -> None:
    for old in owned_outputs(dataset_dir, name):
        if old.name not in keep:
            shutil.rmtree(old, ignore_errors=True)


# --- the worker --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Task:
    source: Source
    dataset_dir: str
    options: JobOptions  # the build's, with the recording's layout and effective recipe
    base: RecordingEntry  # the pending entry: name, paths, input digest, fingerprint, settings


@dataclass(frozen=True)
class _Outcome:
    entry: RecordingEntry
    traceback: str | None = None


_worker_lock_fd: int | None = None
#: In a worker: whether it is building a recording (Ctrl-C then interrupts the build of it).
_worker_busy = False


def _init_worker(lock_path: str, threads: int, build_pid: int) -> None:
    """Hold the dataset lock shared (a later build waits for us), size the thread pools, exit
    with the build process, and make Ctrl-C between recordings a quiet exit."""
    global _worker_lock_fd
    signal.signal(signal.SIGINT, _on_worker_interrupt)
    _exit_with(build_pid)
    try:
        import pyarrow

        pyarrow.set_cpu_count(threads)
    except ImportError:  # pragma: no cover - pyarrow is a dependency
        pass
    try:
        import fcntl

        _worker_lock_fd = os.open(lock_path, os.O_RDONLY)
        fcntl.flock(_worker_lock_fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except (ImportError, OSError):
        pass


def _on_worker_interrupt(signum: int, frame: object) -> None:
    if _worker_busy:
        raise KeyboardInterrupt  # build_recording cleans its staging folder up
    os._exit(128 + signum)  # idle or starting up: nothing to clean, no traceback to print


def _exit_with(build_pid: int) -> None:
    """End this worker as soon as the build process is gone (killed, out of memory).

    Otherwise it would block forever on the pool's pipes, which it holds open itself, keeping
    the dataset lock. multiprocessing's parent sentinel and PR_SET_PDEATHSIG both watch the
    forkserver, which outlives the build, so the worker watches the build's pid: through a
    pidfd (the kernel's notice of its exit, immune to pid reuse) where there is one, else by
    polling.
    """
    try:
        pidfd: int | None = os.pidfd_open(build_pid)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):  # pragma: no cover - not Linux >= 5.3
        pidfd = None

    def watch() -> None:
        if pidfd is not None:
            select.select([pidfd], [], [])
        else:  # pragma: no cover
            while _alive(build_pid):
                time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="collector-watch-build", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # exists, owned by someone else
    return True


def build_recording(task: _Task) -> _Outcome:
    """Compile one recording into place (runs in a worker process; never raises for bad data)."""
    global _worker_busy
    _worker_busy = True
    t0 = time.perf_counter()
    dataset_dir = Path(task.dataset_dir)
    try:
        with temporary_folder(dataset_dir, f"{TMP_PREFIX}build-{task.source.name}-") as staging:
            entry = _compile_into_place(task, staging)
        return _Outcome(entry.model_copy(update={"seconds": round(time.perf_counter() - t0, 3)}))
    except CollectorError as exc:
        return _Outcome(_failed(task.base, exc.one_line()))
    except OSError as exc:  # the dataset folder cannot be written (disk full, permissions)
        where = shown(exc.filename or dataset_dir)
        return _Outcome(_failed(task.base, f"{where}: cannot be written ({exc.strerror or exc})"))
    except Exception as exc:  # a bug: keep the traceback for stderr, go on with the others
        reason = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        return _Outcome(
            _failed(task.base, reason, error_type=type(exc).__name__),
            traceback=f"collector build: unexpected error in {task.source.name}:\n"
            + traceback.format_exc(),
        )
    finally:
        _worker_busy = False


def _compile_into_place(task: _Task, staging: Path) -> RecordingEntry:
    from collector.pipeline import PipelineResult, run_job
    from collector.writers.ronin.info import RoninInfo

    name = task.source.name
    dataset_dir = Path(task.dataset_dir)
    infos: list[RoninInfo] = []
    files: dict[str, dict[str, int]] = {}

    def place(result: PipelineResult) -> list[Path]:
        """Move the staged folders into the dataset (validation then runs on them there)."""
        if result.ground_truth_source and not result.time_offset_reliable:
            why = next((w for w in result.warnings if w.startswith("clock offset not")), "")
            raise SyncError(
                why or "clock offset not estimated reliably",
                path=task.source.dump,
                hint="pass --time-offset S when the clocks are known",
            )
        for n in result.names:
            target = dataset_dir / n
            if not target.exists():
                continue
            if looks_like_dump(target):
                raise BuildError(
                    "output folder would replace a raw dump",
                    path=target,
                    hint="choose another -o; inputs are never overwritten",
                )
            if _owner(target) != name:  # --force replaces only our own outputs
                raise BuildError(
                    f"output folder exists and is not a compiled recording of {name}",
                    path=target,
                    hint="move it away, or choose another -o",
                )
        infos.extend(RoninInfo.load(staging / n) for n in result.names)
        files.update({n: _listing(staging / n) for n in result.names})
        for n in result.names:
            replace_dir(staging / n, dataset_dir / n)
        return [dataset_dir / n for n in result.names]

    job = run_job(task.source.dump, staging, task.options, place=place)
    result = job.pipeline
    names = list(result.names)
    failed_checks = [
        f"{folder.name}: {c.label}" for folder, report in job.validated() for c in report.failed()
    ]
    entry = task.base.model_copy(
        update={
            "status": "ok",
            "device": infos[0].device if infos else None,
            "hours": result.hours,
            "rows": result.rows,
            "segments": [
                SegmentEntry(name=n, hours=i.length / 3600.0, rows=i.rows)
                for n, i in zip(names, infos, strict=True)
            ],
            "dropped_segments": result.dropped_segments,
            "ground_truth_source": result.ground_truth_source,
            "time_offset_s": result.time_offset_s if result.ground_truth_source else None,
            "time_offset_reliable": (
                result.time_offset_reliable if result.ground_truth_source else None
            ),
            "time_offset_stderr_s": infos[0].imu_time_offset_stderr if infos else None,
            "time_drift": infos[0].imu_time_drift if infos else None,
            "acce_bias": (
                infos[0].imu_acce_bias if infos and infos[0].imu_acce_bias_stderr else None
            ),
            "acce_bias_stderr": infos[0].imu_acce_bias_stderr if infos else None,
            "validation": job.verdict,
            "validation_failed": failed_checks,
            "warnings": list(result.warnings),
            "built_at": _now(),
        }
    )
    fp = task.base.fingerprint
    assert fp is not None
    for n in names:  # the stamps go last: a stamped folder is complete
        stamp = BuildStamp(
            recording=name, folder=n, fingerprint=fp, segments=names, files=files[n], entry=entry
        )
        stamp.save(dataset_dir / n)
    _remove_stale(dataset_dir, name, names)
    return entry


def _failed(base: RecordingEntry, reason: str, *, error_type: str | None = None) -> RecordingEntry:
    return base.model_copy(update={"status": "failed", "reason": reason, "error_type": error_type})


# --- the build ---------------------------------------------------------------------------------


@dataclass
class _Plan:
    entries: dict[str, RecordingEntry] = field(default_factory=dict)  # by source path
    tasks: list[_Task] = field(default_factory=list)
    recipes: dict[str, Recipe] = field(default_factory=dict)


def build_dataset(
    raw_root: Path,
    dataset_dir: Path,
    options: JobOptions | None = None,
    *,
    workers: int | None = None,
    list_file: Path | None = None,
    split: Sequence[float] = DEFAULT_SPLIT,
    seed: int = 0,
    progress: Progress | None = None,
) -> BuildResult:
    """Build (or bring up to date) the dataset ``dataset_dir`` from the dumps under ``raw_root``.

    Every recording runs the job of ``collector run`` with ``options`` (its layout, recipe,
    overrides, formats, validation). ``workers`` processes compile recordings in parallel
    (default: the usable cores). Recordings already built with the same input, settings and
    tool version are skipped unless ``options.force``.
    Bad recordings are recorded as failed and never stop the others; bad arguments (a missing
    RAW_ROOT, an unreadable list file, a bad split) raise before any work. Ctrl-C stops the
    build cleanly (``dataset.json`` says ``complete: false``) and re-raises KeyboardInterrupt.
    """
    progress = progress or Progress()
    options = options or JobOptions()
    raw_root, dataset_dir = Path(raw_root), Path(dataset_dir)
    fractions = check_split(split)
    if workers is not None and workers < 1:
        raise UsageError(f"--workers {workers}: need at least 1", hint="check --workers")
    n_workers = workers or usable_cores()
    if not raw_root.exists():
        raise BuildError("no such folder", path=raw_root, expected="RAW_ROOT, a folder of dumps")
    if not raw_root.is_dir():
        raise BuildError("not a folder", path=raw_root, expected="RAW_ROOT, a folder of dumps")
    if dataset_dir.exists() and not dataset_dir.is_dir():
        raise BuildError("not a folder", path=dataset_dir, expected="a dataset folder for -o")
    if dataset_dir.resolve() == raw_root.resolve():
        raise BuildError(
            "the dataset folder is RAW_ROOT itself",
            path=dataset_dir,
            hint="choose another -o; inputs are never written to",
        )
    require_utf8(dataset_dir.resolve(), "dataset folder")
    for folder in [dataset_dir.resolve(), *dataset_dir.resolve().parents]:
        if looks_like_dump(folder):
            raise BuildError(
                f"the dataset folder is inside the raw dump {shown(folder)}",
                path=dataset_dir,
                hint="choose an -o outside every dump; inputs are never written to",
            )
    if not _complete(dataset_dir):  # likely work: the server imports while we hash the inputs
        _start_worker_server(options.validation)
    recipes = {name: options.effective_recipe(name) for name in layout_names()}
    sources, notes = _sources(raw_root, dataset_dir, None if list_file is None else Path(list_file))

    lock = _DatasetLock(dataset_dir)
    try:
        dataset_dir.mkdir(parents=True, exist_ok=True)
        lock.acquire()
    except OSError as exc:
        raise output_error(exc, dataset_dir) from None
    try:
        removed = _remove_leftovers(dataset_dir)
        if removed:
            notes.append(f"removed {removed} temporary item(s) left by an interrupted build")
        lock.share()
        for note in notes:
            progress.message(note)
        plan = _plan(sources, dataset_dir, recipes, options, n_workers, progress)
        index_args = {
            "raw_root": str(raw_root.resolve()),
            "list_file": None if list_file is None else str(Path(list_file).resolve()),
            "split": SplitSettings(
                fractions=dict(zip(SPLITS, fractions, strict=True)),
                seed=seed,
                method=SPLIT_METHOD,
                lists=dict(LIST_FILES),
            ),
            "overrides": options.overrides(),
        }

        def save(complete: bool) -> DatasetIndex:
            index = _index(plan, fractions, seed, complete, index_args)
            write_index(dataset_dir, index)
            return index

        progress.begin(len(plan.entries), len(plan.tasks))
        for entry in plan.entries.values():
            if entry.status != "pending":
                progress.finished(entry)
        save(False)
        try:
            _run_tasks(plan, dataset_dir, n_workers, lock.path, progress, lambda: save(False))
        except KeyboardInterrupt:
            save(False)
            progress.end()
            raise
        index = save(True)
        _write_page(dataset_dir, index, progress)
        progress.end()
    finally:
        lock.release()
    return BuildResult(dataset_dir, index)


def _write_page(dataset_dir: Path, index: DatasetIndex, progress: Progress) -> None:
    """``index.html`` from dataset.json and the folders' reports (no check is re-run)."""
    from collector.validate.dataset_page import write_dataset_page

    try:
        write_dataset_page(
            dataset_dir, index, generated_at=index.generated_at, tool_version=index.tool_version
        )
    except OSError as exc:  # the dataset itself is complete: say so, keep going
        progress.message(f"index.html not written: {exc.strerror or exc}")


def usable_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _plan(
    sources: list[Source],
    dataset_dir: Path,
    recipes: dict[str, Recipe],
    options: JobOptions,
    n_workers: int,
    progress: Progress,
) -> _Plan:
    from concurrent.futures import ThreadPoolExecutor

    plan = _Plan()
    sources = _name_problems(sources)
    buildable = [s for s in sources if s.problem is None]
    if len(buildable) > 1:
        progress.message(f"checking {len(buildable)} recordings (hashing their inputs)")
    with ThreadPoolExecutor(max_workers=max(2, n_workers)) as pool:  # hashlib releases the GIL
        found = pool.map(lambda s: _inspect(s, options.layout), buildable)
        inspected = dict(zip([s.path for s in buildable], found, strict=True))
    first_with: dict[str, Source] = {}
    folders = [p.name for p in dataset_dir.iterdir() if p.is_dir()]
    for s in sources:
        base = RecordingEntry(
            name=s.name,
            path=s.path,
            source=shown(s.dump.resolve()),
            status="pending",
            list_type=s.list_type,
            tool_version=__version__,
        )
        if s.problem is not None:
            plan.entries[s.path] = _failed(base, s.problem)
            continue
        digest, layout, problem = inspected[s.path]
        if digest is None or layout is None:
            plan.entries[s.path] = _failed(base, problem or "cannot be read")
            continue
        base = base.model_copy(
            update={
                "input_files": digest.files,
                "input_bytes": digest.bytes,
                "input_sha256": digest.sha256,
            }
        )
        twin = first_with.setdefault(digest.sha256, s)
        if twin is not s:
            plan.entries[s.path] = _failed(
                base,
                f"same input files as recording {twin.name} ({twin.path}): one walk under two "
                "names would leak across splits; remove one",
            )
            continue
        recipe = recipes[layout]
        plan.recipes[layout] = recipe
        settings = PipelineSettings(
            layout=layout,
            recipe=recipe.name,
            recipe_sha256=recipe.sha256(),
            resample=recipe.resample,
            formats=list(options.formats),
            validated=options.validation,
        )
        fp = fingerprint(s.name, digest.sha256, settings, __version__)
        base = base.model_copy(update={"layout": layout, "settings": settings, "fingerprint": fp})
        stamp = None if options.force else up_to_date(dataset_dir, s.name, fp, folders)
        if stamp is not None:
            _remove_stale(dataset_dir, s.name, stamp.segments)  # repairs a killed cleanup
            plan.entries[s.path] = stamp.entry.model_copy(
                update={
                    "status": "skipped",
                    "path": s.path,
                    "source": base.source,
                    "list_type": s.list_type,
                    "seconds": None,
                }
            )
            continue
        if _exact_is_foreign(dataset_dir / s.name, s.name):  # even with --force
            plan.entries[s.path] = _failed(
                base,
                f"{dataset_dir / s.name} exists and is not a compiled recording of {s.name} "
                "(--force replaces only collector's own outputs); move it away",
            )
            continue
        plan.entries[s.path] = base
        task_options = options.model_copy(update={"layout": layout, "recipe": recipe})
        plan.tasks.append(_Task(s, str(dataset_dir), task_options, base))
    return plan


def _inspect(
    source: Source, layout: str = "auto"
) -> tuple[InputDigest | None, str | None, str | None]:
    """Input digest and layout of a dump, or why it cannot be built (never raises for bad data).

    ``layout`` other than ``auto`` is taken as given (``--layout``).
    """
    try:
        backend = detect(source.dump) if layout == "auto" else get_backend(layout, source.dump)
        digest = input_digest(source.dump, backend)
        layout = backend.name
    except CollectorError as exc:
        return None, None, exc.one_line()
    except OSError as exc:
        return None, None, f"{exc.filename or source.dump}: cannot be read ({exc.strerror or exc})"
    return digest, layout, None


def _exact_is_foreign(folder: Path, name: str) -> bool:
    return os.path.lexists(folder) and (looks_like_dump(folder) or _owner(folder) != name)


def _run_tasks(
    plan: _Plan,
    dataset_dir: Path,
    n_workers: int,
    lock_path: Path,
    progress: Progress,
    checkpoint: Callable[[], object],
) -> None:
    """Run the tasks in a process pool, at most ``n_workers`` in flight, biggest first."""
    if not plan.tasks:
        return
    n_workers = min(n_workers, len(plan.tasks))
    threads = max(1, usable_cores() // n_workers)
    queue = deque(sorted(plan.tasks, key=lambda t: (-(t.base.input_bytes), t.source.path)))
    suspects: deque[_Task] = deque()  # in flight when a worker died: retried one at a time
    running: dict[Future[_Outcome], tuple[_Task, float, bool]] = {}
    pool: ProcessPoolExecutor | None = None
    broken = False

    def finish(entry: RecordingEntry) -> None:
        plan.entries[entry.path] = entry
        progress.finished(entry)
        checkpoint()

    def submit(task: _Task, alone: bool) -> bool:
        assert pool is not None
        try:
            with _ctrl_c_deferred():  # a worker it starts is then known to _interrupt
                fut = pool.submit(build_recording, task)
        except BrokenProcessPool:  # a worker died since the last wait
            return False
        running[fut] = (task, time.monotonic(), alone)
        progress.started(task.source.name)
        return True

    try:
        while queue or suspects or running:
            if broken and not running:  # every worker of the broken pool is gone now
                assert pool is not None
                pool.shutdown(wait=True)
                pool, broken = None, False
                _remove_leftovers(dataset_dir)  # staging folders of the workers that died
            if pool is None:
                pool = _new_pool(n_workers, lock_path, threads, plan.tasks[0].options.validation)
            if not broken and suspects:
                if not running:  # a suspect runs alone: if its worker dies, it is the culprit
                    if submit(suspects[0], True):
                        suspects.popleft()
                    else:
                        broken = True
            elif not broken:
                while queue and len(running) < n_workers:
                    if not submit(queue[0], False):
                        broken = True
                        break
                    queue.popleft()
            done, _ = wait(running, timeout=REDRAW_S, return_when=FIRST_COMPLETED)
            for fut in done:
                task, _start, alone = running.pop(fut)
                try:
                    outcome = fut.result()
                except BrokenProcessPool:
                    broken = True
                    if alone:
                        finish(
                            _failed(
                                task.base,
                                "the worker process died while building it "
                                "(killed, out of memory, or a crash in native code)",
                            )
                        )
                    else:
                        suspects.append(task)
                    continue
                if outcome.traceback:
                    progress.message(outcome.traceback)
                finish(outcome.entry)
            progress.tick({t.source.name: start for t, start, _ in running.values()})
    except KeyboardInterrupt:
        if pool is not None:
            _interrupt(pool, running)
            pool = None
        for fut in running:  # record what finished meanwhile
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                outcome = fut.result()
                if outcome.entry.status == "ok":
                    plan.entries[outcome.entry.path] = outcome.entry
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _context(validate: bool = True) -> BaseContext:
    """forkserver: workers fork from a clean server that imported the pipeline once (no fork of
    a parent with threads, no per-worker import); spawn where there is no forkserver.

    The preload list only matters before the server starts (once per process)."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(WORKER_PRELOAD + (VALIDATE_PRELOAD if validate else []))
        return ctx
    return multiprocessing.get_context("spawn")  # pragma: no cover - Windows


def _start_worker_server(validate: bool) -> None:
    """Start the forkserver now, so that its imports (~1.5 s) overlap the parent's own work.

    It starts with Ctrl-C ignored (inherited through exec): the server never handles it, and
    its workers take their own handler in :func:`_init_worker`, so a Ctrl-C while they start
    prints no traceback.
    """
    if _context(validate).get_start_method() != "forkserver":
        return  # pragma: no cover - Windows
    from multiprocessing import forkserver

    if threading.current_thread() is not threading.main_thread():
        forkserver.ensure_running()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


def _complete(dataset_dir: Path) -> bool:
    """Whether ``dataset_dir`` holds the ``dataset.json`` of a build that ran to its end."""
    try:
        return bool(json.loads((dataset_dir / DATASET_JSON).read_text()).get("complete"))
    except (OSError, ValueError, AttributeError):
        return False


def _new_pool(n_workers: int, lock_path: Path, threads: int, validate: bool) -> ProcessPoolExecutor:
    _start_worker_server(validate)  # when not started early; a no-op when it runs
    ctx = _context(validate)
    return ProcessPoolExecutor(
        max_workers=n_workers,
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(str(lock_path), threads, os.getpid()),
    )


def _interrupt(pool: ProcessPoolExecutor, running: dict) -> None:
    """After Ctrl-C: workers that got it too clean up and return; interrupt the others.

    Then wait (bounded) for every worker to end: one still starting when the build exits would
    find the pool's semaphores gone and print a traceback. A worker that is starting ignores
    Ctrl-C until its handler is set, so the others are interrupted again once a second.
    """
    processes = list(getattr(pool, "_processes", {}).values())
    wait(running, timeout=INTERRUPT_GRACE_S)
    if any(not f.done() for f in running):
        _signal_all(processes, signal.SIGINT)
        wait(running, timeout=INTERRUPT_GRACE_S * 5)
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + INTERRUPT_GRACE_S * 2
    while any(p.is_alive() for p in processes) and time.monotonic() < deadline:
        for p in processes:
            p.join(timeout=max(0.0, min(1.0, deadline - time.monotonic())))
        _signal_all([p for p in processes if p.is_alive()], signal.SIGINT)


@contextmanager
def _ctrl_c_deferred() -> Iterator[None]:
    """Hold a Ctrl-C back until the block is done, then raise it.

    (Blocking the signal would not do: the kernel hands it to another thread of ours.)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def _signal_all(processes: list, signum: int) -> None:
    for proc in processes:
        try:
            os.kill(proc.pid, signum)
        except (OSError, TypeError):  # gone already, or never started
            pass


def _remove_leftovers(dataset_dir: Path) -> int:
    removed = 0
    for p in dataset_dir.iterdir():
        if p.name.startswith(TMP_PREFIX):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            removed += 1
    return removed


class _DatasetLock:
    """Advisory lock of a dataset folder: exclusive while cleaning up, then shared with workers."""

    def __init__(self, dataset_dir: Path) -> None:
        self.path = dataset_dir / LOCK_NAME
        self.fd: int | None = None

    def acquire(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no protection
            return
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        deadline = time.monotonic() + STALE_LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                holder = self._holder()
                # The build that holds it is dead: its workers notice it and exit at once.
                if holder is not None and not _alive(holder) and time.monotonic() < deadline:
                    time.sleep(0.1)
                    continue
                self.release()
                dead = holder is not None and not _alive(holder)
                raise BuildError(
                    f"workers of a killed build (pid {holder}) still hold this dataset folder"
                    if dead
                    else "another build is writing into this dataset folder",
                    path=self.path.parent,
                    hint="wait for it to end, or choose another -o",
                ) from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)

    def _holder(self) -> int | None:
        """The pid of the build that took the lock, as it wrote it."""
        try:
            return int(os.pread(self.fd, 32, 0).decode() or "x") if self.fd is not None else None
        except (OSError, ValueError):
            return None

    def share(self) -> None:
        if self.fd is not None:
            import fcntl

            fcntl.flock(self.fd, fcntl.LOCK_SH)

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


# --- dataset.json, lists, summary --------------------------------------------------------------


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def assign_splits(
    entries: Iterable[RecordingEntry], seed: int, fractions: Sequence[float]
) -> list[RecordingEntry]:
    """Entries sorted by name, each compiled one with its split (all its segments share it)."""
    out = []
    for e in sorted(entries, key=lambda e: (e.name, e.path)):
        split = assign_split(e.name, seed, fractions) if e.compiled else None
        out.append(e.model_copy(update={"split": split}) if e.split != split else e)
    return out


def _index(
    plan: _Plan, fractions: Sequence[float], seed: int, complete: bool, args: dict
) -> DatasetIndex:
    entries = assign_splits(plan.entries.values(), seed, fractions)
    counts: Counter[str] = Counter(e.status for e in entries)
    return DatasetIndex(
        tool_version=__version__,
        generated_at=_now(),
        complete=complete,
        recipes={r.name: r for r in plan.recipes.values()},
        counts={s: counts.get(s, 0) for s in ("ok", "skipped", "failed", "pending")},
        summary=summarise(entries),
        recordings=entries,
        **args,
    )


def summarise(entries: Sequence[RecordingEntry]) -> DatasetSummary:
    def add(totals: Totals, e: RecordingEntry) -> None:
        totals.recordings += 1
        totals.segments += len(e.segments)
        totals.hours = round(totals.hours + e.hours, 9)

    total = Totals()
    splits = {s: Totals() for s in SPLITS}
    devices: dict[str, Totals] = {}
    layouts: dict[str, Totals] = {}
    for e in entries:
        if not e.compiled:
            continue
        add(total, e)
        assert e.split is not None
        add(splits[e.split], e)
        add(devices.setdefault(e.device or "unknown", Totals()), e)
        add(layouts.setdefault(e.layout or "unknown", Totals()), e)
    return DatasetSummary(
        total=total,
        splits=splits,
        devices=dict(sorted(devices.items())),
        layouts=dict(sorted(layouts.items())),
        acce_bias=device_biases(entries),
    )


#: A recording's accelerometer bias further than this (m/s^2), and than BIAS_SPREADS spreads,
#: from its device's median on some axis is flagged.
BIAS_DISAGREE = 0.05
BIAS_SPREADS = 3.0


def device_biases(entries: Sequence[RecordingEntry]) -> dict[str, DeviceBias]:
    """Median and robust spread of the fitted biases per device; recordings that disagree."""
    import numpy as np

    by_device: dict[str, list[RecordingEntry]] = {}
    for e in entries:
        if e.compiled and e.acce_bias is not None:
            by_device.setdefault(e.device or "unknown", []).append(e)
    out = {}
    for device, group in sorted(by_device.items()):
        b = np.array([e.acce_bias for e in group])
        median = np.median(b, axis=0)
        spread = 1.4826 * np.median(np.abs(b - median), axis=0) if len(b) >= 3 else np.zeros(3)
        far = np.abs(b - median) > np.maximum(BIAS_DISAGREE, BIAS_SPREADS * spread)
        flagged = [e.name for e, f in zip(group, far.any(axis=1), strict=True) if f]
        out[device] = DeviceBias(
            recordings=len(group),
            median=[round(float(x), 6) for x in median],
            spread=[round(float(x), 6) for x in spread],
            disagreeing=flagged if len(b) >= 3 else [],
        )
    return out


def list_names(entries: Iterable[RecordingEntry], split: SplitName) -> list[str]:
    """Folder names of a split's list file, sorted: every segment of its compiled recordings."""
    return sorted(
        seg.name for e in entries if e.compiled and e.split == split for seg in e.segments
    )


def write_index(dataset_dir: Path, index: DatasetIndex) -> None:
    """Write the lists, the summary and ``dataset.json`` together: all of them to temporary
    files first, renamed into place only once every one is written, so a full disk or a write
    error leaves the previous index whole (lists and ``dataset.json`` always agree)."""
    lists = list(LIST_FILES.items())
    if any(e.settings and "tlio" in e.settings.formats for e in index.recordings):
        lists += TLIO_LIST_FILES.items()  # the same lists under TLIO's names
    texts = {
        filename: "".join(n + "\n" for n in list_names(index.recordings, split))
        for split, filename in lists
    }
    texts[SUMMARY_TXT] = summary_text(index, dataset_dir) + "\n"
    texts[DATASET_JSON] = index.text()  # renamed last
    written: dict[str, Path] = {}
    try:
        for filename, text in texts.items():
            written[filename] = write_text_temporary(dataset_dir / filename, text)
        for filename, tmp in written.items():
            os.replace(tmp, dataset_dir / filename)
    except OSError as exc:
        for tmp in written.values():
            tmp.unlink(missing_ok=True)
        raise BuildError(
            f"cannot write the dataset index ({exc.strerror or exc}); the previous "
            f"{DATASET_JSON} and lists are left as they were",
            path=dataset_dir,
            hint="free some space or fix the folder's permissions, then run the same command",
        ) from None


def _table(title: str, rows: dict[str, Totals]) -> list[str]:
    lines = [f"  {title:<22} {'recordings':>10} {'segments':>9} {'hours':>9}"]
    for key, t in rows.items():
        lines.append(f"  {key:<22} {t.recordings:>10} {t.segments:>9} {t.hours:>9.3f}")
    return lines


def summary_text(index: DatasetIndex, dataset_dir: Path | None = None) -> str:
    c = index.counts
    where = f" {dataset_dir}" if dataset_dir is not None else ""
    s = index.summary
    lines = [
        f"dataset{where}: {len(index.recordings)} recording(s): {c.get('ok', 0)} built, "
        f"{c.get('skipped', 0)} up to date, {c.get('failed', 0)} failed"
        + (f", {c['pending']} not processed (interrupted)" if c.get("pending") else ""),
        f"compiled: {s.total.recordings} recording(s), {s.total.segments} folder(s), "
        f"{s.total.hours:.3f} h",
    ]
    lines += _table("split", {f"{k} ({LIST_FILES[k]})": v for k, v in s.splits.items()})
    lines += _table("device", s.devices)
    lines += _table("layout", s.layouts)
    for device, db in s.acce_bias.items():
        lines.append(
            f"  accelerometer bias {device}: median ({', '.join(f'{x:+.3f}' for x in db.median)})"
            f" m/s^2, spread ({', '.join(f'{x:.3f}' for x in db.spread)}) over "
            f"{db.recordings} recording(s)"
            + (f"; disagreeing: {', '.join(db.disagreeing)}" if db.disagreeing else "")
        )
    empty = [k for k, v in s.splits.items() if v.recordings == 0 and index.split.fractions[k] > 0]
    if empty and s.total.recordings:
        lines.append(
            f"note: no recording fell into {', '.join(empty)} (splits are drawn per "
            "recording; small datasets can leave a split empty)"
        )
    failed = [e for e in index.recordings if e.status == "failed"]
    if failed:
        lines.append("failed:")
        lines += [f"  {e.path}: {e.reason}" for e in failed]
    bad = [e for e in index.recordings if e.compiled and e.validation == "fail"]
    if bad:
        lines.append("failed validation (compiled and listed; see each folder's report.html):")
        lines += [f"  {e.name}: {', '.join(e.validation_failed)}" for e in bad]
    return "\n".join(lines)


__all__ = [
    "DEFAULT_SPLIT",
    "LIST_FILES",
    "BuildResult",
    "Source",
    "assign_split",
    "assign_splits",
    "build_dataset",
    "build_recording",
    "find_recordings",
    "fingerprint",
    "input_digest",
    "list_names",
    "parse_split",
    "read_list_file",
    "summary_text",
    "up_to_date",
    "write_index",
]
