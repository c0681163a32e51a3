"""A plain (non-editable) install behaves exactly like the source checkout.

The wheel is built from a copy of the checkout (so no ``build/`` or ``*.egg-info`` lands in the
repository), installed with ``pip --no-index --no-deps`` into a fresh venv whose dependencies
come from this interpreter's site-packages (a ``.pth`` line: nothing is downloaded), and then run
from a folder outside the checkout. ``collector run`` on the bundled sample must give the same
verdict and byte-identical ``data.hdf5`` / ``info.json``; ``collector simulate`` the same bytes
for the same seed; the installed copy must read its recipes and schemas from the package.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from tests.conftest import tree_digest

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_data" / "walk_arcore"
#: What the wheel is built from (everything pyproject.toml names).
SOURCES = ("pyproject.toml", "README.md", "collector", "pipelines", "schemas")


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``bin/`` of a fresh venv with the wheel of this checkout installed."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    src.mkdir()
    for name in SOURCES:
        copy = shutil.copytree if (REPO / name).is_dir() else shutil.copy2
        copy(REPO / name, src / name, **({"ignore": _ignored} if (REPO / name).is_dir() else {}))
    wheels = root / "wheels"
    _run(sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", wheels, src, cwd=root)
    (wheel,) = wheels.glob("collector-*.whl")
    shipped = set(zipfile.ZipFile(wheel).namelist())
    assert {"collector/pipelines/arcore-android.toml", "collector/py.typed",
            "collector/schemas_data/info.schema.json"} <= shipped  # fmt: skip
    venv = root / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=root)
    site = next((venv / "lib").glob("python3*/site-packages"))
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run(sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "-q",
         "--no-index", "--no-deps", wheel, cwd=root)  # fmt: skip
    where = _run(venv / "bin" / "python", "-c", "import collector; print(collector.__file__)",
                 cwd=root).stdout.strip()  # fmt: skip
    assert Path(where).is_relative_to(site), f"the venv imports collector from {where}"
    return venv / "bin"


def _ignored(folder: str, names: list[str]) -> set[str]:
    return {n for n in names if n == "__pycache__" or n.endswith(".egg-info")}


def _run(*args: object, cwd: Path, check: bool = True) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run(
        [str(a) for a in args], cwd=cwd, capture_output=True, text=True, check=check, env=env
    )


def _verdict(stdout: str) -> str:
    return next(line for line in stdout.splitlines() if "PASS" in line or "WARN" in line
                or "FAIL" in line)  # fmt: skip


def test_installed_run_gives_the_same_verdict_and_bytes(installed: Path, tmp_path: Path) -> None:
    wheel = _run(installed / "collector", "run", SAMPLE, "-o", tmp_path / "wheel", cwd=tmp_path)
    source = _run(sys.executable, "-m", "collector", "run", SAMPLE, "-o", tmp_path / "source",
                  cwd=REPO)  # fmt: skip
    assert _verdict(wheel.stdout) == _verdict(source.stdout)
    assert ": PASS" in _verdict(wheel.stdout)
    for name in ("data.hdf5", "info.json"):
        a = (tmp_path / "wheel" / SAMPLE.name / name).read_bytes()
        b = (tmp_path / "source" / SAMPLE.name / name).read_bytes()
        assert a == b, f"{name} differs between the installed package and the checkout"


def test_the_installed_distribution_has_the_packages_version(installed: Path) -> None:
    """pyproject.toml reads the version from the package: the wheel's metadata, the installed
    package and ``--version`` agree with the checkout's."""
    from collector import __version__

    code = "import collector, importlib.metadata as m; print(m.version('collector'))"
    code += "; print(collector.__version__)"
    got = _run(installed / "python", "-c", code, cwd=installed).stdout.split()
    assert got == [__version__, __version__]
    shown = _run(installed / "collector", "--version", cwd=installed).stdout.strip()
    assert shown == f"collector {__version__}"


def test_installed_simulate_gives_the_same_bytes(installed: Path, tmp_path: Path) -> None:
    args = ("simulate", "--minutes", "0.3", "--seed", "5", "--layout", "tango")
    _run(installed / "collector", *args[:1], tmp_path / "wheel", *args[1:], cwd=tmp_path)
    _run(sys.executable, "-m", "collector", *args[:1], tmp_path / "source", *args[1:], cwd=REPO)
    assert tree_digest(tmp_path / "wheel") == tree_digest(tmp_path / "source")


def test_installed_copy_reads_its_data_and_never_writes_into_site_packages(
    installed: Path, tmp_path: Path
) -> None:
    python = installed / "python"
    version = _run(installed / "collector", "--version", cwd=tmp_path).stdout
    assert version.startswith("collector ")
    _run(python, "-m", "collector", "--help", cwd=tmp_path)
    refused = _run(python, "-m", "collector.app.schemas", cwd=tmp_path, check=False)
    assert refused.returncode == 2 and "OUT_DIR" in refused.stderr
    assert "Traceback" not in refused.stderr
    _run(python, "-m", "collector.app.schemas", tmp_path / "schemas", cwd=tmp_path)
    for path in (tmp_path / "schemas").iterdir():
        assert path.read_text() == (REPO / "schemas" / path.name).read_text()
    code = (
        "from collector.model.recipe import packaged_recipes; import json; "
        "print(json.dumps(packaged_recipes()))"
    )
    shipped = json.loads(_run(python, "-c", code, cwd=tmp_path).stdout)
    assert shipped == {p.stem: p.read_text() for p in (REPO / "pipelines").glob("*.toml")}
