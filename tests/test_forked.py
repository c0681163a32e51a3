"""collector.core.forked: a function run in a child gives the result it gives inline, and any
failure of the child (exception, crash, hang, unpicklable result) falls back to running it
inline."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from collector.core import forked

pytestmark = [
    pytest.mark.unit,
    pytest.mark.skipif(not forked.ENABLED, reason="fork is only used on Linux"),
]

PARENT = os.getpid()


def where() -> str:
    return "parent" if os.getpid() == PARENT else "child"


def test_a_large_result_comes_back_from_the_child_unchanged() -> None:
    data = np.random.default_rng(1).standard_normal(1_000_000)  # 8 MB: many pipe buffers

    def work() -> tuple[str, np.ndarray]:
        return where(), np.cumsum(data)

    job = forked.start(work, timeout_s=60)
    assert job.in_child
    ran, result = job.result()
    assert ran == "child" and job.in_child
    assert np.array_equal(result, np.cumsum(data))


def test_an_exception_in_the_child_is_computed_again_in_the_parent() -> None:
    def work() -> str:
        if where() == "child":
            raise RuntimeError("only in the child")
        return "inline"

    assert forked.start(work, timeout_s=60).result() == "inline"


def test_a_real_error_is_raised_in_the_parent() -> None:
    def work() -> None:
        raise ValueError("bad data")

    job = forked.start(work, timeout_s=60)
    with pytest.raises(ValueError, match="bad data"):
        job.result()


def test_a_child_that_dies_is_replaced_by_the_parent() -> None:
    def work() -> str:
        if where() == "child":
            os._exit(3)
        return "inline"

    assert forked.start(work, timeout_s=60).result() == "inline"


def test_a_child_past_its_deadline_is_killed_and_the_parent_computes() -> None:
    def work() -> str:
        if where() == "child":
            time.sleep(60)
        return "inline"

    job = forked.start(work, timeout_s=0.5)
    pid = job._pid
    t0 = time.monotonic()
    assert job.result() == "inline"
    assert time.monotonic() - t0 < 10
    with pytest.raises(ChildProcessError):  # killed and reaped: no zombie left
        os.waitpid(pid, os.WNOHANG)


def test_a_result_that_does_not_pickle_is_computed_in_the_parent() -> None:
    def work() -> object:
        return (lambda: 0) if where() == "child" else "inline"

    assert forked.start(work, timeout_s=60).result() == "inline"


def test_disabled_runs_inline_when_the_result_is_asked_for(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(forked, "ENABLED", False)
    calls: list[str] = []

    def work() -> str:
        calls.append(where())
        return "done"

    job = forked.start(work, timeout_s=60)
    assert not job.in_child and calls == []
    assert job.result() == "done" and calls == ["parent"]


def test_no_fork_asked_runs_inline_when_the_result_is_asked_for() -> None:
    calls: list[str] = []

    def work() -> str:
        calls.append(where())
        return "done"

    job = forked.start(work, timeout_s=60, fork=False)
    assert not job.in_child and calls == []
    assert job.result() == "done" and calls == ["parent"]


def test_a_child_whose_result_is_not_asked_for_is_reaped_when_the_caller_fails() -> None:
    def work() -> str:
        time.sleep(60)
        return "late"

    t0 = time.monotonic()
    with pytest.raises(KeyError), forked.start(work, timeout_s=60) as job:
        pid = job._pid
        raise KeyError("the caller's own work failed")
    assert time.monotonic() - t0 < 10
    with pytest.raises(ChildProcessError):  # killed and reaped: no zombie left
        os.waitpid(pid, os.WNOHANG)
