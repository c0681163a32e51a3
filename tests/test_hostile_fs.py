"""Hostile file systems and processes: outputs placed atomically against a concurrent writer,
paths that cannot be resolved, a full disk, Ctrl-C at any instant of start-up.

Every case gives exit 2 (130 for Ctrl-C) and one line naming the file, the problem and the fix,
leaves its inputs byte-identical and places nothing half-written.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from collector.simulate import simulate
from tests.test_hostile import DEADLINE_S


@pytest.fixture(scope="module")
def sim_dump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short simulated ARCore walk (compiles in ~2 s); tests copy it."""
    path = tmp_path_factory.mktemp("hostile_fs") / "walk"
    simulate(path, minutes=0.35, seed=3)
    return path


@pytest.fixture
def walk(sim_dump: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(sim_dump, tmp_path / "walk"))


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
        _, stderr = proc.communicate(timeout=DEADLINE_S)
        outcomes.append((delay, proc.returncode, stderr))
    ours = [(d, rc, err) for d, rc, err in outcomes if INTERPRETER_START_UP not in err]
    for delay, rc, stderr in ours:
        assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, (delay, stderr)
        # before the interpreter installs any handler the kernel ends it by the signal (no
        # output; a shell shows 130), from then on it is exit code 130
        assert rc == 130 or (rc == -signal.SIGINT and not stderr), (delay, rc, stderr)
    assert sum(rc == 130 for _, rc, _ in ours) >= len(EARLY_INSTANTS_S) // 2, outcomes
