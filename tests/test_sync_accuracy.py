"""End-to-end accuracy against the simulator's truth, through the consumers' own loaders.

Two 3-minute ARCore dumps (30 Hz; 60 Hz with a tracking gap) with clock offsets of either sign,
one camera-pose-only variant, and one Tango dump go through ``run_pipeline``; the outputs are then
read the way RoNIN's and IMUNet's loaders read them and compared with the simulator's truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from collector.app.options import JobOptions
from collector.app.pipeline import PipelineResult, run_pipeline
from collector.core import quat
from collector.model.diagnostics import SyncDiagnostics
from collector.testing.simulate import SimulationTruth, load_truth_table, simulate
from tests.conftest import REAL_MS, REAL_NS, real_recording
from tests.loaders import gravity_angle_deg, imunet_proposed, ronin_glob_speed

#: Recovered imu_time_offset against the injected one (issue: within 1 ms).
OFFSET_TOLERANCE_S = 1e-3
#: Per-axis position RMSE against the truth, in units of the injected pose noise (issue: 1.5x).
POSITION_RMSE_NOISE_FACTOR = 1.5
#: Median angle between pose/tango_ori and the true IMU orientation (issue: 0.5 deg).
MEDIAN_ORIENTATION_ERROR_DEG = 0.5
#: Loader's mean world-frame acceleration against +Z (issue: 1 deg on simulations).
WORLD_GRAVITY_TOLERANCE_DEG = 1.0
#: Same on the shared real recordings (issue: 2 deg).
REAL_WORLD_GRAVITY_TOLERANCE_DEG = 2.0
#: Per-axis RMSE of the loader's world gyro against the true world rate, in gyro-noise units.
WORLD_GYRO_RMSE_NOISE_FACTOR = 2.0
#: Estimated camera-to-IMU rotation against the simulator's q_SC (deg).
CAMERA_ROTATION_TOLERANCE_DEG = 0.5
#: On the real nanosecond recording, the sensor-frame pose's rates match the gyro this well
#: (FORMATS.md: "a few thousandths of a rad/s once aligned").
REAL_RATE_FIT_RMS = 0.01

Q_X90 = quat.from_axis_angle([1.0, 0.0, 0.0], math.pi / 2)


@dataclass
class Case:
    name: str
    dump: Path
    truth: SimulationTruth
    table: pd.DataFrame
    result: PipelineResult


def _case(root: Path, name: str, *, layout: str = "arcore-android", drop=(), **sim) -> Case:
    dump = root / "raw" / name
    truth = simulate(dump, layout=layout, **sim)
    source = dump
    if drop:  # a variant without some files: symlinks to the rest, the truth stays put
        source = root / "raw" / f"{name}-variant" / name
        source.mkdir(parents=True)
        for p in dump.glob("*.txt"):
            if p.name not in drop:
                (source / p.name).symlink_to(p)
    result = run_pipeline(source, root / "dataset", JobOptions(layout=layout))
    return Case(name, dump, truth, load_truth_table(dump), result)


@pytest.fixture(scope="module")
def cases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Case]:
    root = tmp_path_factory.mktemp("accuracy")
    return {
        "arcore30": _case(root, "arcore30", minutes=3, seed=21, pose_hz=30, time_offset_ms=31.0),
        "arcore60gap": _case(
            root, "arcore60gap", minutes=3, seed=22, pose_hz=60, time_offset_ms=-44.0, gap_s=2.0
        ),
        "camera_only": _case(
            root,
            "camera_only",
            minutes=3,
            seed=23,
            pose_hz=30,
            time_offset_ms=-18.0,
            drop=("android_sensor_pose.txt", "display_oriented_pose.txt"),
        ),
        "tango": _case(root, "tango", layout="tango", minutes=1.5, seed=24, time_offset_ms=12.0),
        "ios_coremotion": _case(root, "ios_coremotion", layout="ios-coremotion", minutes=1.5,
                                seed=25, imu_hz=100.0, pose_hz=60.0, time_offset_ms=9.0),
        "ios_logger_no_attitude": _case(root, "ios_logger_no_attitude", layout="ios-logger",
                                        minutes=1.5, seed=26, imu_hz=100.0, pose_hz=60.0,
                                        time_offset_ms=-15.0, attitude=False),
    }  # fmt: skip


SIM_CASES = ["arcore30", "arcore60gap", "camera_only", "tango", "ios_coremotion",
             "ios_logger_no_attitude"]  # fmt: skip


def outputs(case: Case) -> list[Path]:
    return [Path(p) for p in case.result.outputs]


def world_from_truth(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """The Z-up output world per FORMATS.md: q_x(+90) applied to the Y-up pose world."""
    q_ow = quat.multiply(Q_X90, case.truth.q_aw_wxyz)  # truth world W -> output world
    offset = quat.rotate(Q_X90, np.array(case.truth.o_a))
    return q_ow, offset


def truth_at(case: Case, t_ns: np.ndarray) -> dict[str, np.ndarray]:
    tab = case.table
    tt = tab["t_ns"].to_numpy()
    cols = {g: [f"{g}_{a}" for a in "xyz"] for g in ("pos", "gyro_body")}
    out = {
        g: np.column_stack([np.interp(t_ns, tt, tab[c].to_numpy()) for c in cs])
        for g, cs in cols.items()
    }
    out["q_ws"] = quat.slerp(tt, tab[["q_w", "q_x", "q_y", "q_z"]].to_numpy(), t_ns)
    return out


def loaded_with_truth(case: Case, folder: Path):
    data = ronin_glob_speed(folder)
    t_ns = data.info["imu_reference_time"] + np.round(data.ts * 1e9).astype(np.int64)
    return data, t_ns, truth_at(case, t_ns)


# --- the accuracy figures ---------------------------------------------------------------


@pytest.mark.parametrize("name", SIM_CASES)
def test_offset_is_recovered_within_1ms(cases: dict[str, Case], name: str) -> None:
    case = cases[name]
    for folder in outputs(case):
        sync = SyncDiagnostics.load(folder)
        data = ronin_glob_speed(folder)
        assert sync.time_offset_method == "xcorr" and sync.time_offset_reliable
        err = data.info["imu_time_offset"] - case.truth.time_offset_ns / 1e9
        assert abs(err) < OFFSET_TOLERANCE_S, f"{folder.name}: offset error {err * 1e3:.3f} ms"


@pytest.mark.parametrize("name", SIM_CASES)
def test_ground_truth_position_and_orientation_match_the_truth(
    cases: dict[str, Case], name: str
) -> None:
    case = cases[name]
    q_ow, offset = world_from_truth(case)
    for folder in outputs(case):
        data, _t, truth = loaded_with_truth(case, folder)
        expect_pos = quat.rotate(q_ow, truth["pos"]) + offset
        rmse = float(np.sqrt(np.mean((data.gt_pos - expect_pos) ** 2)))
        assert rmse <= POSITION_RMSE_NOISE_FACTOR * case.truth.pose_pos_noise, (
            f"{folder.name}: position RMSE {rmse * 1e3:.2f} mm"
        )
        import h5py

        with h5py.File(folder / "data.hdf5", "r") as f:
            tango_ori = np.asarray(f["pose/tango_ori"])
        err = quat.angle_deg(tango_ori, quat.multiply(q_ow, truth["q_ws"]))
        assert np.median(err) < MEDIAN_ORIENTATION_ERROR_DEG, f"{folder.name}: {np.median(err)}"


@pytest.mark.parametrize("name", SIM_CASES)
def test_ronin_loader_world_frame_imu_is_right(cases: dict[str, Case], name: str) -> None:
    case = cases[name]
    q_ow, _ = world_from_truth(case)
    for folder in outputs(case):
        data, _t, truth = loaded_with_truth(case, folder)
        assert data.ori_source == "game_rv"
        assert gravity_angle_deg(data.features[:, 3:]) < WORLD_GRAVITY_TOLERANCE_DEG
        true_world_rate = quat.rotate(quat.multiply(q_ow, truth["q_ws"]), truth["gyro_body"])
        rmse = float(np.sqrt(np.mean((data.features[:, :3] - true_world_rate) ** 2)))
        assert rmse <= WORLD_GYRO_RMSE_NOISE_FACTOR * case.truth.gyro_noise, (
            f"{folder.name}: world gyro RMSE {rmse:.4f} rad/s"
        )


@pytest.mark.parametrize("name", SIM_CASES)
def test_imunet_loader_world_frame_imu_is_right(cases: dict[str, Case], name: str) -> None:
    case = cases[name]
    q_ow, _ = world_from_truth(case)
    for folder in outputs(case):
        data = imunet_proposed(folder)
        t_ns = np.round(data.ts * 1e9).astype(np.int64)  # float seconds of epoch-like stamps
        truth = truth_at(case, t_ns)
        assert gravity_angle_deg(data.features[:, 3:]) < WORLD_GRAVITY_TOLERANCE_DEG
        true_world_rate = quat.rotate(quat.multiply(q_ow, truth["q_ws"]), truth["gyro_body"])
        rmse = float(np.sqrt(np.mean((data.features[:, :3] - true_world_rate) ** 2)))
        assert rmse <= WORLD_GYRO_RMSE_NOISE_FACTOR * case.truth.gyro_noise


@pytest.mark.parametrize("name", SIM_CASES)
def test_grid_is_exactly_uniform(cases: dict[str, Case], name: str) -> None:
    for folder in outputs(cases[name]):
        import pyarrow.parquet as pq

        t_ns = pq.read_table(folder / "data.parquet", columns=["t_ns"]).column(0).to_numpy()
        assert np.all(np.diff(t_ns) == 5_000_000)
        assert t_ns[0] % 5_000_000 == 0
        data = ronin_glob_speed(folder)
        np.testing.assert_array_equal(np.round(np.diff(data.ts) * 1e9), 5_000_000)


def test_tracking_gap_yields_two_segments(cases: dict[str, Case]) -> None:
    case = cases["arcore60gap"]
    assert case.result.segments == 2
    assert [Path(p).name for p in case.result.outputs] == ["arcore60gap_s0", "arcore60gap_s1"]
    sync = SyncDiagnostics.load(Path(case.result.outputs[0]))
    (gap_start, gap_end) = case.truth.pose_gaps_ns[0]
    assert [s.stream for s in sync.splits] == ["pose"]
    assert any("not bridged" in w for w in case.result.warnings)
    first, second = sync.segments
    assert first.end_ns < gap_start and second.start_ns > gap_end  # never bridged


def test_camera_pose_rotation_is_estimated_and_recorded(cases: dict[str, Case]) -> None:
    for name in ("camera_only", "tango", "ios_coremotion", "ios_logger_no_attitude"):
        case = cases[name]
        folder = outputs(case)[0]
        data = ronin_glob_speed(folder)
        assert data.info["ground_truth_source"] == "pose"
        q_cs = np.array(data.info["camera_to_imu_rotation"])
        expect = quat.conjugate(case.truth.q_sc_wxyz)  # q_AS = q_AC * conj(q_SC)
        assert quat.angle_deg(q_cs, expect) < CAMERA_ROTATION_TOLERANCE_DEG
        assert data.info["start_calibration"] == [1.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("name", SIM_CASES)
def test_positions_and_orientations_share_the_z_up_world(cases: dict[str, Case], name: str) -> None:
    """The published-pipeline bug: positions converted to Z-up, orientations left in Y-up."""
    folder = outputs(cases[name])[0]
    data = ronin_glob_speed(folder)
    q = np.array(data.info["pose_world_to_output"])
    assert quat.angle_deg(q, Q_X90) < 1e-6  # ARCore (and the simulator's Tango) worlds are Y-up
    assert data.info["up_axis_tilt_deg"] < 1.0


def test_gyro_bias_comes_from_the_static_start(cases: dict[str, Case]) -> None:
    case = cases["arcore30"]
    info = ronin_glob_speed(outputs(case)[0]).info
    assert info["gyro_bias_source"] == "static"
    np.testing.assert_allclose(info["imu_init_gyro_bias"], case.truth.gyro_bias, atol=1e-3)


def test_orientation_errors_are_reported(cases: dict[str, Case]) -> None:
    case = cases["arcore30"]
    info = ronin_glob_speed(outputs(case)[0]).info
    drift = abs(case.truth.game_rv_drift_deg_per_min) * info["length"] / 60
    assert info["grv_ori_error"] == pytest.approx(drift, abs=0.5)
    assert 0 <= info["gyro_integration_error"] < 5.0
    assert info["ekf_ori_error"] > 360


def test_loader_choosing_among_all_sources_never_picks_the_placeholder(
    cases: dict[str, Case],
) -> None:
    folder = outputs(cases["arcore30"])[0]
    data = ronin_glob_speed(folder, grv_only=False, max_ori_error=-1.0)  # best of all sources
    assert data.ori_source in ("gyro_integration", "game_rv")
    assert gravity_angle_deg(data.features[:, 3:]) < WORLD_GRAVITY_TOLERANCE_DEG


# --- the shared real recordings ----------------------------------------------------------------


@pytest.fixture(scope="module")
def real_outputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, PipelineResult]:
    out = tmp_path_factory.mktemp("real")
    results = {}
    for name in (REAL_NS, REAL_MS):
        try:
            dump = real_recording(name)
        except pytest.skip.Exception:
            continue
        results[name] = run_pipeline(dump, out)
    if not results:
        pytest.skip("shared real recordings not present")
    return results


@pytest.mark.parametrize("name", [REAL_NS, REAL_MS])
def test_real_recording_loads_with_world_gravity_up(
    real_outputs: dict[str, PipelineResult], name: str
) -> None:
    if name not in real_outputs:
        pytest.skip(f"shared real recording {name} not present")
    result = real_outputs[name]
    assert result.segments >= 1
    for folder in map(Path, result.outputs):
        data = ronin_glob_speed(folder)
        angle = gravity_angle_deg(data.features[:, 3:])
        assert angle < REAL_WORLD_GRAVITY_TOLERANCE_DEG, f"{name}: world gravity {angle:.2f} deg"
        assert gravity_angle_deg(imunet_proposed(folder).features[:, 3:]) < (
            REAL_WORLD_GRAVITY_TOLERANCE_DEG
        )
        info, sync = data.info, SyncDiagnostics.load(folder)
        assert info["imu_time_offset_method"] == "xcorr" and info["imu_time_offset_reliable"]
        assert 0.5 <= info["imu_time_offset_confidence"] <= 1.0
        assert sync.time_offset_s == info["imu_time_offset"]
        assert len(sync.xcorr_values) == len(sync.xcorr_lags_s) > 100


def test_real_sensor_pose_rates_match_the_gyro_once_aligned(
    real_outputs: dict[str, PipelineResult],
) -> None:
    if REAL_NS not in real_outputs:
        pytest.skip(f"shared real recording {REAL_NS} not present")
    sync = SyncDiagnostics.load(Path(real_outputs[REAL_NS].outputs[0]))
    assert sync.rate_fit_rms_rad_s is not None and sync.rate_fit_rms_rad_s < REAL_RATE_FIT_RMS
    assert abs(sync.time_offset_s) < 0.005  # both on the boot clock, stamped by one phone


def test_acce_fit_rows_do_not_depend_on_rotation_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    """The rotation matrices are built a few thousand blocks at a time: any chunking gives the
    rows of building them all at once, bit for bit."""
    from collector.sync import calibration

    rng = np.random.default_rng(3)
    n, hz = 30_001, 200.0
    t = np.arange(n) / hz
    q = quat.normalize(rng.normal(size=(n, 4)))
    acce = rng.normal(size=(n, 3)) + np.array([0.0, 0.0, 9.81])
    pos = np.column_stack([np.sin(0.3 * t), np.cos(0.2 * t), 0.01 * t])
    span = calibration.AcceSpan(hz, acce, q, pos)
    monkeypatch.setattr(calibration, "ROTATION_CHUNK_BLOCKS", 10**9)
    whole = calibration._span_rows(span, 3.0, 0.5)
    monkeypatch.setattr(calibration, "ROTATION_CHUNK_BLOCKS", 7)
    chunked = calibration._span_rows(span, 3.0, 0.5)
    assert whole is not None and chunked is not None and len(whole[0]) > 2000
    for a, b in zip(whole, chunked, strict=True):
        np.testing.assert_array_equal(a, b)
