"""Hostile but realistic use: every case gives its documented exit code, one line on stderr
naming the file or option, the problem and the fix, and leaves every input byte-identical.

Data is made on the fly in temporary folders; commands run in-process through the CLI except
where a real process is the point (signals, dropped privileges).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from collector.build import LIST_FILES, list_names
from collector.build_models import DATASET_JSON, DatasetIndex
from collector.cli import app
from collector.fsutil import TMP_PREFIX
from collector.simulate import simulate
from tests.conftest import make_dump, tree_digest

runner = CliRunner()
#: The CLI in a fresh interpreter (for signals and dropped privileges).
COLLECTOR = [sys.executable, "-c", "from collector.cli import main; main()"]
#: Lines of ``collector build``'s progress on stderr.
PROGRESS = re.compile(r"build: \d+ recording|\[\d+/\d+\] |checking \d+ recordings")
#: Seconds a subprocess build may take before a test gives up on it.
DEADLINE_S = 120.0


def cli(*args: object):
    return runner.invoke(app, [os.fsdecode(a) if isinstance(a, Path) else str(a) for a in args])


def assert_refused(result, *needles: str, code: int = 2) -> str:
    """Exit ``code``, exactly one line on stderr, no traceback; returns the line.

    ``collector build`` also reports its progress on stderr: those lines are not counted.
    """
    stderr = result.stderr
    rc = result.exit_code if hasattr(result, "exit_code") else result.returncode
    lines = [ln for ln in stderr.splitlines() if ln.strip() and not PROGRESS.match(ln)]
    assert rc == code, (rc, stderr, getattr(result, "stdout", ""))
    assert "Traceback" not in stderr and len(lines) == 1, stderr
    assert lines[0].startswith("collector: error:"), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def sim_dump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short simulated ARCore walk (compiles in ~2 s, long enough for a reliable clock offset;
    its outputs take 3.6 MB without reports); tests copy it."""
    path = tmp_path_factory.mktemp("hostile") / "walk"
    simulate(path, minutes=0.35, seed=3)
    return path


@pytest.fixture
def walk(sim_dump: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(sim_dump, tmp_path / "walk"))


# --- 1-3: outputs never overlap or replace inputs -------------------------------------------


def test_ingest_never_writes_into_or_deletes_its_input(tmp_path: Path) -> None:
    proj = tmp_path / "proj"
    dump = make_dump(proj / "walk")
    (proj / "neighbour.txt").write_text("keep me\n")
    before = tree_digest(proj)
    for out in (dump, proj, dump / "rec"):
        assert_refused(cli("ingest", dump, "-o", out, "--force"), "input", str(out))
        assert_refused(cli("ingest", dump, "-o", out), str(out))
    assert tree_digest(proj) == before


def test_force_never_replaces_a_raw_dump_or_a_foreign_folder(walk: Path, tmp_path: Path) -> None:
    other = tmp_path / "a"
    dump_there = make_dump(other / "walk")  # a different raw dump with the same name
    foreign = tmp_path / "f" / "walk"
    foreign.mkdir(parents=True)
    (foreign / "thesis.tex").write_text("months of work\n")
    a_file = tmp_path / "notes.txt"
    a_file.write_text("not a folder\n")
    before = {p: tree_digest(p.parent) for p in (dump_there, foreign)}
    assert_refused(cli("run", walk, "-o", other, "--force"), str(dump_there), "--force")
    assert_refused(cli("run", walk, "-o", foreign.parent, "--force"), str(foreign))
    for out in (dump_there, foreign):
        assert_refused(cli("ingest", walk, "-o", out, "--force"), str(out), "not written")
    assert_refused(cli("ingest", walk, "-o", a_file, "--force"), str(a_file), "not a folder")
    assert_refused(cli("simulate", a_file, "--force"), str(a_file), "not a folder")
    assert_refused(cli("simulate", foreign, "--force"), str(foreign), "not written")
    assert {p: tree_digest(p.parent) for p in (dump_there, foreign)} == before
    assert a_file.read_text() == "not a folder\n"
    # our own earlier outputs are replaced
    assert cli("ingest", walk, "-o", tmp_path / "rec").exit_code == 0
    assert cli("ingest", walk, "-o", tmp_path / "rec", "--force").exit_code == 0
    assert cli("simulate", tmp_path / "sim", "--minutes", 0.25).exit_code == 0
    assert cli("simulate", tmp_path / "sim", "--minutes", 0.25, "--force").exit_code == 0


def test_build_never_writes_into_an_input_dump(sim_dump: Path, tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    shutil.copytree(sim_dump, raw / "w1")
    make_dump(raw / "w2")
    (tmp_path / "list.txt").write_text("w1\nw2\n")
    before = tree_digest(raw)
    for out in (raw / "w1", raw / "w1" / "deeper"):
        for extra in ([], ["--list", tmp_path / "list.txt"], ["--force"]):
            assert_refused(cli("build", raw, "-o", out, "--quiet", *extra), "inside the raw dump")
    assert tree_digest(raw) == before


def test_build_force_never_replaces_a_folder_it_did_not_write(
    sim_dump: Path, tmp_path: Path
) -> None:
    raw = tmp_path / "raw"
    shutil.copytree(sim_dump, raw / "w1")
    ds = tmp_path / "ds"
    (ds / "w1").mkdir(parents=True)
    (ds / "w1" / "mine.txt").write_text("keep\n")
    before = tree_digest(ds / "w1")
    result = cli("build", raw, "-o", ds, "--force", "--quiet", "--workers", 1, "--no-validate")
    assert result.exit_code == 1, result.output
    entry = DatasetIndex.load(ds).recordings[0]
    assert entry.status == "failed" and "not a compiled recording" in (entry.reason or "")
    assert tree_digest(ds / "w1") == before


# --- 4: a clock that does not move -----------------------------------------------------------


@pytest.mark.parametrize("stream", ["android_sensor_pose", "acce"])
@pytest.mark.parametrize("command", ["ingest", "run"])
def test_all_equal_stamps_are_refused_naming_the_file(
    walk: Path, tmp_path: Path, stream: str, command: str
) -> None:
    path = walk / f"{stream}.txt"
    lines = path.read_text().splitlines(keepends=True)
    fixed = [ln if ln.startswith("#") else "1724919365238 " + ln.split(" ", 1)[1] for ln in lines]
    path.write_text("".join(fixed))
    before = tree_digest(walk)
    line = assert_refused(cli(command, walk, "-o", tmp_path / "out"), path.name)
    assert "same timestamp" in line
    assert tree_digest(walk) == before and not (tmp_path / "out").exists()


# --- 5: a killed build never locks its folder ------------------------------------------------


def test_sigkill_of_the_build_process_alone_does_not_lock_the_folder(
    sim_dump: Path, tmp_path: Path
) -> None:
    psutil = pytest.importorskip("psutil")
    raw = tmp_path / "raw"
    for i in range(3):
        shutil.copytree(sim_dump, raw / f"w{i}")
        (raw / f"w{i}" / "step.txt").write_text(f"{i}\n")  # three distinct inputs
    ds = tmp_path / "ds"
    args = [*COLLECTOR, "build", str(raw), "-o", str(ds), "--workers", "2", "--quiet"]
    with open(tmp_path / "first.log", "w") as log:  # a file: orphans holding a pipe would hang
        proc = subprocess.Popen(args, stdout=log, stderr=log)
    deadline = time.monotonic() + DEADLINE_S
    while not (ds.is_dir() and any(p.name.startswith(f"{TMP_PREFIX}build-") for p in ds.iterdir())):
        log_text = (tmp_path / "first.log").read_text()
        assert proc.poll() is None and time.monotonic() < deadline, log_text
        time.sleep(0.05)
    spawned = psutil.Process(proc.pid).children(recursive=True)  # forkserver, workers, tracker
    os.kill(proc.pid, signal.SIGKILL)  # the main process only, like the OOM killer
    proc.wait()
    try:
        time.sleep(3.0)
        alive = [p for p in spawned if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
        assert not alive, f"processes of the killed build still running: {alive}"
        again = subprocess.run(args, capture_output=True, text=True, timeout=DEADLINE_S)
    finally:
        for p in spawned:  # only when the test fails: never leave them running
            if p.is_running():
                p.kill()
    assert again.returncode in (0, 1), again.stderr  # 1 would be a failed check, never the lock
    index = DatasetIndex.load(ds)
    assert index.complete and all(e.compiled for e in index.recordings), again.stderr


# --- 6: a full disk never leaves an inconsistent index ---------------------------------------


@pytest.fixture
def small_disk(tmp_path: Path):
    """A 5 MiB file system (tmpfs), unmounted afterwards."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=5m", "tmpfs", str(mnt)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _index_consistent(ds: Path) -> DatasetIndex:
    index = DatasetIndex.load(ds)
    for split, filename in LIST_FILES.items():
        listed = (ds / filename).read_text().split()
        assert listed == list_names(index.recordings, split), (filename, index.counts)
        for name in listed:
            assert (ds / name / "data.hdf5").is_file()
    return index


def _fill(disk: Path) -> None:
    with open(disk / "filler.bin", "wb") as fh:
        fh.write(b"\0" * shutil.disk_usage(disk).free)


# full: not even the index can be written; else the second copy of the outputs does not fit
@pytest.mark.parametrize("full", [True, False], ids=["full", "filling"])
def test_disk_full_during_build_force_keeps_the_index_consistent(
    sim_dump: Path, tmp_path: Path, small_disk: Path, full: bool
) -> None:
    raw = tmp_path / "raw"
    shutil.copytree(sim_dump, raw / "w1")
    ds = small_disk / "ds"
    first = cli("build", raw, "-o", ds, "--workers", 1, "--quiet", "--no-validate")
    assert first.exit_code == 0, first.output
    assert _index_consistent(ds).complete
    before = {f: (ds / f).read_bytes() for f in [*LIST_FILES.values(), DATASET_JSON]}
    raw_before = tree_digest(raw)
    if full:
        _fill(small_disk)
    result = cli("build", raw, "-o", ds, "--workers", 1, "--quiet", "--no-validate", "--force")
    assert "Traceback" not in result.stderr
    index = _index_consistent(ds)
    if full:  # the index itself cannot be written: left as it was
        assert_refused(result, "cannot write", str(ds))
        assert {f: (ds / f).read_bytes() for f in before} == before
    else:  # the recording failed for want of space, recorded as such
        assert result.exit_code == 1, result.output
        (entry,) = index.recordings
        assert entry.status == "failed" and "space" in (entry.reason or ""), entry.reason
    assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]
    assert tree_digest(raw) == raw_before
    json.loads((ds / DATASET_JSON).read_text())
