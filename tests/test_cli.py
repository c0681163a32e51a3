"""The CLI documents itself and starts fast."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from collector.cli import app
from tests.conftest import SAMPLE

runner = CliRunner()
COMMANDS = sorted(c.name or c.callback.__name__ for c in app.registered_commands if c.callback)


def test_the_main_commands_exist() -> None:
    assert {"ingest", "simulate"} <= set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_with_an_example(command: str) -> None:
    result = runner.invoke(app, [command, "--help"])
    assert result.exit_code == 0
    assert "Example" in result.output, f"'collector {command} --help' shows no example"


@pytest.mark.parametrize("command", COMMANDS)
def test_every_option_has_help_text(command: str) -> None:
    cmd = typer.main.get_command(app).commands[command]  # type: ignore[attr-defined]
    undocumented = [p.name for p in cmd.params if not getattr(p, "help", None) and p.name != "help"]
    assert not undocumented, f"collector {command}: options without help: {undocumented}"


def test_help_does_not_import_the_heavy_stack() -> None:
    code = (
        "import sys; from collector.cli import app; "
        "heavy = [m for m in ('numpy', 'pyarrow', 'pandas', 'h5py', 'matplotlib', 'scipy') "
        "if m in sys.modules]; print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_unknown_command_is_a_usage_error() -> None:
    assert runner.invoke(app, ["frobnicate"]).exit_code == 2


def test_version_and_python_dash_m() -> None:
    from collector import __version__

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"collector {__version__}"
    out = subprocess.run(
        [sys.executable, "-m", "collector", "--help"], capture_output=True, text=True, check=True
    )
    assert "run" in out.stdout and "build" in out.stdout


def test_no_arguments_print_the_help_and_exit_2() -> None:
    out = subprocess.run([sys.executable, "-m", "collector"], capture_output=True, text=True)
    assert out.returncode == 2
    assert "Commands:" in out.stderr and "run" in out.stderr
    assert "error" not in out.stderr


EXIT_PROBE = """
import atexit, ctypes, pathlib, sys
marks = pathlib.Path(sys.argv.pop(1))
atexit.register(lambda: (marks / "exit_handler").write_text("ran"))
# Native code torn down after the interpreter, as Arrow's thread pool is: here it aborts always.
libc = ctypes.CDLL(None)
libc.__cxa_atexit(ctypes.cast(libc.abort, ctypes.c_void_p), None, None)
from collector.cli import main
main()
"""


@pytest.mark.parametrize(
    ("args", "code", "stream"),
    [(["--version"], 0, "stdout"), (["validate", "/no/such"], 2, "stderr")],
)
def test_the_cli_leaves_without_the_native_teardown(tmp_path, args, code, stream) -> None:
    """The exit handlers run and both streams are flushed into a pipe, but the teardown of
    native libraries (where Arrow's threads can call std::terminate, exit -6) does not: the
    command's own exit code is the process's."""
    done = subprocess.run(
        [sys.executable, "-c", EXIT_PROBE, str(tmp_path), *args], capture_output=True, text=True
    )
    assert done.returncode == code, done.stderr
    assert getattr(done, stream).strip()  # written through the pipe before the process left
    assert (tmp_path / "exit_handler").exists()


def test_an_unexpected_error_keeps_its_traceback(tmp_path) -> None:
    probe = EXIT_PROBE.replace(
        "from collector.cli import main",
        "import collector.cli as cli\ncli.app = lambda: 1 / 0\nmain = cli.main",
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 1
    assert "ZeroDivisionError" in done.stderr and "Traceback" in done.stderr


#: Heavy modules (0.1-0.7 s each to import) that a command must leave alone when it does not use
#: them: plotting only for a report, the optimiser and the quaternion library only for sync;
#: pandas (which pyarrow imports on its first array unless told otherwise) and scipy.interpolate
#: (which numpy-quaternion tries) never.
NEVER = ("pandas", "scipy.interpolate")
NOT_FOR_LISTING = ("matplotlib", "scipy", "quaternion", "h5py", *NEVER)
NOT_FOR_INGEST = ("matplotlib", "scipy", "quaternion", "h5py", *NEVER)
NOT_WITHOUT_REPORT = ("matplotlib", "collector.checks", "collector.report.page", *NEVER)
#: A command refused for a bad option value answers before importing the pipeline.
NOT_FOR_BAD_OPTION = (
    "scipy", "quaternion", "h5py", "collector.app.pipeline", "collector.app.validate",
    "collector.checks",
)  # fmt: skip


@pytest.mark.parametrize(
    ("args", "forbidden", "code"),
    [
        (["--help"], NOT_FOR_LISTING, 0),
        (["formats"], NOT_FOR_LISTING, 0),
        (["ingest", str(SAMPLE), "-o", "{tmp}/rec"], NOT_FOR_INGEST, 0),
        (["run", str(SAMPLE), "-o", "{tmp}/ds", "--no-validate"], NOT_WITHOUT_REPORT, 0),
        (["run", str(SAMPLE), "-o", "{tmp}/ds"], NEVER, 0),
        (["run", str(SAMPLE), "-o", "{tmp}/ds", "--hz", "0"], NOT_FOR_BAD_OPTION, 2),
        (["resample", str(SAMPLE), "-o", "{tmp}/ds", "--skip-end", "-1"], NOT_FOR_BAD_OPTION, 2),
    ],
    ids=[
        "help",
        "formats",
        "ingest",
        "run-no-validate",
        "run",
        "run-bad-option",
        "resample-bad-option",
    ],
)
def test_a_command_imports_only_what_it_uses(
    args: list[str], forbidden: tuple[str, ...], code: int, tmp_path: Path
) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    script = (
        "import atexit, runpy, sys\n"
        f"sys.argv = ['collector', *{argv!r}]\n"
        f"used = lambda: [m for m in {forbidden!r} if m in sys.modules]\n"
        "atexit.register(lambda: print('IMPORTED', *used()))\n"
        "runpy.run_module('collector', run_name='__main__')\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == code, out.stderr
    imported = out.stdout.splitlines()[-1].split()[1:]
    assert not imported, f"collector {args[0]} imported {imported}"


def test_run_reads_its_dump_before_importing_the_compile_stage(tmp_path: Path) -> None:
    """A bad dump is answered, and a good one parsed, without waiting for the imports of the
    compile stage and the checks (scipy, the clock model: most of ``run``'s start-up)."""
    script = (
        "import runpy, sys\n"
        "import collector.app.ingest as ingest\n"
        "read = ingest.read_dump\n"
        "def spy(*a, **k):\n"
        "    print('LOADED', *[m for m in ('scipy', 'collector.sync.compile', 'collector.checks') "
        "if m in sys.modules], flush=True)\n"
        "    return read(*a, **k)\n"
        "ingest.read_dump = spy\n"
        f"sys.argv = ['collector', 'run', {str(SAMPLE)!r}, '-o', {str(tmp_path / 'ds')!r}]\n"
        "runpy.run_module('collector', run_name='__main__')\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    loaded = next(line for line in out.stdout.splitlines() if line.startswith("LOADED"))
    assert loaded == "LOADED", loaded
    assert (tmp_path / "ds" / SAMPLE.name / "data.hdf5").is_file()
