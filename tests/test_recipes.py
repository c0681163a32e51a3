"""The shipped recipes load through importlib.resources; bad recipes are one-line usage errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from collector.core.errors import UsageError
from collector.io.inputs.base import BUILTIN as LAYOUTS
from collector.io.inputs.base import default_recipe
from collector.model.recipe import load_recipe, packaged_recipes

REPO_PIPELINES = Path(__file__).resolve().parents[1] / "pipelines"
MINIMAL = 'name = "x"\nlayout = "tango"\n[rates]\nacce = 200.0\ngyro = 200.0\n'


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_every_layout_ships_a_recipe(layout: str) -> None:
    path = REPO_PIPELINES / f"{layout}.toml"
    recipe = load_recipe(path)
    assert recipe.layout == layout == recipe.name
    assert recipe == default_recipe(layout)
    assert packaged_recipes()[layout] == path.read_text()


def test_the_shipped_rates_are_the_toml_rates_not_built_in_ones() -> None:
    # An installed package once fell back to built-in rates (acce 400 Hz, Tango pose 30 Hz).
    for layout in LAYOUTS:
        table = tomllib.loads((REPO_PIPELINES / f"{layout}.toml").read_text())["rates"]
        rates = default_recipe(layout).rates.model_dump()
        assert {k: v for k, v in rates.items() if v is not None} == table


def test_a_layout_without_a_recipe_is_an_error() -> None:
    with pytest.raises(UsageError, match="no recipe is shipped for layout 'ios-arkit'"):
        default_recipe("ios-arkit")


def test_the_sha256_covers_every_setting() -> None:
    base = default_recipe("arcore-android")
    changed = base.model_copy(update={"resample": base.resample.model_copy(update={"hz": 100.0})})
    assert base.sha256() == default_recipe("arcore-android").sha256()
    assert changed.sha256() != base.sha256()
    assert len(base.sha256()) == 64


def test_recipe_values_override_the_defaults(tmp_path: Path) -> None:
    path = tmp_path / "r.toml"
    path.write_text(MINIMAL + "[resample]\nhz = 100.0\n[checks]\nimu_gap_fail_s = 0.2\n")
    recipe = load_recipe(path)
    assert recipe.resample.hz == 100.0
    assert recipe.checks.imu_gap_fail_s == 0.2
    assert recipe.resample.pose_gap_s == default_recipe("tango").resample.pose_gap_s


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (MINIMAL + "[resample]\nhz = -5\n", "resample.hz = -5"),
        (MINIMAL + "[resample]\nhz = 1e9\n", "resample.hz"),
        (MINIMAL + "[resample]\nhz = nan\n", "resample.hz"),
        (MINIMAL + "[resample]\nhzz = 5\n", "resample.hzz"),
        (MINIMAL + "[checks]\nstatic_window_s = 1e-9\n", "checks.static_window_s"),
        (MINIMAL + "[checks]\njump_window_s = inf\n", "checks.jump_window_s"),
        ('name = "x"\nlayout = "tango"\n', "recipe lacks the required field rates;"),
        ("[resample]\nhz = 100.0\n", "recipe lacks the required fields name, layout, rates;"),
        ("name = \n", "TOML"),
    ],
)
def test_bad_recipes_are_usage_errors(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(UsageError) as err:
        load_recipe(path)
    assert needle in err.value.one_line()
    assert str(path) in err.value.one_line()


def test_unreadable_recipes_are_usage_errors(tmp_path: Path) -> None:
    binary = tmp_path / "binary.toml"
    binary.write_bytes(bytes(range(256)) * 4)
    for path, needle in ((tmp_path, "is a folder"), (binary, "not a text file"),
                         (tmp_path / "none.toml", "not found")):  # fmt: skip
        with pytest.raises(UsageError, match=needle):
            load_recipe(path)
