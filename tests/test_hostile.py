"""Hostile but realistic use: every case gives its documented exit code, one line on stderr
naming the file or option, the problem and the fix, and leaves every input byte-identical.

Data is made on the fly in temporary folders; commands run in-process through the CLI except
where a real process is the point (signals, dropped privileges).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from collector.app.build import LIST_FILES, list_names
from collector.cli import app
from collector.core.files import TMP_PREFIX
from collector.model.dataset import DATASET_JSON, DatasetIndex
from collector.testing.simulate import simulate
from tests.conftest import (
    REAL_MS,
    SAMPLE,
    make_dump,
    mounted_tmpfs,
    real_recording,
    tree_digest,
)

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
    for i in range(2):
        shutil.copytree(sim_dump, raw / f"w{i}")
        (raw / f"w{i}" / "step.txt").write_text(f"{i}\n")  # distinct inputs
    ds = tmp_path / "ds"
    args = [*COLLECTOR, "build", str(raw), "-o", str(ds), "--workers", "2", "-q", "--no-validate"]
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
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 5 MiB file system (tmpfs) (see mounted_tmpfs)."""
    yield from mounted_tmpfs(tmp_path, "5m")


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
    # a full disk is the environment's problem: one line, exit 2, naming the dataset folder
    if full:  # the index itself cannot be written: left as it was
        assert_refused(result, "cannot write", str(ds))
        assert {f: (ds / f).read_bytes() for f in before} == before
    else:  # the recording failed for want of space, recorded as such
        assert_refused(result, f"no space left on device writing {ds / 'w1'}", "free space")
        (entry,) = index.recordings
        assert entry.status == "failed" and "no space left" in (entry.reason or ""), entry.reason
    assert not [p for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]
    assert tree_digest(raw) == raw_before
    json.loads((ds / DATASET_JSON).read_text())


# --- 7: stamps beyond int64 ------------------------------------------------------------------


def test_a_stamp_beyond_int64_is_a_dropped_row(walk: Path, tmp_path: Path) -> None:
    path = walk / "acce.txt"
    lines = path.read_text().splitlines(keepends=True)
    lines.insert(5, "99999999999999999999999 0.1 0.2 9.8\n")
    path.write_text("".join(lines))
    result = cli("ingest", walk, "-o", tmp_path / "rec")
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "rec" / "manifest.json").read_text())
    assert manifest["streams"]["acce"]["dropped"]["bad_timestamp"] == 1


# --- 8: inputs that cannot be read -----------------------------------------------------------


def unprivileged(*args: object) -> subprocess.CompletedProcess:
    """The CLI in a process without root's power to read and write any file."""
    cmd = [*COLLECTOR, *map(str, args)]
    if os.geteuid() == 0:
        if shutil.which("capsh") is None:
            pytest.skip("capsh is missing: cannot drop root's file capabilities")
        drop = "--drop=cap_dac_override,cap_dac_read_search"
        cmd = ["capsh", drop, "--", "-c", shlex.join(cmd)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=DEADLINE_S)


def test_a_file_without_read_permission_is_one_line(walk: Path, tmp_path: Path) -> None:
    (walk / "gyro.txt").chmod(0)
    before = tree_digest(walk)
    for command in ("ingest", "run"):
        done = unprivileged(command, walk, "-o", tmp_path / command)
        assert_refused(done, "gyro.txt", "Permission denied")
    walk.chmod(0)  # the dump folder itself
    assert_refused(unprivileged("run", walk, "-o", tmp_path / "x"), str(walk), "readable")
    walk.chmod(0o755)
    assert tree_digest(walk) == before


def test_an_io_error_is_one_line_naming_the_file(walk: Path, tmp_path: Path) -> None:
    (walk / "magnet.txt").unlink(missing_ok=True)
    (walk / "magnet.txt").symlink_to("/proc/self/mem")  # reading it fails with EIO
    for command in ("ingest", "run"):
        assert_refused(cli(command, walk, "-o", tmp_path / command), "magnet.txt", "error")
    raw = tmp_path / "raw"
    raw.mkdir()
    (raw / "w1").symlink_to(walk, target_is_directory=True)
    result = cli("build", raw, "-o", tmp_path / "ds", "--quiet", "--workers", 1)
    assert result.exit_code == 1 and "Traceback" not in result.stderr, result.output
    (entry,) = DatasetIndex.load(tmp_path / "ds").recordings
    assert entry.status == "failed" and "magnet.txt" in (entry.reason or ""), entry.reason


# --- 9: outputs that cannot be written -------------------------------------------------------


def test_an_existing_file_as_output_is_one_line(walk: Path, tmp_path: Path) -> None:
    a_file = tmp_path / "taken"
    a_file.write_text("mine\n")
    for args in (
        ("ingest", walk, "-o", a_file),
        ("run", walk, "-o", a_file),
        ("run", walk, "-o", a_file, "--force"),
        ("validate", walk, "-o", a_file),
        ("build", walk.parent, "-o", a_file),
        ("simulate", a_file),
    ):
        assert_refused(cli(*args), str(a_file))
    assert a_file.read_text() == "mine\n"


def test_a_read_only_output_folder_is_one_line(walk: Path, tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    for args in (("ingest", walk, "-o", ro / "rec"), ("run", walk, "-o", ro / "ds")):
        assert_refused(unprivileged(*args), "Permission denied")
    build = unprivileged("build", walk.parent, "-o", ro / "ds", "--quiet")
    assert_refused(build, str(ro / "ds"), "Permission denied")
    assert list(ro.iterdir()) == []


def test_a_full_disk_is_one_line_and_leaves_nothing(walk: Path, small_disk: Path) -> None:
    _fill(small_disk)
    before = tree_digest(walk)
    for command in ("ingest", "run"):
        out = small_disk / command
        assert_refused(cli(command, walk, "-o", out), f"no space left on device writing {out}")
    assert [p.name for p in small_disk.iterdir()] == ["filler.bin"]
    assert tree_digest(walk) == before


# --- 12: names that are not UTF-8 ------------------------------------------------------------


def test_names_that_are_not_utf8_are_one_line_or_escaped(sim_dump: Path, tmp_path: Path) -> None:
    odd = Path(os.fsdecode(bytes(tmp_path) + b"/walk\xff"))
    shutil.copytree(sim_dump, odd)
    for command in ("ingest", "run"):
        assert_refused(cli(command, odd, "-o", tmp_path / command), "UTF-8", "walk\\xff")
    plain = Path(shutil.copytree(sim_dump, tmp_path / "plain"))
    (plain / os.fsdecode(b"extra\xfe.txt")).write_text("1 2 3\n")
    assert cli("ingest", plain, "-o", tmp_path / "rec").exit_code == 0
    manifest = json.loads((tmp_path / "rec" / "manifest.json").read_text())
    assert "extra\\xfe.txt" in manifest["ignored_files"]
    out = Path(os.fsdecode(bytes(tmp_path) + b"/out\xff"))
    for command in ("ingest", "run"):
        assert_refused(cli(command, plain, "-o", out), "UTF-8")
    assert_refused(cli("build", tmp_path, "-o", out, "--quiet"), "UTF-8")
    assert not os.path.lexists(out)
    raw = tmp_path / "raw"
    raw.mkdir()
    odd.rename(Path(os.fsdecode(bytes(raw) + b"/walk\xff")))
    result = cli("build", raw, "-o", tmp_path / "ds", "--quiet", "--no-validate")
    assert result.exit_code == 1 and "Traceback" not in result.stderr, result.output
    (entry,) = DatasetIndex.load(tmp_path / "ds").recordings
    assert entry.status == "failed" and "UTF-8" in (entry.reason or "")
    assert entry.name == "walk\\xff", entry.name


# --- 13: a tampered ingested recording -------------------------------------------------------


@pytest.fixture
def recording(walk: Path, tmp_path: Path) -> Path:
    assert cli("ingest", walk, "-o", tmp_path / "rec").exit_code == 0
    return tmp_path / "rec"


def _drop_acce_from_manifest(rec: Path) -> str:
    manifest = json.loads((rec / "manifest.json").read_text())
    del manifest["streams"]["acce"]
    (rec / "manifest.json").write_text(json.dumps(manifest))
    return "manifest.json"


def _rename_t_ns(rec: Path) -> str:
    import pyarrow.parquet as pq

    table = pq.read_table(rec / "acce.parquet")
    pq.write_table(table.rename_columns(["time", *table.column_names[1:]]), rec / "acce.parquet")
    return "acce.parquet"


def _copy_pose_over_acce(rec: Path) -> str:
    shutil.copyfile(rec / "pose_sensor.parquet", rec / "acce.parquet")
    return "acce.parquet"


def _copy_gyro_over_acce(rec: Path) -> str:
    shutil.copyfile(rec / "gyro.parquet", rec / "acce.parquet")
    return "acce.parquet"


@pytest.mark.parametrize(
    "tamper", [_drop_acce_from_manifest, _rename_t_ns, _copy_pose_over_acce, _copy_gyro_over_acce]
)
def test_a_tampered_recording_is_one_line(recording: Path, tmp_path: Path, tamper) -> None:
    file = tamper(recording)
    before = tree_digest(recording)
    assert_refused(cli("validate", recording, "-o", tmp_path / "report"), file)
    assert_refused(cli("resample", recording, "-o", tmp_path / "ds"), file)
    assert tree_digest(recording) == before


# --- 15: a file too big for memory -----------------------------------------------------------


def test_a_file_too_big_for_memory_is_refused_up_front(
    walk: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from collector.io import textparse

    magnet = walk / "magnet.txt"
    with magnet.open("a") as fh:  # the largest file, by comments that cost nothing to parse
        fh.write("# padding\n" * 300_000)
    sizes = {p.name: p.stat().st_size for p in walk.glob("*.txt")}
    assert max(sizes, key=lambda n: sizes[n]) == "magnet.txt"
    available = sizes["magnet.txt"] * textparse.PARSE_MEMORY_FACTOR - 1
    monkeypatch.setattr(textparse, "available_memory", lambda: available)
    for command in ("ingest", "run"):
        assert_refused(cli(command, walk, "-o", tmp_path / command), "magnet.txt", "too big")


def test_a_huge_file_of_nul_bytes_is_judged_by_its_text(walk: Path, tmp_path: Path) -> None:
    """A sparse file (NUL bytes) bigger than memory holds no text: not 'too big', it is not
    read past its first block; the stream is absent with a warning naming the bytes."""
    from collector.io.textparse import PARSE_MEMORY_FACTOR, available_memory

    available = available_memory()
    if available is None:
        pytest.skip("no /proc/meminfo: the memory available is unknown")
    size = max(8 << 30, available // PARSE_MEMORY_FACTOR + (1 << 30))
    with open(walk / "magnet.txt", "wb") as fh:  # sparse: takes no disk space
        fh.truncate(size)
    t0 = time.perf_counter()
    result = cli("ingest", walk, "-o", tmp_path / "rec")
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "rec" / "manifest.json").read_text())
    assert "magnet" in manifest["absent_streams"]
    assert f"magnet.txt: binary bytes (NUL or no text) from byte 0 on, {size} bytes" in (
        result.output
    )
    assert time.perf_counter() - t0 < 10.0


# --- 16: usage errors, warnings, Ctrl-C ------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["build", ".", "-o", "x", "--workers", "0"], "--workers"),
        (["run", ".", "-o", "x", "--hz", "abc"], "--hz"),
        (["simulate", "x", "--minutes", "nan"], "--minutes"),
        (["run", "."], "-o"),
        (["ingest", ".", "-o", "x", "--bogus"], "--bogus"),
        (["frobnicate"], "frobnicate"),
    ],
)
def test_usage_errors_are_one_line(args: list[str], needle: str) -> None:
    assert_refused(cli(*args), needle, "--help")


def test_numpy_warnings_do_not_reach_stderr(walk: Path, tmp_path: Path) -> None:
    path = walk / "acce.txt"
    lines = path.read_text().splitlines(keepends=True)
    huge = [ln if ln.startswith("#") else ln.split(" ")[0] + " 1.7e308 -1.7e308 1.7e308\n"
            for ln in lines]  # fmt: skip
    path.write_text("".join(huge))
    done = subprocess.run(
        [*COLLECTOR, "run", str(walk), "-o", str(tmp_path / "ds")],
        capture_output=True,
        text=True,
        timeout=DEADLINE_S,
    )
    assert "Warning" not in done.stderr, done.stderr


@pytest.mark.parametrize("delay_s", [0.3, 1.0, 2.0])
def test_ctrl_c_during_worker_start_up_prints_no_traceback(
    sim_dump: Path, tmp_path: Path, delay_s: float
) -> None:
    raw = tmp_path / "raw"
    for i in range(2):
        shutil.copytree(sim_dump, raw / f"w{i}")
        (raw / f"w{i}" / "step.txt").write_text(f"{i}\n")
    proc = subprocess.Popen(
        [*COLLECTOR, "build", str(raw), "-o", str(tmp_path / "ds"), "--workers", "2", "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, like a terminal's foreground job
    )
    time.sleep(delay_s)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: the whole group
    _, stderr = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode in (130, 0), stderr  # 0: it finished before the signal
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr


def test_a_ctrl_c_swallowed_in_a_destructor_is_delivered_again(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A worker's Ctrl-C that lands in ``__del__`` or a weakref callback must still stop the
    recording (and print no "Exception ignored" traceback)."""
    from collector.app.build.runtime import _interrupt_again_if_swallowed

    class InterruptedOnCollection:
        def __del__(self) -> None:
            raise KeyboardInterrupt

    monkeypatch.setattr(sys, "unraisablehook", _interrupt_again_if_swallowed)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            InterruptedOnCollection()  # collected at once: __del__ raises, Python swallows it
            for _ in range(200):  # redelivered a moment later, in ordinary code
                time.sleep(0.01)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert "Exception ignored" not in capsys.readouterr().err


# --- 17: list files --------------------------------------------------------------------------


def test_list_entries_are_normalised_and_kept_inside_raw_root(
    sim_dump: Path, tmp_path: Path
) -> None:
    raw = tmp_path / "raw"
    shutil.copytree(sim_dump, raw / "w1")
    (tmp_path / "outside").mkdir()
    listing = tmp_path / "list.txt"
    listing.write_bytes("\ufeffw1\r\nw1/\r\n./w1\r\n../outside\r\n/etc\r\n".encode())
    result = cli("build", raw, "-o", tmp_path / "ds", "--list", listing, "-q", "--no-validate")
    assert "Traceback" not in result.stderr
    entries = {e.path: e for e in DatasetIndex.load(tmp_path / "ds").recordings}
    assert set(entries) == {"w1", "../outside", "/etc"}, entries
    assert entries["w1"].status == "ok", entries["w1"].reason
    for bad in ("../outside", "/etc"):
        assert entries[bad].status == "failed" and "outside RAW_ROOT" in (entries[bad].reason or "")
    assert result.exit_code == 1


# --- 18: validate -o never overwrites another input's report ---------------------------------


def test_validate_never_overwrites_the_report_of_another_input(
    recording: Path, walk: Path, tmp_path: Path
) -> None:
    out = tmp_path / "reports"
    assert cli("validate", recording, "-o", out).exit_code in (0, 1)
    before = (out / "report.json").read_bytes()
    assert_refused(cli("validate", walk, "-o", out), "another input", "--force")
    assert (out / "report.json").read_bytes() == before
    assert cli("validate", recording, "-o", out).exit_code in (0, 1)  # the same input: fine
    assert cli("validate", walk, "-o", out, "--force").exit_code in (0, 1)
    assert json.loads((out / "report.json").read_text())["input_path"] == str(walk.resolve())
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "report.json").write_text('["my own"]\n')
    for extra in ([], ["--force"]):
        assert_refused(cli("validate", walk, "-o", tmp_path / "mine", *extra), "not written")


# --- 19: temporaries of killed runs ----------------------------------------------------------


def test_temporaries_of_a_killed_run_are_swept_by_the_next(walk: Path, tmp_path: Path) -> None:
    from collector.io.fsutil import atomic_dir, sweep_temporaries

    ds = tmp_path / "ds"
    left = ds / f"{TMP_PREFIX}walk-killed"  # what a SIGKILL inside run --force leaves
    (left / "processed").mkdir(parents=True)
    (left / "data.hdf5").write_bytes(b"half")
    with atomic_dir(ds / "other", force=False) as live:  # sweeps the abandoned one
        assert not left.exists()
        assert sweep_temporaries(ds) == 0 and live.is_dir()  # a run in progress: left alone
    assert cli("run", walk, "-o", ds).exit_code in (0, 1)
    (left / "x").mkdir(parents=True)
    assert cli("run", walk, "-o", ds, "--force").exit_code in (0, 1)
    assert not [p.name for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]


def test_a_sigkill_during_run_force_leaves_nothing_the_next_run_keeps(
    walk: Path, tmp_path: Path
) -> None:
    ds = tmp_path / "ds"
    assert cli("run", walk, "-o", ds).exit_code in (0, 1)
    args = [*COLLECTOR, "run", str(walk), "-o", str(ds), "--force"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + DEADLINE_S
    while proc.poll() is None and time.monotonic() < deadline:
        if any(p.name.startswith(TMP_PREFIX) for p in ds.iterdir()):
            proc.kill()
            break
        time.sleep(0.005)
    proc.wait()
    assert (ds / "walk" / "data.hdf5").is_file()  # the old complete output, or the new one
    assert cli("run", walk, "-o", ds, "--force").exit_code in (0, 1)
    assert not [p.name for p in ds.iterdir() if p.name.startswith(TMP_PREFIX)]


# --- the whole of `collector run`, fuzzed ----------------------------------------------------

#: Examples of the fuzz test: fixed and derandomized, ~1 s each (a run that compiles also
#: validates and renders its report), so the test takes ~20-30 s; COLLECTOR_FUZZ_EXAMPLES=150
#: runs a deeper search (~3 min).
FUZZ_EXAMPLES = int(os.environ.get("COLLECTOR_FUZZ_EXAMPLES", "24"))
FUZZ_FILES = (
    "acce.txt",
    "gyro.txt",
    "magnet.txt",
    "orientation.txt",
    "android_sensor_pose.txt",
    "pose.txt",
)


@pytest.fixture(scope="module")
def fuzz_dump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small dump that compiles: 15 s, IMU at 100 Hz, six of the ARCore files."""
    path = tmp_path_factory.mktemp("fuzz") / "walk"
    simulate(path, minutes=0.25, seed=5, imu_hz=100, junk_rows=False)
    shutil.rmtree(path / "truth")
    for p in path.iterdir():
        if p.name not in FUZZ_FILES:
            p.unlink()
    return path


def _mutations():
    from hypothesis import strategies as st

    files = st.sampled_from(FUZZ_FILES)
    where = st.floats(0.0, 1.0)
    stamp = st.one_of(
        st.integers(-(2**70), 2**70).map(str),
        st.sampled_from(["0", "-1", "1e9", "nan", "inf", "0x10", "1724919365238.5", ""]),
    )
    junk = st.binary(min_size=1, max_size=40)
    return st.one_of(
        st.tuples(st.just("bytes"), files, where, junk),
        st.tuples(st.just("truncate"), files, where),
        st.tuples(st.just("drop_line"), files, where),
        st.tuples(st.just("duplicate_line"), files, where),
        st.tuples(st.just("swap_lines"), files, where, where),
        st.tuples(st.just("stamp"), files, where, stamp),
        st.tuples(st.just("equal_stamps"), files),
        st.tuples(st.just("remove"), files),
        st.tuples(st.just("copy"), files, files),
    )


def _mutate(dump: Path, op: tuple) -> None:
    kind, name, *args = op
    path = dump / name
    if not path.exists():
        return
    data = path.read_bytes()
    lines = data.splitlines(keepends=True)
    at = 0
    if args and isinstance(args[0], float) and lines:
        at = min(int(args[0] * len(lines)), len(lines) - 1)
    if kind == "bytes":
        pos = int(args[0] * len(data))
        data = data[:pos] + args[1] + data[pos + len(args[1]) :]
    elif kind == "truncate":
        data = data[: int(args[0] * len(data))]
    elif kind == "drop_line" and lines:
        data = b"".join(lines[:at] + lines[at + 1 :])
    elif kind == "duplicate_line" and lines:
        data = b"".join(lines[: at + 1] + lines[at:])
    elif kind == "swap_lines" and lines:
        other = min(int(args[1] * len(lines)), len(lines) - 1)
        lines[at], lines[other] = lines[other], lines[at]
        data = b"".join(lines)
    elif kind == "stamp" and lines:
        _, _, rest = lines[at].partition(b" ")
        lines[at] = args[1].encode() + b" " + rest if rest else lines[at]
        data = b"".join(lines)
    elif kind == "equal_stamps":
        rows = [ln.partition(b" ") for ln in lines]
        data = b"".join(b"1000 " + r[2] if not r[0].startswith(b"#") else b"".join(r) for r in rows)
    elif kind == "remove":
        path.unlink()
        return
    elif kind == "copy":  # one stream's file over another's
        if args[0] != name:
            shutil.copyfile(path, dump / args[0])
        return
    path.write_bytes(data)


def test_fuzzed_run_never_tracebacks_or_changes_its_input(fuzz_dump: Path) -> None:
    import tempfile

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    @settings(
        max_examples=FUZZ_EXAMPLES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(st.lists(_mutations(), min_size=1, max_size=3))
    def run_mutated(ops: list[tuple]) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            dump = Path(shutil.copytree(fuzz_dump, Path(tmp) / "walk"))
            for op in ops:
                _mutate(dump, op)
            before = tree_digest(dump)
            result = cli("run", dump, "-o", Path(tmp) / "ds")
            assert result.exception is None or isinstance(result.exception, SystemExit), (
                ops,
                repr(result.exception),
            )
            assert result.exit_code in (0, 1, 2), (ops, result.output)
            if result.exit_code == 2:
                assert_refused(result)
            assert "Traceback" not in result.output, (ops, result.output)
            assert tree_digest(dump) == before, ops

    run_mutated()


def _scale_positions(pose_file: Path, factor: float) -> None:
    """Multiply the position of every pose row (``t tx ty tz qx qy qz qw``) by ``factor``."""
    lines = pose_file.read_text().splitlines(keepends=True)
    for i, line in enumerate(lines):
        tokens = line.split()
        if len(tokens) == 8 and not line.startswith("#"):
            position = [f"{float(v) * factor:.3f}" for v in tokens[1:4]]
            lines[i] = " ".join([tokens[0], *position, *tokens[4:]]) + "\n"
    pose_file.write_text("".join(lines))


@pytest.mark.parametrize(("factor", "why"), [(1000.0, "metres"), (0.0, "never changes")])
def test_ground_truth_positions_that_are_no_walk_fail_validation(
    walk: Path, tmp_path: Path, factor: float, why: str
) -> None:
    """Poses written in millimetres (a walk 1000 times too fast) or with a zero position (an
    orientation-only tracker: all-zero velocity targets) must not pass with warnings: the
    dataset fails gt_speed naming the likely cause."""
    for name in ("android_sensor_pose.txt", "pose.txt", "display_oriented_pose.txt"):
        _scale_positions(walk / name, factor)
    result = cli("run", walk, "-o", tmp_path / "out")
    assert result.exit_code == 1, result.stdout
    report = json.loads((tmp_path / "out" / "walk" / "report.json").read_text())
    speed = [c for c in report["checks"] if c["id"] == "gt_speed"]
    assert speed and all(c["status"] == "fail" for c in speed), speed
    assert why in speed[0]["message"]


def test_an_accelerometer_in_g_is_one_line_naming_the_file(walk: Path, tmp_path: Path) -> None:
    acce = walk / "acce.txt"
    lines = acce.read_text().splitlines(keepends=True)
    for i, line in enumerate(lines):
        tokens = line.split()
        if len(tokens) == 4 and not line.startswith("#"):
            lines[i] = " ".join([tokens[0], *(f"{float(v) / 9.80665:.6f}" for v in tokens[1:])])
            lines[i] += "\n"
    acce.write_text("".join(lines))
    before = tree_digest(walk)
    assert_refused(cli("run", walk, "-o", tmp_path / "out"), str(acce), "m/s^2 (not g)")
    assert tree_digest(walk) == before


@pytest.mark.parametrize("name", ["acce.txt", "android_sensor_pose.txt"])
@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda p: p.mkdir(), "is a folder, not a file"),
        (os.mkfifo, "is a FIFO, not a file"),
        (lambda p: p.symlink_to(p.parent / "nowhere.txt"), "is a broken symbolic link"),
        (lambda p: p.symlink_to(p.name), "cannot be opened"),
    ],
    ids=["folder", "fifo", "broken-link", "link-loop"],
)
def test_a_stream_name_that_is_not_a_file_is_one_line(
    walk: Path, tmp_path: Path, name: str, make, needle: str
) -> None:
    """Not skipped as if absent: the dump would compile without the stream (a camera pose in
    place of the sensor-frame one), and nothing may wait on a FIFO."""
    (walk / name).unlink()
    make(walk / name)
    assert_refused(cli("ingest", walk, "-o", tmp_path / "rec"), f"{walk / name}: {name} {needle}")
    assert not (tmp_path / "rec").exists()


@pytest.mark.parametrize("name", ["acce.txt", "magnet.txt"])
@pytest.mark.parametrize(
    ("encoding", "bom", "needle"),
    [
        ("utf-16-le", True, "UTF-16"),
        ("utf-16-be", True, "UTF-16"),
        ("utf-16-le", False, "UTF-16"),
        ("utf-16-be", False, "UTF-16"),
        ("utf-32-le", False, "UTF-32"),
        ("utf-32-be", False, "UTF-32"),
        ("utf-32-le", True, "UTF-32"),  # its mark starts with UTF-16's
        ("utf-32-be", True, "UTF-32"),
    ],
)
def test_a_utf16_stream_file_is_one_line_naming_the_encoding(
    walk: Path, tmp_path: Path, name: str, encoding: str, bom: bool, needle: str
) -> None:
    """Not 'no usable rows' for a required stream, nor an optional one silently absent, nor
    'binary bytes' for text without a byte-order mark."""
    text = ("\ufeff" if bom else "") + (walk / name).read_text()
    (walk / name).write_bytes(text.encode(encoding))
    assert_refused(cli("ingest", walk, "-o", tmp_path / "rec"), str(walk / name), needle, "iconv")


@pytest.mark.parametrize("name", ["gyro.txt", "magnet.txt"])
def test_a_stream_file_with_carriage_returns_alone_is_one_line_naming_them(
    walk: Path, tmp_path: Path, name: str
) -> None:
    """Old Mac line endings make the file one line: not 'no usable rows', nor an optional
    stream silently absent; CR LF still parses."""
    text = (walk / name).read_bytes()
    (walk / name).write_bytes(text.replace(b"\n", b"\r"))
    assert_refused(cli("ingest", walk, "-o", tmp_path / "rec"), str(walk / name),
                   "carriage return alone", "tr ")  # fmt: skip
    assert not (tmp_path / "rec").exists()
    (walk / name).write_bytes(text.replace(b"\n", b"\r\n"))
    assert cli("ingest", walk, "-o", tmp_path / "rec").exit_code == 0


def test_trims_longer_than_the_walk_are_one_line_naming_them(walk: Path, tmp_path: Path) -> None:
    """The refusal says the trims took the span, not only that the span is too short."""
    result = cli("run", walk, "-o", tmp_path / "out", "--skip-front", 15, "--skip-end", 10)
    assert_refused(result, "15 s skipped at the front, 10 s at the end", "lower --skip-front")
    assert not (tmp_path / "out").exists()


def test_a_compiled_folder_given_for_an_ingested_recording_is_one_line(
    walk: Path, tmp_path: Path
) -> None:
    """Its manifest.json (the source's) made it look ingested: the refusal blamed a missing
    acce.parquet and told to re-run ingest."""
    assert cli("run", walk, "-o", tmp_path / "ds", "--no-validate").exit_code == 0
    compiled = tmp_path / "ds" / "walk"
    before = tree_digest(compiled)
    assert_refused(cli("resample", compiled, "-o", tmp_path / "again"), "not an ingested recording")
    (compiled / "data.hdf5").unlink()
    line = assert_refused(cli("validate", compiled, "-o", tmp_path / "report"), str(compiled))
    assert "not an ingested recording" in line and "data.hdf5 and info.json" in line
    assert "re-run 'collector ingest'" not in line
    del before["data.hdf5"]
    assert tree_digest(compiled) == before


# --- stamps that change unit part-way, and rows that conflict at one stamp -------------------


def _rewrite_stamps(path: Path, stamp, rows: slice | None = None, every: int = 1) -> int:
    """Rewrite the stamp of the data rows ``rows`` (all by default; of those, every
    ``every``-th) of a stream file with ``stamp(int) -> str``; returns how many changed."""
    lines = path.read_text().splitlines(keepends=True)
    data = [i for i, ln in enumerate(lines) if not ln.startswith("#") and ln.strip()]
    chosen = data[rows or slice(None)][::every]
    for i in chosen:
        t, _, rest = lines[i].partition(" ")
        lines[i] = f"{stamp(int(t))} {rest}"
    path.write_text("".join(lines))
    return len(chosen)


def _second_half(path: Path) -> slice:
    n = sum(1 for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#"))
    return slice(n // 2, None)


@pytest.mark.parametrize(
    ("name", "stamp", "half", "every", "units"),
    [
        ("acce.txt", lambda t: int(t // 1e6), "second", 1, "ms after ns"),
        ("android_sensor_pose.txt", lambda t: t // 1_000_000, "second", 1, "ms after ns"),
        ("magnet.txt", lambda t: t // 1000, "second", 1, "us after ns"),
        ("gyro.txt", lambda t: f"{t / 1e9:.6f}", "second", 1, "s after ns"),
        ("acce.txt", lambda t: t // 1_000_000, "first", 1, "ns after ms"),
        ("gyro.txt", lambda t: t // 1_000_000, "all", 2, "ns after ms"),
    ],
    ids=["acce-ms", "pose-ms", "magnet-us", "gyro-s", "acce-ms-first", "gyro-interleaved"],
)
def test_stamps_that_change_unit_are_one_line_naming_the_file(
    walk: Path, tmp_path: Path, name: str, stamp, half: str, every: int, units: str
) -> None:
    """Read in one unit, the rows of the other landed days (or microseconds) away and the run
    compiled the half that overlapped, exit 0 and no warning."""
    path = walk / name
    second = _second_half(path)
    rows = {"second": second, "first": slice(None, second.start), "all": None}[half]
    _rewrite_stamps(path, stamp, rows, every)
    before = tree_digest(walk)
    line = assert_refused(cli("run", walk, "-o", tmp_path / "out"), str(path), "change unit",
                          units, "one timestamp unit")  # fmt: skip
    assert "at row " in line and "(stamp " in line
    assert tree_digest(walk) == before and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("name", "rows", "stamp", "where"),
    [
        ("acce.txt", slice(-40, None), lambda t: t // 1_000_000, "before"),
        ("gyro.txt", slice(None, 20), lambda t: t // 1000, "before"),
        ("android_sensor_pose.txt", slice(-15, None), lambda t: t + 86_400 * 10**9, "after"),
    ],
    ids=["acce-last-40-in-ms", "gyro-first-20-in-us", "pose-last-15-a-day-later"],
)
def test_a_few_rows_on_another_clock_are_left_out_with_a_notice_naming_the_file(
    walk: Path, tmp_path: Path, name: str, rows: slice, stamp, where: str
) -> None:
    """Too few rows to tell a change of unit (that takes a stretch of 64): the run compiled
    the rest, exit 0, and said nothing of the rows it left out."""
    n = _rewrite_stamps(walk / name, stamp, rows)
    result = cli("run", walk, "-o", tmp_path / "out", "--no-validate")
    assert result.exit_code == 0, result.output
    notices = json.loads((tmp_path / "out" / "walk" / "sync.json").read_text())["notices"]
    pattern = rf"{re.escape(name)}: (\d+) rows lie {where} the span every stream shares.*left out"
    [count] = [int(m.group(1)) for x in notices if (m := re.search(pattern, x))]
    assert n - 3 <= count <= n  # (the simulator's junk rows among them are dropped as such)
    assert re.search(pattern, result.output)


@pytest.mark.parametrize("source", ["real-ms", "simulated-ms"])
def test_epoch_ms_stamps_that_change_unit_to_seconds_are_one_line_naming_the_file(
    tmp_path: Path, source: str
) -> None:
    """The second half of an epoch-millisecond acce.txt in epoch seconds: many rows share each
    second, the run took them for a coarse clock, spread them over the gap to the
    milliseconds and died allocating tens of GiB (a traceback, exit 1)."""
    dump = tmp_path / "dump"
    if source == "real-ms":
        shutil.copytree(real_recording(REAL_MS), dump)
    else:
        simulate(dump, minutes=1, seed=1, clock="epoch-ms")
    path = dump / "acce.txt"
    _rewrite_stamps(path, lambda t: t // 1000, _second_half(path))
    before = tree_digest(dump)
    line = assert_refused(cli("run", dump, "-o", tmp_path / "out"), str(path), "change unit",
                          "s after ms", "one timestamp unit")  # fmt: skip
    assert f"at row {_second_half(path).start + 1} " in line and "(stamp " in line
    assert tree_digest(dump) == before and not (tmp_path / "out").exists()


def test_pose_rows_conflicting_at_one_stamp_are_refused_not_reconstructed(
    walk: Path, tmp_path: Path
) -> None:
    """Each pose row followed by one at its stamp 0.5 m away: the run reported a wrong clock
    offset and called the 1 ns clock coarse, spreading the copies in time."""
    path = walk / "android_sensor_pose.txt"
    out = []
    for line in path.read_text().splitlines(keepends=True):
        out.append(line)
        tokens = line.split()
        if len(tokens) == 8 and not line.startswith("#"):
            out.append(" ".join([tokens[0], f"{float(tokens[1]) + 0.5:.6f}", *tokens[2:]]) + "\n")
    path.write_text("".join(out))
    before = tree_digest(walk)
    needle = "repeat the timestamp of another row with other values"
    line = assert_refused(cli("run", walk, "-o", tmp_path / "out"), str(path), needle, "1%")
    assert "reconstructed" not in line and "coarse" not in line
    assert tree_digest(walk) == before and not (tmp_path / "out").exists()


def test_imu_rows_conflicting_at_one_stamp_past_the_fraction_are_refused(
    walk: Path, tmp_path: Path
) -> None:
    """A variant: 3 % of the accelerometer's rows repeated at their stamp with other values."""
    path = walk / "acce.txt"
    lines = path.read_text().splitlines(keepends=True)
    out = []
    for i, line in enumerate(lines):
        out.append(line)
        tokens = line.split()
        if i % 33 == 5 and len(tokens) == 4 and not line.startswith("#"):
            out.append(" ".join([tokens[0], "0.5", "0.5", "9.0"]) + "\n")
    path.write_text("".join(out))
    assert_refused(cli("ingest", walk, "-o", tmp_path / "rec"), str(path), "repeat the timestamp")


def test_a_few_conflicting_rows_are_counted_and_reported(walk: Path, tmp_path: Path) -> None:
    """Below the fraction: the first row of each stamp kept, the count in the manifest and a
    warning; the 1 ns clock stays fine, nothing is reconstructed."""
    path = walk / "gyro.txt"
    lines = path.read_text().splitlines(keepends=True)
    for i in (40, 900, 2500):
        t = lines[i].split()[0]
        lines.insert(i + 1, f"{t} 0.5 -0.5 0.25\n")
    path.write_text("".join(lines))
    result = cli("ingest", walk, "-o", tmp_path / "rec")
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "rec" / "manifest.json").read_text())
    gyro = manifest["streams"]["gyro"]
    assert gyro["dropped"].get("duplicate_timestamp") == 3
    assert not gyro["coarse_clock"] and gyro["timestamps_reconstructed"] == 0
    assert any("gyro.txt: 3 rows repeat the timestamp" in w for w in manifest["warnings"])


# --- binary bytes in a text stream -------------------------------------------------------------


@pytest.mark.parametrize("tail", [4 << 20, 20 << 20], ids=["4MB", "20MB"])
def test_a_tail_of_nul_bytes_stops_the_stream_with_a_warning(
    walk: Path, tmp_path: Path, tail: int
) -> None:
    """A 2 GB tail of NULs after magnet.txt passed with no warning, after 22 s and 6.5 GB of
    memory counting one truncated line. The rows before are kept, the rest is not read, and
    the warning names the file and the byte where the text ends."""
    path = walk / "magnet.txt"
    assert cli("ingest", walk, "-o", tmp_path / "clean").exit_code == 0
    text_bytes = path.stat().st_size
    with path.open("ab") as fh:
        fh.write(bytes(tail))
    before = tree_digest(walk)
    result = cli("ingest", walk, "-o", tmp_path / "rec")
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "rec" / "manifest.json").read_text())
    clean = json.loads((tmp_path / "clean" / "manifest.json").read_text())
    warning = [w for w in manifest["warnings"] if w.startswith("magnet.txt: binary bytes")]
    assert len(warning) == 1 and f"from byte {text_bytes} on, {tail} bytes" in warning[0]
    assert warning[0] in result.output
    magnet = manifest["streams"]["magnet"]
    assert magnet.pop("binary_from_byte") == text_bytes
    assert clean["streams"]["magnet"].pop("binary_from_byte") is None
    assert magnet == clean["streams"]["magnet"]
    assert tree_digest(walk) == before


def test_a_tail_of_nul_bytes_is_a_warning_of_the_report_not_a_pass(
    walk: Path, tmp_path: Path
) -> None:
    """The run printed the binary-tail warning and then 'PASS 0 warnings': the report judges
    the stream that stopped early."""
    with (walk / "magnet.txt").open("ab") as fh:
        fh.write(bytes(1 << 20))
    result = cli("run", walk, "-o", tmp_path / "ds")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "ds" / walk.name / "report.json").read_text())
    (check,) = [c for c in report["checks"] if c["id"] == "dropped" and c["stream"] == "magnet"]
    assert check["status"] == "warn" and "binary bytes at byte" in check["message"]
    assert report["status"] == "warn"


def test_binary_bytes_inside_a_stream_are_one_line(walk: Path, tmp_path: Path) -> None:
    """A hole of NULs with rows after it: stopping there would lose the rows after."""
    path = walk / "acce.txt"
    text = path.read_bytes()
    half = text.index(b"\n", len(text) // 2) + 1
    path.write_bytes(text[:half] + bytes(1 << 20) + text[half:])
    assert_refused(cli("run", walk, "-o", tmp_path / "out"), str(path), f"from byte {half}",
                   "text again after them", "tr -d")  # fmt: skip
    assert not (tmp_path / "out").exists()


# --- a spread that was not computed is never shown as a measured zero ----------------------


def test_a_bias_spread_of_fewer_than_three_recordings_is_not_shown_as_zero() -> None:
    from collector.app.build.index import bias_text, device_biases
    from collector.model.dataset import RecordingEntry

    def entry(name: str, bias: list[float]) -> RecordingEntry:
        return RecordingEntry(name=name, path=name, source=f"/raw/{name}", status="ok",
                              split="train", device="Pixel 7", acce_bias=bias)  # fmt: skip

    two = device_biases([entry("a", [0.0, 0.1, 0.0]), entry("b", [0.22, 0.1, 0.0])])["Pixel 7"]
    assert two.spread is None and two.disagreeing == []
    line = bias_text("Pixel 7", two)
    assert "spread not computed (needs 3 recordings) over 2 recording(s)" in line, line
    assert "0.000, 0.000, 0.000" not in line
    three = device_biases([entry(n, [0.01 * k, 0.1, 0.0]) for k, n in enumerate("abc")])
    assert three["Pixel 7"].spread is not None
    assert "spread (0.015, 0.000, 0.000) over 3" in bias_text("Pixel 7", three["Pixel 7"])


@pytest.mark.parametrize("name", ["gyro.txt", "acce.txt"])
def test_an_imu_file_cut_short_is_a_warning_not_a_pass(tmp_path: Path, name: str) -> None:
    """gyro.txt of the sample walk cut in half gave an output of half the walk and PASS: the
    poses and the other streams of the second half were lost without a word. The ground-truth
    check says how much of the walk the IMU covers, in the run's report and in validate's of the
    raw folder."""
    walk = tmp_path / "walk"
    shutil.copytree(SAMPLE, walk, ignore=shutil.ignore_patterns("truth"))
    path = walk / name
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    result = cli("run", walk, "-o", tmp_path / "ds")
    assert result.exit_code == 0, result.output
    checked = cli("validate", walk, "-o", tmp_path / "rep")
    for report_file in (
        tmp_path / "ds" / walk.name / "report.json",
        tmp_path / "rep" / "report.json",
    ):
        report = json.loads(report_file.read_text())
        (check,) = [c for c in report["checks"] if c["id"] == "gt_tracking_gaps"]
        assert (
            check["status"] == "warn" and "the IMU (acce, gyro) covers only 5" in check["message"]
        )
        assert report["status"] == "warn"
    assert checked.exit_code == 0
