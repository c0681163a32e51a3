"""Tests of the simulator: determinism, raw-file format, and consistency of files with the truth.

Files are parsed with plain Python line splitting, independently of the pipeline's readers.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from collector.core import quat
from collector.core.errors import UsageError
from collector.model.streams import STANDARD_GRAVITY
from collector.testing.simulate import (
    FILES,
    JUNK_SOURCES,
    TANGO_POSE_HZ,
    TRUTH_HZ,
    SimulationTruth,
    load_truth_table,
    simulate,
)

SEED = 7
GAP_S = 4.0
NOISE_RMSE_BAND = (0.8, 1.25)  # measured residual RMSE / expected noise std
MEAN_SIGMAS = 5.0  # allowed |mean residual| in standard errors
ROUNDING = 1e-6  # values are written with 6 decimals
POSE_ANGLE_RMS_DEG = 0.25  # expected sqrt(3) * 0.1 deg of pose orientation noise
OFFSET_SIGN_FACTOR = (
    2.0  # ignoring the clock offset must make the pose error at least this much worse
)
FRAME_ANGLE_DEG = 0.01  # fixed frame rotations reproduced up to 6-decimal rounding
UP_TOLERANCE = 0.15  # m/s^2 on the mean world-frame acce (bias removed) over the walk
FLAT_WALK_M = 0.1  # vertical range of the converted positions (bob ~2.5 cm + noise)
OFFSET_SEARCH_MS = 200
OFFSET_RECOVERY_MS = 6.0  # the estimate scatters by ~1.3 ms std over seeds
GRV_MAX_SIGMAS = 6.0  # max over ~10^4 samples of the rotation-vector noise
PERIOD_REL = 1e-3
STILL_DEG = 1e-5  # angle_deg resolves ~1e-6 deg near zero
UNIT_NORM = 5e-6


@pytest.fixture(scope="module")
def arcore(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SimulationTruth]:
    out = tmp_path_factory.mktemp("sim") / "arcore"
    return out, simulate(out, minutes=1.0, seed=SEED, gap_s=GAP_S)


@pytest.fixture(scope="module")
def tango(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SimulationTruth]:
    out = tmp_path_factory.mktemp("sim") / "tango"
    return out, simulate(out, minutes=0.5, seed=SEED, layout="tango")


def _lines(path: Path) -> list[list[str]]:
    """Data lines split on spaces; checks the header and the final newline on the way."""
    text = path.read_text()
    assert text.endswith("\n")
    lines = text[:-1].split("\n")
    assert lines[0].startswith("# Created at ")
    return [line.split(" ") for line in lines[1:]]


def _rows(path: Path, n_values: int) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps and values of the lines holding exactly ``n_values`` values, in file order."""
    rows = [r for r in _lines(path) if len(r) == n_values]
    t = np.array([int(r[0]) for r in rows], dtype=np.int64)
    v = np.array([[float(x) for x in r[1:]] for r in rows]).reshape(len(rows), n_values - 1)
    return t, v


def _truth_at(table, truth: SimulationTruth, t_ns: np.ndarray, column: str) -> np.ndarray:
    grid = (table["t_ns"].to_numpy() - truth.t0_ns).astype(float)
    return np.interp((t_ns - truth.t0_ns).astype(float), grid, table[column].to_numpy())


def _truth_vec(table, truth: SimulationTruth, t_ns: np.ndarray, prefix: str) -> np.ndarray:
    return np.column_stack([_truth_at(table, truth, t_ns, f"{prefix}{a}") for a in "xyz"])


def _truth_q(table, truth: SimulationTruth, t_ns: np.ndarray) -> np.ndarray:
    q = table[["q_w", "q_x", "q_y", "q_z"]].to_numpy()
    return quat.slerp(table["t_ns"].to_numpy(), q, t_ns)


def _sensor_poses(dump: Path, truth: SimulationTruth, name: str = "android_sensor_pose.txt"):
    """Pose rows on the IMU clock: (t_imu_ns, p_A, q_A* in w x y z)."""
    t, v = _rows(dump / name, 8)
    return t - truth.time_offset_ns, v[:, :3], quat.xyzw_to_wxyz(v[:, 3:])


def _assert_noise_like(residual: np.ndarray, std: float) -> None:
    rmse = np.sqrt(np.mean(residual**2, axis=0))
    lo, hi = NOISE_RMSE_BAND
    assert np.all(rmse > lo * std) and np.all(rmse < hi * std), rmse
    mean = np.abs(residual.mean(axis=0))
    assert np.all(mean < MEAN_SIGMAS * std / math.sqrt(len(residual))), mean


def _tilt_deg(q: np.ndarray) -> np.ndarray:
    """How far ``q`` tilts the Z axis: zero for a pure rotation about Z."""
    z = quat.rotate(q, np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.arccos(np.clip(z[:, 2], -1.0, 1.0)))


def _walking(truth: SimulationTruth, t_ns: np.ndarray) -> np.ndarray:
    return t_ns > truth.t0_ns + (truth.static_s + 2.0) * 1e9


# --- determinism and format -------------------------------------------------------------------


def test_same_seed_gives_identical_bytes_and_another_seed_differs(tmp_path: Path) -> None:
    dumps = [tmp_path / name for name in ("a", "b", "c")]
    for out, seed in zip(dumps, (1, 1, 2), strict=True):
        simulate(out, minutes=0.5, seed=seed)
    files = sorted(p.relative_to(dumps[0]) for p in dumps[0].rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(dumps[1]) for p in dumps[1].rglob("*") if p.is_file())
    for rel in files:
        assert (dumps[0] / rel).read_bytes() == (dumps[1] / rel).read_bytes(), rel
    for rel in ("gyro.txt", "pose.txt", "truth/truth.json", "truth/truth.parquet"):
        assert (dumps[0] / rel).read_bytes() != (dumps[2] / rel).read_bytes(), rel


@pytest.mark.parametrize("which", ["arcore", "tango"])
def test_dump_holds_the_layout_files_with_headers(which: str, request) -> None:
    dump, truth = request.getfixturevalue(which)
    names = {p.name for p in dump.iterdir() if p.is_file()}
    assert names == set(FILES[truth.layout])
    assert {p.name for p in (dump / "truth").iterdir()} == {"truth.json", "truth.parquet"}
    for name in names:
        first = (dump / name).read_text().split("\n", 1)[0]
        assert first == f"# Created at {truth.created_at_ms}"


def test_value_counts_per_line(arcore) -> None:
    dump, truth = arcore
    for name in ("acce.txt", "gyro.txt", "gravity.txt", "linacce.txt", "magnet.txt"):
        counts = {len(r) for r in _lines(dump / name)}
        assert counts == {4}, name
        assert len(_lines(dump / name)) == truth.file_rows[name].rows
    assert {len(r) for r in _lines(dump / "orientation.txt")} == {5}
    for name, (source, _) in JUNK_SOURCES.items():
        lines = _lines(dump / name)
        assert {len(r) for r in lines} == {4, 8}, name
        assert sum(len(r) == 8 for r in lines) == truth.file_rows[name].rows
        assert sum(len(r) == 4 for r in lines) == truth.file_rows[name].junk
        # junk rows are verbatim copies of rows of another stream
        source_lines = {" ".join(r) for r in _lines(dump / source)}
        assert all(" ".join(r) in source_lines for r in lines if len(r) == 4), name
    per_pose = truth.file_rows["pose.txt"].junk / truth.file_rows["pose.txt"].rows
    assert 1.0 < per_pose < 1.7


def test_imu_timing_defects_match_the_counts(arcore) -> None:
    dump, truth = arcore
    period = 1e9 / truth.imu_hz
    for name in ("acce.txt", "gyro.txt"):
        lines = [" ".join(r) for r in _lines(dump / name)]
        t, _ = _rows(dump / name, 4)
        counts = truth.file_rows[name]
        assert sum(a == b for a, b in itertools.pairwise(lines)) == counts.duplicates
        assert np.sum(np.diff(t) < 0) == counts.swapped > 0
        unique = np.unique(t)
        assert len(unique) == counts.rows - counts.duplicates
        missing = np.rint(np.diff(unique) / period).astype(int) - 1
        assert missing.sum() == counts.dropped > 0
        jitter = np.diff(unique) - (missing + 1) * period
        assert 5e3 < jitter.std() < 1e5  # a few tens of microseconds


def test_rotation_vectors_are_unit_xyzw_with_positive_w(arcore, tango) -> None:
    for dump, name in [
        (arcore[0], "orientation.txt"),
        (tango[0], "game_rv.txt"),
        (tango[0], "rv.txt"),
    ]:
        _, v = _rows(dump / name, 5)
        assert np.all(np.abs(np.linalg.norm(v, axis=1) - 1) < UNIT_NORM), name
        assert np.all(v[:, 3] >= 0), name


def test_truth_table_and_json(arcore) -> None:
    dump, truth = arcore
    table = load_truth_table(dump)
    assert SimulationTruth.load(dump) == truth
    assert table["t_ns"].dtype == np.int64
    t = table["t_ns"].to_numpy()
    assert t[0] == truth.t0_ns and t[-1] == truth.t_end_ns
    assert set(np.diff(t)) == {round(1e9 / TRUTH_HZ)}
    q = table[["q_w", "q_x", "q_y", "q_z"]].to_numpy()
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    dt = 1.0 / TRUTH_HZ
    for a in "xyz":
        vel = np.gradient(table[f"pos_{a}"].to_numpy(), dt)
        acc = np.gradient(table[f"vel_{a}"].to_numpy(), dt)
        assert np.abs(vel - table[f"vel_{a}"])[1:-1].max() < 1e-3
        assert np.abs(acc - table[f"acc_{a}"])[1:-1].max() < 2e-2
    omega = quat.angular_velocity_body(t / 1e9, q)
    mid = table[["gyro_body_x", "gyro_body_y", "gyro_body_z"]].to_numpy()
    assert np.abs(omega - (mid[1:] + mid[:-1]) / 2).max() < 2e-3


# --- consistency of the streams with the truth ------------------------------------------------


def test_gyro_is_truth_rate_plus_bias_plus_noise(arcore) -> None:
    dump, truth = arcore
    table = load_truth_table(dump)
    t, gyro = _rows(dump / "gyro.txt", 4)
    residual = gyro - truth.gyro_bias - _truth_vec(table, truth, t, "gyro_body_")
    _assert_noise_like(residual, truth.gyro_noise)


def test_acce_is_specific_force_in_sensor_frame_plus_bias_plus_noise(arcore) -> None:
    dump, truth = arcore
    table = load_truth_table(dump)
    f_w = table[["acc_x", "acc_y", "acc_z"]].to_numpy() + np.array([0.0, 0.0, STANDARD_GRAVITY])
    q = table[["q_w", "q_x", "q_y", "q_z"]].to_numpy()
    f_s = quat.rotate(quat.conjugate(q), f_w)
    t, acce = _rows(dump / "acce.txt", 4)
    grid = (table["t_ns"].to_numpy() - truth.t0_ns).astype(float)
    expected = np.column_stack(
        [np.interp((t - truth.t0_ns).astype(float), grid, f_s[:, i]) for i in range(3)]
    )
    _assert_noise_like(acce - truth.acce_bias - expected, truth.acce_noise)


def test_acce_at_rest_averages_to_gravity_reading_plus_bias(arcore) -> None:
    dump, truth = arcore
    table = load_truth_table(dump)
    t, acce = _rows(dump / "acce.txt", 4)
    rest = t < truth.t0_ns + (truth.static_s - 0.5) * 1e9
    q_rest = _truth_q(table, truth, t[rest])
    assert quat.angle_deg(q_rest, q_rest[:1]).max() < STILL_DEG  # really still
    up_s = quat.rotate(quat.conjugate(q_rest[0]), np.array([0.0, 0.0, 1.0]))
    mean = acce[rest].mean(axis=0)
    tolerance = MEAN_SIGMAS * truth.acce_noise / math.sqrt(rest.sum())
    assert np.all(np.abs(mean - STANDARD_GRAVITY * up_s - truth.acce_bias) < tolerance)
    assert np.dot(mean, up_s) == pytest.approx(STANDARD_GRAVITY, abs=0.2)  # +g on the up axis


def test_sensor_poses_are_truth_in_pose_world_on_the_camera_clock(arcore) -> None:
    dump, truth = arcore
    table = load_truth_table(dump)
    t_imu, p_a, q_as = _sensor_poses(dump, truth)
    q_aw = np.array(truth.q_aw_wxyz)
    q_ws = quat.multiply(quat.conjugate(q_aw), q_as)
    error = quat.angle_deg(q_ws, _truth_q(table, truth, t_imu))
    rms = np.sqrt(np.mean(error**2))
    assert rms < POSE_ANGLE_RMS_DEG
    # reading the stamps as IMU time must be visibly wrong: the offset is really there
    t_unshifted = np.minimum(t_imu + truth.time_offset_ns, truth.t_end_ns)
    wrong = quat.angle_deg(q_ws, _truth_q(table, truth, t_unshifted))
    assert np.sqrt(np.mean(wrong**2)) > OFFSET_SIGN_FACTOR * rms
    p_w = quat.rotate(quat.conjugate(q_aw), p_a - truth.o_a)
    _assert_noise_like(p_w - _truth_vec(table, truth, t_imu, "pos_"), truth.pose_pos_noise)


def test_camera_and_display_poses_are_fixed_rotations_of_the_sensor_pose(arcore) -> None:
    dump, truth = arcore
    _, p_s, q_s = _sensor_poses(dump, truth)
    for name, q_fixed in [
        ("pose.txt", truth.q_sc_wxyz),
        ("display_oriented_pose.txt", truth.q_sd_wxyz),
    ]:
        _, p, q = _sensor_poses(dump, truth, name)
        assert np.abs(p - p_s).max() <= ROUNDING * 1.01
        assert quat.angle_deg(q, quat.multiply(q_s, np.array(q_fixed))).max() < FRAME_ANGLE_DEG
    assert quat.angle_deg(np.array(truth.q_sc_wxyz), quat.IDENTITY) == pytest.approx(90.0)


def test_pose_angular_velocity_matches_truth_body_rate(arcore) -> None:
    dump, truth = arcore
    table = load_truth_table(dump)
    t_imu, _, q_as = _sensor_poses(dump, truth)
    t_s = t_imu / 1e9
    dt = np.diff(t_s)
    ok = dt < 1.5 / truth.pose_hz  # not across the tracking gap
    mid = ((t_imu[1:] + t_imu[:-1]) // 2)[ok]
    expected_noise = math.sqrt(2) * math.radians(truth.pose_ori_noise_deg) * truth.pose_hz
    omega_b = _truth_vec(table, truth, mid, "gyro_body_")
    body = quat.angular_velocity_body(t_s, q_as)[ok]
    _assert_noise_like(body - omega_b, expected_noise)
    # in W, via q_AW: the world-frame rate of the converted poses is the truth rate rotated to W
    q_ws = quat.multiply(quat.conjugate(np.array(truth.q_aw_wxyz)), q_as)
    world = quat.angular_velocity_world(t_s, q_ws)[ok]
    omega_w = quat.rotate(_truth_q(table, truth, mid), omega_b)
    _assert_noise_like(world - omega_w, expected_noise)


def test_clock_offset_is_recoverable_from_angular_speed(arcore) -> None:
    """Correlate pose angular speed with gyro angular speed over candidate lags."""
    dump, truth = arcore
    t_pose, _, q_as = _sensor_poses(dump, truth)
    t_pose = t_pose + truth.time_offset_ns  # back on the pose clock: estimate without truth
    dt = np.diff(t_pose) / 1e9
    ok = dt < 1.5 / truth.pose_hz
    pose_speed = np.linalg.norm(quat.angular_velocity_body(t_pose / 1e9, q_as), axis=1)[ok]
    t_g, gyro = _rows(dump / "gyro.txt", 4)
    t_g, first = np.unique(t_g, return_index=True)
    gyro = gyro[first]
    rel = (t_g - t_g[0]) / 1e9
    cumulative = np.vstack(
        [np.zeros(3), np.cumsum((gyro[1:] + gyro[:-1]) / 2 * np.diff(rel)[:, None], axis=0)]
    )
    lags = np.arange(-OFFSET_SEARCH_MS, OFFSET_SEARCH_MS + 1) * 1e-3
    a = (t_pose[:-1][ok] - t_g[0]) / 1e9 - lags[:, None]
    b = (t_pose[1:][ok] - t_g[0]) / 1e9 - lags[:, None]
    mean_rate = (
        np.stack(
            [
                (np.interp(b, rel, cumulative[:, i]) - np.interp(a, rel, cumulative[:, i]))
                for i in range(3)
            ],
            axis=-1,
        )
        / (b - a)[..., None]
    )
    gyro_speed = np.linalg.norm(mean_rate, axis=-1)
    x = gyro_speed - gyro_speed.mean(axis=1, keepdims=True)
    y = pose_speed - pose_speed.mean()
    corr = (x @ y) / np.linalg.norm(x, axis=1) / np.linalg.norm(y)
    best_ms = lags[np.argmax(corr)] * 1e3
    assert best_ms == pytest.approx(truth.time_offset_ns / 1e6, abs=OFFSET_RECOVERY_MS)


def test_y_up_to_z_up_conversion_gives_a_z_up_world(arcore) -> None:
    """(x, y, z) -> (x, -z, y) with q_x(+90 deg) * q: flat walk, acce averages to +g along Z."""
    dump, truth = arcore
    t_imu, p_a, q_as = _sensor_poses(dump, truth)
    p_z = np.column_stack([p_a[:, 0], -p_a[:, 2], p_a[:, 1]])
    q_z = quat.multiply(quat.from_axis_angle([1.0, 0.0, 0.0], math.pi / 2), q_as)
    walking = _walking(truth, t_imu)
    assert np.ptp(p_z[walking, 2]) < FLAT_WALK_M
    assert np.ptp(p_z[walking, :2], axis=0).max() > 10 * FLAT_WALK_M
    t_a, acce = _rows(dump / "acce.txt", 4)
    order = np.argsort(t_a, kind="stable")
    nearest = order[np.clip(np.searchsorted(t_a[order], t_imu), 0, len(t_a) - 1)]
    mean = quat.rotate(q_z, acce[nearest] - truth.acce_bias)[walking].mean(axis=0)
    assert np.allclose(mean, [0.0, 0.0, STANDARD_GRAVITY], atol=UP_TOLERANCE), mean


def test_game_rotation_vector_is_drifting_yaw_times_truth(arcore) -> None:
    dump, truth = arcore
    table = load_truth_table(dump)
    t, v = _rows(dump / "orientation.txt", 5)
    q_g = quat.xyzw_to_wxyz(v)
    yaw_q = quat.multiply(q_g, quat.conjugate(_truth_q(table, truth, t)))
    tolerance_deg = GRV_MAX_SIGMAS * truth.game_rv_noise_deg
    assert _tilt_deg(yaw_q).max() < tolerance_deg  # a pure yaw about Z
    tau = (t - truth.t0_ns) / 1e9
    expected = truth.game_rv_yaw0_deg + truth.game_rv_drift_deg_per_min * tau / 60
    diff = (np.degrees(np.arctan2(yaw_q[:, 3], yaw_q[:, 0]) * 2) - expected + 180) % 360 - 180
    assert np.abs(diff).max() < tolerance_deg


def test_tracking_gap_has_no_pose_rows(arcore) -> None:
    dump, truth = arcore
    ((start, end),) = truth.pose_gaps_ns
    assert end - start == round(GAP_S * 1e9)
    for name in JUNK_SOURCES:
        t_imu, _, _ = _sensor_poses(dump, truth, name)
        assert not np.any((t_imu >= start) & (t_imu < end)), name
        assert np.any((t_imu >= start - 1e9) & (t_imu < start))
        assert np.any((t_imu >= end) & (t_imu < end + 1e9))
        assert truth.file_rows[name].dropped == pytest.approx(GAP_S * truth.pose_hz, abs=1)


# --- tango and options ------------------------------------------------------------------------


def test_tango_pose_is_the_device_frame_at_200_hz(tango) -> None:
    dump, truth = tango
    table = load_truth_table(dump)
    assert truth.pose_hz == TANGO_POSE_HZ and truth.file_rows["pose.txt"].junk == 0
    assert {len(r) for r in _lines(dump / "pose.txt")} == {8}
    t_imu, _, q_ad = _sensor_poses(dump, truth, "pose.txt")
    mean_period = (t_imu[-1] - t_imu[0]) / (len(t_imu) - 1)
    assert mean_period == pytest.approx(1e9 / TANGO_POSE_HZ, rel=PERIOD_REL)
    q_as = quat.multiply(q_ad, quat.conjugate(np.array(truth.q_sc_wxyz)))
    q_ws = quat.multiply(quat.conjugate(np.array(truth.q_aw_wxyz)), q_as)
    error = quat.angle_deg(q_ws, _truth_q(table, truth, t_imu))
    assert np.sqrt(np.mean(error**2)) < POSE_ANGLE_RMS_DEG
    t, v = _rows(dump / "rv.txt", 5)
    yaw_q = quat.multiply(quat.xyzw_to_wxyz(v), quat.conjugate(_truth_q(table, truth, t)))
    yaw = np.degrees(np.arctan2(yaw_q[:, 3], yaw_q[:, 0]) * 2)
    tolerance_deg = GRV_MAX_SIGMAS * truth.game_rv_noise_deg
    assert _tilt_deg(yaw_q).max() < tolerance_deg
    assert np.abs((yaw - truth.rv_yaw_deg + 180) % 360 - 180).max() < tolerance_deg


def test_junk_rows_can_be_switched_off(tmp_path: Path) -> None:
    truth = simulate(tmp_path / "d", minutes=0.25, junk_rows=False, pose_hz=60.0)
    for name in JUNK_SOURCES:
        assert {len(r) for r in _lines(tmp_path / "d" / name)} == {8}
        assert truth.file_rows[name].junk == 0
    assert truth.file_rows["pose.txt"].rows == pytest.approx(60.0 * 15, rel=0.05)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"layout": "ronin"},
        {"minutes": 0.0},
        {"minutes": float("nan")},
        {"imu_hz": 0.0},
        {"pose_hz": -30.0},
        {"gap_s": -1.0},
        {"gap_s": 20.0, "minutes": 0.5},
        {"seed": -1},
    ],
)
def test_bad_parameters_raise_usage_error(tmp_path: Path, kwargs: dict) -> None:
    with pytest.raises(UsageError):
        simulate(tmp_path / "d", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_existing_output_is_refused_but_an_empty_folder_is_used(tmp_path: Path) -> None:
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("precious")
    with pytest.raises(UsageError):
        simulate(busy, minutes=0.25)
    assert [p.name for p in busy.iterdir()] == ["keep.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    simulate(empty, minutes=0.25)
    assert (empty / "gyro.txt").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy", "empty"]  # no partial left
