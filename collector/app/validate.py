"""``collector validate``: detect what PATH is, load it in memory, run the checks, write the report.

PATH may be a raw dump (parsed in memory with :func:`collector.app.ingest.read_dump`, never written
to), an ingested recording (``manifest.json``), a compiled recording (``data.hdf5`` +
``info.json``, with ``sync.json`` and ``manifest.json`` when the pipeline wrote them) or a
dataset folder whose subfolders are compiled recordings.

Reports go to ``report_dir`` when given. Otherwise: into the recording folder for ingested and
compiled recordings (and into the dataset folder plus each recording's folder for a dataset);
for a raw dump into ``./<dump name>_report`` in the current directory, because inputs are never
modified and raw dumps often sit on read-only or shared storage.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from collector import __version__
from collector import checks as ck
from collector.checks.loading import Compiled, load_compiled
from collector.core.errors import CollectorError, ValidationError
from collector.core.files import check_path
from collector.core.timing import NS_PER_S
from collector.io.fsutil import (
    WRITE_FAILURES,
    missing_folders,
    output_error,
    remove_empty,
    write_errno,
    write_files_together,
)
from collector.io.inputs.base import default_recipe, looks_like_dump
from collector.io.inputs.base import names as layout_names
from collector.io.inputs.ronin_dataset import is_compiled_folder as is_compiled
from collector.model.diagnostics import SyncDiagnostics
from collector.model.recipe import Recipe, load_recipe
from collector.model.recording import Recording, is_recording, load_recording
from collector.model.report import (
    REPORT_HTML,
    REPORT_JSON,
    Check,
    DatasetReport,
    InputKind,
    RecordingSummary,
    Report,
    status_counts,
    verdict,
)

if TYPE_CHECKING:
    from collector.model.compiled import CompiledSegment

PathKind = Literal["raw_dump", "recording", "compiled", "dataset"]


@dataclass
class Evaluation:
    """Everything a report is made of, before it is written."""

    kind: InputKind
    name: str
    path: Path
    layout: str | None
    checks: list[Check]
    series: ck.Series
    notes: list[str] = field(default_factory=list)
    duration_s: float | None = None


# --- what is PATH ----------------------------------------------------------------------------


def detect_kind(path: Path) -> PathKind:
    path = Path(path)
    check_path(path, "PATH")
    if not path.exists():
        raise ValidationError(
            "no such file or folder",
            path=path,
            expected="a raw dump, recording, compiled recording or dataset",
        )
    if not path.is_dir():
        if looks_like_dump(path):  # a single-file dump (a ULog)
            return "raw_dump"
        raise ValidationError(
            "not a folder, nor a single-file dump of a registered layout",
            path=path,
            expected="a raw dump, recording, compiled recording or dataset folder",
        )
    if is_compiled(path):
        return "compiled"
    if is_recording(path):
        return "recording"
    if looks_like_dump(path):
        return "raw_dump"
    if any(is_compiled(p) for p in _children(path)):
        return "dataset"
    names = sorted(p.name[:30] for p in path.iterdir())
    shown = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
    raise ValidationError(
        f"not a raw dump, ingested recording, compiled recording or dataset (holds "
        f"{shown or 'nothing'})",
        path=path,
        expected="a raw dump of a registered layout (" + ", ".join(layout_names()) + "), "
        "manifest.json, data.hdf5 + info.json, or subfolders with data.hdf5 + info.json",
        hint="point PATH at one of those",
    )


def _children(path: Path) -> list[Path]:
    try:
        return sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError:
        return []


def default_report_dir(path: Path, kind: PathKind) -> Path:
    if kind == "raw_dump":
        return Path.cwd() / f"{Path(path).resolve().name}_report"
    return Path(path)


def _recipe_for(recipe: Recipe | Path | str | None, layout: str | None) -> Recipe:
    if isinstance(recipe, Recipe):
        return recipe
    if recipe is not None:
        return load_recipe(Path(recipe))
    return default_recipe(layout or "arcore-android")


# --- public entry points -----------------------------------------------------------------------


def validate_path(
    path: Path | str,
    report_dir: Path | str | None = None,
    recipe: Recipe | Path | str | None = None,
    *,
    write: bool = True,
    force: bool = False,
) -> Report | DatasetReport:
    """Validate ``path`` (any supported kind) and write ``report.json`` + ``report.html``.

    Returns the report; its ``status`` is ``fail`` when any check failed. Bad input (PATH is none
    of the supported kinds, an unreadable recipe) raises :class:`ValidationError`. The report of
    another input already in the report folder is replaced only with ``force``.
    """
    path = Path(path)
    check_path(report_dir, "-o")
    if not isinstance(recipe, Recipe):
        check_path(recipe, "--recipe")
    kind = detect_kind(path)
    out = Path(report_dir) if report_dir is not None else default_report_dir(path, kind)
    if kind == "raw_dump" and _inside(out, path):
        raise ValidationError(
            "the report folder is inside the raw dump",
            path=out,
            expected="a folder outside the dump (inputs are never modified)",
            hint="pass -o REPORT_DIR elsewhere",
        )
    if write:
        _check_report_of(out, path, force=force)

    def check_again() -> None:  # under the placement lock: another input's report meanwhile
        _check_report_of(out, path, force=force)

    if kind == "dataset":
        return validate_dataset(
            path, report_dir=out, recipe=recipe, write=write, before_placing=check_again
        )
    ev = evaluate(path, kind, recipe)
    report = build_report(ev, _provenance(recipe, ev.layout))
    if write:
        write_report(report, ev.series, out, before_placing=check_again)
    return report


def validate_outputs(
    outputs: Sequence[Path | str],
    recipe: Recipe | Path | str | None = None,
    histograms: Mapping[str, ck.IntervalHistogram] | None = None,
) -> list[Report]:
    """Validate the compiled folders ``collector run`` just wrote, each report into its folder.

    For the end of ``collector run``: print :func:`summary_text` of each and exit 1 when any
    report's status is ``fail``. ``histograms``: the source's sample intervals per stream
    (:func:`collector.checks.interval_histograms`), which only the raw stamps give.
    """
    return [validate_output(Path(folder), recipe, histograms) for folder in outputs]


def validate_output(
    folder: Path,
    recipe: Recipe | Path | str | None = None,
    histograms: Mapping[str, ck.IntervalHistogram] | None = None,
    *,
    final: Path | None = None,
    written: CompiledSegment | None = None,
) -> Report:
    """Validate one compiled folder and write its report into it (see :func:`validate_outputs`).

    ``final``: where the folder is renamed to afterwards, when it is validated while still
    staged (``collector run`` checks the RoNIN files while its last writers run); the report
    names that place. ``written``: the segment just written there, whose arrays the checks take
    instead of reading data.hdf5 back (:func:`~collector.checks.loading.load_compiled`).
    """
    if written is None and not is_compiled(folder):
        raise ValidationError(
            "not a compiled recording",
            path=final or folder,
            expected="data.hdf5 + info.json written by the pipeline",
        )
    comp = load_compiled(folder, written)
    if final is not None:
        comp = replace(comp, path=Path(final))
    layout = comp.manifest.layout if comp.manifest is not None else None
    ev = evaluate_compiled(comp, _recipe_for(recipe, layout))
    for span in ev.series.spans:
        span.histogram = (histograms or {}).get(span.name)
    report = build_report(ev, _provenance(recipe, ev.layout))
    write_report(report, ev.series, folder)
    return report


def validate_dataset(
    path: Path,
    report_dir: Path | None = None,
    recipe: Recipe | Path | str | None = None,
    *,
    write: bool = True,
    before_placing: Callable[[], None] | None = None,
) -> DatasetReport:
    """Validate every compiled folder of the dataset ``path``; the reports of the recordings,
    then the dataset's ``report.json`` and ``index.html`` (together; ``before_placing`` runs
    just before, see :func:`~collector.io.fsutil.write_files_together`)."""
    path = Path(path)
    out = Path(report_dir) if report_dir is not None else path
    folders = [p for p in _children(path) if is_compiled(p)]
    if not folders:
        raise ValidationError(
            "no compiled recordings in the dataset folder",
            path=path,
            expected="subfolders holding data.hdf5 + info.json",
        )
    summaries: list[RecordingSummary] = []
    reports: list[Report] = []
    report_dirs: dict[str, Path] = {}
    for folder in folders:
        rec_out = folder if report_dir is None else out / folder.name
        try:
            ev = evaluate(folder, "compiled", recipe)
            report = build_report(ev, _provenance(recipe, ev.layout))
            series = ev.series
        except CollectorError as exc:
            report = unreadable_report(folder, exc)
            series = ck.Series()
        if write:
            write_report(report, series, rec_out)
        reports.append(report)
        report_dirs[folder.name] = rec_out
        rel = Path(
            rec_out.resolve().relative_to(out.resolve())
            if _inside(rec_out, out)
            else rec_out.resolve()
        )
        summaries.append(
            RecordingSummary(
                name=report.recording,
                status=report.status,
                report=str(rel / REPORT_HTML),
                duration_s=report.duration_s,
                failed=[c.label for c in report.failed()],
                warned=[c.label for c in report.warned()],
            )
        )
    statuses: list[str] = [s.status for s in summaries]
    ds = DatasetReport(
        status=verdict(statuses),
        dataset=str(path.resolve()),
        generated_at=_now(),
        tool_version=__version__,
        counts={s: statuses.count(s) for s in ("pass", "warn", "fail")},
        recordings=summaries,
    )
    ds._reports = reports
    if write:
        from collector.report.dataset_page import load_index, write_dataset_page

        with _report_folder(out):
            write_dataset_page(
                path,
                load_index(path),
                reports={f.name: r for f, r in zip(folders, reports, strict=True)},
                report_dirs=report_dirs,
                out_dir=out,
                generated_at=ds.generated_at,
                tool_version=__version__,
                together=[(out / REPORT_JSON, ds.json_text())],
                before_placing=before_placing,
            )
    return ds


def evaluate(
    path: Path,
    kind: PathKind,
    recipe: Recipe | Path | str | None = None,
    written: CompiledSegment | None = None,
) -> Evaluation:
    """Load ``path`` in memory and run every check (no files written); ``written``: a compiled
    segment already read from ``path``, whose arrays stand for its data.hdf5 (see
    :func:`~collector.checks.loading.load_compiled`)."""
    if kind in ("raw_dump", "recording"):
        from collector.app.ingest import read_dump
        from collector.sync.compile import clock_diagnostics

        rec = read_dump(path) if kind == "raw_dump" else load_recording(path)
        rcp = _recipe_for(recipe, rec.manifest.layout)
        sync = clock_diagnostics(rec, rcp)  # the clock verdict collector run gives this walk
        return evaluate_recording(rec, rcp, kind, sync)
    if kind == "compiled":
        comp = load_compiled(path, written)
        layout = comp.manifest.layout if comp.manifest is not None else None
        return evaluate_compiled(comp, _recipe_for(recipe, layout))
    raise ValidationError(f"cannot evaluate a {kind} directly", path=path)


# --- running the checks ----------------------------------------------------------------------


def validate_unaligned(
    rec: Recording, recipe: Recipe, sync: SyncDiagnostics, kind: InputKind, folder: Path
) -> Report:
    """The report of a recording whose clocks the sync stage could not align (``sync``: what it
    found), so that no dataset was written: the checks of the recording in memory, with
    ``clock_offset`` failed and saying why. Written into ``folder``."""
    ev = evaluate_recording(rec, recipe, kind, sync)
    ev.notes.insert(
        0,
        "no dataset written: the data give no clock offset (see clock_offset); the checks that "
        "need a compiled recording did not run",
    )
    report = build_report(ev, _provenance(recipe, ev.layout))
    write_report(report, ev.series, folder)
    return report


def evaluate_recording(
    rec: Recording, recipe: Recipe, kind: InputKind, sync: SyncDiagnostics | None = None
) -> Evaluation:
    """Every check on a raw dump or ingested recording in memory (``sync``: see
    :func:`validate_unaligned`)."""
    subject = ck.RecordingSubject(rec, recipe, sync)
    checks, figures = ck.evaluate(kind, subject, subject.stream_subjects)
    notes = list(rec.manifest.warnings)
    if rec.manifest.absent_streams:
        notes.append("absent streams: " + ", ".join(rec.manifest.absent_streams))
    return Evaluation(
        kind,
        rec.manifest.name,
        rec.path,
        subject.layout,
        checks,
        ck.Series(**subject.timeline(), **figures),
        notes,
        duration_s=(subject.t_end - subject.t0) / NS_PER_S,
    )


def evaluate_compiled(comp: Compiled, recipe: Recipe) -> Evaluation:
    """Every check on a compiled recording, as RoNIN's loader reads it."""
    subject = ck.CompiledSubject(comp, recipe)
    checks, figures = ck.evaluate("compiled", subject, subject.stream_subjects)
    notes = list(comp.notes)
    if comp.sync is not None:
        notes += comp.sync.notices
        if subject.seg is not None:
            notes.append(
                f"segment {subject.seg.name}: {subject.seg.rows} rows of the source recording "
                f"{comp.sync.recording}"
            )
    if comp.manifest is not None:
        notes += comp.manifest.warnings
    return Evaluation(
        "compiled",
        comp.path.name,
        comp.path,
        subject.layout,
        checks,
        ck.Series(**subject.timeline(), **figures),
        notes,
        duration_s=float(subject.t_s[-1]),
    )


# --- reports ---------------------------------------------------------------------------------


def _provenance(recipe: Recipe | Path | str | None, layout: str | None) -> tuple[str, str]:
    """Name (the file, for ``--recipe FILE``) and sha256 of the recipe whose thresholds apply."""
    effective = _recipe_for(recipe, layout)
    name = effective.name if isinstance(recipe, Recipe) or recipe is None else str(recipe)
    return name, effective.sha256()


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def build_report(ev: Evaluation, recipe: tuple[str, str]) -> Report:
    """The report of ``ev``; ``recipe`` is the name and sha256 of the recipe applied."""
    return Report(
        status=verdict([c.status for c in ev.checks]),
        recording=ev.name,
        input_kind=ev.kind,
        input_path=str(Path(ev.path).resolve()),
        layout=ev.layout,
        recipe=recipe[0],
        recipe_sha256=recipe[1],
        generated_at=_now(),
        tool_version=__version__,
        duration_s=ev.duration_s,
        counts=status_counts(ev.checks),
        checks=ev.checks,
        notes=ev.notes,
    )


def unreadable_report(folder: Path, exc: CollectorError) -> Report:
    checks, _ = ck.evaluate("dataset", exc)
    return Report(
        status="fail",
        recording=folder.name,
        input_kind="compiled",
        input_path=str(folder.resolve()),
        recipe="-",
        generated_at=_now(),
        tool_version=__version__,
        counts=status_counts(checks),
        checks=checks,
    )


def write_report(
    report: Report,
    series: ck.Series,
    out: Path,
    *,
    before_placing: Callable[[], None] | None = None,
) -> tuple[Path, Path]:
    """Render the figures and write ``report.json`` and ``report.html`` into ``out``, placed
    together or not at all (the page first: a ``report.json`` never stands without it);
    ``before_placing`` see :func:`~collector.io.fsutil.write_files_together`."""
    from collector.report.page import render_html
    from collector.report.plots import render_figures

    t = time.perf_counter()
    figures = render_figures(series, report)
    report.figures = [f.id for f in figures]
    html = render_html(report, figures, elapsed_s=time.perf_counter() - t)
    path_html, path_json = out / REPORT_HTML, out / REPORT_JSON
    with _report_folder(out):
        write_files_together(
            [(path_html, html), (path_json, report.json_text())], before_placing=before_placing
        )
    return path_json, path_html


@contextmanager
def _report_folder(out: Path) -> Iterator[None]:
    """``out`` created for a report; failing to write into it is bad output (one line, exit 2),
    and the folders created for it are removed again."""
    created = missing_folders(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        yield
    except BaseException as exc:
        remove_empty(created)
        if not isinstance(exc, OSError):
            raise
        if write_errno(exc) in WRITE_FAILURES:
            raise output_error(exc, out) from None
        raise ValidationError(
            f"cannot write the report: {exc.strerror or exc}",
            path=out,
            hint="pass -o REPORT_DIR somewhere writable",
        ) from None


def _check_report_of(out: Path, path: Path, *, force: bool) -> None:
    """Refuse to overwrite the report of another input without ``force`` (re-validating the
    same input is fine), and a ``report.json`` we did not write in any case."""
    file = out / REPORT_JSON
    if not file.exists():
        return
    try:
        old = json.loads(file.read_text())
        subject = old.get("input_path") or old.get("dataset")
    except (OSError, ValueError, AttributeError):
        subject = None
    if not isinstance(subject, str):
        raise ValidationError(
            f"the report folder holds a {REPORT_JSON} not written by collector",
            path=file,
            hint="choose another -o, or move the file away",
        )
    if not force and Path(subject) != path.resolve():
        raise ValidationError(
            f"the report folder holds the report of another input ({subject})",
            path=out / REPORT_JSON,
            hint="choose another -o, or pass --force to replace it",
        )


def _inside(child: Path, parent: Path) -> bool:
    try:
        Path(child).resolve().relative_to(Path(parent).resolve())
        return True
    except ValueError:
        return False


__all__ = [
    "REPORT_JSON",
    "detect_kind",
    "evaluate",
    "validate_dataset",
    "validate_output",
    "validate_outputs",
    "validate_path",
    "validate_unaligned",
]
