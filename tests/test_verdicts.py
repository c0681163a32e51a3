"""Verdicts a researcher believes: clean real walks PASS, advice is ``info``, real defects still
warn or fail (a relocalisation jump in the ground truth, an IMU gap), and an IMU-only dump is a
valid recording for inference datasets."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from collector import checks as ck
from collector.app.pipeline import run_pipeline
from collector.app.validate import validate_outputs, validate_path
from collector.model.recipe import CheckSettings
from collector.model.report import Check, Report
from collector.model.streams import POSE_STREAMS
from collector.testing.simulate import simulate
from tests.conftest import REAL_MS, REAL_NS, real_recording

#: A relocalisation: every pose after JUMP_AT_S moves JUMP_M metres along world x at once, so
#: the ground truth's speed over the recipe's 0.1 s jump window is JUMP_M / 0.1 s = 35 m/s.
JUMP_M, JUMP_AT_S = 3.5, 40.0
JUMP_SPEED = 35.0
#: Rows removed from acce.txt and gyro.txt: an IMU gap four times the 0.1 s fail level.
IMU_GAP_S = 0.4
POSE_FILES = ("pose.txt", "android_sensor_pose.txt", "display_oriented_pose.txt")


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("verdicts")


@pytest.fixture(scope="module")
def sim_dump(work: Path) -> Path:
    dump = work / "walk"
    simulate(dump, minutes=1.0, seed=11, imu_hz=500.0, junk_rows=False)
    return dump


def _noted(report: Report) -> list[str]:
    return [f"{c.status} {c.label}: {c.message}" for c in report.checks if c.status != "pass"]


def _only(report: Report, check_id: str, stream: str | None = None) -> Check:
    found = [
        c for c in report.checks if c.id == check_id and (stream is None or c.stream == stream)
    ]
    assert len(found) == 1, [c.label for c in found]
    return found[0]


def _read(path: Path) -> tuple[str, pd.DataFrame]:
    header, *_ = path.read_text().splitlines(keepends=True)
    return header, pd.read_csv(path, sep=" ", comment="#", header=None, dtype={0: np.int64})


def _write(path: Path, header: str, table: pd.DataFrame) -> None:
    rows = [
        f"{int(t)} " + " ".join(f"{v:.6f}" for v in vals) for t, *vals in table.itertuples(False)
    ]
    path.write_text(header + "\n".join(rows) + "\n")


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("truth"))
    return dst


# --- real walks --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", [REAL_NS, REAL_MS])
def test_clean_real_walks_pass_raw_and_compiled(name: str, work: Path) -> None:
    dump = real_recording(name)
    raw = validate_path(dump, work / f"raw_{name}")
    result = run_pipeline(dump, work / f"ds_{name}")
    (compiled,) = validate_outputs(result.outputs)
    for report in (raw, compiled):
        assert isinstance(report, Report)
        assert report.status == "pass", _noted(report)
        # the walk starts moving: advice, not a defect
        assert _only(report, "static_start").status == "info"
        # pose, pose_sensor and pose_display share ARCore's frame clock: one jitter verdict
        jitters = [c for c in report.checks if c.id == "jitter" and c.stream in POSE_STREAMS]
        assert len(jitters) == 1 and jitters[0].stream == "pose_sensor"
        assert sorted(jitters[0].details["shared_with"]) == ["pose", "pose_display"]  # type: ignore[arg-type]


def test_jitter_is_judged_against_the_interval_and_the_clock() -> None:
    cs = CheckSettings()
    # 4.45 ms at 30 Hz is 13 % of the interval: a camera's frame timing, not a defect
    assert ck.jitter_check("pose_sensor", 4.45, 30.3, cs).status == "pass"
    # 1 ms at 500 Hz is half the interval on a fine clock: irregular stamps
    assert ck.jitter_check("acce", 1.0, 500.0, cs, resolution_ns=1).status == "warn"
    # 1.48 ms on a 1 ms clock at 500 Hz is the clock's quantisation (intervals of 1, 2, 3 ms)
    quantised = ck.jitter_check("acce", 1.4825, 500.0, cs, resolution_ns=1_000_000)
    assert quantised.status == "pass" and "quantisation" in quantised.message
    # 12 ms at 30 Hz (36 %) warns
    assert ck.jitter_check("pose_sensor", 12.0, 30.0, cs, resolution_ns=1).status == "warn"


# --- real defects still warn or fail -------------------------------------------------------------


def test_relocalisation_jump_warns_on_that_jump(work: Path, sim_dump: Path) -> None:
    dump = _copy(sim_dump, work / "walk_jump")
    for name in POSE_FILES:
        header, table = _read(dump / name)
        t_s = (table[0] - table[0].iloc[0]) / 1e9
        table.loc[t_s >= JUMP_AT_S, 1] += JUMP_M
        _write(dump / name, header, table)
    clean = validate_path(sim_dump, work / "rep_clean")
    assert isinstance(clean, Report) and clean.status == "pass", _noted(clean)

    raw = validate_path(dump, work / "rep_jump")
    result = run_pipeline(dump, work / "ds_jump")
    (compiled,) = validate_outputs(result.outputs)
    for report in (raw, compiled):
        assert isinstance(report, Report)
        assert report.status == "warn"
        assert [c.id for c in report.warned()] == ["gt_jumps"], _noted(report)
        jump = report.warned()[0]
        ((at_s, speed),) = jump.details["where"]  # type: ignore[misc]
        assert speed == pytest.approx(JUMP_SPEED, rel=0.1)
        assert at_s == pytest.approx(JUMP_AT_S, abs=1.5)


def test_imu_gap_still_fails(work: Path, sim_dump: Path) -> None:
    dump = _copy(sim_dump, work / "walk_imu_gap")
    for name in ("acce.txt", "gyro.txt"):
        header, table = _read(dump / name)
        t_s = (table[0] - table[0].iloc[0]) / 1e9
        _write(dump / name, header, table[~((t_s >= 20.0) & (t_s < 20.0 + IMU_GAP_S))])
    report = validate_path(dump, work / "rep_gap")
    assert isinstance(report, Report) and report.status == "fail"
    failed = {c.label for c in report.failed()}
    assert failed == {"acce gaps", "gyro gaps"}, _noted(report)
    assert _only(report, "gaps", "acce").value == pytest.approx(IMU_GAP_S, abs=0.01)


# --- IMU-only dumps ----------------------------------------------------------------------------


def test_imu_only_dump_is_a_valid_inference_recording(work: Path) -> None:
    """The ARCore app's IMU files without poses: compiled without ground truth, game_rv from
    orientation.txt, the RoNIN contract minus pose/ checked, PASS with an info note."""
    src = real_recording(REAL_NS)
    dump = work / "imu_only"
    dump.mkdir()
    for name in ("acce", "gyro", "orientation", "gravity", "linacce", "magnet"):
        shutil.copy(src / f"{name}.txt", dump / f"{name}.txt")
    result = run_pipeline(dump, work / "ds_imu_only")
    assert result.ground_truth_source is None
    (report,) = validate_outputs(result.outputs)
    assert report.status == "pass", _noted(report)
    contract = _only(report, "compiled_contract")
    assert contract.status == "info" and "inference" in contract.message
    assert contract.details["problems"] == ["pose/tango_pos missing", "pose/tango_ori missing"]
    assert _only(report, "non_finite", "game_rv").status == "pass"  # orientation.txt was read
    page = (Path(result.outputs[0]) / "report.html").read_text()
    assert "ready for inference" in page and "ready for training" not in page
    assert "µsed" not in page  # units are respelt, words are not
