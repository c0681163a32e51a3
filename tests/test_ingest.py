"""Ingest input rules, each on a crafted file, plus the shared real recordings."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from collector.app.ingest import ingest, read_dump
from collector.cli import app
from collector.core.errors import IngestError, UsageError
from collector.io.inputs.clean import QUATERNION_NORM_TOLERANCE
from collector.model.recording import load_recording
from tests.conftest import (
    HEADER,
    REAL_MS,
    REAL_NS,
    imu_rows,
    make_dump,
    pose_rows,
    real_recording,
    tree_digest,
    write_rows,
)

runner = CliRunner()

#: Rebuilt sub-millisecond stamps stay within this of the true sample times (1 tick + jitter).
REBUILT_STAMP_TOLERANCE_MS = 1.5


def stream_info(dump: Path, name: str):
    return read_dump(dump).manifest.streams[name]


# --- comments, blank lines, column counts -------------------------------------------------


def test_comment_and_blank_lines_are_skipped(tmp_path: Path) -> None:
    rows = imu_rows(10)
    text = HEADER + "# another comment\n\n"
    text += "".join(
        " ".join(map(str, r)) + "\n" + ("\n" if i == 3 else "") for i, r in enumerate(rows)
    )
    text += "# trailing comment\n"
    dump = make_dump(tmp_path / "d", acce=text)
    info = stream_info(dump, "acce")
    assert info.rows == 10
    assert info.dropped == {}


def test_rows_with_wrong_value_count_are_dropped_and_counted(tmp_path: Path) -> None:
    rows = imu_rows(20)
    rows[5] = rows[5][:3]  # 2 values
    rows[9] = [*rows[9], 1.0]  # 4 values
    dump = make_dump(tmp_path / "d", gyro=rows)
    info = stream_info(dump, "gyro")
    assert info.rows == 18
    assert info.dropped == {"wrong_column_count": 2}


def test_pose_keeps_exactly_the_eight_value_rows(tmp_path: Path) -> None:
    poses = pose_rows(40)
    junk = imu_rows(60)
    mixed: list[list] = []
    for i, p in enumerate(poses):
        mixed.append(p)
        mixed.extend(junk[i * 3 // 2 : (i + 1) * 3 // 2])  # ~1.5 junk rows per pose row
    dump = make_dump(tmp_path / "d", pose=mixed)
    rec = read_dump(dump)
    info = rec.manifest.streams["pose"]
    n_junk = len(mixed) - len(poses)
    assert info.rows == len(poses)
    assert info.dropped == {"wrong_column_count": n_junk}
    kept = rec.streams["pose"]
    np.testing.assert_array_equal(kept.t_ns, [p[0] for p in poses])
    np.testing.assert_allclose(kept.values[:, :3], [p[1:4] for p in poses], atol=1e-6)


def test_values_that_are_not_numbers_are_dropped_as_unparseable(tmp_path: Path) -> None:
    rows = imu_rows(12)
    rows[4] = [rows[4][0], "abc", 1.0, 2.0]
    dump = make_dump(tmp_path / "d", acce=rows)
    info = stream_info(dump, "acce")
    assert info.rows == 11
    assert info.dropped == {"unparseable": 1}


# --- quaternions -----------------------------------------------------------------------------


def _rv_rows(n: int, extra: bool) -> tuple[list[list], np.ndarray]:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)  # x y z w
    rows = [
        [1_000_000_000_000 + i * 5_000_000, *map(float, q[i]), *([2.0] if extra else [])]
        for i in range(n)
    ]
    return rows, q


@pytest.mark.parametrize("extra", [False, True], ids=["4-values", "5-values-with-accuracy"])
def test_rotation_vectors_are_reordered_to_wxyz(tmp_path: Path, extra: bool) -> None:
    rows, q_xyzw = _rv_rows(20, extra)
    rec = read_dump(make_dump(tmp_path / "d", orientation=rows))
    got = rec.streams["game_rv"].values
    assert rec.streams["game_rv"].columns == ("w", "x", "y", "z")
    np.testing.assert_allclose(got[:, 0], q_xyzw[:, 3], atol=2e-6)
    np.testing.assert_allclose(got[:, 1:], q_xyzw[:, :3], atol=2e-6)


def test_quaternion_rows_far_from_unit_norm_are_dropped_the_rest_normalised(tmp_path: Path) -> None:
    rows, _ = _rv_rows(20, False)
    rows[3][1:5] = [0.5, 0.5, 0.5, 0.9]  # norm 1.17
    rows[7][1:5] = [v * (1 + QUATERNION_NORM_TOLERANCE / 2) for v in rows[7][1:5]]  # slightly off
    rec = read_dump(make_dump(tmp_path / "d", orientation=rows))
    assert rec.manifest.streams["game_rv"].dropped == {"bad_norm": 1}
    np.testing.assert_allclose(
        np.linalg.norm(rec.streams["game_rv"].values, axis=1), 1.0, atol=1e-12
    )


# --- bad rows, truncation, duplicates, order --------------------------------------------------


def test_non_finite_rows_are_dropped_and_counted(tmp_path: Path) -> None:
    rows = imu_rows(15)
    rows[2][1] = "nan"
    rows[6][3] = "inf"
    rows[8][2] = "-Infinity"
    info = stream_info(make_dump(tmp_path / "d", acce=rows), "acce")
    assert info.rows == 12
    assert info.dropped == {"non_finite": 3}


def test_values_no_phone_produces_are_dropped_as_implausible(tmp_path: Path) -> None:
    """Limits leave a wide margin over Android's ranges (16 g, 35 rad/s): a real extreme stays,
    a corrupt sample goes, counted apart from NaN/inf and named in one warning per file."""
    acce, gyro, magnet, pose = imu_rows(15), imu_rows(15), imu_rows(15), pose_rows(30)
    acce[3][1], acce[5][2], acce[7][3], acce[9][1] = "1.7e308", "-2000.5", "157.0", "nan"
    gyro[4][1], gyro[6][2] = "1e10", "-35.0"
    magnet[2][3], magnet[8][1] = "2e4", "-900.0"
    pose[10][1], pose[12][3] = "1e300", "-9e4"  # position x; z at 90 km is still a position
    dump = make_dump(tmp_path / "d", acce=acce, gyro=gyro, magnet=magnet, android_sensor_pose=pose)
    before = tree_digest(dump)
    rec = read_dump(dump)
    manifest = rec.manifest
    expected = {"acce": (12, 2, 1), "gyro": (14, 1, 0), "magnet": (14, 1, 0)}
    expected["pose_sensor"] = (29, 1, 0)
    for name, (rows, implausible, non_finite) in expected.items():
        info = manifest.streams[name]
        assert (info.rows, info.dropped.get("implausible"), info.dropped.get("non_finite", 0)) == (
            rows,
            implausible,
            non_finite,
        ), name
    assert np.abs(rec.streams["acce"].values).max() == pytest.approx(157.0)
    assert np.abs(rec.streams["pose_sensor"].values[:, :3]).max() == pytest.approx(9e4)
    wild = [w for w in manifest.warnings if "implausible" in w]
    assert wild == [
        "acce.txt: 2 rows with a value no phone produces (|value| over 2000 m/s^2) dropped as "
        "implausible; check the recorder",
        "gyro.txt: 1 row with a value no phone produces (|value| over 100 rad/s) dropped as "
        "implausible; check the recorder",
        "magnet.txt: 1 row with a value no phone produces (|value| over 10000 uT) dropped as "
        "implausible; check the recorder",
        "android_sensor_pose.txt: 1 row with a position no phone produces (|position| over "
        "100000 m) dropped as implausible; check the recorder",
    ]
    assert tree_digest(dump) == before


def test_truncated_last_line_is_dropped_and_counted(tmp_path: Path) -> None:
    rows = imu_rows(10)
    text = HEADER + "".join(" ".join(map(str, r)) + "\n" for r in rows)
    text += f"{rows[-1][0] + 2_000_000} 0.12345"  # the app died mid-line
    info = stream_info(make_dump(tmp_path / "d", acce=text), "acce")
    assert info.rows == 10
    assert info.dropped == {"truncated_line": 1}


def test_last_line_cut_inside_a_number_is_truncated(tmp_path: Path) -> None:
    rows = imu_rows(10)
    text = HEADER + "".join(
        " ".join(f"{v:.6f}" if isinstance(v, float) else str(v) for v in r) + "\n" for r in rows
    )
    text += f"{rows[-1][0] + 2_000_000} 0.123456 0.654321 1.2"  # right count, last value cut
    info = stream_info(make_dump(tmp_path / "d", acce=text), "acce")
    assert info.rows == 10
    assert info.dropped == {"truncated_line": 1}


def test_complete_last_line_without_newline_is_kept(tmp_path: Path) -> None:
    rows = imu_rows(10)
    text = HEADER + "\n".join(
        " ".join(f"{v:.6f}" if isinstance(v, float) else str(v) for v in r) for r in rows
    )
    info = stream_info(make_dump(tmp_path / "d", acce=text), "acce")
    assert info.rows == 10
    assert info.dropped == {}


def test_exact_duplicate_rows_are_dropped_and_counted(tmp_path: Path) -> None:
    rows = imu_rows(20)
    rows.insert(5, list(rows[4]))
    rows.insert(12, list(rows[11]))
    rows.insert(13, list(rows[11]))
    info = stream_info(make_dump(tmp_path / "d", gyro=rows), "gyro")
    assert info.rows == 20
    assert info.dropped == {"duplicate": 3}


def test_out_of_order_rows_are_stably_sorted_and_counted(tmp_path: Path) -> None:
    rows = imu_rows(20)
    rows[6], rows[7] = rows[7], rows[6]
    rows[15], rows[16] = rows[16], rows[15]
    rec = read_dump(make_dump(tmp_path / "d", acce=rows))
    assert rec.manifest.streams["acce"].reordered == 2
    expected = sorted(rows, key=lambda r: r[0])
    np.testing.assert_array_equal(rec.streams["acce"].t_ns, [r[0] for r in expected])
    np.testing.assert_allclose(rec.streams["acce"].values, [r[1:] for r in expected], atol=1e-6)


def test_repeated_stamp_on_a_fine_clock_keeps_the_first(tmp_path: Path) -> None:
    rows = imu_rows(500)
    rows.insert(10, [rows[9][0], 9.0, 9.0, 9.0])  # same ns stamp, other values
    rec = read_dump(make_dump(tmp_path / "d", gyro=rows))
    info = rec.manifest.streams["gyro"]
    assert info.rows == 500
    assert info.dropped == {"duplicate_timestamp": 1}
    assert not info.coarse_clock
    assert 9.0 not in rec.streams["gyro"].values


def _epoch_ms_rows(n: int, hz: float, seed: int = 0) -> tuple[list[list], np.ndarray]:
    """Samples at ``hz`` with small jitter, stamped on an epoch-millisecond clock."""
    rng = np.random.default_rng(seed)
    t_true = 1_724_943_314_324.0 + np.arange(n) * 1000.0 / hz + rng.normal(0, 0.05, n)
    vals = rng.normal(size=(n, 3))
    return [[int(np.floor(t)), *map(float, vals[i])] for i, t in enumerate(t_true)], t_true


def test_coarse_clock_keeps_every_sample_and_rebuilds_stamps(tmp_path: Path) -> None:
    rows, t_true_ms = _epoch_ms_rows(2000, 1250.0)
    n_repeats = sum(rows[i][0] == rows[i - 1][0] for i in range(1, len(rows)))
    assert n_repeats > 100  # epoch ms at 1250 Hz: many stamps carry two samples
    acce_rows, _ = _epoch_ms_rows(2000, 1250.0, seed=1)
    pose = [[1_724_943_314_324 + 33 * i, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] for i in range(60)]
    rec = read_dump(make_dump(tmp_path / "d", gyro=rows, acce=acce_rows, android_sensor_pose=pose))
    info = rec.manifest.streams["gyro"]
    assert info.time_unit == "ms"
    assert info.rows == 2000 and info.dropped == {}
    assert info.coarse_clock
    assert info.clock_resolution_ns == 1_000_000
    assert info.timestamps_reconstructed == n_repeats
    t = rec.streams["gyro"].t_ns
    assert np.all(np.diff(t) > 0)
    # Rebuilt stamps stay within one clock tick (plus the jitter) of the true sample times.
    err_ms = (t - t[0]) / 1e6 - (t_true_ms - t_true_ms[0])
    assert np.max(np.abs(err_ms - np.median(err_ms))) < REBUILT_STAMP_TOLERANCE_MS
    assert any("reconstructed" in w for w in rec.manifest.warnings)


# --- timestamp units -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("unit", "scale", "t0"),
    [
        ("ns", 1, 1_000_000_000_000),  # boot clock in ns, as small as epoch ms in magnitude
        ("us", 1_000, 5_000_000_000),
        ("ms", 1_000_000, 1_724_943_314_324),
        ("s", 1_000_000_000, 1_724_943_314),
    ],
)
def test_time_unit_comes_from_the_sampling_interval(
    tmp_path: Path, unit: str, scale: int, t0: int
) -> None:
    n = 400
    period_ns = 5_000_000  # 200 Hz
    t_ns = np.arange(n) * period_ns
    if unit == "s":
        stamps = [f"{t0 + t / 1e9:.6f}" for t in t_ns]
    else:
        stamps = [str(t0 + t // scale) for t in t_ns]
    rows = [[s, 0.1, 0.2, 9.8] for s in stamps]
    rec = read_dump(make_dump(tmp_path / "d", acce=rows, gyro=rows))
    info = rec.manifest.streams["acce"]
    assert info.time_unit == unit
    assert info.rate_hz == pytest.approx(200.0, rel=1e-3)
    assert rec.streams["acce"].t_ns[0] == t0 * scale


def test_real_recordings_time_units() -> None:
    assert stream_info(real_recording(REAL_NS), "acce").time_unit == "ns"
    assert stream_info(real_recording(REAL_MS), "acce").time_unit == "ms"


# --- absent streams and bad input ------------------------------------------------------------


@pytest.mark.parametrize("content", ["", HEADER], ids=["empty", "header-only"])
def test_header_only_or_empty_file_means_absent(tmp_path: Path, content: str) -> None:
    rec = read_dump(make_dump(tmp_path / "d", magnet=content))
    assert "magnet" in rec.manifest.absent_streams
    assert "magnet" not in rec.streams
    assert any("magnet.txt" in w for w in rec.manifest.warnings)


def _cli(args: list[str]):
    return runner.invoke(app, args)


def _assert_one_line_error(result, *needles: str) -> None:
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for needle in needles:
        assert needle in lines[0]


def test_missing_required_stream_is_bad_input(tmp_path: Path) -> None:
    dump = make_dump(tmp_path / "d")
    (dump / "gyro.txt").unlink()
    before = tree_digest(dump)
    result = _cli(["ingest", str(dump), "-o", str(tmp_path / "out"), "--layout", "arcore-android"])
    _assert_one_line_error(result, "gyro.txt", "missing")
    assert tree_digest(dump) == before
    assert not (tmp_path / "out").exists()


def test_required_stream_without_rows_is_bad_input(tmp_path: Path) -> None:
    dump = make_dump(tmp_path / "d", acce=HEADER)
    _assert_one_line_error(_cli(["ingest", str(dump), "-o", str(tmp_path / "o")]), "acce.txt")


def test_empty_folder_is_bad_input(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    _assert_one_line_error(
        _cli(["ingest", str(tmp_path / "empty"), "-o", str(tmp_path / "o")]), "empty"
    )


def test_path_that_is_not_a_folder_is_bad_input(tmp_path: Path) -> None:
    f = tmp_path / "acce.txt"
    f.write_text(HEADER)
    _assert_one_line_error(_cli(["ingest", str(f), "-o", str(tmp_path / "o")]), "not a folder")


def test_unrecognised_layout_lists_what_is_registered(tmp_path: Path) -> None:
    d = tmp_path / "d"
    d.mkdir()
    (d / "notes.txt").write_text("hello\n")
    _assert_one_line_error(_cli(["ingest", str(d), "-o", str(tmp_path / "o")]), "arcore-android")
    _assert_one_line_error(
        _cli(["ingest", str(d), "-o", str(tmp_path / "o"), "--layout", "nope"]), "unknown layout"
    )


def test_existing_output_is_refused_without_force(tmp_path: Path) -> None:
    dump = make_dump(tmp_path / "d")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    _assert_one_line_error(_cli(["ingest", str(dump), "-o", str(out)]), "--force")
    assert (out / "keep.txt").read_text() == "mine"
    with pytest.raises(UsageError):
        ingest(dump, out)
    # --force replaces only what collector wrote: not this folder, but an earlier ingest
    _assert_one_line_error(
        _cli(["ingest", str(dump), "-o", str(out), "--force"]), "not written by collector"
    )
    assert (out / "keep.txt").read_text() == "mine"
    ours = tmp_path / "ours"
    assert _cli(["ingest", str(dump), "-o", str(ours)]).exit_code == 0
    (ours / "extra.txt").write_text("left by an earlier run")
    result = _cli(["ingest", str(dump), "-o", str(ours), "--force"])
    assert result.exit_code == 0, result.output
    assert not (ours / "extra.txt").exists()
    assert (ours / "manifest.json").is_file()


def test_failed_ingest_leaves_no_partial_output(tmp_path: Path) -> None:
    dump = make_dump(tmp_path / "d", acce=HEADER)
    with pytest.raises(IngestError):
        ingest(dump, tmp_path / "out")
    assert list(tmp_path.iterdir()) == [dump]


def test_bad_input_from_a_real_process_has_no_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "collector.cli",
            "ingest",
            str(tmp_path / "missing"),
            "-o",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "missing" in proc.stderr


# --- the written recording -------------------------------------------------------------------


def test_written_recording_round_trips(tmp_path: Path) -> None:
    dump = make_dump(tmp_path / "d", orientation=_rv_rows(40, True)[0])
    mem = read_dump(dump)
    out = tmp_path / "rec"
    ingest(dump, out)
    disk = load_recording(out)
    assert disk.manifest == mem.manifest
    for name, stream in mem.streams.items():
        table = pq.read_table(out / f"{name}.parquet")
        assert table.schema.field("t_ns").type == "int64"
        assert all(table.schema.field(c).type == "double" for c in stream.columns)
        np.testing.assert_array_equal(disk.streams[name].t_ns, stream.t_ns)
        np.testing.assert_array_equal(disk.streams[name].values, stream.values)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["layout"] == "arcore-android"
    assert set(manifest["streams"]) == {"acce", "gyro", "game_rv", "pose_sensor"}


# --- the shared real recordings --------------------------------------------------------------


def _independent_counts(path: Path) -> tuple[int, int]:
    """(8-value rows, other data rows) of a pose file, counted with plain Python."""
    widths = [
        len(ln.split())
        for ln in path.read_text().splitlines()
        if ln.strip() and not ln.startswith("#")
    ]
    return sum(w == 8 for w in widths), sum(w != 8 for w in widths)


@pytest.mark.parametrize("name", [REAL_NS, REAL_MS])
def test_real_recordings_ingest(tmp_path: Path, name: str) -> None:
    dump = real_recording(name)
    before = tree_digest(dump)
    result = _cli(["ingest", str(dump), "-o", str(tmp_path / "rec")])
    assert result.exit_code == 0, result.output
    assert tree_digest(dump) == before
    manifest = load_recording(tmp_path / "rec").manifest
    assert manifest.layout == "arcore-android" and manifest.layout_detected
    for stream, file in [
        ("pose", "pose.txt"),
        ("pose_sensor", "android_sensor_pose.txt"),
        ("pose_display", "display_oriented_pose.txt"),
    ]:
        good, junk = _independent_counts(dump / file)
        info = manifest.streams[stream]
        assert info.rows == good
        assert info.dropped == {"wrong_column_count": junk}
    unit = "ns" if name == REAL_NS else "ms"
    assert {i.time_unit for i in manifest.streams.values()} == {unit}
    assert "step.txt" in manifest.ignored_files


# --- layouts ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("files", "layout", "streams"),
    [
        (
            {"android_sensor_pose": pose_rows(30), "pose": pose_rows(30)},
            "arcore-android",
            {"acce", "gyro", "pose", "pose_sensor"},
        ),
        ({"pose": pose_rows(30), "game_rv": pose_rows(30)}, "tango", None),
        ({"gyro_uncalib": imu_rows(500)}, "ronin-android", {"acce", "gyro", "gyro_uncalib"}),
    ],
    ids=["arcore-android", "tango", "ronin-android"],
)
def test_layout_is_detected_from_the_files(
    tmp_path: Path, files: dict, layout: str, streams: set[str] | None
) -> None:
    folder = tmp_path / "d"
    folder.mkdir()
    for name, rows in {"acce": imu_rows(500), "gyro": imu_rows(500), **files}.items():
        write_rows(folder / f"{name}.txt", rows)
    rec = read_dump(folder)
    assert rec.manifest.layout == layout
    if streams is not None:
        assert set(rec.streams) == streams
    forced = read_dump(folder, layout="ronin-android")
    assert forced.manifest.layout == "ronin-android" and not forced.manifest.layout_detected


def test_corrupted_bytes_are_unparseable_rows_not_a_crash(tmp_path: Path) -> None:
    rows = imu_rows(40)
    text = bytearray((HEADER + "".join(" ".join(map(str, r)) + "\n" for r in rows)).encode())
    line_starts = [i + 1 for i, b in enumerate(text) if b == 10][:-1]
    for k in (3, 17, 29):  # one corrupted byte inside each of three rows
        text[line_starts[k] + 20] = 0xE9
    text[line_starts[10] + 5] = 0x00
    dump = make_dump(tmp_path / "d", acce=bytes(text).decode("latin-1"))
    info = stream_info(dump, "acce")
    assert info.rows == 36
    assert info.dropped == {"unparseable": 4}


def test_timestamps_beyond_int64_nanoseconds_are_dropped(tmp_path: Path) -> None:
    rows = imu_rows(200)
    rows[50][0] = 9_000_000_000_000_000_000  # cannot be ns of any clock we know, nor fit int64 ns
    info = stream_info(make_dump(tmp_path / "d", gyro=rows), "gyro")
    assert info.rows == 199
    assert info.dropped == {"bad_timestamp": 1}


def test_the_most_negative_int64_stamp_is_dropped(tmp_path: Path) -> None:
    """Its absolute value overflows int64 (it stays negative): judged by range, not np.abs."""
    rows = imu_rows(200)
    rows[50][0] = int(np.iinfo(np.int64).min)
    info = stream_info(make_dump(tmp_path / "d", gyro=rows), "gyro")
    assert info.rows == 199
    assert info.dropped == {"bad_timestamp": 1}


def test_exact_median_is_numpys_median_to_the_bit():
    """The one-partition median the stamps' statistics use equals np.median exactly: floats,
    ties, huge integers, odd and even lengths."""
    from collector.core.timing import exact_median

    rng = np.random.default_rng(11)
    for trial in range(400):
        n = int(rng.integers(1, 3000))
        kind = trial % 4
        x = (
            rng.normal(size=n)
            if kind == 0
            else rng.integers(0, 5, n).astype(float)
            if kind == 1
            else rng.integers(-(10**17), 10**17, n)
            if kind == 2
            else np.diff(np.cumsum(rng.integers(1_900_000, 2_100_000, n + 1)))
        )
        assert exact_median(x) == float(np.median(x)), (trial, n)


def test_exact_median_in_place_is_the_same_median():
    from collector.core.timing import exact_median

    rng = np.random.default_rng(12)
    for n in (1, 2, 3, 1000, 1001):
        x = rng.normal(size=n)
        assert exact_median(x.copy(), overwrite=True) == exact_median(x) == float(np.median(x))


def test_the_clock_tick_from_a_head_and_remainders_is_the_whole_gcd():
    """The common divisor of the steps equals np.gcd.reduce for a fine clock, a microsecond
    clock in ns, epoch milliseconds, and a tick that only the tail's steps break."""
    from collector.core.timing import _common_divisor

    rng = np.random.default_rng(13)
    base = rng.integers(1_900_000, 2_100_000, 20_000)
    cases = [base, base // 1000 * 1000, base // 1_000_000 * 1_000_000 + 1_000_000]
    late = base // 1000 * 1000
    late[-1] += 500  # the head says 1 us, the last step says 500 ns
    cases += [late, np.array([7]), np.array([6, 9]), (base // 1000 * 1000)[:100]]
    for steps in cases:
        assert _common_divisor(steps) == int(np.gcd.reduce(steps))
    assert _common_divisor(late) == 500


def test_cleaning_in_order_stamps_takes_the_short_way_to_the_same_result():
    """Stamps in order with no repeats: no reordering index, and every figure as the full
    cleaning gives it for the same stamps with one repeat added (and dropped)."""
    from collector.core.timing import clean_times, timing_stats

    rng = np.random.default_rng(14)
    for unit in (1, 1000, 1_000_000):
        t = np.cumsum(rng.integers(1_900_000, 2_100_000, 50_000)) // unit * unit
        values = rng.normal(size=(len(t), 3))
        fast = clean_times(t, values, unit)
        assert fast.order is None and fast.steps_ns is not None
        np.testing.assert_array_equal(fast.steps_ns, np.diff(t))
        repeat = np.insert(t, 10, t[10])  # an exact repeat: the full way, then the same rows
        full = clean_times(repeat, np.insert(values, 10, values[10], axis=0), unit)
        assert full.order is not None and full.duplicate == 1
        np.testing.assert_array_equal(full.t_ns, fast.t_ns)
        for field in ("clock_resolution_ns", "coarse_clock", "median_step_ns", "reordered"):
            assert getattr(fast, field) == getattr(full, field), (unit, field)
        assert timing_stats(t, fast.median_step_ns, steps=fast.steps_ns) == timing_stats(t)


@pytest.mark.parametrize(("unit", "period"), [(1, 33_333_333), (1_000_000, 33)])
def test_rows_repeated_at_their_stamp_do_not_make_a_fine_clock_coarse(unit: int, period: int):
    """Every stamp twice with other values: the run-aware interval halves, and the clock (1 ns,
    or 1 ms at 30 Hz) was called coarse and the copies spread in time. The tick against the
    step between distinct stamps says fine: the copies are conflicting duplicates."""
    from collector.core.timing import clean_times

    rng = np.random.default_rng(3)
    t = (1_092_750_236 + np.arange(600) * period + rng.integers(0, 2, 600)) * unit
    doubled = np.repeat(t, 2)
    values = rng.normal(size=(len(doubled), 7))
    cleaned = clean_times(doubled, values, unit)
    assert not cleaned.coarse_clock and cleaned.reconstructed == 0
    assert cleaned.duplicate_timestamp == 600
    np.testing.assert_array_equal(cleaned.t_ns, t)
    assert cleaned.order is not None
    np.testing.assert_array_equal(cleaned.order, np.arange(0, 1200, 2))  # the first of each


def test_a_unit_change_needs_the_median_and_the_mean_step_to_move_together() -> None:
    """Bunched stamps (the median step falls, the mean does not) and long gaps (the mean
    grows, the median does not) are one unit; a stretch in ms among ns is found to the row,
    in file order, also when its rows are interleaved with the others."""
    from collector.core.timing import find_unit_change

    rng = np.random.default_rng(5)
    t = 10**12 + np.cumsum(rng.normal(2e6, 2e4, 6000))
    bunched = t.copy()
    bunched[1000:3000] = np.repeat(t[1000:3000:10], 10) + np.tile(np.arange(10) * 1e3, 200)
    gaps = t + np.repeat(np.arange(6) * 600e9, 1000)  # 10 minutes between stretches of 2 s
    assert find_unit_change(bunched, 500) is None
    assert find_unit_change(gaps, 500) is None
    assert find_unit_change(t[:30], 500) is None
    mixed = t.copy()
    mixed[3500:] //= 1e6
    change = find_unit_change(mixed, 500)
    assert change is not None
    assert (change.row, change.rows, change.unit, change.before_unit) == (3500, 2500, "ms", "ns")
    assert change.stamp == mixed[3500]
    assert change.step == pytest.approx(2, abs=1) and change.before_step == pytest.approx(2e6, 0.02)
    even = t.copy()
    even[3000:] //= 1e6  # half and half: each side's step is its own median
    change = find_unit_change(even, 500)
    assert change is not None and change.row == 3000
    assert change.step == pytest.approx(2, abs=1) and change.before_step == pytest.approx(2e6, 0.02)
    interleaved = t.copy()
    interleaved[1::3] //= 1e6
    change = find_unit_change(interleaved, 500)
    assert change is not None and (change.row, change.unit) == (1, "ms") and change.rows == 2000
