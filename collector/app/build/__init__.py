"""``collector build``: every recording under a raw root -> one dataset folder, in parallel.

:func:`build_dataset` finds the dumps under RAW_ROOT (or reads a RoNIN-style list file), runs the
``collector run`` pipeline (and ``collector validate``) on each in worker processes, and writes

* ``DATASET_DIR/<name>/`` or ``<name>_s<k>/`` per recording, each with a ``build.json`` stamp;
* ``dataset.json`` (:class:`~collector.model.dataset.DatasetIndex`): one entry per recording with
  its status (ok / failed / skipped), reason, hours, segments, split, settings and tool version;
* ``list_train.txt``, ``list_val.txt``, ``list_test.txt``: compiled folder names, one per line
  (RoNIN's list format), split by source recording;
* ``dataset_summary.txt``: hours per split, device and layout.

Resume: a recording is skipped when each of its folders holds a ``build.json`` whose fingerprint
(sha256 over the input files' names, sizes and contents, the effective recipe, the formats and
the tool version) matches, whose segment list names exactly the folders present, and whose
recorded output files are all there. ``build.json`` is written only after the folders are in
place and validated, so a stamp implies complete outputs. The stamp is of the bytes compiled:
after the compile, before anything is placed, the worker hashes the inputs again and compares
each file's content, size, times and identity with the plan's; on a difference the recording
fails ("changed while it was compiled; run again") and nothing is placed.

Crash safety: a recording is compiled into a private staging folder (``core.files.TMP_PREFIX``)
inside DATASET_DIR, each complete folder is renamed into place, validated, stamped; stale folders
of the recording are removed last. A kill leaves only complete folders (possibly an unstamped or
partial set, which the next run rebuilds) and temporary folders, which the next run removes.
``dataset.json`` and the lists are rewritten atomically after every recording. An advisory lock
(``.collector-build.lock``, held by the build and its workers) keeps two builds apart. Ctrl-C,
SIGTERM and SIGHUP (:mod:`~collector.app.build.stop`) stop it cleanly: the workers clean up and end,
``dataset.json`` records what finished; stopped before its first ``dataset.json``, the build
removes the folders it created, so that nothing was written.

On object storage (RAW_ROOT or DATASET_DIR an fsspec URL, :mod:`collector.io.store`) a worker
compiles a local copy of its dump in local scratch, and uploads each folder with its stamp last
(no rename there): a folder without its stamp is incomplete to resume and to the lists.

Failure isolation: a recording that fails is recorded with its reason and the rest go on; a
worker process that dies (out of memory, a crash in native code) is replaced, and the recordings
it may have taken down are retried one at a time, so only the culprit is marked failed.

The package, by concern: ``sources`` (finding recordings, their names), ``fingerprint`` (input
digest and fingerprint), ``resume`` (what the folder holds, up to date or to repair),
``splits``, ``plan`` (inspecting the sources into entries and tasks), ``worker`` (one
recording), ``scheduler`` (the process pool and its supervision), ``runtime`` (the worker
processes' plumbing: the preloading forkserver, each worker's set-up), ``cluster`` (the same tasks
on a Dask cluster, ``--scheduler``), ``stop`` (the signals that
stop a build), ``lock``, ``index``
(``dataset.json``, lists, summary) and ``dataset`` (:func:`build_dataset`).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collector.app.build.dataset import BuildResult, build_dataset
    from collector.app.build.fingerprint import InputDigest, input_digest
    from collector.app.build.index import (
        LIST_FILES,
        SUMMARY_TXT,
        TLIO_LIST_FILES,
        device_biases,
        list_names,
        summarise,
        summary_text,
        write_index,
    )
    from collector.app.build.lock import LOCK_NAME
    from collector.app.build.resume import owned_outputs, up_to_date
    from collector.app.build.scheduler import usable_cores
    from collector.app.build.sources import Source, find_recordings, read_list_file
    from collector.app.build.splits import (
        DEFAULT_SPLIT,
        assign_split,
        assign_splits,
        check_split,
        parse_split,
    )
    from collector.app.build.worker import Outcome, Task, build_recording

#: Where each name lives: the package imports a module on first use of one of its names, so
#: that importing a light one (``collector.app.build.runtime``) does not import them all. (The
#: fingerprint function is ``collector.app.build.fingerprint.fingerprint``: the package's attribute
#: of that name is its module.)
_EXPORTS = {
    "BuildResult": "collector.app.build.dataset",
    "build_dataset": "collector.app.build.dataset",
    "InputDigest": "collector.app.build.fingerprint",
    "input_digest": "collector.app.build.fingerprint",
    "LIST_FILES": "collector.app.build.index",
    "SUMMARY_TXT": "collector.app.build.index",
    "TLIO_LIST_FILES": "collector.app.build.index",
    "device_biases": "collector.app.build.index",
    "list_names": "collector.app.build.index",
    "summarise": "collector.app.build.index",
    "summary_text": "collector.app.build.index",
    "write_index": "collector.app.build.index",
    "LOCK_NAME": "collector.app.build.lock",
    "owned_outputs": "collector.app.build.resume",
    "up_to_date": "collector.app.build.resume",
    "usable_cores": "collector.app.build.scheduler",
    "Source": "collector.app.build.sources",
    "find_recordings": "collector.app.build.sources",
    "read_list_file": "collector.app.build.sources",
    "DEFAULT_SPLIT": "collector.app.build.splits",
    "assign_split": "collector.app.build.splits",
    "assign_splits": "collector.app.build.splits",
    "check_split": "collector.app.build.splits",
    "parse_split": "collector.app.build.splits",
    "Outcome": "collector.app.build.worker",
    "Task": "collector.app.build.worker",
    "build_recording": "collector.app.build.worker",
}


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    return getattr(import_module(module), name)


__all__ = list(_EXPORTS)
