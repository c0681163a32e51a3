"""The check registry: a new check is one function and one registration, and the report, its
page and its schema follow the registry."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import h5py
import pytest

from collector import checks as ck
from collector.app.pipeline import run_job
from collector.app.schemas import packaged, render
from collector.app.validate import evaluate, unreadable_report
from collector.checks import CHECKS
from collector.core.errors import ValidationError
from collector.model.report import REPORT_HTML, REPORT_JSON, Report
from tests.conftest import SAMPLE

TOY = "toy_grid_rows"
TOY_ELSEWHERE = "toy needs the grid of a compiled recording"


def toy_grid_rows(s: ck.CompiledSubject) -> ck.Outcome:
    """A toy check: how many rows the grid has."""
    rows = len(s.t_s)
    return ck.outcome(ck.make_check(TOY, "pass", f"{rows} grid rows", value=rows, unit="rows"))


@pytest.fixture
def toy_check() -> Iterator[ck.CheckSpec]:
    spec = ck.declare(
        TOY, "input", "Toy grid rows", compiled=toy_grid_rows, elsewhere=TOY_ELSEWHERE
    )
    try:
        yield spec
    finally:
        ck.unregister(TOY)


def test_a_new_check_is_one_function_and_one_registration(
    toy_check: ck.CheckSpec, tmp_path: Path
) -> None:
    outputs = run_job(SAMPLE, tmp_path / "ds").outputs
    folder = Path(outputs[0])
    data = json.loads((folder / REPORT_JSON).read_text())
    toy = [c for c in data["checks"] if c["id"] == TOY]
    with h5py.File(folder / "data.hdf5", "r") as f:
        rows = len(f["synced/time"])
    assert len(toy) == 1 and toy[0]["value"] == rows and toy[0]["section"] == "input"
    # reported in its section: after the input checks declared before it, before the streams
    ids = [c["id"] for c in data["checks"]]
    assert ids.index("grid_uniform") < ids.index(TOY) < ids.index("rate")
    assert "Toy grid rows" in (folder / REPORT_HTML).read_text()
    # the schema lists it while it is registered, and the report validates against the model
    schema = json.loads(render(Report))
    assert TOY in schema["$defs"]["Check"]["properties"]["id"]["enum"]
    Report.model_validate(data)
    # where it has no function it is a skip with its reason, after every check that ran
    raw = evaluate(SAMPLE, "raw_dump")
    (skipped,) = [c for c in raw.checks if c.id == TOY]
    assert skipped.status == "skip" and skipped.message == TOY_ELSEWHERE
    raw_ids = [c.id for c in raw.checks]
    assert raw_ids.index(TOY) > raw_ids.index("world_gyro")  # world_gyro: the last that ran


def test_an_id_is_registered_once(toy_check: ck.CheckSpec) -> None:
    with pytest.raises(ValueError, match="already registered"):
        ck.declare(TOY, "sync", "Again", compiled=toy_grid_rows)


def test_every_registered_check_is_reported_and_in_the_shipped_schema(tmp_path: Path) -> None:
    """Each input kind reports every check that applies to it or names a reason elsewhere; the
    shipped schema lists every registered id."""
    shipped = json.loads((packaged() / "report.schema.json").read_text())
    assert list(shipped["$defs"]["Check"]["properties"]["id"]["enum"]) == list(CHECKS)
    outputs = run_job(SAMPLE, tmp_path / "ds").outputs
    compiled = Report.load(Path(outputs[0]) / REPORT_JSON)
    raw = evaluate(SAMPLE, "raw_dump")
    unreadable = unreadable_report(tmp_path, ValidationError("broken", path=tmp_path))
    seen: set[str] = set()
    for kind, checks in (
        ("compiled", compiled.checks),
        ("raw_dump", raw.checks),
        ("dataset", unreadable.checks),
    ):
        ran = [cid for cid, spec in CHECKS.items() if kind in spec.applies_to]
        elsewhere = [
            cid
            for cid, spec in CHECKS.items()
            if kind not in spec.applies_to and spec.elsewhere and kind != "dataset"
        ]
        # first appearances: the checks that ran in registry order, then the skipped ones
        assert list(dict.fromkeys(c.id for c in checks)) == ran + elsewhere, kind
        seen |= {c.id for c in checks}
    assert seen == set(CHECKS)


@pytest.mark.unit
def test_an_imu_slower_than_its_recipe_fails_with_the_fix() -> None:
    """A 200 Hz phone read with a 500 Hz recipe fails its rate and says how to declare the device;
    a pose stream (whatever its rate) and a rate within the tolerance do not."""
    from collector.checks.streams import rate_check
    from collector.model.recipe import CheckSettings

    cs = CheckSettings()
    slow = rate_check("gyro", 200.0, 500.0, cs)
    assert slow.status == "fail"
    assert "[rates]" in slow.message and "--recipe FILE" in slow.message
    assert rate_check("gyro", 500.0, 500.0, cs).status == "pass"
    assert "--recipe" not in rate_check("gyro", 500.0, 500.0, cs).message
    assert rate_check("pose_sensor", 15.0, 30.0, cs).status != "fail"


@pytest.mark.unit
def test_rows_of_another_width_are_not_all_called_other_streams() -> None:
    """A line cut short in gyro.txt has another width too: the message must not claim that
    every such row is a copy of another stream."""
    from collector.checks.streams import dropped_check
    from collector.model.manifest import StreamManifest
    from collector.model.recipe import CheckSettings

    # only the fields the check reads
    info = StreamManifest.model_construct(
        file="gyro.txt", input_rows=1000, dropped={"wrong_column_count": 1}
    )
    check = dropped_check("gyro", info, CheckSettings())
    assert "1 rows of another width in gyro.txt skipped" in check.message
    assert "or lines cut short" in check.message
    assert check.status == "pass"
