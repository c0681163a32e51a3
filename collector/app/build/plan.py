"""The plan of a build: each found recording inspected (input digest, layout), fingerprinted
and either skipped (up to date), failed (cannot be built) or made a task for a worker."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from collector import __version__
from collector.app.build.fingerprint import InputDigest, fingerprint, input_digest
from collector.app.build.resume import is_foreign, remove_stale, up_to_date
from collector.app.build.sources import Source, local_copy, name_problems
from collector.app.build.worker import Task, failed
from collector.app.options import JobOptions
from collector.app.progress import Progress
from collector.core.errors import CollectorError
from collector.io.inputs.base import detect, get_backend
from collector.io.store import Store, redact
from collector.model.dataset import PipelineSettings, RecordingEntry
from collector.model.recipe import Recipe


@dataclass
class Plan:
    entries: dict[str, RecordingEntry] = field(default_factory=dict)  # by source path
    tasks: list[Task] = field(default_factory=list)
    recipes: dict[str, Recipe] = field(default_factory=dict)


def make_plan(
    sources: list[Source],
    dataset: Store,
    recipes: dict[str, Recipe],
    options: JobOptions,
    n_workers: int,
    progress: Progress,
) -> Plan:
    """Inspect every source (hashing inputs on ``n_workers`` threads) and sort it into the plan."""
    plan = Plan()
    sources = name_problems(sources)
    buildable = [s for s in sources if s.problem is None]
    if len(buildable) > 1:
        progress.message(f"checking {len(buildable)} recordings (hashing their inputs)")
    with ThreadPoolExecutor(max_workers=max(2, n_workers)) as pool:  # hashlib releases the GIL
        found = pool.map(lambda s: inspect_source(s, options.layout), buildable)
        inspected = dict(zip([s.path for s in buildable], found, strict=True))
    first_with: dict[str, Source] = {}
    folders = dataset.dirs()
    for s in sources:
        base = RecordingEntry(
            name=s.name,
            path=s.path,
            source=s.shown,
            status="pending",
            list_type=s.list_type,
            tool_version=__version__,
        )
        if s.problem is not None:
            plan.entries[s.path] = failed(base, s.problem)
            continue
        digest, layout, problem = inspected[s.path]
        if digest is None or layout is None:
            plan.entries[s.path] = failed(base, problem or "cannot be read")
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
            plan.entries[s.path] = failed(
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
        stamp = None if options.force else up_to_date(dataset, s.name, fp, folders)
        if stamp is not None:
            remove_stale(dataset, s.name, stamp.segments)  # repairs a killed cleanup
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
        if is_foreign(dataset, s.name, s.name):  # even with --force
            plan.entries[s.path] = failed(
                base,
                f"{redact(dataset.url(s.name))} exists and is not a compiled recording of {s.name} "
                "(--force replaces only collector's own outputs); move it away",
            )
            continue
        plan.entries[s.path] = base
        task_options = options.model_copy(update={"layout": layout, "recipe": recipe})
        plan.tasks.append(Task(s, dataset.url(), task_options, base, digest))
    return plan


def inspect_source(
    source: Source, layout: str = "auto"
) -> tuple[InputDigest | None, str | None, str | None]:
    """Input digest and layout of a dump, or why it cannot be built (never raises for bad data).

    ``layout`` other than ``auto`` is taken as given (``--layout``).
    """
    try:
        with local_copy(source) as dump:
            backend = detect(dump) if layout == "auto" else get_backend(layout, dump)
            digest = input_digest(dump, backend)
        layout = backend.name
    except CollectorError as exc:
        return None, None, exc.one_line()
    except OSError as exc:
        where = source.shown if source.url is not None else exc.filename or source.dump
        return None, None, f"{where}: cannot be read ({exc.strerror or exc})"
    return digest, layout, None
