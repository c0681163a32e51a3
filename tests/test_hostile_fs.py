"""Hostile file systems and processes: outputs placed atomically against a concurrent writer,
paths that cannot be resolved, a full disk, Ctrl-C at any instant of start-up.

Every case gives exit 2 (130 for Ctrl-C) and one line naming the file, the problem and the fix,
leaves its inputs byte-identical and places nothing half-written.
"""

from __future__ import annotations

import json
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from collector.core.files import TMP_PREFIX
from tests.conftest import mounted_tmpfs
from tests.test_hostile import DEADLINE_S, assert_refused, cli, unprivileged

#: The two ways a user starts the command line: the console script and ``python -m``.
ENTRY_POINTS = {
    "script": [str(Path(sys.executable).with_name("collector"))],
    "module": [sys.executable, "-m", "collector"],
}


# --- Ctrl-C while the command line is still loading ------------------------------------------

#: Seconds after the start at which Ctrl-C is sent: at once, then through the imports.
EARLY_INSTANTS_S = (0.0, *(i / 100 for i in range(2, 22, 2)))
#: What the interpreter itself prints for a signal during its own start-up (``site``, before
#: any of collector's code runs; not ours to handle).
INTERPRETER_START_UP = "Fatal Python error: init_"
#: A frame of a collector function in a traceback (not a module's top level being imported).
OUR_FUNCTION = re.compile(r'File "[^"]*/collector/[^"]*", line \d+, in (?!<module>)')


#: Seconds a process Ctrl-C'd at start-up gets to end (it ends within a second when quiet).
START_UP_DEADLINE_S = 60.0


def before_our_code(stderr: str) -> bool:
    """The signal came before collector's entry function ran: the interpreter's start-up, or a
    KeyboardInterrupt while Python imports the entry module (runpy, importlib, the standard
    library's enums), which no handler of ours can be in place for yet."""
    if INTERPRETER_START_UP in stderr:
        return True
    return "KeyboardInterrupt" in stderr and not OUR_FUNCTION.search(stderr)


@pytest.mark.parametrize("entry", ENTRY_POINTS)
def test_ctrl_c_while_loading_is_130_without_a_traceback(
    entry: str, walk: Path, tmp_path: Path
) -> None:
    if entry == "script" and not Path(ENTRY_POINTS["script"][0]).exists():
        pytest.skip("the console script is not installed beside this interpreter")
    outcomes = []
    for i, delay in enumerate(EARLY_INSTANTS_S):
        args = [*ENTRY_POINTS[entry], "run", str(walk), "-o", str(tmp_path / f"ds{i}")]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if delay:
            time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        try:
            _, stderr = proc.communicate(timeout=START_UP_DEADLINE_S)
        except subprocess.TimeoutExpired:
            # CPython's own: a KeyboardInterrupt in importlib's module-lock callback, before our
            # handler exists, leaves the lock held and the next import waits (a second Ctrl-C
            # ends it); from our handler on, collector.app.build.stop.outside_imports prevents it
            proc.kill()
            _, stderr = proc.communicate()
            assert before_our_code(stderr) and "_get_module_lock" in stderr, (delay, stderr)
        outcomes.append((delay, proc.returncode, stderr))
    ours = [(d, rc, err) for d, rc, err in outcomes if not before_our_code(err)]
    for delay, rc, stderr in ours:
        assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, (delay, stderr)
        # before the interpreter installs any handler the kernel ends it by the signal (no
        # output; a shell shows 130), from then on it is exit code 130
        assert rc == 130 or (rc == -signal.SIGINT and not stderr), (delay, rc, stderr)
    assert sum(rc == 130 for _, rc, _ in ours) >= len(EARLY_INSTANTS_S) // 2, outcomes


def test_a_signal_inside_the_import_machinery_is_sent_again_after_it() -> None:
    """Raised inside importlib (a module lock's weakref callback), a KeyboardInterrupt is printed
    as ignored and the lock stays held: the process hung on its next import. The handler the
    commands run under sends the signal again a moment later instead, and raises outside."""
    from collector.app.build.stop import RESEND_S, outside_imports

    raised: list[int] = []
    handler = outside_imports(lambda signum, frame: raised.append(signum))
    namespace: dict[str, object] = {"sys": sys}
    exec(compile("frame = sys._getframe()", "<frozen importlib._bootstrap>", "exec"), namespace)
    inside = namespace["frame"]
    sent_again: list[int] = []
    previous = signal.signal(signal.SIGUSR1, lambda signum, frame: sent_again.append(signum))
    try:
        handler(signal.SIGUSR1, inside)  # type: ignore[arg-type]
        assert raised == []
        deadline = time.monotonic() + 50 * RESEND_S + 5.0
        while not sent_again and time.monotonic() < deadline:
            time.sleep(RESEND_S)
        assert sent_again == [signal.SIGUSR1]
        handler(signal.SIGUSR1, sys._getframe())
        assert raised == [signal.SIGUSR1]
    finally:
        signal.signal(signal.SIGUSR1, previous)


# --- two processes writing one new output at once --------------------------------------------

#: The CLI in a fresh interpreter.
COLLECTOR = [sys.executable, "-m", "collector"]


def race(*commands: list[object]) -> list[subprocess.CompletedProcess]:
    """Start every command at once (each in its own process), wait for all."""
    procs = [
        subprocess.Popen(
            [*COLLECTOR, *map(str, c)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for c in commands
    ]
    done = []
    for proc in procs:
        out, err = proc.communicate(timeout=DEADLINE_S)
        done.append(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
    return done


@pytest.fixture
def two_walks(sim_dump: Path, tmp_path: Path) -> tuple[Path, Path]:
    """Two different dumps, both named ``walk``."""
    a = Path(shutil.copytree(sim_dump, tmp_path / "a" / "walk"))
    b = Path(shutil.copytree(sim_dump, tmp_path / "b" / "walk"))
    (b / "notes.txt").write_text("the other walk\n")
    return a, b


def _source(manifest: Path) -> str:
    return json.loads(manifest.read_text())["source"]


def one_wins(results: list[subprocess.CompletedProcess], *needles: str) -> int:
    """Exactly one exited 0, the other was refused (exit 2, one line); the winner's index."""
    codes = [r.returncode for r in results]
    assert sorted(codes) == [0, 2], [(r.returncode, r.stderr) for r in results]
    assert_refused(results[codes.index(2)], *needles)
    return codes.index(0)


@pytest.mark.parametrize("validated", [False, True], ids=["no-validate", "validated"])
def test_two_runs_into_one_new_output_one_wins(
    two_walks: tuple[Path, Path], tmp_path: Path, validated: bool
) -> None:
    ds = tmp_path / "ds"
    extra = [] if validated else ["--no-validate"]
    results = race(*(["run", dump, "-o", ds, *extra] for dump in two_walks))
    winner = one_wins(results, str(ds), "already exists")
    out = ds / "walk"
    assert _source(out / "manifest.json") == str(two_walks[winner].resolve())
    assert json.loads((out / "info.json").read_text())["recording"] == "walk"
    expected = {"data.hdf5", "info.json", "sync.json", "manifest.json", "data.parquet"}
    assert expected <= {p.name for p in out.iterdir()}
    assert ((out / "report.json").is_file() and (out / "report.html").is_file()) == validated
    assert sorted(p.name for p in ds.iterdir()) == ["walk"]  # no temporaries left
    h5py = pytest.importorskip("h5py")
    with h5py.File(out / "data.hdf5") as f:
        assert len(f["synced/gyro"]) > 0


def test_two_forced_runs_into_one_output_both_replace_only_ours(
    two_walks: tuple[Path, Path], tmp_path: Path
) -> None:
    ds = tmp_path / "ds"
    assert cli("run", two_walks[0], "-o", ds, "--no-validate").exit_code == 0
    results = race(*(["run", d, "-o", ds, "--no-validate", "--force"] for d in two_walks))
    assert [r.returncode for r in results] == [0, 0], [r.stderr for r in results]
    assert _source(ds / "walk" / "manifest.json") in {str(d.resolve()) for d in two_walks}
    assert sorted(p.name for p in ds.iterdir()) == ["walk"]


def test_two_ingests_resamples_converts_and_reports_into_one_output_one_wins(
    two_walks: tuple[Path, Path], tmp_path: Path
) -> None:
    rec = tmp_path / "rec"
    winner = one_wins(race(*(["ingest", d, "-o", rec] for d in two_walks)), str(rec), "exists")
    assert _source(rec / "manifest.json") == str(two_walks[winner].resolve())
    assert sorted(p.name for p in rec.parent.iterdir()) == ["a", "b", "rec"]

    recs = [tmp_path / "r" / side / "walk" for side in "ab"]
    for dump, out in zip(two_walks, recs, strict=True):
        assert cli("ingest", dump, "-o", out).exit_code == 0
    ds = tmp_path / "ds"
    args = [["resample", r, "-o", ds, "--no-validate"] for r in recs]
    winner = one_wins(race(*args), str(ds), "already exists")
    assert _source(ds / "walk" / "manifest.json") == str(two_walks[winner].resolve())

    compiled = [tmp_path / "c" / side for side in "ab"]
    for dump, out in zip(two_walks, compiled, strict=True):
        assert cli("run", dump, "-o", out, "--no-validate").exit_code == 0
    conv = tmp_path / "conv"
    args = [["convert", c, "-o", conv, "--formats", "tum"] for c in compiled]
    winner = one_wins(race(*args), str(conv), "already exists")
    index = json.loads((conv / "convert.json").read_text())
    assert index["source"] == str(compiled[winner].resolve())
    assert (conv / "walk" / "groundtruth.tum").is_file()

    reports = tmp_path / "reports"
    winner = one_wins(race(*(["validate", d, "-o", reports] for d in two_walks)), "another input")
    report = json.loads((reports / "report.json").read_text())
    assert report["input_path"] == str(two_walks[winner].resolve())
    assert sorted(p.name for p in reports.iterdir()) == ["report.html", "report.json"]


@pytest.mark.parametrize("renameat2", [True, False], ids=["renameat2", "fallback"])
def test_placing_never_replaces_what_appeared_meanwhile(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, renameat2: bool
) -> None:
    from collector.core.errors import UsageError
    from collector.io import fsutil

    if not renameat2:  # a system or file system without renameat2
        monkeypatch.setattr(fsutil, "_RENAMEAT2", None)
    ours = lambda p: (p / "mine").is_file()  # noqa: E731
    out = tmp_path / "out"
    with pytest.raises(UsageError, match="written by another process"):
        with fsutil.atomic_dir(out, force=False, ours=ours) as tmp:
            (tmp / "mine").write_text("second\n")
            out.mkdir()  # another process placed its output meanwhile
            (out / "mine").write_text("first\n")
    assert (out / "mine").read_text() == "first\n"
    foreign = tmp_path / "foreign"
    with pytest.raises(UsageError, match="not written by collector"):
        with fsutil.atomic_dir(foreign, force=True, ours=ours) as tmp:
            (tmp / "mine").write_text("ours\n")
            foreign.mkdir()  # not ours: --force never replaces it
            (foreign / "thesis.tex").write_text("months of work\n")
    assert [p.name for p in foreign.iterdir()] == ["thesis.tex"]
    with fsutil.atomic_dir(out, force=True, ours=ours) as tmp:
        (tmp / "mine").write_text("replaced\n")
    assert (out / "mine").read_text() == "replaced\n"
    # several folders: all or none (the first placed is taken back when the second cannot be)
    a, b = tmp_path / "walk_s0", tmp_path / "walk_s1"
    with pytest.raises(UsageError, match="already exists"):
        with fsutil.atomic_dirs([a, b], force=False) as tmps:
            for t in tmps:
                (t / "mine").write_text("new\n")
            b.mkdir()
    assert not a.exists() and list(b.iterdir()) == []
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(fsutil.TMP_PREFIX)]
    # files that belong together replace the old ones together, or none of them
    old = {tmp_path / n: f"old {n}\n" for n in ("report.html", "report.json")}
    for path, text in old.items():
        path.write_text(text)
    fsutil.write_files_together([(p, "new\n") for p in old])
    assert all(p.read_text() == "new\n" for p in old)
    (tmp_path / "page").mkdir()
    with pytest.raises(IsADirectoryError):
        fsutil.write_files_together([(tmp_path / "report.html", "x"), (tmp_path / "page", "y")])
    assert all(p.read_text() == "new\n" for p in old)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(fsutil.TMP_PREFIX)]


@pytest.mark.parametrize("renameat2", [True, False], ids=["renameat2", "fallback"])
def test_a_swapped_out_folder_is_not_swept_before_placing_ends(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, renameat2: bool
) -> None:
    """Another process sweeping temporaries while a later folder fails to be placed: the old
    folder swapped out for the first is still there to be taken back."""
    from collector.core.errors import UsageError
    from collector.io import fsutil

    if not renameat2:
        monkeypatch.setattr(fsutil, "_RENAMEAT2", None)
    a, b = tmp_path / "walk_s0", tmp_path / "walk_s1"
    a.mkdir()
    (a / "mine").write_text("old\n")

    def ours(path: Path) -> bool:
        if path == b:  # checked after walk_s0 is swapped: another process sweeps meanwhile
            fsutil.sweep_temporaries(tmp_path)
        return (path / "mine").is_file()

    with pytest.raises(UsageError, match="not written by collector"):
        with fsutil.atomic_dirs([a, b], force=True, ours=ours) as tmps:
            for t in tmps:
                (t / "mine").write_text("new\n")
            b.mkdir()  # not ours: walk_s1 cannot be placed, walk_s0 is taken back
    assert (a / "mine").read_text() == "old\n"
    assert list(b.iterdir()) == []
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(fsutil.TMP_PREFIX)]


# --- paths that cannot be resolved -----------------------------------------------------------


@pytest.fixture(scope="module")
def made(sim_dump: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A dump, its ingested recording and compiled dataset, and paths that cannot be resolved."""
    base = tmp_path_factory.mktemp("paths")
    walk = Path(shutil.copytree(sim_dump, base / "walk"))
    assert cli("ingest", walk, "-o", base / "rec").exit_code == 0
    assert cli("run", walk, "-o", base / "ds", "--no-validate").exit_code == 0
    (base / "a_file").write_text("not a folder\n")
    (base / "loop").symlink_to("loop")
    (base / "ping").symlink_to("pong")
    (base / "pong").symlink_to("ping")
    (base / "list.txt").write_text("walk\n")
    return {"base": base, "walk": walk, "rec": base / "rec", "ds": base / "ds"}


#: Paths that cannot be resolved -> what the line says.
UNRESOLVABLE = {
    "loop": ("loop", "symbolic link loop"),
    "inside-a-loop": ("loop/x", "symbolic link loop"),
    "two-link-loop": ("ping/x", "symbolic link loop"),
    "name-too-long": ("n" * 300, "too long"),
    "file-as-folder": ("a_file/x", "a file stands where a folder"),
}
#: Every command and path option; BAD is the path that cannot be resolved.
PATH_ARGS = {
    "run DUMP": ["run", "BAD", "-o", "{base}/o"],
    "run -o": ["run", "{walk}", "-o", "BAD"],
    "run --recipe": ["run", "{walk}", "-o", "{base}/o", "--recipe", "BAD"],
    "ingest DUMP": ["ingest", "BAD", "-o", "{base}/o"],
    "ingest -o": ["ingest", "{walk}", "-o", "BAD"],
    "resample REC": ["resample", "BAD", "-o", "{base}/o"],
    "resample -o": ["resample", "{rec}", "-o", "BAD"],
    "validate PATH": ["validate", "BAD"],
    "validate -o": ["validate", "{ds}/walk", "-o", "BAD"],
    "validate --recipe": ["validate", "{walk}", "-o", "{base}/r", "--recipe", "BAD"],
    "convert SRC": ["convert", "BAD", "-o", "{base}/o", "--formats", "tum"],
    "convert -o": ["convert", "{ds}", "-o", "BAD", "--formats", "tum"],
    "build RAW_ROOT": ["build", "BAD", "-o", "{base}/o", "-q"],
    "build -o": ["build", "{base}", "-o", "BAD", "-q", "--list", "{base}/list.txt"],
    "build --list": ["build", "{base}", "-o", "{base}/o", "-q", "--list", "BAD"],
    "simulate OUT": ["simulate", "BAD"],
}


@pytest.mark.parametrize("problem", UNRESOLVABLE)
@pytest.mark.parametrize("where", PATH_ARGS)
def test_a_path_that_cannot_be_resolved_is_one_line(
    made: dict[str, Path], where: str, problem: str
) -> None:
    relative, needle = UNRESOLVABLE[problem]
    bad = str(made["base"] / relative)
    args = [bad if a == "BAD" else a.format(**made) for a in PATH_ARGS[where]]
    flag = where.split()[1]
    assert_refused(cli(*args), bad, needle, f"another {flag}")
    assert not (made["base"] / "o").exists()


def test_a_folder_without_search_permission_on_the_path_is_one_line(
    made: dict[str, Path], tmp_path: Path
) -> None:
    closed = tmp_path / "closed"
    (closed / "inner").mkdir(parents=True)
    closed.chmod(0o600)  # readable, but cannot be entered
    bad = str(closed / "inner" / "x")
    try:
        for where in ("run DUMP", "run -o", "validate PATH", "convert -o", "build --list"):
            args = [bad if a == "BAD" else a.format(**made) for a in PATH_ARGS[where]]
            done = unprivileged(*args)
            assert_refused(done, bad, "permission denied", f"another {where.split()[1]}")
    finally:
        closed.chmod(0o755)


# --- a full disk -----------------------------------------------------------------------------


@pytest.fixture
def tiny_disk(tmp_path: Path) -> Iterator[Path]:
    """A 3 MiB file system (see mounted_tmpfs)."""
    yield from mounted_tmpfs(tmp_path, "3m")


#: Bytes left free on the tiny disk: none, a little (a file or two fits), most of an output.
FREE_BYTES = (0, 200_000, 1_000_000)


@pytest.mark.parametrize("free", FREE_BYTES)
def test_a_full_disk_is_one_line_for_every_command_and_places_nothing(
    made: dict[str, Path], tiny_disk: Path, free: int
) -> None:
    from tests.conftest import tree_digest

    raw = tiny_disk.parent / "raw"
    raw.mkdir()
    (raw / "walk").symlink_to(made["walk"], target_is_directory=True)
    commands = {
        "run": ["run", made["walk"], "-o", "{out}"],
        "resample": ["resample", made["rec"], "-o", "{out}"],
        "ingest": ["ingest", made["walk"], "-o", "{out}"],
        "convert": ["convert", made["ds"], "-o", "{out}", "--formats", "tlio,ronin,tum"],
        "validate": ["validate", made["ds"] / "walk", "-o", "{out}"],
        "build": ["build", raw, "-o", "{out}", "-q", "--workers", "1"],
    }
    before = tree_digest(made["base"])
    filler = tiny_disk / "filler.bin"
    for name, args in commands.items():
        filler.unlink(missing_ok=True)
        with open(filler, "wb") as fh:
            fh.write(b"\0" * max(0, shutil.disk_usage(tiny_disk).free - free))
        out = tiny_disk / name
        result = cli(*(str(a).format(out=out) for a in args))
        if result.exit_code in (0, 1):  # it fitted: then it is whole
            assert name in ("validate", "ingest") and free, (name, result.output)
            continue
        line = assert_refused(result, "no space left on device writing", "free space")
        assert str(out) in line and TMP_PREFIX not in line, line
        left = sorted(p.name for p in tiny_disk.iterdir())
        if name == "build":  # the dataset folder holds its index, never a half-placed recording
            assert not [p for p in out.iterdir() if p.name.startswith(TMP_PREFIX)]
            assert not (out / "walk").exists()
        else:
            assert left == ["filler.bin"], (name, left)
    assert tree_digest(made["base"]) == before


def test_a_report_is_placed_whole_or_not_at_all(made: dict[str, Path], tiny_disk: Path) -> None:
    """With room for report.json but not for its page, neither is placed (and an earlier
    report in the folder stays whole)."""
    out = tiny_disk / "rep"
    assert cli("validate", made["ds"] / "walk", "-o", out).exit_code in (0, 1)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    html = len(before["report.html"])
    with open(tiny_disk / "filler.bin", "wb") as fh:  # the JSON fits, the page does not
        fh.write(b"\0" * max(0, shutil.disk_usage(tiny_disk).free - html // 2))
    result = cli("validate", made["ds"] / "walk", "-o", out)
    assert_refused(result, f"no space left on device writing {out}")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_an_interrupt_landing_in_a_finalizer_is_sent_again_not_lost() -> None:
    """Raised in a finalizer, a KeyboardInterrupt is "Exception ignored" and the command ran
    on: under the hook the commands install, the signal comes again, and nothing is printed."""
    script = """
import signal, sys, time
from collector.app.build.stop import interrupts_kept
got = []
signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
sys.unraisablehook = interrupts_kept(sys.unraisablehook)
class Finalized:
    def __del__(self):
        raise KeyboardInterrupt
Finalized()  # its __del__ raises where no exception can go
deadline = time.monotonic() + 5
while not got and time.monotonic() < deadline:
    time.sleep(0.01)
print(got)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=DEADLINE_S)  # fmt: skip
    assert done.stdout.strip() == f"[{int(signal.SIGINT)}]", done.stdout + done.stderr
    assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr
