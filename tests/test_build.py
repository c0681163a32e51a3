"""``collector build``: discovery, resume, failure isolation, crash safety, splits, the CLI."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from collector import __version__
from collector.app.build import (
    LIST_FILES,
    LOCK_NAME,
    SUMMARY_TXT,
    Source,
    Task,
    assign_split,
    assign_splits,
    build_recording,
    find_recordings,
    input_digest,
    list_names,
    parse_split,
)
from collector.app.options import JobOptions
from collector.cli import app
from collector.core.errors import UsageError
from collector.core.files import TMP_PREFIX
from collector.model.dataset import (
    DATASET_JSON,
    STAMP_NAME,
    BuildStamp,
    DatasetIndex,
    RecordingEntry,
    SegmentEntry,
)
from collector.testing.simulate import simulate
from tests.conftest import REAL_NS, REAL_ROOT, assert_one_line_error, make_dump, real_recording
from tests.loaders import tlio_memmapped

runner = CliRunner()
GOOD_SIM = ("walk_a", "walk_b", "walk_c")  # walk_b has a tracking gap: two segments
SEGMENTS = {"walk_a": ["walk_a"], "walk_b": ["walk_b_s0", "walk_b_s1"], "walk_c": ["walk_c"]}
#: Seconds a subprocess build may take before a test gives up on it.
DEADLINE_S = 120.0


def cli(*args: object):
    return runner.invoke(app, ["build", *(str(a) for a in args)])


def make_broken(folder: Path) -> Path:
    """Looks like an ARCore dump (the marker files exist) but its accelerometer holds no rows."""
    return make_dump(folder, acce="# Created at 1724919365238\n")


@pytest.fixture(scope="module")
def raw_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three simulated walks (one nested, one split by a gap), a broken dump, the real recording
    when present (as a symbolic link: never copied), and a folder that is not a dump."""
    root = tmp_path_factory.mktemp("raw")
    simulate(root / "walk_a", minutes=0.5, seed=11)
    simulate(root / "walk_b", minutes=0.75, seed=12, gap_s=2.0)
    simulate(root / "phone2" / "walk_c", minutes=0.5, seed=13)
    make_broken(root / "broken")
    (root / "notes").mkdir()
    (root / "notes" / "readme.txt").write_text("not a dump\n")
    if (REAL_ROOT / REAL_NS).is_dir():
        (root / "real").symlink_to(REAL_ROOT / REAL_NS, target_is_directory=True)
    return root


def expected_names(raw: Path) -> set[str]:
    names = set(GOOD_SIM)
    if (raw / "real").exists():
        names.add(REAL_NS)
    return names


@pytest.fixture(scope="module")
def clean(raw_root: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """One uninterrupted build of ``raw_root`` through the CLI (the reference of other tests)."""
    out = tmp_path_factory.mktemp("clean") / "dataset"
    result = cli(raw_root, "-o", out, "--workers", 2, "--quiet")
    return out, result


def load(ds: Path) -> DatasetIndex:
    return DatasetIndex.load(ds)


def by_name(index: DatasetIndex) -> dict[str, RecordingEntry]:
    return {e.name: e for e in index.recordings}


def read_list(path: Path) -> list[str]:
    """The way RoNIN reads a list file."""
    with open(path) as f:
        return [s.strip().split(",")[0] for s in f.readlines() if len(s) > 0 and s[0] != "#"]


def h5_arrays(path: Path) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda n, o: arrays.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None
        )
    return arrays


def file_states(ds: Path) -> dict[str, tuple[int, int]]:
    """Relative path -> (inode, mtime_ns) of every file under the recording folders."""
    return {
        str(p.relative_to(ds)): (p.stat().st_ino, p.stat().st_mtime_ns)
        for d in ds.iterdir()
        if d.is_dir()
        for p in sorted(d.rglob("*"))
        if p.is_file()
    }


def compiled_view(ds: Path) -> dict[str, tuple[str, str | None, list[str], str | None]]:
    """What must match between two builds of the same inputs (skipped counts as built)."""
    view = {}
    for e in load(ds).recordings:
        status = "ok" if e.status == "skipped" else e.status
        view[e.name] = (status, e.split, [s.name for s in e.segments], e.fingerprint)
    return view


def assert_same_data(a: Path, b: Path) -> None:
    folders_a = sorted(p.name for p in a.iterdir() if p.is_dir())
    assert folders_a == sorted(p.name for p in b.iterdir() if p.is_dir())
    for name in folders_a:
        xa, xb = h5_arrays(a / name / "data.hdf5"), h5_arrays(b / name / "data.hdf5")
        assert xa.keys() == xb.keys(), name
        for key in xa:
            np.testing.assert_array_equal(xa[key], xb[key], err_msg=f"{name}/{key}")


def assert_lists_honest(ds: Path, *, interrupted: bool = False) -> None:
    """Lists cover exactly the compiled folders, are disjoint, and never split a recording.

    After a kill, a worker may have stamped a recording the build had no time to record: then
    every listed folder is complete, but not every complete folder is listed yet.
    """
    index = load(ds)
    lists = {split: read_list(ds / name) for split, name in LIST_FILES.items()}
    listed = [n for names in lists.values() for n in names]
    assert len(listed) == len(set(listed)), "a folder is in two lists"
    compiled = {s.name for e in index.recordings if e.compiled for s in e.segments}
    assert set(listed) == compiled
    on_disk = {p.name for p in ds.iterdir() if (p / STAMP_NAME).is_file()}
    assert set(listed) <= on_disk if interrupted else set(listed) == on_disk
    for e in index.recordings:
        homes = {split for split, names in lists.items() for s in e.segments if s.name in names}
        assert homes == ({e.split} if e.compiled else set()), e.name


# --- the scenario ----------------------------------------------------------------------


def test_scenario_builds_good_recordings_and_names_the_broken_one(raw_root, clean) -> None:
    real_recording(REAL_NS)  # skips with a reason when the shared recording is absent
    ds, result = clean
    assert result.exit_code == 1, result.output
    index = load(ds)
    entries = by_name(index)
    assert set(entries) == expected_names(raw_root) | {"broken"}  # 'notes' is no recording
    for name in expected_names(raw_root):
        e = entries[name]
        assert e.status == "ok", (name, e.reason)
        assert e.hours > 0 and e.segments and e.split in ("train", "val", "test")
        assert e.validation in ("pass", "warn"), (name, e.validation_failed)
        assert e.fingerprint and e.input_sha256 and e.tool_version and e.settings is not None
        for seg in e.segments:
            folder = ds / seg.name
            assert {"data.hdf5", "info.json", "data.parquet", "sync.json", "manifest.json",
                    "report.json", STAMP_NAME} <= {p.name for p in folder.iterdir()}  # fmt: skip
            assert (folder / "processed" / "data.csv").is_file()
    assert [s.name for s in entries["walk_b"].segments] == SEGMENTS["walk_b"]
    assert entries[REAL_NS].path == "real"  # named like the dump folder the link points to
    broken = entries["broken"]
    assert broken.status == "failed" and broken.split is None and not broken.segments
    assert "acce" in (broken.reason or "") and broken.error_type is None
    assert not list(ds.glob("broken*"))
    assert index.complete and index.counts["failed"] == 1
    assert index.summary.total.recordings == len(expected_names(raw_root))
    assert index.summary.total.hours == pytest.approx(sum(e.hours for e in index.recordings))
    assert sum(t.hours for t in index.summary.splits.values()) == pytest.approx(
        index.summary.total.hours
    )
    assert set(index.summary.layouts) == {"arcore-android"}
    assert_lists_honest(ds)
    summary = (ds / SUMMARY_TXT).read_text()
    assert "broken" in summary and "list_train.txt" in summary
    assert "broken" in result.stdout and "failed" in result.stdout
    assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]


def test_a_reason_that_mentions_a_full_disk_is_not_a_full_disk(tmp_path: Path) -> None:
    """Only a write that failed for want of space makes the build's answer exit 2: a broken
    dump whose name reads like that message is an ordinary failed recording (exit 1)."""
    raw = tmp_path / "raw"
    make_broken(raw / "no space left on device")
    result = cli(raw, "-o", tmp_path / "ds", "--workers", 1, "--quiet", "--no-validate")
    (entry,) = load(tmp_path / "ds").recordings
    assert entry.status == "failed" and "no space left on device" in (entry.reason or "")
    assert result.exit_code == 1, result.output


def test_rerun_skips_everything_without_rewriting(clean, raw_root) -> None:
    ds, _ = clean
    before = file_states(ds)
    listing_before = {p.name: p.read_text() for p in ds.glob("list_*.txt")}
    result = cli(raw_root, "-o", ds, "--workers", 2, "--quiet")
    assert result.exit_code == 1  # the broken dump is tried again and fails again
    entries = by_name(load(ds))
    assert {n for n, e in entries.items() if e.status == "skipped"} == expected_names(raw_root)
    assert entries["broken"].status == "failed"
    assert file_states(ds) == before, "an up-to-date recording was rewritten"
    assert {p.name: p.read_text() for p in ds.glob("list_*.txt")} == listing_before
    assert "up to date" in result.stderr


def test_up_to_date_build_exits_0_and_needs_no_worker(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    simulate(raw / "solo", minutes=0.5, seed=21)
    ds = tmp_path / "ds"
    assert cli(raw, "-o", ds, "--workers", 1, "--no-validate", "-q").exit_code == 0
    again = cli(raw, "-o", ds, "--no-validate", "-q")
    assert again.exit_code == 0 and load(ds).recordings[0].status == "skipped"
    assert "start" not in again.stderr  # nothing was handed to a worker


def test_force_and_changes_rebuild_exactly_what_changed(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    simulate(raw / "one", minutes=0.5, seed=31)
    simulate(raw / "two", minutes=0.5, seed=32)
    ds = tmp_path / "ds"
    assert cli(raw, "-o", ds, "--workers", 2, "--no-validate", "-q").exit_code == 0
    states = file_states(ds)

    forced = cli(raw, "-o", ds, "--workers", 2, "--no-validate", "--force", "-q")
    assert forced.exit_code == 0
    assert {e.status for e in load(ds).recordings} == {"ok"}
    renewed = file_states(ds)
    assert all(renewed[k] != states[k] for k in states if k.endswith("data.hdf5"))

    with (raw / "two" / "gyro.txt").open("a") as fh:  # new input content: only 'two' rebuilds
        fh.write("# appended comment\n")
    after_input = cli(raw, "-o", ds, "--workers", 2, "--no-validate", "-q")
    assert after_input.exit_code == 0
    entries = by_name(load(ds))
    assert (entries["one"].status, entries["two"].status) == ("skipped", "ok")

    hz = cli(raw, "-o", ds, "--workers", 2, "--no-validate", "--hz", 100, "-q")
    assert hz.exit_code == 0
    entries = by_name(load(ds))
    assert {e.status for e in entries.values()} == {"ok"}  # new settings: everything rebuilds
    assert all(e.settings and e.settings.resample.hz == 100 for e in entries.values())
    assert load(ds).overrides == {"hz": 100.0}
    with h5py.File(ds / "one" / "data.hdf5") as f:
        assert np.median(np.diff(f["synced/time"][()])) == pytest.approx(0.01)

    turned_on = cli(raw, "-o", ds, "--workers", 2, "--hz", 100, "-q")  # validation is a setting
    assert {e.status for e in load(ds).recordings} == {"ok"}
    assert turned_on.exit_code == 0 and (ds / "one" / "report.json").is_file()


# --- the caller's working folder ---------------------------------------------------------------

#: The installed console script (``[project.scripts]``), beside this interpreter.
SCRIPT = shutil.which("collector", path=str(Path(sys.executable).parent))


def _namespace_folder(cwd: Path) -> None:  # a clone's parent: collector/ without __init__.py
    (cwd / "collector" / "collector").mkdir(parents=True)
    (cwd / "collector" / "README.md").write_text("a clone\n")


def _older_checkout(cwd: Path) -> None:  # a package of that name, which says when it is imported
    (cwd / "collector").mkdir()
    (cwd / "collector" / "__init__.py").write_text(
        "import pathlib\n"
        "pathlib.Path(__file__).with_name('imported').write_text('yes')\n"
        "__version__ = '0.0.old'\n"
    )


@pytest.mark.skipif(SCRIPT is None, reason="the collector console script is not installed")
@pytest.mark.parametrize("stray", [_namespace_folder, _older_checkout], ids=["clone", "checkout"])
def test_build_from_a_folder_holding_a_collector_folder_runs_the_installed_code(
    tmp_path: Path, stray
) -> None:
    """Neither the build nor its workers (nor their forkserver, started by ``python -c``)
    import a ``collector/`` of the working folder."""
    cwd = tmp_path / "work"
    cwd.mkdir()
    stray(cwd)
    simulate(cwd / "raw" / "walk", minutes=0.3, seed=61)
    assert SCRIPT is not None
    version = subprocess.run([SCRIPT, "--version"], cwd=cwd, capture_output=True, text=True)
    assert version.returncode == 0 and version.stdout.strip() == f"collector {__version__}"
    done = subprocess.run(
        [SCRIPT, "build", "raw", "-o", "ds", "--workers", "1", "--no-validate", "-q"],
        cwd=cwd, capture_output=True, text=True, timeout=DEADLINE_S,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (entry,) = load(cwd / "ds").recordings
    assert entry.status == "ok" and entry.tool_version == __version__
    assert not (cwd / "collector" / "imported").exists(), "the stray package was imported"


def test_python_m_collector_under_a_shadowing_folder_runs_the_installed_package(
    tmp_path: Path,
) -> None:
    """``python -m`` puts the working folder first: a folder named collector/ there without an
    __init__.py (a clone's parent) would become the package; the installed one runs instead,
    for --version and for a whole run."""
    _namespace_folder(tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "collector", "--version"], cwd=tmp_path, capture_output=True,
        text=True,
    )  # fmt: skip
    assert done.returncode == 0 and done.stdout.strip() == f"collector {__version__}", done
    assert done.stderr == ""
    simulate(tmp_path / "walk", minutes=0.3, seed=62)
    run = subprocess.run(
        [sys.executable, "-m", "collector", "run", "walk", "-o", "out", "--formats", "ronin"],
        cwd=tmp_path, capture_output=True, text=True, timeout=DEADLINE_S,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "out" / "walk" / "data.hdf5").is_file()


# --- crash safety ------------------------------------------------------------------------------


def _start_build(raw: Path, ds: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "collector.cli", "build", str(raw), "-o", str(ds), "--quiet",
         *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,  # its own process group: the signal reaches every worker
    )  # fmt: skip


def a_worker_is_busy(ds: Path) -> bool:
    """A worker is compiling into ``ds``: its staging folder is there."""
    try:
        return any(p.name.startswith(f"{TMP_PREFIX}build-") for p in ds.iterdir())
    except OSError:
        return False


def _wait_for(cond: Callable[[], bool], proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + DEADLINE_S
    try:
        while not cond():
            if proc.poll() is not None:
                pytest.fail(f"build ended before the kill: {proc.communicate()}")
            if time.monotonic() > deadline:
                pytest.fail("build made no progress")
            time.sleep(0.02)
    except BaseException:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        raise


def _first_recording_visible(ds: Path) -> bool:
    try:
        return load(ds).counts["ok"] >= 1
    except (OSError, ValueError):
        return False


def _our_lines(stderr: str) -> list[str]:
    """The lines of stderr that are not progress (``--quiet`` prints one per event)."""
    progress = ("checking ", "build: ", "[")
    return [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith(progress)]


@pytest.mark.parametrize(
    "sig", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM], ids=["SIGKILL", "SIGINT", "SIGTERM"]
)
def test_killed_build_resumes_to_the_clean_result(raw_root, clean, tmp_path, sig) -> None:
    ds = tmp_path / "ds"
    proc = _start_build(raw_root, ds, "--workers", "1")
    _wait_for(lambda: _first_recording_visible(ds), proc)
    time.sleep(0.3)  # into the second recording
    os.killpg(proc.pid, sig)
    _out, err = proc.communicate(timeout=DEADLINE_S)
    if sig != signal.SIGKILL:  # one line of ours, workers and semaphores cleaned up
        what = "interrupted" if sig == signal.SIGINT else "stopped by SIGTERM"
        assert proc.returncode == 128 + sig, err
        assert _our_lines(err) == [
            f"collector build: {what}; {ds / DATASET_JSON} records what finished, the same "
            "command resumes"
        ], err
        assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)], "not cleaned up"
    interrupted = load(ds)
    assert not interrupted.complete and interrupted.counts["pending"] >= 1
    assert_lists_honest(ds, interrupted=True)  # what is listed at any moment is complete

    resumed = cli(raw_root, "-o", ds, "--workers", 2, "--quiet")
    assert resumed.exit_code == 1, resumed.output
    index = load(ds)
    assert index.complete and index.counts["pending"] == 0
    assert index.counts["skipped"] >= 1  # work done before the kill was kept
    clean_ds, _ = clean
    assert compiled_view(ds) == compiled_view(clean_ds)
    assert_same_data(ds, clean_ds)
    assert_lists_honest(ds)
    for name in LIST_FILES.values():
        assert (ds / name).read_text() == (clean_ds / name).read_text()
    assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]


@pytest.mark.parametrize(
    ("sig", "to_group"), [(signal.SIGTERM, False), (signal.SIGHUP, True)],
    ids=["SIGTERM-to-the-build", "SIGHUP-to-the-group"],
)  # fmt: skip
def test_a_stop_signal_stops_the_workers_and_says_one_line(
    tmp_path: Path, sig: int, to_group: bool
) -> None:
    """SIGTERM (a service manager) or SIGHUP (a closed terminal), to the build alone or to its
    process group: one line of ours, exit 128 + signum, no warning of leaked semaphores, no
    temporary folder, and no process of the build left running."""
    psutil = pytest.importorskip("psutil")
    raw = tmp_path / "raw"
    for i in range(3):
        simulate(raw / f"w{i}", minutes=0.3, seed=80 + i)
    ds = tmp_path / "ds"
    proc = _start_build(raw, ds, "--workers", "2", "--no-validate")

    _wait_for(lambda: a_worker_is_busy(ds), proc)
    spawned = psutil.Process(proc.pid).children(recursive=True)  # forkserver, workers, tracker
    (os.killpg if to_group else os.kill)(proc.pid, sig)
    _out, err = proc.communicate(timeout=DEADLINE_S)
    try:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(
            p.is_running() and p.status() != psutil.STATUS_ZOMBIE for p in spawned
        ):
            time.sleep(0.1)
        alive = [p for p in spawned if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    finally:
        for p in spawned:  # only when the test fails: never leave them running
            if p.is_running():
                p.kill()
    assert proc.returncode == 128 + sig, err
    name = signal.Signals(sig).name
    assert _our_lines(err) == [
        f"collector build: stopped by {name}; {ds / DATASET_JSON} records what finished, the "
        "same command resumes"
    ], err
    assert not alive, f"processes of the stopped build still running: {alive}"
    assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)], "not cleaned up"
    index = load(ds)
    assert not index.complete
    assert_lists_honest(ds, interrupted=True)


@pytest.mark.unit
def test_a_stop_signal_held_back_is_raised_after_the_block_and_only_once() -> None:
    from collector.app.build.stop import Stopped, deferred, stopping_on_signals

    with stopping_on_signals():
        with pytest.raises(Stopped) as stopped:
            with deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # (the handler would run here)
                reached = True
        assert reached and stopped.value.signum == signal.SIGTERM
        assert stopped.value.exit_code == 143 and stopped.value.signal_name == "SIGTERM"
        os.kill(os.getpid(), signal.SIGTERM)  # a second one, while the build cleans up: ignored
        time.sleep(0.05)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def _stop_in(monkeypatch: pytest.MonkeyPatch, where: str, exc: BaseException) -> None:
    import collector.app.build.dataset as dataset_module

    def stop(*args: object, **kwargs: object) -> None:
        raise exc

    monkeypatch.setattr(dataset_module, where, stop)


def test_stopped_before_anything_was_written_says_so_and_leaves_no_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The line is true at every instant: before the index is written, nothing is, and the
    folders the build created (the lock file in them) are removed again."""
    from collector.app.build.stop import Stopped

    raw = tmp_path / "raw"
    make_dump(raw / "rec")
    out = tmp_path / "new" / "deeper" / "ds"
    _stop_in(monkeypatch, "make_plan", KeyboardInterrupt())  # after the folder and its lock
    result = cli(raw, "-o", out, "-q")
    assert result.exit_code == 130
    assert _our_lines(result.stderr) == [
        f"collector build: interrupted; nothing was written to {out}"
    ]
    assert not (tmp_path / "new").exists()

    existing = tmp_path / "empty"  # a folder that was there stays, as it was: empty
    existing.mkdir()
    _stop_in(monkeypatch, "make_plan", Stopped(signal.SIGTERM))
    result = cli(raw, "-o", existing, "-q")
    assert result.exit_code == 143
    assert _our_lines(result.stderr) == [
        f"collector build: stopped by SIGTERM; nothing was written to {existing}"
    ]
    assert list(existing.iterdir()) == []

    _stop_in(monkeypatch, "gather_sources", Stopped(signal.SIGHUP))  # before the folder
    result = cli(raw, "-o", out, "-q")
    assert result.exit_code == 129 and not (tmp_path / "new").exists()
    assert "nothing was written" in result.stderr


def test_stopped_once_the_index_is_written_says_it_records_what_finished(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    raw = tmp_path / "raw"
    make_dump(raw / "rec")
    ds = tmp_path / "ds"
    _stop_in(monkeypatch, "run_tasks", KeyboardInterrupt())  # the index says: pending
    result = cli(raw, "-o", ds, "-q")
    assert result.exit_code == 130
    assert _our_lines(result.stderr) == [
        f"collector build: interrupted; {ds / DATASET_JSON} records what finished, the same "
        "command resumes"
    ]
    index = load(ds)
    assert not index.complete and index.counts["pending"] == 1


def _copy_dataset(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, symlinks=True)
    (dst / LOCK_NAME).unlink(missing_ok=True)
    return dst


def _drop_second_segment(ds: Path) -> str:  # killed between the renames of walk_b's folders
    shutil.rmtree(ds / "walk_b_s1")
    return "walk_b"


def _drop_a_stamp(ds: Path) -> str:  # killed between the stamps
    (ds / "walk_b_s1" / STAMP_NAME).unlink()
    return "walk_b"


def _truncate_an_output(ds: Path) -> str:  # a damaged output file
    path = ds / "walk_a" / "data.parquet"
    path.write_bytes(path.read_bytes()[:100])
    return "walk_a"


def _leave_temporaries(ds: Path) -> str:  # killed inside run_pipeline and inside place_dirs
    (ds / f"{TMP_PREFIX}build-walk_c-x" / "walk_c").mkdir(parents=True)
    (ds / f"{TMP_PREFIX}old-walk_a-1").mkdir()
    (ds / f"{TMP_PREFIX}abc").write_text("half a dataset.json")
    return ""


def _leave_a_stale_segment(ds: Path) -> str:  # killed before the stale folders were removed
    shutil.copytree(ds / "walk_b_s1", ds / "walk_b_s2")
    stamp = BuildStamp.load(ds / "walk_b_s2")
    stamp = stamp.model_copy(update={"folder": "walk_b_s2", "fingerprint": "0" * 64})
    (ds / "walk_b_s2" / STAMP_NAME).write_text(stamp.model_dump_json())
    return ""


@pytest.mark.parametrize(
    "damage",
    [_drop_second_segment, _drop_a_stamp, _truncate_an_output, _leave_temporaries,
     _leave_a_stale_segment],
)  # fmt: skip
def test_every_partial_state_is_repaired(raw_root, clean, tmp_path, damage) -> None:
    clean_ds, _ = clean
    ds = _copy_dataset(clean_ds, tmp_path / "ds")
    rebuilt = damage(ds)
    listed_before = {n: (clean_ds / n).read_text() for n in LIST_FILES.values()}
    result = cli(raw_root, "-o", ds, "--workers", 2, "--quiet")
    assert result.exit_code == 1
    entries = by_name(load(ds))
    statuses = {n: e.status for n, e in entries.items() if n != "broken"}
    assert statuses == {n: "ok" if n == rebuilt else "skipped" for n in expected_names(raw_root)}
    assert compiled_view(ds) == compiled_view(clean_ds)
    assert_same_data(ds, clean_ds)  # also: no stale or temporary folder is left
    assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]
    assert {n: (ds / n).read_text() for n in LIST_FILES.values()} == listed_before


# --- the stamp describes the bytes that were compiled --------------------------------------------


def _plan(raw: Path, ds: Path):  # type: ignore[no-untyped-def]
    """The build's plan of ``raw``: every input hashed, a task per recording to build."""
    from collector.app.build.plan import make_plan
    from collector.app.build.sources import gather_sources
    from collector.app.progress import Progress
    from collector.io.inputs.base import names as layouts
    from collector.io.store import LocalStore

    options = JobOptions(formats=("ronin",), validation=False)
    sources, _ = gather_sources(LocalStore(raw), LocalStore(ds), None)
    ds.mkdir(exist_ok=True)
    recipes = {n: options.effective_recipe(n) for n in layouts()}
    return make_plan(sources, LocalStore(ds), recipes, options, 1, Progress())


def _truncate_acce(dump: Path) -> str:
    with (dump / "acce.txt").open("r+b") as fh:
        fh.truncate(fh.seek(0, os.SEEK_END) // 2)
    return "acce.txt"


def _append_to_gyro(dump: Path) -> str:
    lines = (dump / "gyro.txt").read_text().splitlines(keepends=True)
    with (dump / "gyro.txt").open("a") as fh:
        fh.write(lines[-1])
    return "gyro.txt"


def _remove_magnet(dump: Path) -> str:
    (dump / "magnet.txt").unlink()
    return "magnet.txt"


def _same_size_other_bytes_same_mtime(dump: Path) -> str:
    path = dump / "android_sensor_pose.txt"
    st = path.stat()
    text = path.read_text()
    path.write_text(text[: len(text) // 2] + text[len(text) // 2 :].replace("1", "2", 1))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    return "android_sensor_pose.txt"


def _add_a_file(dump: Path) -> str:
    (dump / "notes.txt").write_text("written during the build\n")
    return "notes.txt"


@pytest.mark.parametrize(
    "change",
    [_truncate_acce, _append_to_gyro, _remove_magnet, _same_size_other_bytes_same_mtime,
     _add_a_file],
    ids=["truncated", "appended", "removed", "same-size-and-mtime", "new-file"],
)  # fmt: skip
def test_an_input_changed_after_its_hash_is_not_stamped(tmp_path: Path, change) -> None:
    """The fingerprint is of the hashed bytes: a recording whose input changed between the hash
    and the compile's read fails, named, with nothing placed, and the next build compiles it."""
    raw = tmp_path / "raw"
    simulate(raw / "walk", minutes=0.3, seed=51)
    saved = tmp_path / "saved"
    shutil.copytree(raw / "walk", saved, copy_function=shutil.copy2)
    ds = tmp_path / "ds"
    plan = _plan(raw, ds)
    (task,) = plan.tasks
    name = change(raw / "walk")  # after the hash, before the worker reads the dump
    outcome = build_recording(task)
    assert outcome.entry.status == "failed" and outcome.traceback is None
    assert outcome.entry.reason == (
        f"{raw / 'walk' / name}: changed while it was compiled; run again once the dump is complete"
    )
    assert sorted(p.name for p in ds.iterdir()) == [], "a folder was placed or left behind"

    shutil.rmtree(raw / "walk")  # the dump restored, its times too: the next build compiles it
    shutil.copytree(saved, raw / "walk", copy_function=shutil.copy2)
    rebuilt = build_dataset_quietly(raw, ds)
    assert [e.status for e in rebuilt.entries] == ["ok"]


def build_dataset_quietly(raw: Path, ds: Path):  # type: ignore[no-untyped-def]
    from collector.app.build import build_dataset

    return build_dataset(raw, ds, JobOptions(formats=("ronin",), validation=False), workers=1)


@pytest.mark.unit
def test_workers_drop_the_working_folder_from_sys_path(tmp_path: Path, monkeypatch) -> None:
    from collector.app.build.runtime import without_working_folder

    monkeypatch.chdir(tmp_path)
    path = ["", str(tmp_path), f"{tmp_path}/.", "/usr/lib/python3", str(tmp_path / "sub")]
    assert without_working_folder(path) == ["/usr/lib/python3", str(tmp_path / "sub")]


@pytest.mark.unit
def test_changed_input_sees_a_file_changed_and_restored(tmp_path: Path) -> None:
    """Same bytes and mtime again: the change time still shows that it was written meanwhile
    (whoever read it in between may have read other bytes)."""
    from collector.app.build.fingerprint import changed_input
    from collector.io.inputs.base import detect

    dump = make_dump(tmp_path / "d")
    backend = detect(dump)
    time.sleep(0.05)  # past the kernel's timestamp tick of the files' creation
    hashed = input_digest(dump, backend)
    assert changed_input(dump, backend, hashed) is None
    path = dump / "acce.txt"
    st, content = path.stat(), path.read_bytes()
    path.write_bytes(content[:100])
    path.write_bytes(content)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert input_digest(dump, backend) == hashed  # the content is as it was
    assert changed_input(dump, backend, hashed) == path


# --- failure isolation -------------------------------------------------------------------------


def test_a_bug_in_one_recording_is_recorded_with_its_traceback(tmp_path, monkeypatch) -> None:
    import collector.app.pipeline

    def boom(*args, **kwargs):
        raise RuntimeError("synthetic bug\nsecond line")

    monkeypatch.setattr(collector.app.pipeline, "run_pipeline", boom)
    dump = make_dump(tmp_path / "raw" / "rec")
    ds = tmp_path / "ds"
    ds.mkdir()
    base = RecordingEntry(name="rec", path="rec", source=str(dump), status="pending",
                          fingerprint="f" * 64)  # fmt: skip
    options = JobOptions(layout="arcore-android", formats=("ronin",), validation=False)
    task = Task(Source("rec", "rec", dump), str(ds), options, base, input_digest(dump))
    outcome = build_recording(task)
    assert outcome.entry.status == "failed"
    assert outcome.entry.error_type == "RuntimeError"
    assert outcome.entry.reason == "RuntimeError: synthetic bug second line"
    assert outcome.traceback and "Traceback" in outcome.traceback and "boom" in outcome.traceback
    assert list(ds.iterdir()) == [], "the staging folder was left behind"


def test_a_worker_that_dies_costs_no_recording(raw_root, clean, tmp_path) -> None:
    psutil = pytest.importorskip("psutil")
    ds = tmp_path / "ds"
    proc = _start_build(raw_root, ds, "--workers", "2")
    parent = psutil.Process(proc.pid)

    _wait_for(lambda: a_worker_is_busy(ds), proc)
    server = [c for c in parent.children() if "forkserver" in " ".join(c.cmdline())]
    workers = server[0].children() if server else []
    assert workers, "no worker process found"
    workers[0].kill()  # what the out-of-memory killer does
    out, err = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode == 1, (out, err)
    assert compiled_view(ds) == compiled_view(clean[0])
    assert_lists_honest(ds)
    assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]


def test_clashing_names_duplicates_and_foreign_folders_fail_alone(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    simulate(raw / "good", minutes=0.5, seed=41)
    simulate(raw / "site1" / "twin", minutes=0.5, seed=42)
    simulate(raw / "site2" / "twin", minutes=0.5, seed=43)  # same folder name: outputs clash
    shutil.copytree(raw / "good", raw / "good_copy")  # the same walk under a second name
    simulate(raw / "mine", minutes=0.5, seed=44)
    make_dump(raw / "list_train.txt")  # would replace a list file
    make_dump(raw / "odd,name")  # cannot be written in a list file
    ds = tmp_path / "ds"
    (ds / "mine").mkdir(parents=True)
    (ds / "mine" / "my_notes.txt").write_text("keep me")  # not ours: never overwritten
    result = cli(raw, "-o", ds, "--workers", 2, "--no-validate", "-q")
    assert result.exit_code == 1
    entries = {e.path: e for e in load(ds).recordings}
    assert entries["good"].status == "ok"
    assert entries["good_copy"].status == "failed"
    assert "same input files as recording good" in (entries["good_copy"].reason or "")
    for path in ("site1/twin", "site2/twin"):
        assert entries[path].status == "failed" and "name clash" in (entries[path].reason or "")
    assert entries["mine"].status == "failed" and "--force" in (entries["mine"].reason or "")
    assert "file of the dataset folder" in (entries["list_train.txt"].reason or "")
    assert "RoNIN's list format" in (entries["odd,name"].reason or "")
    assert (ds / "list_train.txt").is_file()
    assert (ds / "mine" / "my_notes.txt").read_text() == "keep me"
    assert not (ds / "twin").exists() and not (ds / "good_copy").exists()
    assert_lists_honest(ds)


def test_a_build_where_every_recording_failed_is_no_dataset(tmp_path: Path) -> None:
    """Said on stdout and in one error line, exit 1; no page (an earlier build's is removed),
    nothing listed; dataset.json records why each failed."""
    raw = tmp_path / "raw"
    simulate(raw / "walk", minutes=0.3, seed=71)
    ds = tmp_path / "ds"
    assert cli(raw, "-o", ds, "--workers", 1, "-q").exit_code == 0
    assert (ds / "index.html").is_file()
    make_broken(raw / "walk")  # its accelerometer now holds no rows
    make_broken(raw / "second")
    (raw / "second" / "gyro.txt").write_text("# other\n")
    result = cli(raw, "-o", ds, "--workers", 1, "-q")
    assert result.exit_code == 1
    errors = [ln for ln in result.stderr.splitlines() if ln.startswith("collector")]
    assert errors == [
        f"collector: error: none of the 2 recording(s) compiled, so {ds} holds no dataset; "
        f"{ds / DATASET_JSON} records why each failed"
    ]
    assert "none of 2 recording(s) compiled: no dataset" in result.stdout
    assert "dataset page" not in result.stdout and not (ds / "index.html").exists()
    assert all(read_list(ds / name) == [] for name in LIST_FILES.values())
    assert {e.status for e in load(ds).recordings} == {"failed"}


def test_an_unreadable_dump_fails_alone(tmp_path: Path, monkeypatch) -> None:
    import collector.app.build as build_module
    import collector.app.build.plan as plan_module

    raw = tmp_path / "raw"
    simulate(raw / "fine", minutes=0.5, seed=45)
    make_dump(raw / "locked")
    real_digest = plan_module.input_digest

    def digest(dump: Path, backend=None):  # type: ignore[no-untyped-def]
        if dump.name == "locked":
            raise PermissionError(13, "Permission denied", str(dump / "acce.txt"))
        return real_digest(dump, backend)

    monkeypatch.setattr(plan_module, "input_digest", digest)
    result = build_module.build_dataset(
        raw, tmp_path / "ds", JobOptions(validation=False), workers=1
    )
    assert result.exit_code == 1
    entries = {e.name: e for e in result.entries}
    assert entries["fine"].status == "ok"
    assert entries["locked"].status == "failed"
    assert (
        entries["locked"].reason
        == f"{raw / 'locked' / 'acce.txt'}: cannot be read (Permission denied)"
    )


def test_a_second_build_into_the_same_folder_is_refused(tmp_path: Path) -> None:
    import fcntl

    raw = tmp_path / "raw"
    make_dump(raw / "rec")
    ds = tmp_path / "ds"
    ds.mkdir()
    fd = os.open(ds / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)  # what a running build (or its worker) holds
        result = cli(raw, "-o", ds)
    finally:
        os.close(fd)
    assert result.exit_code == 2 and "another build" in result.stderr
    assert not (ds / DATASET_JSON).exists()


def test_the_workers_hold_the_lock_of_their_build(tmp_path: Path) -> None:
    """A worker holds the build's own locked file: the folder stays locked while it runs, even
    once the build has let go of it (as when the build is killed), and is free once it ends."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from collector.app.build.lock import DatasetLock
    from collector.app.build.runtime import init_worker
    from collector.core.errors import BuildError

    build = DatasetLock(tmp_path)
    build.acquire()
    pool = ProcessPoolExecutor(
        1, mp_context=multiprocessing.get_context("forkserver"), initializer=init_worker,
        initargs=(build.for_workers(), 1, os.getpid()),
    )  # fmt: skip
    try:
        assert pool.submit(os.getpid).result(timeout=DEADLINE_S) != os.getpid()
        assert build.fd is not None
        os.close(build.fd)  # the build's own descriptor is gone, not unlocked
        build.fd = None
        with pytest.raises(BuildError, match="another build"):
            DatasetLock(tmp_path).acquire()
    finally:
        pool.shutdown(wait=True)
    later = DatasetLock(tmp_path)
    later.acquire()  # the worker ended: the folder is free
    later.release()


@pytest.mark.parametrize("with_server_module", [True, False])
def test_the_worker_server_exits_without_the_teardown(tmp_path: Path, with_server_module) -> None:
    """The worker server skips the interpreter's teardown when its build ends (it would hold
    the build's stdout and stderr open meanwhile): exit work registered before the server's own
    module (here: a file written at exit) never runs. Without that module it does."""
    marker = tmp_path / "torn_down"
    (tmp_path / "exit_marker.py").write_text(
        f"import atexit, pathlib\natexit.register(pathlib.Path({str(marker)!r}).write_text, 'x')\n"
    )
    preload = ["exit_marker"] + (["collector.app.build.runtime"] if with_server_module else [])
    script = (
        "import multiprocessing\n"
        "from multiprocessing import forkserver\n"
        f"multiprocessing.get_context('forkserver').set_forkserver_preload({preload!r})\n"
        "forkserver.ensure_running()\n"
    )
    # capture_output: returns once the server, which shares the pipes, has exited too
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}  # the server's sys.path
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=DEADLINE_S, env=env
    )
    assert done.returncode == 0, done.stderr
    assert marker.exists() != with_server_module
    import collector.app.build.runtime  # noqa: F401  (imported here, outside a server: no effect)


def test_workers_fork_from_a_server_whose_preloaded_objects_are_frozen() -> None:
    """The worker server freezes what it preloaded (its own module is the preload's last), so a
    worker's garbage collector never walks those objects. In a fresh interpreter: the server's
    preload is fixed by whoever starts it first."""
    script = (
        "import gc\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from collector.app.build.runtime import SERVER_SETUP, preload, worker_context\n"
        "if __name__ == '__main__':\n"
        "    formats, validation = ['ronin'], False\n"
        "    assert preload(formats, validation)[-1] == SERVER_SETUP\n"
        "    with ProcessPoolExecutor(1, mp_context=worker_context(formats, validation)) as pool:\n"
        "        print(pool.submit(gc.get_freeze_count).result(), gc.get_freeze_count())\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=DEADLINE_S
    )
    assert done.returncode == 0, done.stderr
    in_worker, here = map(int, done.stdout.split())
    assert in_worker > 10_000 and here == 0


def test_a_build_into_a_new_folder_starts_its_worker_server_before_its_own_imports(
    raw_root, tmp_path
) -> None:
    """For a new or empty dataset folder the worker server starts before the build imports
    numpy and its models; for a folder with content, bad formats or a missing RAW_ROOT the
    build starts it later (or not at all). In fresh interpreters: one server per process."""
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "dataset.json").write_text("{}")
    (tmp_path / "empty").mkdir()
    cases = {
        (raw_root, tmp_path / "new", "ronin,parquet", True): True,
        (raw_root, tmp_path / "empty", " parquet ,tum", False): True,
        (raw_root, tmp_path / "used", "ronin", True): False,
        (raw_root, tmp_path / "new", "parquet", True): False,  # validation without ronin
        (raw_root, tmp_path / "new", "ronin,nope", True): False,
        (tmp_path / "no_raw", tmp_path / "new", "ronin", True): False,
    }
    for (raw, out, formats, validation), started in cases.items():
        script = (
            "import sys\n"
            "from multiprocessing import forkserver\n"
            "from pathlib import Path\n"
            "from collector.app.build.runtime import start_for_new_folder\n"
            f"start_for_new_folder(Path({str(raw)!r}), Path({str(out)!r}), {formats!r}, "
            f"{validation})\n"
            "print(forkserver._forkserver._forkserver_pid is not None, 'numpy' in sys.modules)\n"
        )
        done = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, timeout=DEADLINE_S
        )
        assert done.returncode == 0, done.stderr
        assert done.stdout.split() == [str(started), "False"], (out.name, formats)
    assert not (tmp_path / "new").exists()


# --- list files --------------------------------------------------------------------------------


def test_list_file_with_comments_types_and_a_missing_name(raw_root, tmp_path) -> None:
    listing = tmp_path / "my_list.txt"
    listing.write_text(
        "# recordings of the first session\n"
        "walk_a,handheld\n"
        "\n"
        "phone2/walk_c\n"
        "   # an indented comment\n"
        "walk_a\n"  # listed twice: built once
        "walk_zz,bag\n"
        "notes\n"  # a folder, but no dump
    )
    ds = tmp_path / "ds"
    result = cli(raw_root, "-o", ds, "--list", listing, "--workers", 2, "--no-validate", "-q")
    assert result.exit_code == 1
    index = load(ds)
    entries = by_name(index)
    assert set(entries) == {"walk_a", "walk_c", "walk_zz", "notes"}  # nothing else
    assert entries["walk_a"].status == "ok" and entries["walk_a"].list_type == "handheld"
    assert entries["walk_c"].status == "ok" and entries["walk_c"].path == "phone2/walk_c"
    missing = entries["walk_zz"]
    assert missing.status == "failed" and missing.list_type == "bag"
    assert "walk_zz" in (missing.reason or "") and "no such folder" in (missing.reason or "")
    assert entries["notes"].status == "failed"
    assert "no known recorder layout" in (entries["notes"].reason or "")
    assert index.list_file == str(listing.resolve())
    assert "listed twice" in result.stderr
    assert_lists_honest(ds)


def test_read_list_file_matches_ronins_reader(tmp_path: Path) -> None:
    from collector.app.build import read_list_file

    path = tmp_path / "l.txt"
    path.write_text("#c\na,x\nb\n\n c , y \n")
    assert read_list_file(path) == [("a", "x"), ("b", None), ("c", "y")]


# --- splits ------------------------------------------------------------------------------------


def _entry(name: str, segments: int) -> RecordingEntry:
    segs = [SegmentEntry(name=f"{name}_s{k}" if segments > 1 else name, hours=0.1, rows=10)
            for k in range(segments)]  # fmt: skip
    return RecordingEntry(name=name, path=name, source=name, status="ok", segments=segs,
                          hours=0.1 * segments)  # fmt: skip


def test_splits_follow_fractions_are_deterministic_and_stable_under_additions() -> None:
    fractions = (0.6, 0.3, 0.1)
    names = [f"rec{k:04d}" for k in range(3000)]
    first = {n: assign_split(n, 7, fractions) for n in names}
    counts = {s: sum(v == s for v in first.values()) / len(names) for s in ("train", "val", "test")}
    assert counts == pytest.approx({"train": 0.6, "val": 0.3, "test": 0.1}, abs=0.03)
    assert {n: assign_split(n, 7, fractions) for n in names} == first  # deterministic
    more = [*names, *(f"new{k}" for k in range(500))]
    entries = assign_splits([_entry(n, 1) for n in reversed(more)], 7, fractions)
    assert {e.name: e.split for e in entries if e.name in first} == first  # nobody moved
    other_seed = {n: assign_split(n, 8, fractions) for n in names}
    assert other_seed != first
    assert {assign_split(n, 7, (0.0, 0.0, 1.0)) for n in names} == {"test"}


def test_all_segments_of_a_walk_share_one_split() -> None:
    entries = assign_splits([_entry(f"walk{k}", 3) for k in range(60)], 0, (1 / 3, 1 / 3, 1 / 3))
    lists = {s: set(list_names(entries, s)) for s in ("train", "val", "test")}
    assert all(lists.values()), "a split is empty: the check below would prove nothing"
    for e in entries:
        homes = [s for s, names in lists.items() if names & {seg.name for seg in e.segments}]
        assert homes == [e.split]
        assert {seg.name for seg in e.segments} <= lists[e.split]
    failed = RecordingEntry(name="bad", path="bad", source="bad", status="failed")
    assert assign_splits([failed], 0, (1, 0, 0))[0].split is None


def test_adding_a_recording_keeps_existing_assignments(raw_root, clean, tmp_path) -> None:
    ds = _copy_dataset(clean[0], tmp_path / "ds")
    split = ("--split", "0.34,0.33,0.33", "--seed", 5)
    assert cli(raw_root, "-o", ds, *split, "-q").exit_code == 1  # all skipped: new draw only
    before = {e.name: e.split for e in load(ds).recordings}
    lists_before = {s: set(read_list(ds / n)) for s, n in LIST_FILES.items()}
    bigger = tmp_path / "raw"
    bigger.mkdir()
    for child in raw_root.iterdir():
        (bigger / child.name).symlink_to(child.resolve(), target_is_directory=True)
    simulate(bigger / "walk_new", minutes=0.5, seed=51)
    result = cli(bigger, "-o", ds, *split, "--workers", 2, "-q")
    assert result.exit_code == 1
    after = by_name(load(ds))
    assert {n: after[n].split for n in before} == before
    assert after["walk_new"].status == "ok" and after["walk_new"].split is not None
    for s, names in lists_before.items():
        assert names <= set(read_list(ds / LIST_FILES[s]))
    assert_lists_honest(ds)


def test_parse_split() -> None:
    assert parse_split("0.8,0.1,0.1") == (0.8, 0.1, 0.1)
    assert parse_split("1,0,0") == (1.0, 0.0, 0.0)
    for bad in ("0.8,0.1", "0.8,0.3,0.1", "a,b,c", "-0.1,0.6,0.5", "nan,0.5,0.5"):
        with pytest.raises(UsageError):
            parse_split(bad)


# --- discovery and command-line errors ---------------------------------------------------------


def test_find_recordings_walks_nested_folders_and_skips_the_dataset(raw_root, tmp_path) -> None:
    found = find_recordings(raw_root, exclude=[raw_root / "walk_a"])
    names = {p.relative_to(raw_root).as_posix() for p in found}
    expected = {"walk_b", "phone2/walk_c", "broken"} | ({"real"} if (raw_root / "real").exists()
                                                        else set())  # fmt: skip
    assert names == expected  # truth/ inside a dump and notes/ are not recordings


def test_input_digest_sees_content_not_time(tmp_path: Path) -> None:
    dump = make_dump(tmp_path / "d")
    first = input_digest(dump)
    os.utime(dump / "acce.txt", (0, 0))
    assert input_digest(dump) == first
    text = (dump / "gyro.txt").read_text()
    (dump / "gyro.txt").write_text(text.replace("1", "2", 1))  # same size, other content
    assert input_digest(dump).sha256 != first.sha256


def test_bad_raw_root_is_one_line_and_exit_2(tmp_path: Path) -> None:
    assert_one_line_error(cli(tmp_path / "nope", "-o", tmp_path / "ds"), "nope", "no such folder")
    (tmp_path / "file").write_text("x")
    assert_one_line_error(cli(tmp_path / "file", "-o", tmp_path / "ds"), "not a folder")
    (tmp_path / "empty").mkdir()
    assert_one_line_error(cli(tmp_path / "empty", "-o", tmp_path / "ds"), "no recordings found")
    assert not (tmp_path / "ds").exists()


def test_bad_options_are_one_line_and_exit_2(raw_root, tmp_path: Path) -> None:
    ds = tmp_path / "ds"
    assert_one_line_error(cli(raw_root, "-o", ds, "--split", "0.9,0.2,0.1"), "--split")
    assert_one_line_error(cli(raw_root, "-o", ds, "--list", tmp_path / "none.txt"), "list file")
    (tmp_path / "empty.txt").write_text("# nothing\n\n")
    assert_one_line_error(cli(raw_root, "-o", ds, "--list", tmp_path / "empty.txt"), "names no")
    assert_one_line_error(cli(raw_root, "-o", ds, "--hz", -5), "--hz")
    assert_one_line_error(cli(raw_root, "-o", raw_root), "RAW_ROOT itself")
    assert cli(raw_root, "-o", ds, "--workers", 0).exit_code == 2
    assert not ds.exists()


def test_build_json_and_dataset_json_schemas_are_exported() -> None:
    from collector.app.schemas import packaged, render

    for name, model in (("dataset.schema.json", DatasetIndex), ("build_stamp.schema.json",
                                                                  BuildStamp)):  # fmt: skip
        assert (packaged() / name).read_text() == render(model), (
            "run python -m collector.app.schemas"
        )
    doc = json.loads((packaged() / "dataset.schema.json").read_text())
    assert set(doc["$defs"]["RecordingEntry"]["properties"]["status"]["enum"]) == {
        "ok", "failed", "skipped", "pending",
    }  # fmt: skip


def test_tlio_lists_are_written_when_tlio_is_a_format(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    simulate(raw / "walk", minutes=0.5, seed=11)
    plain, tlio = tmp_path / "plain", tmp_path / "tlio"
    assert cli(raw, "-o", plain, "--formats", "ronin", "--no-validate", "-q").exit_code == 0
    assert not list(plain.glob("*_list.txt"))
    result = cli(raw, "-o", tlio, "--formats", "ronin,tlio", "--no-validate", "-q")
    assert result.exit_code == 0, result.output
    for split in ("train", "val", "test"):  # the same folders as RoNIN's lists
        assert (tlio / f"{split}_list.txt").read_text() == (tlio / f"list_{split}.txt").read_text()
    split = next(s for s in ("train", "val", "test") if (tlio / f"{s}_list.txt").read_text())
    assert list(tlio_memmapped(tlio, split)) == ["walk"]
