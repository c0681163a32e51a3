"""Running the recordings' tasks in worker processes, at most N at a time, biggest first.

Supervision is :class:`concurrent.futures.ProcessPoolExecutor`'s: a worker that dies breaks
the pool (:class:`BrokenProcessPool`); the scheduler then starts a new pool and retries the
recordings that were in flight one at a time, so only the culprit is marked failed. Workers
fork from a forkserver that imported the pipeline once (:mod:`collector.app.build.runtime`).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from collector.app.build.lock import DatasetLock
from collector.app.build.resume import remove_leftovers
from collector.app.build.runtime import init_worker, start_worker_server, worker_context
from collector.app.build.stop import deferred
from collector.app.build.worker import Outcome, Task, build_recording, failed
from collector.app.options import JobOptions
from collector.app.progress import REDRAW_S, Progress
from collector.core.forked import usable_cores
from collector.model.dataset import RecordingEntry

#: Seconds given to running workers to finish after Ctrl-C before they are interrupted too.
INTERRUPT_GRACE_S = 2.0


def run_tasks(
    tasks: list[Task],
    entries: dict[str, RecordingEntry],
    dataset_dir: Path | None,
    n_workers: int,
    lock: DatasetLock | None,
    progress: Progress,
    checkpoint: Callable[[], object],
    then: Callable[[Executor | None, int], object],
    no_space: set[str],
) -> None:
    """Run the tasks in a process pool, at most ``n_workers`` in flight, biggest first.

    Each outcome goes into ``entries`` (by source path), then ``checkpoint`` runs; the path of
    a recording that failed for want of space also goes into ``no_space``. Once every
    task has its outcome, ``then`` runs with the pool and its number of (now idle) workers, for
    the build's last work, or with ``(None, 0)`` when there is no healthy pool.
    """
    if not tasks:
        then(None, 0)
        return
    n_workers = min(n_workers, len(tasks))
    threads = max(1, usable_cores() // n_workers)
    queue = deque(sorted(tasks, key=lambda t: (-(t.base.input_bytes), t.source.path)))
    suspects: deque[Task] = deque()  # in flight when a worker died: retried one at a time
    running: dict[Future[Outcome], tuple[Task, float, bool]] = {}
    pool: ProcessPoolExecutor | None = None
    broken = False

    def finish(entry: RecordingEntry) -> None:
        entries[entry.path] = entry
        progress.finished(entry)
        checkpoint()

    def submit(task: Task, alone: bool) -> bool:
        assert pool is not None
        with deferred():  # a task it hands to a worker is in ``running`` for _interrupt
            try:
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
                if dataset_dir is not None:  # staging folders of the workers that died
                    remove_leftovers(dataset_dir)
            if pool is None:
                pool = _new_pool(n_workers, lock, threads, tasks[0].options)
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
                            failed(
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
                if outcome.no_space:
                    no_space.add(outcome.entry.path)
                finish(outcome.entry)
            progress.tick({t.source.name: start for t, start, _ in running.values()})
        if broken:
            then(None, 0)
        else:
            then(pool, n_workers)
    except KeyboardInterrupt:
        if pool is not None:
            _interrupt(pool, running)
            pool = None
        for fut in running:  # record what finished meanwhile
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                outcome = fut.result()
                if outcome.entry.status == "ok":
                    entries[outcome.entry.path] = outcome.entry
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _new_pool(
    n_workers: int, lock: DatasetLock | None, threads: int, options: JobOptions
) -> ProcessPoolExecutor:
    start_worker_server(options.formats, options.validation)  # when not started early
    ctx = worker_context(options.formats, options.validation)
    return ProcessPoolExecutor(
        max_workers=n_workers,
        mp_context=ctx,
        initializer=init_worker,
        initargs=(None if lock is None else lock.for_workers(), threads, os.getpid()),
    )


def _interrupt(pool: ProcessPoolExecutor, running: dict) -> None:
    """After Ctrl-C: workers that got it too clean up and return; interrupt the others.

    Then wait (bounded) for every worker to end: one still starting when the build exits would
    find the pool's semaphores gone and print a traceback. A worker that is starting ignores
    Ctrl-C until its handler is set, so the others are interrupted again once a second.
    """
    processes = multiprocessing.active_children()  # the pool's workers: our only children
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


def _signal_all(processes: list, signum: int) -> None:
    for proc in processes:
        try:
            os.kill(proc.pid, signum)
        except (OSError, TypeError):  # gone already, or never started
            pass
