"""One recording in a worker process: compiled in a staging folder, moved into place,
validated, stamped (:func:`build_recording`; :func:`build_on_cluster` as a Dask task). The
worker process's own set-up is :mod:`~collector.app.build.runtime`'s."""

from __future__ import annotations

import tempfile
import time
import traceback
from dataclasses import dataclass, replace
from pathlib import Path

from collector.app.build.fingerprint import InputDigest, changed_input, input_digest
from collector.app.build.index import now
from collector.app.build.resume import listing, owner, remove_stale
from collector.app.build.sources import Source, local_copy
from collector.app.options import JobOptions
from collector.core import forked, imports
from collector.core.errors import BuildError, CollectorError, NoSpaceError, SyncError, described
from collector.core.files import TMP_PREFIX
from collector.io.fsutil import output_error, place_dirs, placement_lock, temporary_folder
from collector.io.inputs.base import get_backend, looks_like_dump
from collector.io.store import LocalStore, Store, open_store, redact
from collector.model.dataset import STAMP_NAME, BuildStamp, RecordingEntry, SegmentEntry


@dataclass(frozen=True)
class Task:
    source: Source
    dataset_dir: str
    options: JobOptions  # the build's, with the recording's layout and effective recipe
    base: RecordingEntry  # the pending entry: name, paths, input digest, fingerprint, settings
    inputs: InputDigest  # what the fingerprint was computed from, file by file


@dataclass(frozen=True)
class Outcome:
    entry: RecordingEntry
    traceback: str | None = None
    #: Whether it failed for want of space (a full disk: the build's answer, not the recording's)
    no_space: bool = False


def build_on_cluster(task: Task) -> Outcome:
    """:func:`build_recording` as a Dask task. A Dask worker runs its tasks on threads beside
    its own, so nothing here forks a child (the report's figures are drawn in this process)."""
    forked.ENABLED = False
    return build_recording(task)


def build_recording(task: Task) -> Outcome:
    """Compile one recording into place (runs in a worker process; never raises for bad data)."""
    # imported here, not with this module: the worker server preloads this module first and
    # the runtime module last, whose import freezes what the server holds by then
    import collector.app.build.runtime as runtime

    imports.arrow_without_pandas()  # (once per worker process or Dask worker)
    runtime.worker_busy = True
    t0 = time.perf_counter()
    store = open_store(task.dataset_dir, flag="-o")
    dataset_dir = store.root if isinstance(store, LocalStore) else store.shown  # (for errors)
    checked: list[bool] = []  # once the inputs are found as hashed, a failure is not theirs

    def changed() -> InputChanged | None:
        return None if checked else _changed(task)

    try:
        with local_copy(task.source) as dump:
            task = _reading(task, dump)
            if task.source.url is not None:  # a private copy, found as hashed: none can change it
                checked.append(True)
            prefix = f"{TMP_PREFIX}build-{task.source.name}-"
            if isinstance(store, LocalStore):
                with temporary_folder(store.root, prefix) as staging:
                    entry = _compile_into_place(task, store, staging, checked)
            else:  # staged here, then uploaded folder by folder with the stamp last
                with tempfile.TemporaryDirectory(prefix=prefix) as staging_name:
                    entry = _compile_into_place(task, store, Path(staging_name), checked)
        return Outcome(entry.model_copy(update={"seconds": round(time.perf_counter() - t0, 3)}))
    except InputChanged as exc:
        return Outcome(failed(task.base, exc.one_line()))
    except CollectorError as exc:  # bad data, or data that changed while it was read
        return _failed(task, changed() or exc)
    except OSError as exc:  # the dataset folder cannot be written (disk full, permissions)
        # (or an input went away while it was read)
        return _failed(task, changed() or output_error(exc, dataset_dir))
    except Exception as exc:  # a bug: keep the traceback for stderr, go on with the others
        reason = redact(described(exc))
        return Outcome(
            failed(task.base, reason, error_type=type(exc).__name__),
            traceback=f"collector build: unexpected error in {task.source.name}:\n"
            + redact(traceback.format_exc()),
        )
    finally:
        runtime.worker_busy = False


def _reading(task: Task, dump: Path) -> Task:
    """The task of a remote dump, made to read its local copy ``dump``, once the copy is found
    to hold the bytes the plan hashed."""
    if task.source.url is None:
        return task
    digest = input_digest(dump, get_backend(task.options.layout, dump))
    if digest.sha256 != task.base.input_sha256:
        raise InputChanged(
            "changed since the build hashed it",
            path=task.source.shown,
            hint="run again once the dump is complete",
        )
    options = task.options.model_copy(update={"source_shown": task.source.shown})
    return replace(task, source=replace(task.source, dump=dump), inputs=digest, options=options)


def _compile_into_place(
    task: Task, store: Store, staging: Path, checked: list[bool]
) -> RecordingEntry:
    """Compile into ``staging`` and place into ``store``; ``checked`` gets ``True`` once the
    inputs are found to be as they were hashed (they are not hashed again when a later step
    fails). On the local file system the staged folders are renamed into place and validated
    there; elsewhere they are validated and stamped where they are, then uploaded."""
    from collector.app.pipeline import PipelineResult, run_job
    from collector.io.formats.ronin.info import INFO_NAME, RoninInfo

    name = task.source.name
    local = store.root if isinstance(store, LocalStore) else None
    infos: list[RoninInfo] = []
    files: dict[str, dict[str, int]] = {}

    def place(result: PipelineResult) -> list[Path]:
        """Move the staged folders into the dataset (validation then runs on them there)."""
        if not checked:  # the inputs are read: the stamp must describe those bytes
            changed = _changed(task)
            if changed is not None:
                raise changed
            checked.append(True)
        if result.alignment_unconfirmed and not result.time_offset_reliable:
            why = next((w for w in result.warnings if w.startswith("clock offset not")), "")
            raise SyncError(
                why or "clock offset not estimated reliably",
                path=task.source.dump,
                hint=None
                if "--time-offset" in why
                else "pass --time-offset S when the clocks are known",
            )
        if result.alignment_unconfirmed:  # the output world's vertical is the accelerometer's
            assert result.up_axis_unsnapped_deg is not None
            raise SyncError(
                f"the accelerometer's up is {result.up_axis_unsnapped_deg:.1f} deg from every "
                "axis of the ground truth's world, whose vertical is an axis",
                path=task.source.dump,
                hint="check that acce.txt's axes match the gyroscope's and that the pose files "
                "belong to this IMU",
            )
        if local is None:
            for n in result.names:
                if store.exists(n) and owner(store, n) != name:
                    raise BuildError(
                        f"output folder exists and is not a compiled recording of {name}",
                        path=redact(store.url(n)),
                        hint="move it away, or choose another -o",
                    )
            infos.extend(RoninInfo.load(staging / n) for n in result.names)
            files.update({n: listing(staging / n) for n in result.names})
            return [staging / n for n in result.names]
        with placement_lock(local):  # checked and placed as one step
            for n in result.names:
                target = local / n
                if not target.exists():
                    continue
                if looks_like_dump(target):
                    raise BuildError(
                        "output folder would replace a raw dump",
                        path=target,
                        hint="choose another -o; inputs are never overwritten",
                    )
                if owner(store, n) != name:  # --force replaces only our own outputs
                    raise BuildError(
                        f"output folder exists and is not a compiled recording of {name}",
                        path=target,
                        hint="move it away, or choose another -o",
                    )
            infos.extend(RoninInfo.load(staging / n) for n in result.names)
            files.update({n: listing(staging / n) for n in result.names})
            pairs = [(staging / n, local / n) for n in result.names]
            place_dirs(
                pairs,
                force=True,
                ours=lambda p: (
                    owner(LocalStore(p.parent), p.name) == name and not looks_like_dump(p)
                ),
            )
        return [local / n for n in result.names]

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
            "built_at": now(),
        }
    )
    fp = task.base.fingerprint
    assert fp is not None
    for n in names:  # the stamps go last: a stamped folder is complete
        stamp = BuildStamp(
            recording=name, folder=n, fingerprint=fp, segments=names, files=files[n], entry=entry
        )
        stamp.save((local or staging) / n)
    if local is None:  # over what was there: the old stamp first, the new one last
        for n in names:
            store.remove(f"{n}/{STAMP_NAME}")
            store.remove(n)
            store.put_folder(staging / n, n, first=[INFO_NAME], last=STAMP_NAME)
    remove_stale(store, name, names)
    return entry


class InputChanged(BuildError):
    """An input file that changed between its hash (the fingerprint) and the end of the read."""


def _changed(task: Task) -> InputChanged | None:
    """Why the recording's compiled outputs would not be those of its fingerprint: an input
    file not as it was hashed (its reader saw other bytes, or may have)."""
    backend = get_backend(task.options.layout, task.source.dump)
    path = changed_input(task.source.dump, backend, task.inputs)
    if path is None:
        return None
    return InputChanged(
        "changed while it was compiled", path=path, hint="run again once the dump is complete"
    )


def _failed(task: Task, error: CollectorError) -> Outcome:
    return Outcome(failed(task.base, error.one_line()), no_space=isinstance(error, NoSpaceError))


def failed(base: RecordingEntry, reason: str, *, error_type: str | None = None) -> RecordingEntry:
    return base.model_copy(update={"status": "failed", "reason": reason, "error_type": error_type})
