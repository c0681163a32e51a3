"""The commands and code of the README and the docs run as written, and their links resolve."""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from collector.io.inputs.clean import RawStream
from collector.testing.contract import check_format
from tests.conftest import SAMPLE

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIAL = DOCS / "tutorial" / "first-dataset.md"


def code_blocks(path: Path, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", path.read_text(), flags=re.S)


def shell(script: str, cwd: Path) -> subprocess.CompletedProcess:
    env = os.environ | {"PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    return subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)  # fmt: skip


@pytest.fixture
def checkout(tmp_path: Path) -> Path:
    """A folder standing for the repository root: the bundled sample data, nothing else."""
    (tmp_path / "sample_data").symlink_to(SAMPLE.parent, target_is_directory=True)
    return tmp_path


def test_the_readme_main_command_runs_on_the_sample(checkout: Path) -> None:
    first = code_blocks(ROOT / "README.md", "bash")[0]
    command = first.strip().split(" && ")[-1]
    assert command.startswith("collector run sample_data/"), command
    done = shell(command, checkout)
    assert done.returncode == 0, done.stderr
    assert "PASS" in done.stdout and (checkout / "out/dataset/walk_arcore/data.hdf5").is_file()


def test_the_tutorial_runs_as_written(checkout: Path) -> None:
    for script in code_blocks(TUTORIAL, "bash"):
        done = shell(script, checkout)
        assert done.returncode == 0, (script, done.stderr)
    (code,) = code_blocks(TUTORIAL, "python")
    done = subprocess.run([sys.executable, "-c", code], cwd=checkout, capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "rows at 200 Hz" in done.stdout and "clock offset +22." in done.stdout
    assert (checkout / "out/dataset/list_train.txt").is_file()


def test_the_format_how_to_writer_keeps_the_contract(tmp_path: Path) -> None:
    from collector.app.ingest import read_dump
    from collector.io.inputs.base import default_recipe
    from collector.sync.compile import compile_recording

    (code,) = [c for c in code_blocks(DOCS / "how-to" / "format-plugin.md", "python")
               if "class SpeedCsv" in c]  # fmt: skip
    scope: dict = {}
    exec(code, scope)
    segment = compile_recording(read_dump(SAMPLE), default_recipe("arcore-android")).segments[0]
    (path,) = check_format(scope["SpeedCsv"](), segment, tmp_path / "out")
    assert path.read_text().startswith("time_s,speed_mps\n")


def test_the_recorder_how_to_declares_what_raw_stream_takes() -> None:
    (snippet,) = [c for c in code_blocks(DOCS / "how-to" / "recorder-plugin.md", "python")
                  if "RawStream(" in c]  # fmt: skip
    call = snippet.split("RawStream(", 1)[1].split("\n)", 1)[0]
    keywords = set(re.findall(r"^\s+(\w+)=", call, flags=re.M))
    fields = {f.name for f in dataclasses.fields(RawStream)}
    assert keywords and keywords <= fields, keywords - fields


def test_every_relative_link_of_the_docs_resolves() -> None:
    broken = []
    for page in [ROOT / "README.md", ROOT / "CHANGELOG.md", *DOCS.rglob("*.md")]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if re.match(r"[a-z]+://", target):
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert broken == []


@pytest.mark.parametrize("page", ["cli.md", "recipe.md"])
def test_the_generated_reference_pages_are_current(page: str) -> None:
    import runpy

    generate = runpy.run_path(str(DOCS / "reference" / "generate.py"))
    assert (DOCS / "reference" / page).read_text() == generate["PAGES"][page](), (
        "run python docs/reference/generate.py"
    )
