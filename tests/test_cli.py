"""The CLI documents itself and starts fast."""

from __future__ import annotations

import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from collector.cli import app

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
