"""The house rules that are structure, not behaviour: the import direction between the stages,
and the writer registry's entry-point group (a third-party format is one module plus one line).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from collector.cli import app
from collector.errors import UsageError
from collector.ingest import read_dump
from collector.options import JobOptions
from collector.pipeline import write_compiled
from collector.recipe import default_recipe
from collector.simulate import simulate
from collector.sync.compile import compile_recording
from collector.writers.base import BUILTIN, ENTRY_POINT_GROUP, get_writer, registered

runner = CliRunner()
PACKAGE = Path(__file__).resolve().parent.parent / "collector"
#: Modules below the writers: they must not import a writer (the writers read their output).
BELOW_WRITERS = [*sorted((PACKAGE / "sync").glob("*.py")), PACKAGE / "compiled.py"]

TOY_MODULE = """
from pathlib import Path


class ToyWriter:
    name = "toy"
    description = "Row count and ground-truth source, one line"
    files = ("toy.txt",)

    def write(self, segment, folder: Path) -> list[Path]:
        path = folder / "toy.txt"
        meta = segment.meta
        path.write_text(f"{len(segment.t_ns)} {meta.ground_truth_source} {meta.grid_hz:g}\\n")
        return [path]


class NotAWriter:
    name = "broken"
"""


def imported_modules(path: Path) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            modules.add(node.module)
            modules.update(f"{node.module}.{alias.name}" for alias in node.names)
    return modules


@pytest.mark.unit
@pytest.mark.parametrize("path", BELOW_WRITERS, ids=lambda p: p.name)
def test_sync_and_the_compiled_model_import_no_writer(path: Path) -> None:
    upward = sorted(
        m for m in imported_modules(path) if m == "collector.writers" or
        m.startswith(("collector.writers.", "collector.validate", "collector.pipeline"))
    )  # fmt: skip
    assert not upward, f"{path.name} imports {upward}"


@pytest.mark.unit
def test_the_scan_sees_an_upward_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from collector.writers.ronin.info import RoninInfo\n")
    assert "collector.writers.ronin.info" in imported_modules(bad)


@pytest.fixture
def toy_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A distribution declaring two writers in the entry-point group, found on sys.path as an
    installed one would be (a ``.dist-info`` beside its module), without installing anything."""
    site = tmp_path / "site"
    dist = site / "collector_toy-0.1.dist-info"
    dist.mkdir(parents=True)
    (site / "collector_toy.py").write_text(TOY_MODULE)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: collector-toy\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\ntoy = collector_toy:ToyWriter\nbroken = collector_toy:NotAWriter\n"
    )
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "collector_toy", raising=False)
    return site


def test_a_writer_from_an_entry_point_is_registered_and_writes(
    toy_plugin: Path, tmp_path: Path
) -> None:
    with pytest.raises(UsageError, match=r"'broken'.*is not a writer"):
        registered()
    listed = runner.invoke(app, ["formats"])
    assert listed.exit_code == 2 and "is not a writer" in listed.stderr
    (toy_plugin / "collector_toy-0.1.dist-info" / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\ntoy = collector_toy:ToyWriter\n"
    )
    writers = registered()
    assert list(writers)[-1] == "toy" and set(BUILTIN) < set(writers)  # built-ins first
    assert get_writer("toy").files == ("toy.txt",)
    assert JobOptions(formats="ronin,toy").formats == ("ronin", "toy")
    listed = runner.invoke(app, ["formats"]).stdout.splitlines()
    assert [line.split()[:2] for line in listed][-1] == ["toy", "toy.txt"]

    dump = tmp_path / "walk"
    simulate(dump, minutes=0.25, seed=5, pose_hz=30)
    compiled = compile_recording(read_dump(dump), default_recipe("arcore-android"))
    [folder] = write_compiled(compiled, tmp_path / "out", ("toy",))
    rows = len(compiled.segments[0].t_ns)
    assert (folder / "toy.txt").read_text() == f"{rows} pose_sensor 200\n"
    assert not (folder / "data.hdf5").exists()
