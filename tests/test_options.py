"""One options model for ``run``, ``resample`` and ``build``: range checks, the effective recipe,
the formats from the writer registry, and the help text of the commands."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from collector.app.options import MAX_UPSAMPLE, JobOptions
from collector.cli import app
from collector.core.errors import UsageError
from collector.io.formats import DEFAULT_FORMATS
from collector.io.formats.base import registered
from collector.io.inputs.base import BUILTIN as LAYOUTS
from collector.io.inputs.base import default_recipe
from collector.model.recipe import MAX_HZ
from collector.testing import simulate as sim
from tests.conftest import SAMPLE, assert_one_line_error

runner = CliRunner()


def cli(*args: object):
    return runner.invoke(app, [str(a) for a in args])


# --- the model ---------------------------------------------------------------------------------

BAD_VALUES = [
    ("time_offset_s", float("nan"), "--time-offset nan", "-86400 <= x <= 86400"),
    ("time_offset_s", float("inf"), "--time-offset inf", "-86400 <= x <= 86400"),
    ("time_offset_s", 1e10, "--time-offset 1e+10", "-86400 <= x <= 86400"),
    ("skip_front_s", float("inf"), "--skip-front inf", "0 <= x <= 86400"),
    ("skip_end_s", 1e12, "--skip-end 1e+12", "0 <= x <= 86400"),
    ("skip_front_s", -1.0, "--skip-front -1", "0 <= x <= 86400"),
    ("hz", 1e9, "--hz 1e+09", f"1 <= x <= {MAX_HZ:g}"),
    ("hz", 1e5, "--hz 100000", f"1 <= x <= {MAX_HZ:g}"),
    ("hz", float("inf"), "--hz inf", f"1 <= x <= {MAX_HZ:g}"),
    ("hz", 0.0, "--hz 0", f"1 <= x <= {MAX_HZ:g}"),
]


@pytest.mark.unit
@pytest.mark.parametrize(("key", "value", "shown", "accepted"), BAD_VALUES)
def test_out_of_range_values_are_refused_naming_flag_value_and_range(
    key: str, value: float, shown: str, accepted: str
) -> None:
    with pytest.raises(UsageError) as err:
        JobOptions(**{key: value})
    line = err.value.one_line()
    assert line.startswith(shown + ":") and f"accepted: {accepted}" in line, line


@pytest.mark.unit
def test_the_effective_recipe_carries_the_overrides() -> None:
    options = JobOptions(hz=100, skip_front_s=2.0)
    recipe = options.effective_recipe("tango")
    assert (recipe.resample.hz, recipe.resample.skip_front_s) == (100.0, 2.0)
    assert recipe.rates == default_recipe("tango").rates
    assert recipe.sha256() != default_recipe("tango").sha256()
    assert JobOptions().effective_recipe("tango") == default_recipe("tango")


@pytest.mark.unit
def test_formats_come_from_the_writer_registry() -> None:
    assert JobOptions(formats="parquet, ronin").formats == ("parquet", "ronin")
    assert JobOptions().formats == DEFAULT_FORMATS
    assert set(DEFAULT_FORMATS) < set(registered())  # tum is opt-in
    assert JobOptions(formats="tum").formats == ("tum",)
    with pytest.raises(UsageError, match="unknown format 'matlab'"):
        JobOptions(formats="ronin,matlab")
    with pytest.raises(UsageError, match="no format given"):
        JobOptions(formats=",")


@pytest.mark.unit
def test_layouts_come_from_the_layout_registry(tmp_path: Path) -> None:
    for name in ("auto", *LAYOUTS):
        assert JobOptions(layout=name).layout == name
    with pytest.raises(UsageError, match="one of auto, ios-coremotion, ios-logger, arcore-android"):
        JobOptions(layout="arkit")


@pytest.mark.unit
def test_a_recipe_path_is_loaded_when_the_options_are_built(tmp_path: Path) -> None:
    path = tmp_path / "r.toml"
    text = (Path(__file__).resolve().parents[1] / "pipelines" / "tango.toml").read_text()
    path.write_text(text.replace('name = "tango"', 'name = "mine"'))
    assert JobOptions(recipe=path).effective_recipe("arcore-android").name == "mine"
    (tmp_path / "window.toml").write_text(text + "static_window_s = 1e-9\n")
    with pytest.raises(UsageError, match=r"checks\.static_window_s"):
        JobOptions(recipe=tmp_path / "window.toml")


# --- the commands ------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["run", "resample", "build"])
@pytest.mark.parametrize(("key", "value", "shown", "accepted"), BAD_VALUES[::2])
def test_every_job_command_refuses_bad_values_before_any_work(
    tmp_path: Path, command: str, key: str, value: float, shown: str, accepted: str
) -> None:
    flag = shown.split()[0]
    out = tmp_path / "out"
    result = cli(command, SAMPLE, "-o", out, flag, value)
    assert_one_line_error(result, shown, accepted)
    assert not out.exists()


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (None, "is a folder"),
        (bytes(range(256)) * 8, "not a text file"),
        (
            b'name = "x"\nlayout = "tango"\n[rates]\nacce = 200.0\ngyro = 200.0\n[checks]\n'
            b"static_window_s = 1e-9\n",
            "checks.static_window_s",
        ),
    ],
)
@pytest.mark.parametrize("command", ["run", "build", "validate"])
def test_bad_recipe_files_are_one_line_errors(
    tmp_path: Path, command: str, content: bytes | None, needle: str
) -> None:
    recipe = tmp_path / "recipe.toml"
    if content is None:
        recipe.mkdir()
    else:
        recipe.write_bytes(content)
    out = ["-o", tmp_path / "out"]
    result = cli(command, SAMPLE, *out, "--recipe", recipe)
    assert_one_line_error(result, str(recipe), needle)


def test_a_grid_much_denser_than_the_imu_is_refused(tmp_path: Path) -> None:
    dump = tmp_path / "slow"
    sim.simulate(dump, minutes=0.3, seed=3, imu_hz=50.0)
    result = cli("run", dump, "-o", tmp_path / "out", "--hz", 400)
    assert_one_line_error(result, "--hz 400", "IMU (50 Hz)", "up to 200 Hz")
    assert not (tmp_path / "out").exists()


def test_run_validates_against_the_effective_rate(tmp_path: Path) -> None:
    """``collector run DUMP --hz 100`` is judged against 100 Hz (it once warned "the recipe
    asks for 200 Hz"), and the effective recipe is what info.json and report.json record."""
    result = cli("run", SAMPLE, "-o", tmp_path / "ds", "--hz", 100)
    assert result.exit_code == 0, result.output
    assert ": PASS" in result.stdout and "warnings" in result.stdout
    folder = tmp_path / "ds" / SAMPLE.name
    info = json.loads((folder / "info.json").read_text())
    report = json.loads((folder / "report.json").read_text())
    grid = next(c for c in report["checks"] if c["id"] == "grid_uniform")
    assert grid["status"] == "pass" and "100 Hz" in grid["message"]
    assert report["status"] == "pass"
    effective = JobOptions(hz=100).effective_recipe("arcore-android")
    assert info["grid_hz"] == 100.0
    assert info["recipe"] == report["recipe"] == "arcore-android"
    assert info["recipe_sha256"] == report["recipe_sha256"] == effective.sha256()
    assert effective.sha256() != default_recipe("arcore-android").sha256()


def test_formats_select_the_writers(tmp_path: Path) -> None:
    result = cli("run", SAMPLE, "-o", tmp_path / "ds", "--formats", "ronin", "--no-validate")
    assert result.exit_code == 0, result.output
    folder = tmp_path / "ds" / SAMPLE.name
    files = {p.name for p in folder.iterdir()}
    assert {"data.hdf5", "info.json"} <= files
    assert not files & {"data.parquet", "processed", "report.json"}


@pytest.mark.parametrize("command", ["run", "build"])
def test_formats_without_the_ronin_files_are_validated_too(tmp_path: Path, command: str) -> None:
    out = tmp_path / "ds"
    source = SAMPLE if command == "run" else SAMPLE.parent
    result = cli(command, source, "-o", out, "--formats", "tlio,tum")
    assert result.exit_code == 0, result.output
    folder = out / SAMPLE.name
    report = json.loads((folder / "report.json").read_text())
    assert report["status"] == "pass" and not (folder / "data.hdf5").exists()


def test_build_takes_the_job_options(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    shutil.copytree(SAMPLE, raw / "walk")
    recipe = tmp_path / "mine.toml"
    shipped = Path(__file__).resolve().parents[1] / "pipelines" / "arcore-android.toml"
    recipe.write_text(shipped.read_text().replace('name = "arcore-android"', 'name = "mine"'))
    ds = tmp_path / "ds"
    args = ["build", raw, "-o", ds, "--workers", 1, "-q", "--hz", 100, "--time-offset", 0.023,
            "--recipe", recipe, "--layout", "arcore-android",
            "--formats", "ronin,parquet"]  # fmt: skip
    result = cli(*args)
    assert result.exit_code == 0, result.output
    index = json.loads((ds / "dataset.json").read_text())
    (entry,) = index["recordings"]
    settings = entry["settings"]
    effective = JobOptions(recipe=recipe, hz=100, time_offset_s=0.023).effective_recipe("x")
    assert settings["recipe"] == "mine" and settings["recipe_sha256"] == effective.sha256()
    assert settings["resample"]["hz"] == 100.0 and settings["formats"] == ["ronin", "parquet"]
    assert settings["layout"] == "arcore-android" and entry["validation"] == "pass"
    info = json.loads((ds / "walk" / "info.json").read_text())
    assert info["imu_time_offset_method"] == "override" and info["grid_hz"] == 100.0
    assert info["recipe_sha256"] == effective.sha256()
    assert not (ds / "walk" / "processed").exists()
    # the recipe's content is part of the fingerprint: an edited recipe rebuilds
    assert "up to date" in cli(*args).stdout
    recipe.write_text(recipe.read_text().replace("max_speed_mps = 3.0", "max_speed_mps = 4.0"))
    rerun = cli(*args)
    assert rerun.exit_code == 0 and "1 built" in rerun.stdout, rerun.stdout


# --- help --------------------------------------------------------------------------------------

COMMANDS = sorted(c.name or c.callback.__name__ for c in app.registered_commands if c.callback)


@pytest.mark.unit
@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_metavars_not_type_placeholders(command: str) -> None:
    text = cli(command, "--help").stdout
    assert "<bool>" not in text and "<float>" not in text and "<str>" not in text, text


@pytest.mark.unit
def test_help_names_what_the_readme_names() -> None:
    # one line per help text, without the line breaks Click puts after hyphens
    helps = {c: re.sub(r"-\s+", "-", " ".join(cli(c, "--help").stdout.split())) for c in COMMANDS}
    assert "{DUMP}" in helps["run"] and "-o, --out DATASET" in helps["run"]
    assert "{DUMP}" in helps["ingest"] and "-o, --out REC" in helps["ingest"]
    assert "{REC}" in helps["resample"] and "{RAW_ROOT}" in helps["build"]
    assert "--recipe FILE" in helps["validate"] and "-o, --out REPORT_DIR" in helps["validate"]
    for command in ("run", "ingest", "build"):
        assert "one of: " + ", ".join(["auto", *LAYOUTS]) in helps[command]
    for command in ("run", "resample", "build"):
        for flag in ("--hz HZ", "--time-offset S", "--recipe FILE", "--formats LIST"):
            assert flag in helps[command], (command, flag)
    assert f"+{sim.DEFAULT_TIME_OFFSET_MS:g} ms" in helps["simulate"]
    assert f"accepted: 1 to {MAX_HZ:g} and at most {MAX_UPSAMPLE:g}x the IMU rate" in helps["run"]


@pytest.mark.unit
def test_every_option_is_documented() -> None:
    for command in COMMANDS:
        cmd = typer.main.get_command(app).commands[command]  # type: ignore[attr-defined]
        assert all(getattr(p, "help", None) for p in cmd.params if p.name != "help"), command
