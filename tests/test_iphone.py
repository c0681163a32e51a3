"""The iPhone recorders: the shared real Core Motion + ARKit recording, and simulated walks of
both layouts (with and without an attitude file) against the simulator's exact truth."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from collector.app.ingest import read_dump
from collector.app.options import JobOptions
from collector.app.pipeline import run_job
from collector.core import quat
from collector.io.inputs.base import detect
from collector.testing.contract import check_input_backend
from collector.testing.simulate import ATTITUDE_FILE, IPHONE_LAYOUTS, simulate
from tests.conftest import REAL_DATA
from tests.loaders import gravity_angle_deg, imunet_proposed, ronin_glob_speed, tlio_memmapped

IPHONE_REAL = REAL_DATA / "real" / "ios-coremotion-arkit" / "20190621173834"
#: The offset found on a simulated walk is within this of the injected one (ms).
OFFSET_TOLERANCE_MS = 0.1
#: A computed attitude over a 5-minute walk: its median error against the ground truth (deg),
#: and its end error after the start alignment RoNIN's loader makes (deg). A logged game
#: rotation vector drifts by about as much (FORMATS.md: ~1-2 deg a minute on phones).
ATTITUDE_MEDIAN_DEG = 1.5
ATTITUDE_END_DEG = 2.5


@pytest.fixture(scope="module")
def real_iphone() -> Path:
    if not IPHONE_REAL.is_dir():
        pytest.skip(f"shared iPhone recording not present at {IPHONE_REAL} (COLLECTOR_REAL_DATA)")
    return IPHONE_REAL


@pytest.fixture(scope="module")
def real_compiled(real_iphone: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("iphone") / "ds"
    result = run_job(real_iphone, out, JobOptions(formats="ronin,imunet,tlio"))
    assert result.reports[0].status in ("pass", "warn"), [
        (c.id, c.message) for c in result.reports[0].checks if c.status == "fail"
    ]
    return out


def test_the_real_recording_is_detected_as_its_layout_and_keeps_the_contract(
    real_iphone: Path,
) -> None:
    assert detect(real_iphone).name == "ios-coremotion"  # not RoNIN's IMU-only Android app
    rec = check_input_backend(detect(real_iphone), real_iphone)
    assert "pose" in rec.streams and "gps.txt" not in {
        s.file for s in rec.manifest.streams.values()
    }
    warned = [w for w in rec.manifest.warnings if "another clock" in w]
    assert len(warned) == 1 and "gps.txt" in warned[0] and "battery.txt" in warned[0]
    # Core Motion's sign turned into Android's: +g up at rest, along the mean specific force
    g = rec.streams["acce"].values.mean(axis=0)
    grav = rec.streams["gravity"].values.mean(axis=0)
    assert np.dot(g, grav) > 0 and 9.0 < np.linalg.norm(grav) < 10.6


def test_the_real_recording_loads_in_every_consumer_with_gravity_up(real_compiled: Path) -> None:
    folder = real_compiled / IPHONE_REAL.name
    ronin = ronin_glob_speed(folder)
    assert gravity_angle_deg(ronin.features[:, 3:]) < 1.0
    imunet = imunet_proposed(folder)
    assert gravity_angle_deg(imunet.features[:, 3:]) < 1.0
    # the split list collector build writes beside the sequences (run writes none)
    (real_compiled / "train_list.txt").write_text(IPHONE_REAL.name + "\n")
    seqs = tlio_memmapped(real_compiled, "train")
    assert list(seqs) == [IPHONE_REAL.name]
    (seq,) = seqs.values()
    assert gravity_angle_deg(seq.features[:, 3:]) < 1.0


def test_the_real_recordings_clock_and_camera_rotation(real_compiled: Path) -> None:
    folder = real_compiled / IPHONE_REAL.name
    info = json.loads((folder / "info.json").read_text())
    assert info["imu_time_offset_stderr"] is not None and info["imu_time_offset_reliable"]
    q_cs = np.array(info["camera_to_imu_rotation"])
    angle = quat.angle_deg(q_cs[None], quat.IDENTITY[None])[0]
    assert abs(angle - 90.0 * round(angle / 90.0)) < 2.0, angle  # the back camera: k * 90 deg
    # the world gyro against the ground truth's angular velocity: aligned at the scan's optimum
    with h5py.File(folder / "data.hdf5") as f:
        t = np.asarray(f["synced/time"])
        gyro = np.asarray(f["synced/gyro_uncalib"]) - np.asarray(info["imu_init_gyro_bias"])
        q_gt = quat.normalize(np.asarray(f["pose/tango_ori"]))
    world = quat.rotate(q_gt, gyro)
    dq = quat.multiply(q_gt[1:], quat.conjugate(q_gt[:-1]))
    rate = quat.to_rotvec(quat.make_positive_w(dq)) / np.diff(t)[:, None]
    mid = (t[1:] + t[:-1]) / 2
    shifts_ms = np.arange(-20.0, 20.01, 0.25)
    inner = slice(20, -20)
    misfit = [
        np.mean(
            (np.column_stack([np.interp(t[inner] + s / 1e3, mid, rate[:, k]) for k in range(3)])
             - world[inner]) ** 2
        )
        for s in shifts_ms
    ]  # fmt: skip
    assert abs(shifts_ms[int(np.argmin(misfit))]) <= 1.0


def test_the_real_recordings_walking_checks_say_it_is_no_walk(real_compiled: Path) -> None:
    report = json.loads((real_compiled / IPHONE_REAL.name / "report.json").read_text())
    failed = [c["id"] for c in report["checks"] if c["status"] == "fail"]
    assert failed == []
    path = next(c for c in report["checks"] if c["id"] == "gt_path_length")
    assert path["status"] == "warn" and path["value"] < 5.0  # waved in hand: 1 m, said so


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, bool], Path]:
    """One-minute walks of both layouts, with and without the attitude file."""
    root = tmp_path_factory.mktemp("iphone-sim")
    out = {}
    for layout in IPHONE_LAYOUTS:
        for attitude in (True, False):
            dump = root / f"{layout}-{'att' if attitude else 'noatt'}"
            simulate(dump, minutes=1.0, layout=layout, seed=7, imu_hz=100.0, pose_hz=60.0,
                     attitude=attitude)  # fmt: skip
            out[layout, attitude] = dump
    return out


@pytest.mark.parametrize("attitude", [True, False], ids=["attitude", "no-attitude"])
@pytest.mark.parametrize("layout", IPHONE_LAYOUTS)
def test_a_simulated_iphone_walk_passes_at_the_injected_offset(
    simulated: dict[tuple[str, bool], Path], tmp_path: Path, layout: str, attitude: bool
) -> None:
    """Position, orientation and the loaders' world frames against the truth: the iPhone rows of
    tests/test_sync_accuracy.py. Here: detection, the verdict, the offset to 0.1 ms, and a
    computed attitude marked as such."""
    dump = simulated[layout, attitude]
    assert detect(dump).name == layout
    assert (dump / ATTITUDE_FILE[layout]).exists() == attitude
    result = run_job(dump, tmp_path / "ds", JobOptions())
    (report,) = result.reports
    assert report.status == "pass", [(c.id, c.message) for c in report.checks if c.status != "pass"]
    truth = json.loads((dump / "truth" / "truth.json").read_text())
    info = json.loads((tmp_path / "ds" / dump.name / "info.json").read_text())
    assert abs(info["imu_time_offset"] * 1e9 - truth["time_offset_ns"]) / 1e6 < OFFSET_TOLERANCE_MS
    assert ("game_rv" in info["derived_streams"]) == (not attitude)  # never passed off as logged


def test_a_computed_attitude_holds_over_five_minutes(tmp_path: Path) -> None:
    dump = tmp_path / "walk"
    simulate(dump, minutes=5.0, layout="ios-logger", seed=4, imu_hz=100.0, pose_hz=60.0,
             attitude=False)  # fmt: skip
    result = run_job(dump, tmp_path / "ds", JobOptions(formats="ronin"))
    assert result.reports[0].status == "pass"
    info = json.loads((tmp_path / "ds" / "walk" / "info.json").read_text())
    assert info["grv_ori_error"] < ATTITUDE_END_DEG
    drift = next(c for c in result.reports[0].checks if c.id == "grv_drift")
    assert drift.details["median_deg"] < ATTITUDE_MEDIAN_DEG
    assert "computed" in info["derived_streams"]["game_rv"]


def test_a_camera_pose_at_a_quarter_turn_is_found(
    simulated: dict[tuple[str, bool], Path], tmp_path: Path
) -> None:
    """The phone held in landscape: ARKit's camera frame a quarter turn further from the IMU's
    (rewritten from the portrait walk); the rotation is estimated, not assumed."""
    dump = tmp_path / "landscape"
    shutil.copytree(simulated["ios-logger", False], dump)
    rows = np.loadtxt(dump / "ARposes.txt", delimiter=",")
    q = quat.multiply(rows[:, 4:8], quat.from_axis_angle([0.0, 0.0, 1.0], np.pi / 2)[None])
    rows[:, 4:8] = quat.make_positive_w(q)
    np.savetxt(dump / "ARposes.txt", rows, delimiter=",", fmt=["%.6f"] + ["%.6f"] * 7)
    portrait = run_job(simulated["ios-logger", False], tmp_path / "p", JobOptions(formats="ronin"))
    landscape = run_job(dump, tmp_path / "ds", JobOptions(formats="ronin"))
    assert portrait.reports[0].status == landscape.reports[0].status == "pass"
    q = [np.array(json.loads((out / "info.json").read_text())["camera_to_imu_rotation"])
         for out in (tmp_path / "p" / simulated["ios-logger", False].name,
                     tmp_path / "ds" / "landscape")]  # fmt: skip
    assert abs(float(quat.angle_deg(q[0][None], q[1][None])[0]) - 90.0) < 1.0


# --- the real recording and the simulated ones varied --------------------------------------


def _copy_without(src: Path, dst: Path, *names: str) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(*names))
    return dst


def test_a_dump_without_its_arkit_poses_is_refused_naming_them(
    real_iphone: Path, tmp_path: Path
) -> None:
    from tests.test_hostile import assert_refused, cli

    dump = _copy_without(real_iphone, tmp_path / "walk", "ARKit_pose.txt")
    line = assert_refused(cli("run", dump, "-o", tmp_path / "ds"), "ARKit_pose.txt missing")
    assert "iPhone Core Motion logger" in line and "--layout ronin-android" in line


def test_a_shifted_pose_clock_moves_the_offset_by_the_shift_alone(
    real_iphone: Path, real_compiled: Path, tmp_path: Path
) -> None:
    shift_ns = 100_000_000
    dump = _copy_without(real_iphone, tmp_path / IPHONE_REAL.name)
    path = dump / "ARKit_pose.txt"
    header, *rows = path.read_text().splitlines()
    shifted = [f"{int(r.split(' ', 1)[0]) + shift_ns} {r.split(' ', 1)[1]}" for r in rows]
    path.write_text("\n".join([header, *shifted]) + "\n")
    result = run_job(dump, tmp_path / "ds", JobOptions(formats="ronin"))
    before = json.loads((real_compiled / IPHONE_REAL.name / "info.json").read_text())
    after = json.loads((tmp_path / "ds" / IPHONE_REAL.name / "info.json").read_text())
    assert result.reports[0].status in ("pass", "warn")
    moved_ms = (after["imu_time_offset"] - before["imu_time_offset"]) * 1e3
    assert abs(moved_ms - shift_ns / 1e6) < 0.05


def test_corrupt_arkit_rows_are_dropped_and_counted(
    simulated: dict[tuple[str, bool], Path], tmp_path: Path
) -> None:
    dump = _copy_without(simulated["ios-coremotion", True], tmp_path / "walk")
    path = dump / "ARKit_pose.txt"
    header, *rows = path.read_text().splitlines()
    rows[10] = rows[10].rsplit(" ", 5)[0]  # a row cut short
    parts = rows[20].split()
    rows[20] = " ".join([parts[0], *["0"] * 9, *parts[10:]])  # no rotation: R all zeros
    parts = rows[30].split()
    rows[30] = " ".join([parts[0], "nan", *parts[2:]])
    path.write_text("\n".join([header, *rows]) + "\n")
    pose = read_dump(dump).manifest.streams["pose"]
    assert pose.dropped == {"wrong_column_count": 1, "bad_norm": 1, "non_finite": 1}
    assert pose.rows == len(rows) - 3
    assert run_job(dump, tmp_path / "ds", JobOptions(formats="ronin")).reports[0].status == "pass"


def test_comma_and_space_separated_csv_reads_the_same(
    simulated: dict[tuple[str, bool], Path], tmp_path: Path
) -> None:
    dump = _copy_without(simulated["ios-logger", True], tmp_path / "walk")
    for name in ("Accel.txt", "Gyro.txt", "ARposes.txt"):
        (dump / name).write_text((dump / name).read_text().replace(",", ", "))
    spaced, plain = read_dump(dump), read_dump(simulated["ios-logger", True])
    for name, stream in plain.streams.items():
        assert np.array_equal(spaced.streams[name].t_ns, stream.t_ns)
        assert np.array_equal(spaced.streams[name].values, stream.values)
