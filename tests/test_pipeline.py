"""``run_pipeline`` / ``resample_recording`` and the ``run`` / ``resample`` commands."""

from __future__ import annotations

import json
import math
import pickle
import shutil
import stat
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from collector.app.ingest import ingest, read_dump
from collector.app.options import JobOptions
from collector.app.pipeline import (
    PipelineResult,
    resample_recording,
    run_job,
    run_pipeline,
    write_compiled,
)
from collector.app.validate import validate_path
from collector.cli import app
from collector.core import quat
from collector.core.errors import ClockOffsetError, SyncError, UsageError
from collector.io.inputs.base import default_recipe
from collector.model.diagnostics import SyncDiagnostics
from collector.model.manifest import Manifest
from collector.sync.compile import compile_recording
from collector.testing.simulate import simulate
from tests.conftest import REAL_NS, assert_one_line_error, real_recording, tree_digest, write_rows

runner = CliRunner()
NS = 1_000_000_000
OUTPUT_FILES = {
    "data.hdf5",
    "info.json",
    "data.parquet",
    "processed/data.csv",
    "sync.json",
    "manifest.json",
}
#: ``collector run`` also validates each compiled folder and leaves its report there.
RUN_FILES = OUTPUT_FILES | {"report.json", "report.html"}


@pytest.fixture(scope="module")
def dump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pipeline") / "walk"
    simulate(path, minutes=0.5, seed=41, pose_hz=30, time_offset_ms=-25.0)
    return path


def cli(args: list[str]):
    return runner.invoke(app, [str(a) for a in args])


def files_in(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def test_released_streams_compile_to_the_same_segments(tmp_path: Path) -> None:
    """``collector run`` lets each raw stream go once it is resampled (stream by stream over
    every span): the segments of a recording split by a tracking gap are those of a compile
    that keeps the streams."""
    dump = tmp_path / "gap"
    simulate(dump, minutes=0.75, seed=43, gap_s=2.0)
    recipe = default_recipe("arcore-android")
    kept = compile_recording(read_dump(dump), recipe)
    handed_over = read_dump(dump)
    released = compile_recording(handed_over, recipe, release_streams=True)
    assert handed_over.streams == {}
    assert len(kept.segments) == 2
    assert released.sync == kept.sync
    for a, b in zip(released.segments, kept.segments, strict=True):
        np.testing.assert_array_equal(a.t_ns, b.t_ns)
        assert a.imu.keys() == b.imu.keys()
        for key in a.imu:
            np.testing.assert_array_equal(a.imu[key], b.imu[key])
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.orientation, b.orientation)
        assert a.meta == b.meta and a.sync == b.sync


def test_a_released_segment_is_written_the_same_and_lets_go_of_its_arrays(
    dump: Path, tmp_path: Path
) -> None:
    recipe = default_recipe("arcore-android")
    kept = compile_recording(read_dump(dump), recipe)
    handed_over = compile_recording(read_dump(dump), recipe)
    seen: list[set[str]] = []
    [a] = write_compiled(kept, tmp_path / "kept")
    [b] = write_compiled(
        handed_over,
        tmp_path / "released",
        while_writing=lambda staged, final, _: seen.append(files_in(staged)),
        release=True,
    )
    seg = handed_over.segments[0]
    assert seg.imu == {} and seg.position is None and seg.orientation is None
    assert len(seg.t_ns) == len(kept.segments[0].t_ns)  # the grid stays for the summary
    assert {"data.hdf5", "info.json"} <= seen[0]
    for name in OUTPUT_FILES - {"manifest.json"}:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


# --- crafted dumps -----------------------------------------------------------------------------


def crafted(
    folder: Path,
    *,
    seconds: float = 20.0,
    imu_hz: float = 200.0,
    pose_span: tuple[float, float] | None = (0.5, 19.5),
    rotating: bool = True,
    ronin: bool = False,
) -> Path:
    """A small consistent dump: the phone yaws back and forth (or stays still)."""
    folder.mkdir(parents=True)
    t0 = 1_092_750_000_000_000
    t = t0 + np.arange(0, round(seconds * NS), round(NS / imu_hz), dtype=np.int64)
    tau = (t - t0) / NS
    amp = 0.6 if rotating else 0.0
    yaw = amp * np.sin(2 * math.pi * 0.7 * tau) + 0.3 * amp * np.sin(2 * math.pi * 1.9 * tau)
    rate = amp * 2 * math.pi * (0.7 * np.cos(2 * math.pi * 0.7 * tau) + 0.57 * np.cos(
        2 * math.pi * 1.9 * tau
    ))  # fmt: skip
    zeros = np.zeros_like(tau)
    gyro = np.column_stack([zeros, zeros, rate])
    acce = np.column_stack([zeros, zeros, zeros + 9.81])
    q = quat.from_rotvec(np.column_stack([zeros, zeros, yaw]))
    rows = lambda v: [[int(a), *map(float, b)] for a, b in zip(t, v, strict=True)]  # noqa: E731
    write_rows(folder / "acce.txt", rows(acce))
    write_rows(folder / "gyro.txt", rows(gyro))
    write_rows(folder / "gravity.txt", rows(acce))
    write_rows(folder / "game_rv.txt" if ronin else folder / "orientation.txt",
               rows(quat.wxyz_to_xyzw(q)))  # fmt: skip
    if ronin:
        write_rows(folder / "gyro_uncalib.txt", rows(gyro + np.array([0.01, -0.02, 0.03])))
    if pose_span is not None:
        tp = t0 + np.arange(round(pose_span[0] * NS), round(pose_span[1] * NS), 33_333_333)
        taup = (tp - t0) / NS
        yp = amp * np.sin(2 * math.pi * 0.7 * taup) + 0.3 * amp * np.sin(2 * math.pi * 1.9 * taup)
        # Y-up pose world: the device's Z-up world rotated by -90 deg about X
        q_aw = quat.from_axis_angle([1, 0, 0], -math.pi / 2)
        qp = quat.multiply(q_aw, quat.from_rotvec(np.column_stack([0 * yp, 0 * yp, yp])))
        pos = np.column_stack([0.5 * taup, 0 * taup, 0 * taup])
        write_rows(
            folder / "android_sensor_pose.txt",
            [[int(a), *map(float, p), *map(float, qq)]
             for a, p, qq in zip(tp, pos, quat.wxyz_to_xyzw(qp), strict=True)],
        )  # fmt: skip
    return folder


# --- library -----------------------------------------------------------------------------------


def test_run_writes_every_output_and_a_picklable_result(dump: Path, tmp_path: Path) -> None:
    before = tree_digest(dump)
    result = run_pipeline(dump, tmp_path / "ds")
    assert isinstance(pickle.loads(pickle.dumps(result)), PipelineResult)
    assert result.names == ("walk",) and result.segments == 1
    assert result.hours == pytest.approx(result.rows / 200 / 3600, rel=1e-3)
    assert result.ground_truth_source == "pose_sensor" and result.time_offset_method == "xcorr"
    folder = Path(result.outputs[0])
    assert folder == (tmp_path / "ds" / "walk").resolve()
    assert files_in(folder) == OUTPUT_FILES
    assert stat.S_IMODE(folder.stat().st_mode) == 0o755
    assert Manifest.load(folder).name == "walk"
    assert SyncDiagnostics.load(folder).segment == "walk"
    assert tree_digest(dump) == before  # inputs untouched
    assert not [p for p in (tmp_path / "ds").iterdir() if p.name.startswith(".")]


def test_run_validates_each_folder_before_it_is_placed(dump: Path, tmp_path: Path) -> None:
    """The checks run on the staged folder while the last writers encode: the report names the
    final folder and says what validating the placed folder says."""
    job = run_job(dump, tmp_path / "ds")
    ((folder, report),) = job.validated()
    assert folder == (tmp_path / "ds" / "walk").resolve()
    assert files_in(folder) == RUN_FILES
    assert not [p for p in (tmp_path / "ds").iterdir() if p.name != "walk"]  # no temporaries
    saved = json.loads((folder / "report.json").read_text())
    assert saved["input_path"] == str(folder) and saved["recording"] == "walk"
    again = validate_path(folder, tmp_path / "again", job.recipe, write=False)
    assert [(c.id, c.status, c.message) for c in report.checks] == [
        (c.id, c.status, c.message) for c in again.checks
    ]


def test_validation_judges_the_compiled_recording_whatever_the_formats(
    dump: Path, tmp_path: Path
) -> None:
    """Without RoNIN's files the checks judge the segment written: every check gives the
    verdict it gives beside data.hdf5, but RoNIN's own contract, which is not judged."""
    ronin = run_job(dump, tmp_path / "a", JobOptions())
    parquet = run_job(dump, tmp_path / "b", JobOptions(formats="parquet"))
    written = OUTPUT_FILES - {"data.hdf5", "processed/data.csv"} | {"report.json", "report.html"}
    assert files_in(tmp_path / "b" / "walk") == written
    (with_ronin,), (without,) = ronin.reports, parquet.reports
    seen = {c.id: (c.status, c.message) for c in without.checks if c.id != "compiled_contract"}
    assert seen == {
        c.id: (c.status, c.message) for c in with_ronin.checks if c.id != "compiled_contract"
    }
    contract = next(c for c in without.checks if c.id == "compiled_contract")
    assert contract.status == "info" and "not judged" in contract.message
    assert without.status == with_ronin.status


def test_resample_of_an_ingested_recording_equals_run(dump: Path, tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    ingest(dump, rec)
    before = tree_digest(rec)
    a = resample_recording(rec, tmp_path / "a")
    b = run_pipeline(dump, tmp_path / "b")
    assert tree_digest(rec) == before
    with (
        h5py.File(Path(a.outputs[0]) / "data.hdf5") as fa,
        h5py.File(Path(b.outputs[0]) / "data.hdf5") as fb,
    ):
        for key in ("synced/time", "synced/acce", "pose/tango_pos", "pose/tango_ori"):
            np.testing.assert_array_equal(fa[key], fb[key])


def test_existing_output_is_refused_before_any_work(dump: Path, tmp_path: Path) -> None:
    ds = tmp_path / "ds"
    (ds / "walk").mkdir(parents=True)
    (ds / "walk" / "mine.txt").write_text("keep")
    for force in (False, True):  # not ours: --force does not replace it either
        with pytest.raises(UsageError, match="not written by collector"):
            run_pipeline(dump, ds, JobOptions(force=force))
    assert (ds / "walk" / "mine.txt").read_text() == "keep"
    shutil.rmtree(ds / "walk")
    run_pipeline(dump, ds)
    with pytest.raises(UsageError, match="already exists"):
        run_pipeline(dump, ds)
    (ds / "walk" / "stale.txt").write_text("left by an earlier run")
    run_pipeline(dump, ds, JobOptions(force=True))
    assert files_in(ds / "walk") == OUTPUT_FILES


def test_force_removes_stale_segments_of_the_same_recording_only(
    dump: Path, tmp_path: Path
) -> None:
    ds = tmp_path / "ds"
    for name, owner in (("walk_s0", "walk"), ("walk_s1", "walk"), ("walk_s7", "other")):
        (ds / name).mkdir(parents=True)
        (ds / name / "info.json").write_text(json.dumps({"recording": owner}))
    (ds / "walk_s2").mkdir()  # no info.json: not known to be ours, left alone
    with pytest.raises(UsageError, match="walk_s0, walk_s1"):
        run_pipeline(dump, ds)
    run_pipeline(dump, ds, JobOptions(force=True))
    assert sorted(p.name for p in ds.iterdir()) == ["walk", "walk_s2", "walk_s7"]


def test_output_never_replaces_or_enters_the_input(dump: Path, tmp_path: Path) -> None:
    copy = tmp_path / "raw" / "walk"
    shutil.copytree(dump, copy)
    before = tree_digest(copy)
    for out in (copy.parent, copy, copy / "dataset"):  # dataset/walk would be the dump itself
        with pytest.raises(UsageError, match="input"):
            run_pipeline(copy, out, JobOptions(force=True))
    assert_one_line_error(cli(["run", copy, "-o", copy.parent, "--force"]), "input")
    assert tree_digest(copy) == before


def test_time_offset_override_is_used_and_recorded(dump: Path, tmp_path: Path) -> None:
    result = run_pipeline(dump, tmp_path / "ds", JobOptions(time_offset_s=-0.02))
    info = json.loads((Path(result.outputs[0]) / "info.json").read_text())
    assert info["imu_time_offset"] == pytest.approx(-0.02)
    assert info["imu_time_offset_method"] == "override"
    sync = SyncDiagnostics.load(Path(result.outputs[0]))
    assert "--time-offset" in sync.time_offset_note and "suggest" in sync.time_offset_note
    assert sync.time_offset_estimate_s == pytest.approx(-0.025, abs=1e-3)


def test_rate_and_trims(dump: Path, tmp_path: Path) -> None:
    plain = run_pipeline(dump, tmp_path / "a")
    other = run_pipeline(dump, tmp_path / "b", JobOptions(hz=100, skip_front_s=2.0, skip_end_s=3.0))
    with h5py.File(Path(other.outputs[0]) / "data.hdf5") as f:
        np.testing.assert_allclose(np.diff(f["synced/time"]), 0.01, atol=1e-12)
    assert plain.rows / 200 - other.rows / 100 == pytest.approx(5.0, abs=0.02)


def test_imu_only_dump_gives_an_imu_only_recording(tmp_path: Path) -> None:
    dump = crafted(tmp_path / "imu", pose_span=None, ronin=True)
    result = run_pipeline(dump, tmp_path / "ds")
    assert result.ground_truth_source is None
    assert any("IMU-only" in w for w in result.warnings)
    folder = Path(result.outputs[0])
    info = json.loads((folder / "info.json").read_text())
    assert info["type"] == "ronin-android" and info["gyro_bias_source"] == "gyro_uncalib"
    np.testing.assert_allclose(info["imu_init_gyro_bias"], [0.01, -0.02, 0.03], atol=1e-6)
    with h5py.File(folder / "data.hdf5") as f:
        assert "pose" not in f
        diff = np.asarray(f["synced/gyro_uncalib"]) - f["synced/gyro"]
    np.testing.assert_allclose(diff, np.tile([0.01, -0.02, 0.03], (len(diff), 1)), atol=1e-6)


def test_ground_truth_that_never_overlaps_is_a_sync_error(tmp_path: Path) -> None:
    dump = crafted(tmp_path / "far", pose_span=(100.0, 130.0))
    with pytest.raises(SyncError, match="never overlaps"):
        run_pipeline(dump, tmp_path / "ds")
    assert not (tmp_path / "ds").exists()
    assert_one_line_error(cli(["run", dump, "-o", tmp_path / "ds"]), "never overlaps")


def test_too_short_overlap_is_a_sync_error(tmp_path: Path) -> None:
    dump = crafted(tmp_path / "short", pose_span=(12.0, 19.0))
    assert_one_line_error(cli(["run", dump, "-o", tmp_path / "ds"]), "no segment of at least")


def test_a_still_phone_is_not_compiled_with_a_made_up_offset(tmp_path: Path) -> None:
    dump = crafted(tmp_path / "still", rotating=False)
    with pytest.raises(ClockOffsetError, match="too little rotation") as err:
        run_pipeline(dump, tmp_path / "ds")
    assert err.value.exit_code == 1  # the data failed a check: not bad input (2)
    assert "no dataset written" in err.value.one_line() and "--time-offset" in err.value.one_line()
    assert not (tmp_path / "ds").exists()
    # the override still compiles it, recorded as such
    result = run_pipeline(dump, tmp_path / "ds", JobOptions(time_offset_s=0.0))
    assert result.time_offset_method == "override" and result.time_offset_reliable
    info = json.loads((Path(result.outputs[0]) / "info.json").read_text())
    assert info["imu_time_offset_method"] == "override"
    assert info["imu_time_offset_confidence"] == 0.0


def test_files_of_older_versions_that_say_fallback_zero_read_as_not_aligned(
    tmp_path: Path,
) -> None:
    """Older versions wrote a 0 they substituted as ``fallback_zero``: read as ``none`` (no
    offset estimated or applied), and the ground truth of such a folder fails clock_offset."""
    from collector.app.validate import validate_path
    from collector.io.inputs.ronin_dataset import RoninDataset

    result = run_pipeline(crafted(tmp_path / "yaw"), tmp_path / "ds")
    folder = Path(result.outputs[0])
    for name, key in (("info.json", "imu_time_offset_method"), ("sync.json", "time_offset_method")):
        doc = json.loads((folder / name).read_text())
        doc[key] = "fallback_zero"
        doc["imu_time_offset_reliable" if name == "info.json" else "time_offset_reliable"] = False
        (folder / name).write_text(json.dumps(doc))
    assert SyncDiagnostics.load(folder).time_offset_method == "none"
    assert RoninDataset().read(folder).segment.meta.clock.method == "none"
    report = validate_path(folder)
    check = next(c for c in report.checks if c.id == "clock_offset")
    assert check.status == "fail" and "not estimated" in check.message


def test_crafted_dump_lands_in_a_z_up_world(tmp_path: Path) -> None:
    result = run_pipeline(crafted(tmp_path / "yaw"), tmp_path / "ds")
    folder = Path(result.outputs[0])
    with h5py.File(folder / "data.hdf5") as f:
        ori = np.asarray(f["pose/tango_ori"])
        acce = np.asarray(f["synced/acce"])
        pos = np.asarray(f["pose/tango_pos"])
    world = quat.rotate(ori, acce).mean(axis=0)
    np.testing.assert_allclose(world, [0, 0, 9.81], atol=0.02)
    assert np.ptp(pos[:, 2]) < 1e-9 and np.ptp(pos[:, 0]) > 5  # walked along x, height fixed
    assert abs(result.time_offset_s) < 1e-3


# --- command line ------------------------------------------------------------------------------


def test_cli_run_and_resample(dump: Path, tmp_path: Path) -> None:
    result = cli(["run", dump, "-o", tmp_path / "ds"])
    assert result.exit_code == 0, result.output
    assert "walk" in result.stdout and "clock offset" in result.stdout
    assert "chunks agree" in result.stdout and "NOT RELIABLE" not in result.stdout
    assert_one_line_error(cli(["run", dump, "-o", tmp_path / "ds"]), "already exists", "--force")
    assert cli(["run", dump, "-o", tmp_path / "ds", "--force"]).exit_code == 0
    rec = tmp_path / "rec"
    assert cli(["ingest", dump, "-o", rec]).exit_code == 0
    result = cli(["resample", rec, "-o", tmp_path / "ds2", "--hz", "100", "--time-offset", "0"])
    assert result.exit_code == 0, result.output
    info = json.loads((tmp_path / "ds2" / "walk" / "info.json").read_text())
    assert info["grid_hz"] == 100.0 and info["imu_time_offset_method"] == "override"


def test_cli_bad_input_is_one_line(dump: Path, tmp_path: Path) -> None:
    assert_one_line_error(cli(["run", tmp_path / "missing", "-o", tmp_path / "o"]), "missing")
    assert_one_line_error(cli(["run", dump, "-o", tmp_path / "o", "--hz", "0"]), "--hz")
    assert_one_line_error(cli(["run", dump, "-o", tmp_path / "o", "--skip-front", "-1"]))
    assert_one_line_error(cli(["resample", dump, "-o", tmp_path / "o"]), "not an ingested")
    assert_one_line_error(
        cli(["run", dump, "-o", tmp_path / "o", "--recipe", tmp_path / "none.toml"]), "recipe"
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["run", "resample"])
def test_commands_document_themselves(command: str) -> None:
    result = cli([command, "--help"])
    assert result.exit_code == 0
    for needle in ("Example", "--hz", "--time-offset", "--skip-front", "--skip-end", "--force"):
        assert needle in result.stdout


def test_cli_on_a_real_recording(tmp_path: Path) -> None:
    dump = real_recording(REAL_NS)
    result = cli(["run", dump, "-o", tmp_path / "ds"])
    assert result.exit_code == 0, result.output
    assert files_in(tmp_path / "ds" / REAL_NS) == RUN_FILES
    shutil.rmtree(tmp_path / "ds")
