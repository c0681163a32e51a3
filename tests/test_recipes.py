"""Recipes under pipelines/ load, and bad recipes are one-line usage errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from collector.errors import UsageError
from collector.layouts import LAYOUTS
from collector.recipe import PIPELINES_DIR, Recipe, default_recipe, load_recipe


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_every_layout_ships_a_recipe(layout: str) -> None:
    path = PIPELINES_DIR / f"{layout}.toml"
    assert path.is_file()
    recipe = load_recipe(path)
    assert recipe.layout == layout
    assert recipe == default_recipe(layout)


def test_recipe_values_override_the_defaults(tmp_path: Path) -> None:
    path = tmp_path / "r.toml"
    path.write_text(
        'name = "x"\nlayout = "tango"\n[resample]\nhz = 100.0\n[checks]\nimu_gap_fail_s = 0.2\n'
    )
    recipe = load_recipe(path)
    assert recipe.resample.hz == 100.0
    assert recipe.checks.imu_gap_fail_s == 0.2
    assert recipe.resample.pose_gap_s == Recipe(name="d", layout="d").resample.pose_gap_s


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('name = "x"\nlayout = "tango"\n[resample]\nhz = -5\n', "resample.hz"),
        ('name = "x"\nlayout = "tango"\n[resample]\nhzz = 5\n', "resample.hzz"),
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
