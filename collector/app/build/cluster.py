"""Running the recordings' tasks on a Dask distributed cluster (``collector build --scheduler``).

The build process is the cluster's client: it planned the build, and it alone writes
``dataset.json``, the lists and the dataset page. Each recording is one task,
:func:`~collector.app.build.worker.build_on_cluster`, which compiles and places it exactly as a
local worker does (same fingerprints, same staging and atomic placement, the stamp last).

What the cluster retries: a task whose worker is lost (killed, out of memory, its machine gone)
is run again by the scheduler on another worker, up to Dask's ``distributed.scheduler.
allowed-failures`` (3 by default); a task that keeps killing workers then fails with the
reason. A recording that fails for its data is not retried: its failure is the answer.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from collector.app.build.worker import Outcome, Task, build_on_cluster, failed
from collector.app.progress import REDRAW_S, Progress
from collector.core.errors import UsageError, described
from collector.io.store import redact

if TYPE_CHECKING:
    from distributed import Client

    from collector.model.dataset import RecordingEntry

#: ``--scheduler`` for a Dask LocalCluster started by the build.
LOCAL = "local"
#: Dask's own setting of the scheduler's address (its configuration key ``scheduler-address``).
ADDRESS_VARIABLE = "DASK_SCHEDULER_ADDRESS"
#: Seconds to wait for the scheduler to answer before the build is refused.
CONNECT_TIMEOUT_S = 20


def run_tasks_on_cluster(
    tasks: list[Task],
    entries: dict[str, RecordingEntry],
    client: Client,
    progress: Progress,
    checkpoint: Callable[[], object],
    no_space: set[str],
) -> None:
    """Run every task on the cluster of ``client``; each outcome goes into ``entries``, then
    ``checkpoint`` runs."""
    from distributed import wait

    if not tasks:
        return
    futures = {
        client.submit(build_on_cluster, task, key=_key(task), pure=False): task
        for task in sorted(tasks, key=lambda t: (-(t.base.input_bytes), t.source.path))
    }
    by_key = {f.key: t for f, t in futures.items()}
    started: dict[str, float] = {}
    pending = set(futures)
    try:
        while pending:
            try:
                wait(pending, timeout=REDRAW_S, return_when="FIRST_COMPLETED")
            except TimeoutError:  # (Dask's wait raises where concurrent.futures' returns)
                pass
            done = {f for f in pending if f.done()}
            pending -= done
            for fut in done:
                task = futures[fut]
                outcome = _outcome(fut, task)
                started.pop(task.source.name, None)
                if outcome.traceback:
                    progress.message(outcome.traceback)
                if outcome.no_space:
                    no_space.add(outcome.entry.path)
                entries[outcome.entry.path] = outcome.entry
                progress.finished(outcome.entry)
                checkpoint()
            for key in _processing(client):
                running = by_key.get(key)
                if running is not None and running.source.name not in started:
                    started[running.source.name] = time.monotonic()
                    progress.started(running.source.name)
            progress.tick(started)
    except KeyboardInterrupt:
        client.cancel(list(pending))  # a task already running on a worker runs to its end
        raise


def _key(task: Task) -> str:
    fp = task.base.fingerprint or "unplanned"
    return f"collector-build-{task.source.name}-{fp[:16]}"


def _outcome(future: Any, task: Task) -> Outcome:
    from distributed import KilledWorker

    try:
        outcome = future.result()
    except KilledWorker:
        return Outcome(
            failed(
                task.base,
                "the Dask workers running it died each time it was tried (killed, out of "
                "memory, or a crash in native code)",
            )
        )
    except Exception as exc:  # the task could not run there (unpicklable, a missing module)
        reason = redact(f"the cluster could not run it: {described(exc)}")
        reason = reason.replace("\n", " ")
        return Outcome(failed(task.base, reason, error_type=type(exc).__name__))
    assert isinstance(outcome, Outcome)
    return outcome


def _processing(client: Client) -> set[str]:
    """The keys the cluster's workers are running now (for the progress display)."""
    try:
        return {k for keys in client.processing().values() for k in keys}
    except Exception:  # a scheduler going away: the next wait says so
        return set()


@contextmanager
def connect(scheduler: str, n_workers: int) -> Iterator[Client]:
    """A client of the cluster at ``scheduler`` (``local``: a LocalCluster of ``n_workers``
    processes, closed afterwards); no scheduler there is a one-line :class:`UsageError`."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UsageError(
            f"--scheduler {redact(scheduler)} needs Dask's distributed scheduler, which is not "
            "installed",
            hint="pip install 'collector[dask]'",
        ) from None
    # The cluster's own log lines (worker restarts, closing comms) are not the build's to show.
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler == LOCAL:
        with (
            LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client
        return
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(
            f"no Dask scheduler answers at {redact(scheduler)} ({type(exc).__name__}: "
            f"{redact(str(exc))})",
            hint=f"start one ('dask scheduler'), or check --scheduler and {ADDRESS_VARIABLE}",
        ) from None
    try:
        yield client
    finally:
        client.close()
