"""The house rules that are structure, not behaviour: the import direction between the stages,
and the writer registry's entry-point group (a third-party format is one module plus one line).
"""

from __future__ import annotations

import ast
import importlib
import io
import sys
import tokenize
from pathlib import Path

import pytest
from typer.testing import CliRunner

from collector.app.ingest import read_dump
from collector.app.options import JobOptions
from collector.app.pipeline import write_compiled
from collector.cli import app
from collector.core.errors import UsageError
from collector.io.formats.base import BUILTIN, ENTRY_POINT_GROUP, get_writer, registered
from collector.io.inputs.base import default_recipe
from collector.io.registry import PluginWarning
from collector.sync.compile import compile_recording
from collector.testing.simulate import simulate

runner = CliRunner()
PACKAGE = Path(__file__).resolve().parent.parent / "collector"
#: The layers, lowest first: a module imports only from its own layer or the ones below it
#: (every import statement counts: top-level, in a function, under TYPE_CHECKING). ``testing``
#: (the simulator, the contract suites) may use every layer but the commands; only the CLI
#: imports it.
LAYERS = ("core", "model", "io", "sync", "checks", "report", "app", "testing", "cli")
#: Modules outside the layer folders -> their layer.
TOP_MODULES = {"__init__": "core", "cli": "cli", "__main__": "cli"}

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


#: Constants with one home: the definition's module -> the literal it alone may spell.
ONE_HOME = {
    "NS_PER_S": ("core/timing.py", 1e9),
    "STANDARD_GRAVITY": ("model/streams.py", 9.80665),
    "BLOCK_ROWS": ("core/blocks.py", 65_536),
}


def numeric_literals(source: str) -> list[tuple[int, float]]:
    """(line, value) of every number in the code (strings, docstrings and comments excluded)."""
    return [
        (tok.start[0], float(ast.literal_eval(tok.string)))
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type == tokenize.NUMBER and not tok.string.lower().endswith("j")
    ]


def imported_modules(path: Path) -> set[str]:
    modules = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            modules.add(node.module)
            modules.update(f"{node.module}.{alias.name}" for alias in node.names)
    return modules


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def layer_of(module: str) -> str | None:
    """The layer of a ``collector`` module (``None``: not one of ours)."""
    parts = module.split(".")
    if parts[0] != "collector":
        return None
    if len(parts) == 1:
        return "core"  # the package itself: __version__
    return parts[1] if parts[1] in LAYERS else TOP_MODULES.get(parts[1])


def import_graph() -> dict[str, set[str]]:
    """Every module of the package -> the package's modules it imports (a name imported from a
    package that is a module of it counts as that module)."""
    paths = sorted(PACKAGE.rglob("*.py"))
    known = {module_name(p) for p in paths}
    graph = {}
    for path in paths:
        wanted = set()
        for name in imported_modules(path):
            while name not in known and "." in name:
                name = name.rsplit(".", 1)[0]
            if name in known:
                wanted.add(name)
        graph[module_name(path)] = wanted - {module_name(path)}
    return graph


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    found = []
    for module, imports in graph.items():
        mine = layer_of(module)
        for other in imports:
            theirs = layer_of(other)
            if mine is None or theirs is None:
                found.append(f"{module} -> {other}: outside the layers")
            elif LAYERS.index(theirs) > LAYERS.index(mine):
                found.append(f"{module} ({mine}) -> {other} ({theirs})")
    return sorted(found)


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


@pytest.mark.unit
def test_every_module_imports_only_from_its_layer_and_below() -> None:
    graph = import_graph()
    assert all(layer_of(m) is not None for m in graph), [m for m in graph if not layer_of(m)]
    assert upward_imports(graph) == []


@pytest.mark.unit
def test_the_package_has_no_import_cycle() -> None:
    assert cycles(import_graph()) == []


@pytest.mark.unit
def test_the_layer_and_cycle_scans_see_a_violation(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from collector.checks.registry import CHECKS\n"
        "def f():\n    from collector.io.formats.ronin.info import RoninInfo\n"
    )
    assert {"collector.checks.registry", "collector.io.formats.ronin.info"} <= imported_modules(bad)
    graph = {
        "collector.sync.compile": {"collector.checks.registry"},
        "collector.checks.registry": set(),
    }
    assert upward_imports(graph) == [
        "collector.sync.compile (sync) -> collector.checks.registry (checks)"
    ]
    graph["collector.checks.registry"] = {"collector.checks.subjects"}
    graph["collector.checks.subjects"] = {"collector.checks.registry"}
    assert cycles(graph) == [["collector.checks.registry", "collector.checks.subjects"]]


@pytest.mark.unit
@pytest.mark.parametrize("name", ONE_HOME)
def test_each_shared_constant_is_defined_once_and_never_spelled_out(name: str) -> None:
    home, value = ONE_HOME[name]
    defined, spelled = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        source = path.read_text()
        rel = path.relative_to(PACKAGE).as_posix()
        defined += [f"{rel}:{i}" for i, line in enumerate(source.splitlines(), 1)
                    if line.startswith(f"{name} =")]  # fmt: skip
        spelled += [
            f"{rel}:{i}" for i, v in numeric_literals(source) if abs(v - value) < 1e-3 * value
        ]
    assert len(defined) == 1 and defined[0].startswith(f"{home}:"), f"{name} defined at {defined}"
    assert spelled == [defined[0]], f"{value:g} spelled out instead of {name}: {spelled}"


#: Functions with one definition in the package: the stillness detector and its window statistics,
#: the gap finder, the grid and its ends, the up axis.
ONE_DEFINITION = ("find_stillness", "window_stats", "runs", "find_gaps", "grid", "snap_inward",
                  "find_up")  # fmt: skip


@pytest.mark.unit
def test_each_shared_function_is_defined_once() -> None:
    defined: dict[str, list[str]] = {name: [] for name in ONE_DEFINITION}
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.FunctionDef | ast.ClassDef) and node.name in defined:
                defined[node.name].append(path.relative_to(PACKAGE).as_posix())
    assert {name: len(where) for name, where in defined.items()} == dict.fromkeys(
        ONE_DEFINITION, 1
    ), defined


@pytest.mark.unit
def test_the_literal_scan_sees_code_and_not_text() -> None:
    source = 'x = t / 1e9  # 1e9\ny = round(s * 1_000_000_000)\n"""1e9 in a docstring"""\n'
    assert [(i, v) for i, v in numeric_literals(source) if v == 1e9] == [(1, 1e9), (2, 1e9)]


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
    with pytest.warns(PluginWarning, match=r"skipped: writer 'broken'.*is not a writer"):
        assert "toy" in registered() and "broken" not in registered()
    with pytest.raises(UsageError, match=r"'broken'.*is not a writer"):
        get_writer("broken")
    with pytest.warns(PluginWarning):
        listed = runner.invoke(app, ["formats"])
    assert listed.exit_code == 0 and "toy" in listed.stdout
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


@pytest.mark.unit
def test_the_build_package_is_documented_module_by_module() -> None:
    """docs/explanation/architecture.md's tree of ``build/`` names exactly the package's modules
    (the dataset's file models are ``model/dataset.py``, outside the package)."""
    doc = (PACKAGE.parent / "docs" / "explanation" / "architecture.md").read_text()
    tree = doc.split("  build/\n", 1)[1].split("  ```", 1)[0]
    documented = {line.split()[0] for line in tree.splitlines() if line.strip()}
    assert documented == {p.name for p in (PACKAGE / "app" / "build").glob("*.py")}


def type_checking_imports(path: Path) -> dict[str, str]:
    """Name -> module of the imports under ``if TYPE_CHECKING:`` in a module."""
    names = {}
    for node in ast.parse(path.read_text(), str(path)).body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module, ast.unparse(imp)
                names.update((alias.name, imp.module) for alias in imp.names)
    return names


@pytest.mark.unit
@pytest.mark.parametrize("package", ["collector.app.build"])
def test_a_package_of_names_imported_on_first_use_serves_what_it_declares(package: str) -> None:
    """The names the type checker is shown are the ones ``__getattr__`` serves (``_EXPORTS``,
    from the same module each) and ``__all__`` lists, and each resolves to its module's object."""
    module = importlib.import_module(package)
    init = PACKAGE.parent / package.replace(".", "/") / "__init__.py"
    assert type_checking_imports(init) == module._EXPORTS
    assert sorted(module.__all__) == sorted(module._EXPORTS)
    for name, home in module._EXPORTS.items():
        assert getattr(module, name) is getattr(importlib.import_module(home), name)
    with pytest.raises(AttributeError):
        module.not_exported  # noqa: B018
