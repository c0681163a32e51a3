"""``build_dataset``: the whole build of one dataset folder, and its result."""

from __future__ import annotations

import importlib
import tempfile
import threading
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import Executor
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from collector import __version__
from collector.app.build.index import LIST_FILES, now, summarise, summary_text, write_index
from collector.app.build.lock import DatasetLock
from collector.app.build.plan import Plan, make_plan
from collector.app.build.resume import is_complete, remove_leftovers
from collector.app.build.runtime import start_worker_server
from collector.app.build.scheduler import run_tasks, usable_cores
from collector.app.build.sources import Source, gather_sources
from collector.app.build.splits import DEFAULT_SPLIT, SPLIT_METHOD, assign_splits, check_split
from collector.app.options import JobOptions
from collector.app.progress import Progress
from collector.core.errors import BuildError, UsageError
from collector.core.files import check_path, require_utf8
from collector.io.fsutil import missing_folders, output_error, remove_empty, shown
from collector.io.inputs.base import looks_like_dump
from collector.io.inputs.base import names as layout_names
from collector.io.store import LocalStore, Store, contains, open_store, protocol_of
from collector.model.dataset import (
    SPLITS,
    DatasetIndex,
    RecordingEntry,
    SplitSettings,
    Status,
)
from collector.model.report import INDEX_HTML, REPORT_HTML, REPORT_JSON

if TYPE_CHECKING:
    from distributed import Client

PAGE_MODULE = "collector.report.dataset_page"


@dataclass
class BuildResult:
    """What :func:`build_dataset` did; ``index`` is what ``dataset.json`` holds."""

    dataset_dir: Path | str  # a local folder, or the URL it was built at (without secrets)
    index: DatasetIndex
    #: The recordings (by source path) that failed for want of space in this build.
    no_space_paths: frozenset[str] = field(default_factory=frozenset)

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
    def no_dataset(self) -> bool:
        """Whether every recording failed: the folder holds no dataset (no folder is listed, no
        page is written; ``dataset.json`` records why each failed)."""
        return not self.compiled

    @property
    def no_space(self) -> RecordingEntry | None:
        """The first recording that failed for want of space (the disk is full: the build's
        answer is then that one line, exit 2, not a recording's failure)."""
        return next((e for e in self.failed if e.path in self.no_space_paths), None)

    @property
    def exit_code(self) -> int:
        """2 when the disk filled up; 1 when a recording failed to build or its outputs failed
        validation; else 0."""
        if self.no_space is not None:
            return 2
        return 1 if self.failed or self.validation_failed else 0

    def summary(self) -> str:
        if isinstance(self.dataset_dir, Path):
            local_page = self.dataset_dir / INDEX_HTML
            page: str | None = str(local_page) if local_page.is_file() else None
        else:
            page = f"{self.dataset_dir}/{INDEX_HTML}"
        return summary_text(self.index, self.dataset_dir) + (
            f"\ndataset page: {page}" if page is not None and not self.no_dataset else ""
        )


def build_dataset(
    raw_root: Path | str,
    dataset_dir: Path | str,
    options: JobOptions | None = None,
    *,
    workers: int | None = None,
    list_file: Path | None = None,
    split: Sequence[float] = DEFAULT_SPLIT,
    seed: int = 0,
    progress: Progress | None = None,
    scheduler: str | None = None,
) -> BuildResult:
    """Build (or bring up to date) the dataset ``dataset_dir`` from the dumps under ``raw_root``.

    Every recording runs the job of ``collector run`` with ``options`` (its layout, recipe,
    overrides, formats, validation). ``workers`` processes compile recordings in parallel
    (default: the usable cores). Recordings already built with the same input, settings and
    tool version are skipped unless ``options.force``.
    Bad recordings are recorded as failed and never stop the others; bad arguments (a missing
    RAW_ROOT, an unreadable list file, a bad split) raise before any work. Ctrl-C (or a
    :class:`~collector.app.build.stop.Stopped` signal) stops the build cleanly and re-raises it:
    ``dataset.json`` says ``complete: false``, or, when the build was stopped before it wrote
    one, the folders it created are removed again (nothing was written).

    ``scheduler`` runs the recordings on a Dask cluster instead of local worker processes:
    ``"local"`` for a LocalCluster of ``workers`` processes, or a scheduler's address
    (:mod:`~collector.app.build.cluster`).
    """
    progress = progress or Progress()
    options = options or JobOptions()
    raw, dataset = open_store(raw_root, flag="RAW_ROOT"), open_store(dataset_dir, flag="-o")
    check_path(list_file, "--list")
    fractions = check_split(split)
    if workers is not None and workers < 1:
        raise UsageError(f"--workers {workers}: need at least 1", hint="check --workers")
    n_workers = workers or usable_cores()
    if isinstance(raw, LocalStore) and isinstance(dataset, LocalStore):
        _check_local_folders(raw.root, dataset.root)
        if scheduler is None and not is_complete(dataset):  # likely work: the server imports
            start_worker_server(options.formats, options.validation)  # while we hash the inputs
    else:
        _check_stores(raw, dataset)
    with ExitStack() as engine:
        client = None
        if scheduler is not None:  # (connected first: no answer there is refused before any work)
            from collector.app.build.cluster import connect

            client = engine.enter_context(connect(scheduler, n_workers))
        return _build(
            raw, dataset, options, n_workers, list_file, fractions, seed, progress, client
        )


def _build(
    raw: Store,
    dataset: Store,
    options: JobOptions,
    n_workers: int,
    list_file: Path | None,
    fractions: Sequence[float],
    seed: int,
    progress: Progress,
    client: Client | None,
) -> BuildResult:
    recipes = {name: options.effective_recipe(name) for name in layout_names()}
    sources, notes = gather_sources(raw, dataset, None if list_file is None else Path(list_file))
    _check_outside_dumps(dataset, sources)

    local = dataset.root if isinstance(dataset, LocalStore) else None
    lock = DatasetLock(local) if local is not None else None
    created = missing_folders(local) if local is not None else []  # removed again if unused
    new_lock = lock is not None and not lock.path.exists()
    indexed = False
    try:
        if local is not None and lock is not None:
            local.mkdir(parents=True, exist_ok=True)
            lock.acquire()
    except OSError as exc:
        raise output_error(exc, local or dataset.shown) from None
    try:
        removed = remove_leftovers(local) if local is not None else 0
        if removed:
            notes.append(f"removed {removed} temporary item(s) left by an interrupted build")
        for note in notes:
            progress.message(note)
        plan = make_plan(sources, dataset, recipes, options, n_workers, progress)
        index_args = {
            "raw_root": str(raw.root.resolve()) if isinstance(raw, LocalStore) else raw.shown,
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
            nonlocal indexed
            index = make_index(plan, fractions, seed, complete, index_args)
            write_index(dataset, index)
            indexed = True
            return index

        # The dataset page's modules (~1 s of imports) load now, on the core the worker server
        # leaves free while it preloads, not after the last recording.
        page_imports = threading.Thread(
            target=importlib.import_module, args=(PAGE_MODULE,), daemon=True
        )
        page_imports.start()
        progress.begin(len(plan.entries), len(plan.tasks))
        for entry in plan.entries.values():
            if entry.status != "pending":
                progress.finished(entry)
        save(False)
        finished: list[DatasetIndex] = []
        no_space: set[str] = set()

        def finish(pool: Executor | None, idle_workers: int) -> None:
            """The complete index, then the page, its figures partly drawn by the pool's idle
            workers, which have matplotlib loaded when the build validates."""
            finished.append(save(True))
            if not any(e.compiled for e in finished[0].recordings):  # no dataset: no page
                dataset.remove(INDEX_HTML)  # (nor an earlier build's)
                return
            page_imports.join()
            helpers = pool if options.validation else None
            _write_page(dataset, finished[0], progress, helpers, idle_workers)

        try:
            if client is None:
                run_tasks(
                    plan.tasks, plan.entries, local, n_workers, lock, progress,
                    lambda: save(False), finish, no_space,
                )  # fmt: skip
            else:
                from collector.app.build.cluster import run_tasks_on_cluster

                run_tasks_on_cluster(
                    plan.tasks, plan.entries, client, progress,
                    lambda: save(False), no_space,
                )  # fmt: skip
                if local is not None:  # the staging folders of workers the cluster lost
                    remove_leftovers(local)
                finish(None, 0)
        except KeyboardInterrupt:
            if not finished:  # (after the recordings, the index stays complete)
                save(False)
            progress.end()
            raise
        index = finished[0]
        progress.end()
    finally:
        if lock is not None:
            if not indexed and new_lock:  # stopped (or failed) before its first write: no trace
                lock.path.unlink(missing_ok=True)  # (while locked: no build takes it meanwhile)
            lock.release()
        if not indexed:
            remove_empty(created)
    return BuildResult(local or dataset.shown, index, frozenset(no_space))


def _check_local_folders(raw_root: Path, dataset_dir: Path) -> None:
    for path, flag in ((raw_root, "RAW_ROOT"), (dataset_dir, "-o")):
        check_path(path, flag)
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
        if looks_like_dump(folder):  # (imports the input backends)
            raise BuildError(
                f"the dataset folder is inside the raw dump {shown(folder)}",
                path=dataset_dir,
                hint="choose an -o outside every dump; inputs are never written to",
            )


def _check_stores(raw: Store, dataset: Store) -> None:
    """The refusals of :func:`_check_local_folders` where either side is a URL."""
    private = [s for s in (raw, dataset) if protocol_of(s.url()) == "memory"]
    if private:
        raise UsageError(
            f"{private[0].shown}: a memory:// file system lives inside one process, and the "
            "build's workers are other processes",
            hint="use a local folder or a shared file system (s3://, gs://, ...)",
        )
    try:
        found = raw.exists("")
    except OSError as exc:
        raise BuildError(
            exc.strerror or str(exc),
            hint="check the URL, the endpoint (FSSPEC_S3_ENDPOINT_URL for S3) and the credentials",
        ) from None
    if not found:
        raise BuildError("no such folder", path=raw.shown, expected="RAW_ROOT, a folder of dumps")
    if contains(raw, dataset) and contains(dataset, raw):
        raise BuildError(
            "the dataset folder is RAW_ROOT itself",
            path=dataset.shown,
            hint="choose another -o; inputs are never written to",
        )
    if contains(dataset, raw):
        raise BuildError(
            "RAW_ROOT is inside the dataset folder",
            path=dataset.shown,
            hint="choose an -o that holds no input; inputs are never written to",
        )


def _check_outside_dumps(dataset: Store, sources: list[Source]) -> None:
    """Refuse a remote dataset folder inside one of the dumps found."""
    if isinstance(dataset, LocalStore):
        return  # (refused before the search, by looking at the folder's parents)
    for source in sources:
        if source.url is not None and contains(open_store(source.url, flag="RAW_ROOT"), dataset):
            raise BuildError(
                f"the dataset folder is inside the raw dump {source.shown}",
                path=dataset.shown,
                hint="choose an -o outside every dump; inputs are never written to",
            )


def _write_page(
    dataset: Store,
    index: DatasetIndex,
    progress: Progress,
    helpers: Executor | None = None,
    n_helpers: int = 0,
) -> None:
    """``index.html`` from dataset.json and the folders' reports (no check is re-run). Of a
    remote dataset, the reports are read from a local copy and the page is uploaded."""
    write_dataset_page = importlib.import_module(PAGE_MODULE).write_dataset_page

    def write(folder: Path) -> Path:
        return write_dataset_page(
            folder,
            index,
            generated_at=index.generated_at,
            tool_version=index.tool_version,
            helpers=helpers,
            n_helpers=n_helpers,
        )

    try:
        if isinstance(dataset, LocalStore):
            write(dataset.root)
            return
        with tempfile.TemporaryDirectory(prefix="collector-page-") as tmp:
            mirror = Path(tmp)
            for entry in index.recordings:
                for segment in entry.segments if entry.compiled else []:
                    (mirror / segment.name).mkdir()
                    for name in (REPORT_JSON, REPORT_HTML):
                        if dataset.exists(f"{segment.name}/{name}"):
                            dataset.get(f"{segment.name}/{name}", mirror / segment.name / name)
            dataset.write_text(INDEX_HTML, write(mirror).read_text())
    except OSError as exc:  # the dataset itself is complete: say so, keep going
        progress.message(f"index.html not written: {exc.strerror or exc}")


def make_index(
    plan: Plan, fractions: Sequence[float], seed: int, complete: bool, args: dict
) -> DatasetIndex:
    entries = assign_splits(plan.entries.values(), seed, fractions)
    counts: Counter[str] = Counter(e.status for e in entries)
    return DatasetIndex(
        tool_version=__version__,
        generated_at=now(),
        complete=complete,
        recipes={r.name: r for r in plan.recipes.values()},
        counts={s: counts.get(s, 0) for s in ("ok", "skipped", "failed", "pending")},
        summary=summarise(entries),
        recordings=entries,
        **args,
    )
