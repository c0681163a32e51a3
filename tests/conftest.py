"""Shared fixtures: the real recordings (skipped when absent) and crafted raw dumps; the tiers.

Two tiers: ``python -m pytest -m unit`` runs the fast unit tests (one function or module each,
no whole pipeline; under 30 s), ``-m e2e`` the end-to-end rest; plain ``python -m pytest`` runs
both. Modules listed in :data:`UNIT_MODULES` are unit tests whole; other modules mark single
tests ``@pytest.mark.unit``; everything else is marked ``e2e`` here.

The shared real recordings are found at ``$COLLECTOR_REAL_DATA`` (the folder holding
``real/arcore-android/``), by default ``../shared/data`` beside the checkout.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np
import pytest

REAL_DATA = Path(
    os.environ.get("COLLECTOR_REAL_DATA") or Path(__file__).resolve().parents[2] / "shared" / "data"
)
REAL_ROOT = REAL_DATA / "real" / "arcore-android"
REAL_NS = "20240829041605"  # boot-clock nanoseconds
REAL_MS = "20240829_225513"  # epoch milliseconds
HEADER = "# Created at 1724919365238\n"


#: Test modules that are unit tests as a whole.
UNIT_MODULES = {
    "test_cli",
    "test_ingest",
    "test_recipes",
    "test_schemas",
    "test_sync_clock",
    "test_sync_resample",
    "test_textparse",
    "test_writers",
}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.module is not None and item.module.__name__.rpartition(".")[2] in UNIT_MODULES:
            item.add_marker(pytest.mark.unit)
        if item.get_closest_marker("unit") is None:
            item.add_marker(pytest.mark.e2e)


def real_recording(name: str) -> Path:
    path = REAL_ROOT / name
    if not path.is_dir():
        pytest.skip(
            f"shared real recording {name} not present at {path} (set COLLECTOR_REAL_DATA to the "
            "folder holding real/arcore-android/)"
        )
    return path


@pytest.fixture(scope="module")
def sim_dump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short simulated ARCore walk (compiles in ~2 s, long enough for a reliable clock offset;
    its outputs take 3.6 MB without reports); tests copy it (``walk``). Modules that need
    another walk define their own."""
    from collector.testing.simulate import simulate

    path = tmp_path_factory.mktemp("sim") / "walk"
    simulate(path, minutes=0.35, seed=3)
    return path


@pytest.fixture
def walk(sim_dump: Path, tmp_path: Path) -> Path:
    """A copy of ``sim_dump`` the test may change."""
    return Path(shutil.copytree(sim_dump, tmp_path / "walk"))


@pytest.fixture(params=[REAL_NS, REAL_MS])
def real_dump(request: pytest.FixtureRequest) -> Path:
    return real_recording(request.param)


def write_rows(path: Path, rows: Iterable[Sequence[object]], header: str = HEADER) -> Path:
    """Write a stream file the way recorder apps do: header line, one row per line."""
    lines = [" ".join(_fmt(v) for v in row) for row in rows]
    path.write_text(header + "".join(line + "\n" for line in lines))
    return path


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.6f}"
    return str(v)


def imu_rows(n: int, t0: int = 1_092_750_236_807_054, period: int = 2_000_000) -> list[list]:
    rng = np.random.default_rng(n)
    vals = rng.normal(size=(n, 3))
    return [[t0 + i * period, *map(float, vals[i])] for i in range(n)]


def pose_rows(n: int, t0: int = 1_092_750_236_807_054, period: int = 33_333_333) -> list[list]:
    q = np.array([0.1, 0.2, 0.3, 0.927362])  # x y z w, unit norm to 1e-6
    return [[t0 + i * period, 0.01 * i, 0.0, -0.02 * i, *map(float, q)] for i in range(n)]


def make_dump(folder: Path, **files: Iterable[Sequence[object]] | str) -> Path:
    """A minimal arcore-android dump; keyword arguments replace or add files (name without .txt).

    A string value is written verbatim as the file's content.
    """
    folder.mkdir(parents=True, exist_ok=True)
    content: dict[str, Iterable[Sequence[object]] | str] = {
        "acce": imu_rows(500),
        "gyro": imu_rows(500),
        "android_sensor_pose": pose_rows(30),
    }
    content.update(files)
    for name, rows in content.items():
        path = folder / f"{name}.txt"
        if isinstance(rows, str):
            path.write_text(rows)
        else:
            write_rows(path, rows)
    return folder


def tree_digest(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under ``folder`` (to prove inputs are untouched)."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def assert_one_line_error(result, *needles: str, code: int = 2) -> None:
    """A CLI result that is exit ``code`` with one line on stderr holding every needle."""
    assert result.exit_code == code, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("collector: error:") and "Traceback" not in result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.fixture(autouse=True, scope="session")
def _quaternion_backend_imported() -> None:
    """collector.core.quat imports numpy-quaternion on first use (0.3-0.5 s): do it once before the
    property tests, whose examples each have a deadline."""
    from collector.core import quat

    quat.multiply(quat.IDENTITY, quat.IDENTITY)


def mounted_tmpfs(tmp_path: Path, size: str) -> Iterator[Path]:
    """A file system of ``size`` (tmpfs, mounted as root) in ``tmp_path/disk``, unmounted
    afterwards; the test is skipped with the reason where mounting is not permitted."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


#: The bundled one-minute simulated walk (never modified: tests copy it).
SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "walk_arcore"
