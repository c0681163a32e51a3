"""The main jobs: ``collector run`` (dump to dataset) and ``collector resample`` (recording).

One options model, :class:`~collector.app.options.JobOptions`, carries every setting of a job
(layout, recipe, grid rate, clock offset, trims, formats, validation, force); ``run``,
``resample`` and ``build`` take the same one, and it range-checks every value before any work.
:func:`run_job` is the whole job (ingest or load, compile, write, validate against the
*effective* recipe); the CLI and ``collector build`` both call it. :func:`run_pipeline` and
:func:`resample_recording` are its compile-and-write halves: pure functions of their arguments
returning a picklable :class:`PipelineResult` (with the effective recipe), callable from worker
processes. Outputs go to ``DATASET_DIR/<name>/`` (or ``<name>_s0/``, ``<name>_s1/``, ... when
gaps split the recording), each holding ``data.hdf5``, ``info.json``, ``data.parquet``,
``processed/data.csv``, ``sync.json`` and a copy of the ingest ``manifest.json``. Every folder is
built under a temporary name and renamed into place only when all segments are complete;
existing outputs of the same recording are refused without ``force`` (checked before any work)
and replaced with it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import re
import shutil
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa

from collector.app.options import MAX_UPSAMPLE, JobOptions
from collector.core.errors import ClockOffsetError, UsageError
from collector.core.files import check_path
from collector.io.formats import DEFAULT_FORMATS
from collector.io.formats.ronin.info import INFO_NAME, write_info
from collector.io.fsutil import atomic_dirs, check_not_input
from collector.model.compiled import CompiledRecording, CompiledSegment
from collector.model.manifest import Manifest
from collector.model.recipe import Recipe
from collector.model.recording import Recording
from collector.model.streams import IMU_REQUIRED

#: ``(staged folder, final folder, effective recipe, segment written)``: see
#: :func:`write_compiled`.
WhileWriting = Callable[[Path, Path, Recipe, CompiledSegment], None]
#: ``(recording, effective recipe, error)``: called, before the error is raised, for a recording
#: whose clocks cannot be aligned (nothing is written for it).
WhenUnaligned = Callable[[Recording, Recipe, ClockOffsetError], None]
#: The format whose files the checks read.
RONIN = "ronin"

if TYPE_CHECKING:
    from collector.checks import IntervalHistogram
    from collector.model.report import Report


@dataclass(frozen=True)
class PipelineResult:
    """What one recording produced (picklable: plain values only)."""

    recording: str
    source: str
    dataset_dir: str
    outputs: tuple[str, ...]  # folders written, absolute
    segments: int
    rows: int
    hours: float
    dropped_segments: int
    ground_truth_source: str | None
    time_offset_s: float
    time_offset_method: str
    time_offset_confidence: float
    time_offset_reliable: bool
    time_offset_stderr_s: float | None
    time_drift: float  # s per s, applied
    time_offset_chunks: tuple[int, int]  # (agreeing, used)
    up_axis_unsnapped_deg: float | None  # the accelerometer's up this far from every pose axis
    formats: tuple[str, ...]
    warnings: tuple[str, ...]  # ingest warnings, then sync notices
    recipe: Recipe  # the effective recipe: shipped or --recipe, with the overrides applied

    @property
    def alignment_unconfirmed(self) -> bool:
        """The ground truth is aligned at a clock offset the data do not confirm, or in an output
        world whose vertical is the accelerometer's own (the ``clock_offset`` or
        ``world_gravity`` check fails): never a success, validated or not."""
        unsure = not self.time_offset_reliable or self.up_axis_unsnapped_deg is not None
        return self.ground_truth_source is not None and unsure

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(Path(p).name for p in self.outputs)

    def summary(self) -> str:
        lines = [
            f"compiled {self.recording} -> {self.dataset_dir}: {self.segments} "
            f"segment{'' if self.segments == 1 else 's'}, "
            f"{self.rows} rows, {self.hours * 60:.2f} min ({', '.join(self.formats)})",
        ]
        if self.ground_truth_source is None:
            lines.append("ground truth: none (IMU-only)")
        else:
            agreeing, used = self.time_offset_chunks
            stderr = (
                f" +- {self.time_offset_stderr_s * 1e3:.2f}"
                if self.time_offset_stderr_s is not None
                else ""
            )
            drift = f", drift {self.time_drift * 6e4:+.2f} ms/min" if self.time_drift else ""
            verdict = "" if self.time_offset_reliable else " -- NOT RELIABLE, see the report"
            lines.append(
                f"ground truth: {self.ground_truth_source}; clock offset (pose - IMU) "
                f"{self.time_offset_s * 1e3:+.2f}{stderr} ms{drift}, {self.time_offset_method}, "
                f"{agreeing}/{used} chunks agree, confidence {self.time_offset_confidence:.2f}"
                f"{verdict}"
            )
        lines.append(
            f"folder{'' if len(self.names) == 1 else 's'} written: {', '.join(self.names)}"
        )
        if self.dropped_segments:
            lines.append(f"dropped segments: {self.dropped_segments}")
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def run_pipeline(
    dump: Path,
    dataset_dir: Path,
    options: JobOptions | None = None,
    *,
    inspect: Callable[[Recording], None] | None = None,
    while_writing: WhileWriting | None = None,
    when_unaligned: WhenUnaligned | None = None,
) -> PipelineResult:
    """Ingest ``dump`` in memory, synchronise and resample it, write every format.

    ``inspect`` sees the parsed recording before it is dropped (the report's raw-stamp figures);
    ``while_writing`` see :func:`write_compiled`. When the data give no clock offset (and no
    ``--time-offset`` does) nothing is written: :class:`~collector.core.errors.ClockOffsetError`,
    after ``when_unaligned``.
    """
    from collector.app.ingest import check_dump, read_dump
    from collector.io.inputs.base import recording_name

    options = options or JobOptions()
    dump = Path(dump)
    check_path(dump, "DUMP")
    check_path(dataset_dir, "-o")
    check_dump(dump)
    dataset_dir = Path(dataset_dir)
    name = recording_name(dump)
    _check_not_input(dataset_dir, [dataset_dir / name], dump)
    _check_outputs(dataset_dir, name, force=options.force)
    return _compile_and_write(
        lambda: read_dump(dump, options.layout), dump, dataset_dir, options, inspect,
        while_writing, when_unaligned,
    )  # fmt: skip


def resample_recording(
    recording_dir: Path,
    dataset_dir: Path,
    options: JobOptions | None = None,
    *,
    inspect: Callable[[Recording], None] | None = None,
    while_writing: WhileWriting | None = None,
    when_unaligned: WhenUnaligned | None = None,
) -> PipelineResult:
    """Synchronise and resample an ingested recording folder, write every format (the hooks:
    see :func:`run_pipeline`)."""
    from collector.model.recording import load_recording

    options = options or JobOptions()
    recording_dir = Path(recording_dir)
    check_path(recording_dir, "REC")
    check_path(dataset_dir, "-o")
    manifest = load_recording(recording_dir, streams=()).manifest  # validates the folder
    dataset_dir = Path(dataset_dir)
    _check_not_input(dataset_dir, [dataset_dir / manifest.name], recording_dir)
    _check_outputs(dataset_dir, manifest.name, force=options.force)
    return _compile_and_write(
        lambda: load_recording(recording_dir),
        recording_dir,
        dataset_dir,
        options,
        inspect,
        while_writing,
        when_unaligned,
    )


@dataclass(frozen=True)
class JobResult:
    """A whole job: what was compiled, and the report of each folder (when validated)."""

    pipeline: PipelineResult
    outputs: tuple[Path, ...]  # where the folders are now (after ``place``)
    reports: tuple[Report, ...] = ()

    @property
    def recipe(self) -> Recipe:
        return self.pipeline.recipe

    def validated(self) -> list[tuple[Path, Report]]:
        """(folder, its report) for each folder; empty when the job did not validate."""
        return list(zip(self.outputs, self.reports, strict=bool(self.reports)))

    @property
    def failed(self) -> bool:
        """A check failed; or, not validated, the alignment is unconfirmed
        (:attr:`PipelineResult.alignment_unconfirmed`)."""
        if self.reports:
            return self.verdict == "fail"
        return self.pipeline.alignment_unconfirmed

    @property
    def verdict(self) -> str | None:
        """``fail`` / ``warn`` / ``pass``, the worst of the reports; ``None`` if not validated."""
        statuses = {r.status for r in self.reports}
        for status in ("fail", "warn", "pass"):
            if status in statuses:
                return status
        return None


def run_job(
    source: Path,
    dataset_dir: Path,
    options: JobOptions | None = None,
    *,
    ingested: bool = False,
    place: Callable[[PipelineResult], Sequence[Path]] | None = None,
) -> JobResult:
    """The whole job: compile ``source`` (a raw dump, or an ingested recording when
    ``ingested``) into ``dataset_dir``, then validate each folder against the effective recipe.

    ``place`` moves the written folders to their final place before validation (the dataset
    builder compiles into a staging folder) and returns where they are.

    A recording whose clocks cannot be aligned raises :class:`~collector.core.errors.
    ClockOffsetError` (exit code 1) with nothing written; when validating without ``place``, the
    report of the recording itself (``clock_offset`` failed, with the reason and the fix) is
    written first into ``DATASET_DIR/<name>/``, alone, and the error names it.
    """
    options = options or JobOptions()
    compile_ = resample_recording if ingested else run_pipeline
    histograms: dict[str, IntervalHistogram] = {}

    def keep_histograms(rec: Recording) -> None:  # the raw stamps are gone once compiled
        from collector.checks import interval_histograms

        used = options.effective_recipe(rec.manifest.layout)
        stamps = {name: s.t_ns for name, s in rec.streams.items()}
        histograms.update(interval_histograms(stamps, used.rates, used.checks))

    if not options.validation:
        result = compile_(source, dataset_dir, options)
        return JobResult(result, tuple(place(result) if place else map(Path, result.outputs)))
    # the checks and the report are imported once the dump is parsed (keep_histograms, and
    # validate_output where it is called), like the compile stage in _compile_and_write
    if place is not None:
        # Validated once placed. Without RoNIN's data.hdf5 to read back, the checks take each
        # segment as it was written (held until then).
        kept: dict[str, CompiledSegment] = {}

        def keep(folder: Path, final: Path, recipe: Recipe, seg: CompiledSegment) -> None:
            kept[final.name] = seg

        hold = None if RONIN in options.formats else keep
        result = compile_(source, dataset_dir, options, inspect=keep_histograms,
                          while_writing=hold)  # fmt: skip
        outputs = tuple(place(result))
        from collector.app.validate import validate_output

        reports = [
            validate_output(out, result.recipe, histograms, written=kept.pop(out.name, None))
            for out in outputs
        ]
        return JobResult(result, outputs, tuple(reports))
    # Each folder is validated while it is still staged, as soon as its RoNIN files are written:
    # the checks and figures (Python) overlap the Parquet and CSV encoders (native, no GIL). An
    # error of the checks is raised once the outputs are in place, as if they ran afterwards.
    staged: dict[Path, Report] = {}
    failed: list[Exception] = []

    def validate_staged(folder: Path, final: Path, recipe: Recipe, seg: CompiledSegment) -> None:
        if failed:
            return
        from collector.app.validate import validate_output

        try:
            staged[final.resolve()] = validate_output(
                folder, recipe, histograms, final=final, written=seg
            )
        except Exception as exc:  # re-raised below, once the outputs are in place
            failed.append(exc)

    reported: list[Path] = []

    def report_unaligned(rec: Recording, recipe: Recipe, exc: ClockOffsetError) -> None:
        reported.append(
            _write_unaligned_report(rec, recipe, exc, dataset_dir, ingested=ingested,
                                    force=options.force)
        )  # fmt: skip

    try:
        result = compile_(
            source, dataset_dir, options, inspect=keep_histograms, while_writing=validate_staged,
            when_unaligned=report_unaligned,
        )  # fmt: skip
    except ClockOffsetError as exc:
        if not reported:
            raise
        raise ClockOffsetError(
            f"{exc.message}; report: {reported[0]}", path=exc.path, sync=exc.sync
        ) from None
    if failed:
        raise failed[0]
    outputs = tuple(map(Path, result.outputs))
    return JobResult(result, outputs, tuple(staged[p] for p in outputs))


def write_compiled(
    compiled: CompiledRecording,
    dataset_dir: Path,
    formats: Sequence[str] = DEFAULT_FORMATS,
    *,
    force: bool = False,
    protect: Path | None = None,
    while_writing: Callable[[Path, Path, CompiledSegment], None] | None = None,
    release: bool = False,
) -> list[Path]:
    """Write every segment of ``compiled`` into ``dataset_dir``; all folders appear together.

    ``protect`` (the input folder) is never written into or replaced. ``while_writing(staged,
    final, segment)`` is called for each segment's folder, still under its temporary name, once
    its RoNIN files and JSON files are written (after all its files without format ronin), while
    the other writers run; ``segment`` holds the arrays written (the checks take them instead of
    reading the file back). ``release``: the caller hands ``compiled`` over, and each segment's
    arrays but its grid are dropped as soon as its last writer is done, while ``while_writing``
    may still run (then only ``while_writing``'s ``segment`` holds them).
    """
    writers = _writers(formats)
    dataset_dir = Path(dataset_dir)
    outputs = [dataset_dir / seg.name for seg in compiled.segments]
    if protect is not None:
        _check_not_input(dataset_dir, outputs, protect)
    stale = _check_outputs(dataset_dir, compiled.name, force=force)

    def check_again() -> None:  # under the placement lock: what another writer placed meanwhile
        stale[:] = _check_outputs(dataset_dir, compiled.name, force=force)

    def remove_stale() -> None:  # earlier segments of the recording that are not replaced
        for old in stale:
            if old not in outputs:
                shutil.rmtree(old, ignore_errors=True)

    staging = atomic_dirs(
        outputs,
        force=force,
        ours=lambda p: _compiled_by_us(p, compiled.name),
        before_placing=check_again,
        after_placing=remove_stale,
    )
    with staging as tmps:  # every folder is placed only if all succeed
        for seg, tmp, out in zip(compiled.segments, tmps, outputs, strict=True):
            write_info(seg, tmp)
            seg.sync.save(tmp)
            seg.manifest.save(tmp)
            # the arrays for ``while_writing``, kept whole when ``release`` drops the segment's
            written = replace(seg, imu=dict(seg.imu)) if while_writing is not None else seg
            # The writers' heavy lifting (HDF5, Parquet, CSV encoding) runs in C without the
            # GIL, so the formats are written side by side; .result() re-raises any error.
            with ThreadPoolExecutor(max_workers=max(1, len(writers))) as pool:
                jobs = {writer.name: pool.submit(writer.write, seg, tmp) for writer in writers}
                if release:
                    _drop_arrays_when_done(seg, list(jobs.values()))
                if while_writing is not None and RONIN in jobs:
                    jobs[RONIN].result()
                    while_writing(tmp, out, written)
            for job in jobs.values():
                job.result()
            if while_writing is not None and RONIN not in jobs:
                while_writing(tmp, out, written)
            del written
    return outputs


# --- internals ---------------------------------------------------------------------------------


def _drop_arrays_when_done(segment: CompiledSegment, jobs: list[Future[list[Path]]]) -> None:
    """Drop the segment's streams and ground truth (not its grid) once every job is done."""
    pending = set(jobs)
    lock = threading.Lock()

    def done(job: Future[list[Path]]) -> None:
        with lock:
            pending.discard(job)
            if pending:
                return
        segment.imu = {}
        segment.position = segment.orientation = None

    for job in jobs:
        job.add_done_callback(done)


def _compile_and_write(
    load: Callable[[], Recording],
    source: Path,
    dataset_dir: Path,
    options: JobOptions,
    inspect: Callable[[Recording], None] | None = None,
    while_writing: WhileWriting | None = None,
    when_unaligned: WhenUnaligned | None = None,
) -> PipelineResult:
    writers = _writers(options.formats)
    _map_large_allocations()
    rec = load()
    if options.source_shown is not None:
        rec.manifest = rec.manifest.model_copy(update={"source": options.source_shown})
    if inspect is not None:
        inspect(rec)
    _release_freed_memory()  # the parser's buffers, before the next peak
    manifest = rec.manifest
    recipe = options.effective_recipe(manifest.layout)
    _check_grid(manifest, recipe, overridden="hz" in options.overrides())
    # imported once parsed: a bad dump is answered, and the parse starts, without waiting for
    # scipy and the clock model (most of the start-up of run)
    from collector.sync.compile import compile_recording
    from collector.sync.frames import unsnapped_up_deg

    try:
        # the raw streams are released as they are resampled (a clock-offset refusal comes
        # before, with the recording whole)
        compiled = compile_recording(rec, recipe, release_streams=True)
    except ClockOffsetError as exc:
        if when_unaligned is not None:
            when_unaligned(rec, recipe, exc)
        raise
    del rec
    _release_freed_memory()
    formats = tuple(w.name for w in writers)
    hook = None
    if while_writing is not None:
        checks = while_writing

        def hook(staged: Path, final: Path, segment: CompiledSegment) -> None:
            checks(staged, final, recipe, segment)

    outputs = write_compiled(
        compiled,
        dataset_dir,
        formats,
        force=options.force,
        protect=source,
        while_writing=hook,
        release=True,
    )
    sync = compiled.sync
    return PipelineResult(
        recording=manifest.name,
        source=manifest.source,
        dataset_dir=str(dataset_dir.resolve()),
        outputs=tuple(str(p.resolve()) for p in outputs),
        segments=len(compiled.segments),
        rows=sum(len(s.t_ns) for s in compiled.segments),
        hours=compiled.hours,
        dropped_segments=len(sync.dropped_segments),
        ground_truth_source=sync.ground_truth_source,
        time_offset_s=sync.time_offset_s,
        time_offset_method=sync.time_offset_method,
        time_offset_confidence=sync.time_offset_confidence,
        time_offset_reliable=sync.time_offset_reliable,
        time_offset_stderr_s=sync.time_offset_stderr_s,
        time_drift=sync.time_drift,
        time_offset_chunks=(sync.time_offset_chunks_agreeing, sync.time_offset_chunks_used),
        up_axis_unsnapped_deg=unsnapped_up_deg(sync.up_axis_pose_world),
        formats=formats,
        warnings=tuple(manifest.warnings) + tuple(compiled.notices),
        recipe=recipe,
    )


def _write_unaligned_report(
    rec: Recording,
    recipe: Recipe,
    exc: ClockOffsetError,
    dataset_dir: Path,
    *,
    ingested: bool,
    force: bool,
) -> Path:
    """The report of a recording that could not be aligned, alone in ``DATASET_DIR/<name>/``
    (it replaces, with ``force``, the recording's earlier outputs); returns the report page."""
    from collector.app.validate import validate_unaligned
    from collector.model.diagnostics import SyncDiagnostics
    from collector.model.report import REPORT_HTML

    assert isinstance(exc.sync, SyncDiagnostics)
    name = rec.manifest.name
    out = Path(dataset_dir) / name
    stale = _check_outputs(Path(dataset_dir), name, force=force)

    def check_again() -> None:
        stale[:] = _check_outputs(Path(dataset_dir), name, force=force)

    def remove_stale() -> None:
        for old in stale:
            if old != out:
                shutil.rmtree(old, ignore_errors=True)

    staging = atomic_dirs(
        [out],
        force=force,
        ours=lambda p: _compiled_by_us(p, name),
        before_placing=check_again,
        after_placing=remove_stale,
    )
    with staging as (tmp,):
        validate_unaligned(rec, recipe, exc.sync, "recording" if ingested else "raw_dump", tmp)
    return out / REPORT_HTML


def _glibc() -> ctypes.CDLL | None:
    """The C library when it is glibc (its ``malloc_trim``), else ``None``."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None
    return libc if hasattr(libc, "malloc_trim") else None


_LIBC = _glibc()
#: glibc's ``mallopt`` parameter number of the mmap threshold, and the threshold we set.
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 4 << 20


def _map_large_allocations() -> None:
    """Have glibc give every allocation of :data:`MMAP_THRESHOLD_BYTES` or more its own pages,
    returned to the system when freed. By default the threshold grows up to 32 MB after the
    first large free, so the freed arrays of a long recording (tens of MB each) stay in the heap
    and add up to the peak: 200 MB less at 120 minutes, for about 5% more system time."""
    if _LIBC is not None:
        _LIBC.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)


def _release_freed_memory() -> None:
    """Return freed memory to the system: pyarrow's pool, and glibc's heap, which otherwise
    keeps the freed numpy arrays below its mmap threshold (about 80 MB after parsing a
    60-minute dump) in the process until the writers' peak."""
    pa.default_memory_pool().release_unused()
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


def _check_grid(manifest: Manifest, recipe: Recipe, *, overridden: bool) -> None:
    """Refuse a grid much denser than the IMU: its arrays would dwarf the input (--hz 1e5)."""
    rates = [manifest.streams[n].rate_hz for n in IMU_REQUIRED if n in manifest.streams]
    if not rates:
        return  # ingest or compile says what is missing
    limit = MAX_UPSAMPLE * max(rates)
    hz = recipe.resample.hz
    if hz > limit:
        flag = "--hz" if overridden else f"recipe {recipe.name} resample.hz"
        raise UsageError(
            f"{flag} {hz:g}: the grid would be {hz / max(rates):.1f}x denser than the IMU "
            f"({max(rates):.0f} Hz) of {manifest.name} (accepted: up to {limit:.0f} Hz, "
            f"{MAX_UPSAMPLE:g}x the IMU rate)",
            hint="choose a lower --hz",
        )


def _writers(formats: Sequence[str]) -> list:
    from collector.io.formats.base import get_writer

    if not formats:
        raise UsageError("no output format given", hint="pass at least one --formats")
    return [get_writer(name) for name in dict.fromkeys(formats)]


def _existing_outputs(dataset_dir: Path, name: str) -> list[Path]:
    """Folders of ``dataset_dir`` holding a compiled output of recording ``name``."""
    if not dataset_dir.is_dir():
        return []
    pattern = re.compile(re.escape(name) + r"(_s\d+)?")
    found = []
    for p in sorted(dataset_dir.iterdir()):
        if not p.is_dir() or not pattern.fullmatch(p.name):
            continue
        if p.name == name and not _compiled_by_us(p, name):
            raise UsageError(
                "output folder exists and is not a compiled recording of "
                f"{name} (a raw dump, or not written by collector); --force replaces only "
                "collector's own outputs",
                path=p,
                hint="choose another -o, or move it away",
            )
        if _compiled_by_us(p, name):  # else a folder that merely looks like a segment name
            found.append(p)
    return found


def _compiled_by_us(folder: Path, name: str) -> bool:
    """Whether ``folder`` is an output of recording ``name`` (and not a raw dump): compiled, or
    the report alone of a recording that could not be aligned."""
    from collector.io.inputs.base import looks_like_dump

    try:
        owner = json.loads((folder / INFO_NAME).read_text()).get("recording")
    except (OSError, ValueError, AttributeError):
        from collector.model.report import REPORT_HTML, REPORT_JSON

        try:
            alone = {p.name for p in folder.iterdir()} == {REPORT_JSON, REPORT_HTML}
            report = json.loads((folder / REPORT_JSON).read_text()) if alone else {}
            owner = report.get("recording")
        except (OSError, ValueError, AttributeError):
            return False
    return owner == name and not looks_like_dump(folder)


def _check_not_input(dataset_dir: Path, outputs: list[Path], source: Path) -> None:
    """Refuse outputs that are, contain or sit inside the input folder (never destroy data)."""
    check_not_input(source, replaced=outputs, written_into=[dataset_dir])


def _check_outputs(dataset_dir: Path, name: str, *, force: bool) -> list[Path]:
    """The outputs of recording ``name`` in ``dataset_dir`` (refused unless ``force``)."""
    existing = _existing_outputs(dataset_dir, name)
    if existing and not force:
        _refuse(existing)
    return existing


def _refuse(existing: list[Path]) -> None:
    shown = ", ".join(p.name for p in existing)
    raise UsageError(
        f"output already exists ({shown})",
        path=existing[0].parent,
        hint="choose another -o, or pass --force to replace it",
    )


__all__ = [
    "INFO_NAME",
    "JobOptions",
    "JobResult",
    "PipelineResult",
    "resample_recording",
    "run_job",
    "run_pipeline",
    "write_compiled",
]
