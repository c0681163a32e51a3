"""A finite value no phone produces (one accelerometer row at 1.7e308, a gyro at 1e10, a pose x of
1e300) is dropped at ingest as ``implausible`` and counted, so the compiled recording is the
clean one minus that row (issue: one such row turned the measured up axis 90 deg)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from collector import checks as ck
from collector.app.ingest import read_dump
from collector.cli import app
from collector.model.recipe import CheckSettings
from collector.testing.simulate import simulate
from tests.conftest import tree_digest

runner = CliRunner()
#: One row fewer moves the mean world-frame acceleration by far less than this.
SAME_GRAVITY_DEG = 1.0
#: ... and the fitted accelerometer bias by far less than this (its standard error is ~0.001).
SAME_ACCE_BIAS = 0.01


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("implausible")


@pytest.fixture(scope="module")
def clean(work: Path) -> Path:
    sim = work / "sim"
    simulate(sim, minutes=0.5, seed=7, imu_hz=500.0, junk_rows=False)
    dump = work / "clean"
    shutil.copytree(sim, dump, ignore=shutil.ignore_patterns("truth"))
    return dump


def _run(dump: Path, out: Path) -> dict:
    result = runner.invoke(app, ["run", str(dump), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return json.loads((out / dump.name / "report.json").read_text())


def _acce_bias(folder: Path) -> list[float]:
    return json.loads((folder / "sync.json").read_text())["acce_bias"]


def _check(report: dict, check_id: str) -> dict:
    (found,) = [c for c in report["checks"] if c["id"] == check_id]
    return found


@pytest.fixture(scope="module")
def clean_report(work: Path, clean: Path) -> dict:
    return _run(clean, work / "out_clean")


@pytest.mark.parametrize(
    ("file", "stream", "column", "value"),
    [
        ("acce.txt", "acce", 1, "1.7e308"),
        ("gyro.txt", "gyro", 2, "1e10"),
        ("android_sensor_pose.txt", "pose_sensor", 1, "1e300"),
    ],
)
def test_one_impossible_value_is_dropped_and_the_run_matches_the_clean_one(
    work: Path, clean: Path, clean_report: dict, file: str, stream: str, column: int, value: str
) -> None:
    dump = work / f"bad_{stream}"
    shutil.copytree(clean, dump)
    lines = (dump / file).read_text().splitlines(keepends=True)
    middle = len(lines) // 2
    fields = lines[middle].split()
    fields[column] = value
    lines[middle] = " ".join(fields) + "\n"
    (dump / file).write_text("".join(lines))
    before = tree_digest(dump)

    manifest = read_dump(dump).manifest
    clean_info = read_dump(clean).manifest.streams[stream]
    info = manifest.streams[stream]
    assert info.dropped.get("implausible") == 1
    assert info.rows == clean_info.rows - 1
    assert [w for w in manifest.warnings if "implausible" in w] == [
        next(w for w in manifest.warnings if w.startswith(f"{file}: 1 row with a "))
    ]

    report = _run(dump, work / f"out_{stream}")
    assert report["status"] == clean_report["status"] == "pass"
    gravity, clean_gravity = _check(report, "world_gravity"), _check(clean_report, "world_gravity")
    assert gravity["status"] == "pass"
    assert gravity["value"] == pytest.approx(clean_gravity["value"], abs=SAME_GRAVITY_DEG)
    assert _check(report, "acce_calibration")["status"] == "pass"
    assert _check(clean_report, "acce_calibration")["status"] == "pass"
    bias = _acce_bias(work / f"out_{stream}" / dump.name)
    assert bias == pytest.approx(_acce_bias(work / "out_clean" / clean.name), abs=SAME_ACCE_BIAS)
    assert tree_digest(dump) == before  # inputs untouched

    rec = read_dump(dump)
    checked = ck.non_finite_check(stream, rec.streams[stream].values, info)
    assert (checked.status, checked.message) == ("warn", "1 implausible rows dropped at ingest")
    assert ck.dropped_check(stream, info, CheckSettings()).value == 0  # judged by non_finite
