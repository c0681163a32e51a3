"""Writers: one round-trip test class per output format, plus each format's contract."""

from __future__ import annotations

import errno
import json
import shutil
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from collector.app.ingest import read_dump
from collector.app.schemas import registry
from collector.core import blocks
from collector.core.errors import UsageError
from collector.io.formats.base import OutputError, ReadableWriter, get_writer, registered
from collector.io.formats.imunet_csv import CSV_NAME, DECIMALS
from collector.io.formats.parquet import CompiledParquetRow, read_info
from collector.io.formats.ronin.info import RoninInfo, write_info
from collector.io.formats.ronin.loader_view import ronin_loader_view
from collector.io.inputs.base import default_recipe
from collector.model.compiled import CompiledSegment
from collector.model.recording import Recording
from collector.sync.compile import compile_recording
from collector.testing.simulate import simulate
from tests.conftest import mounted_tmpfs
from tests.loaders import ronin_glob_speed

#: The CSV rounds to DECIMALS decimals; reading back is within half a unit of the last one.
CSV_TOLERANCE = 0.5 * 10.0**-DECIMALS * 1.0001
#: Keys RoNIN's loader reads from info.json (FORMATS.md section 3).
RONIN_INFO_KEYS = {
    "imu_init_gyro_bias",
    "imu_acce_bias",
    "imu_acce_scale",
    "start_calibration",
    "gyro_integration_error",
    "grv_ori_error",
    "ekf_ori_error",
    "device",
}
#: Formats that need the ground truth and refuse an IMU-only segment.
TRAJECTORY_FORMATS = frozenset(("tum", "tlio"))
IMUNET_COLUMNS = (
    ["time"]
    + [f"{g}_{a}" for g in ("gyro", "acce", "linacce", "grav", "magnet", "pos") for a in "xyz"]
    + [f"{g}_{a}" for g in ("ori", "rv") for a in "wxyz"]
)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    dump = tmp_path_factory.mktemp("writers") / "walk"
    simulate(dump, minutes=0.75, seed=31, pose_hz=30, time_offset_ms=15.0)
    return read_dump(dump)


@pytest.fixture(scope="module")
def segment(recording: Recording) -> CompiledSegment:
    return compile_recording(recording, default_recipe("arcore-android")).segments[0]


@pytest.fixture(scope="module")
def imu_only(recording: Recording) -> CompiledSegment:
    streams = {k: v for k, v in recording.streams.items() if not k.startswith("pose")}
    rec = replace(recording, streams=streams)
    return compile_recording(rec, default_recipe("arcore-android")).segments[0]


def expected_arrays(seg: CompiledSegment, keys: frozenset[str] | None = None) -> dict:
    arrays = {"t_ns": seg.t_ns, **seg.imu}
    if seg.position is not None:
        arrays["position"] = seg.position
        arrays["orientation"] = seg.orientation
    if keys is not None:
        arrays = {k: v for k, v in arrays.items() if k in keys}
    return arrays


class WriterRoundTrip:
    """Write a compiled segment, read it back with the writer, compare. One subclass per format."""

    writer_name: str
    atol: float = 0.0
    #: Arrays the format holds (None: everything the segment has).
    holds: frozenset[str] | None = None
    #: Arrays the format adds, computed from the others (checked by their own tests).
    derived: frozenset[str] = frozenset()

    @property
    def writer(self) -> ReadableWriter:
        writer = get_writer(self.writer_name)
        assert hasattr(writer, "read")
        return writer  # type: ignore[return-value]

    def prepare(self, seg: CompiledSegment, folder: Path) -> None:
        """Files the format's reader needs beside its own (none by default)."""

    def expected(self, seg: CompiledSegment) -> dict:
        return expected_arrays(seg, self.holds)

    def check(self, seg: CompiledSegment, folder: Path) -> None:
        folder.mkdir()
        self.prepare(seg, folder)
        written = self.writer.write(seg, folder)
        assert written and all(p.is_file() for p in written)
        assert {str(p.relative_to(folder)) for p in written} == set(self.writer.files)
        back = self.writer.read(folder)
        expect = self.expected(seg)
        assert set(back) - self.derived == set(expect)
        np.testing.assert_array_equal(back["t_ns"], seg.t_ns)
        for key, values in expect.items():
            assert back[key].shape == values.shape, key
            np.testing.assert_allclose(back[key], values, atol=self.atol, rtol=0, err_msg=key)

    def test_round_trip(self, segment: CompiledSegment, tmp_path: Path) -> None:
        self.check(segment, tmp_path / "out")

    def test_round_trip_without_ground_truth(
        self, imu_only: CompiledSegment, tmp_path: Path
    ) -> None:
        self.check(imu_only, tmp_path / "out")

    def test_is_registered(self) -> None:
        assert type(self.writer) is registered()[self.writer_name]


class TestRoninHdf5(WriterRoundTrip):
    writer_name = "ronin"

    def prepare(self, seg: CompiledSegment, folder: Path) -> None:
        write_info(seg, folder)  # synced/time is relative to info.json's imu_reference_time


class TestParquet(WriterRoundTrip):
    writer_name = "parquet"
    derived = frozenset(("world_ori", "world_gyro", "world_acce"))


class TestImunetCsv(WriterRoundTrip):
    writer_name = "imunet"
    atol = CSV_TOLERANCE
    holds = frozenset(
        ("t_ns", "gyro", "acce", "linacce", "gravity", "magnet", "game_rv", "position",
         "orientation")
    )  # fmt: skip

    def expected(self, seg: CompiledSegment) -> dict:
        """IMUNet's loader does not calibrate the accelerometer: the CSV holds it calibrated."""
        return {**expected_arrays(seg, self.holds), "acce": seg.acce_calibrated}


class TestTum(WriterRoundTrip):
    writer_name = "tum"
    holds = frozenset(("t_ns", "position", "orientation"))

    def test_round_trip_without_ground_truth(
        self, imu_only: CompiledSegment, tmp_path: Path
    ) -> None:
        with pytest.raises(UsageError, match="no ground-truth poses"):
            self.writer.write(imu_only, tmp_path)
        assert not list(tmp_path.iterdir())


class TestTlio(TestTum):
    """The array holds the grid, the orientation and position exactly (float64); the IMU
    columns, velocity and the reader's contract: tests/test_tlio.py."""

    writer_name = "tlio"


# --- format contracts --------------------------------------------------------------------------


def write_all(seg: CompiledSegment, folder: Path) -> Path:
    folder.mkdir()
    for name in registered():
        if name in TRAJECTORY_FORMATS and seg.position is None:
            continue  # they refuse an IMU-only segment (their own tests)
        get_writer(name).write(seg, folder)
    write_info(seg, folder)
    return folder


def test_hdf5_holds_every_dataset_of_the_contract(segment: CompiledSegment, tmp_path: Path) -> None:
    folder = write_all(segment, tmp_path / "c")
    n = len(segment.t_ns)
    with h5py.File(folder / "data.hdf5", "r") as f:
        for key, width in [
            ("synced/time", None),
            ("synced/gyro_uncalib", 3),
            ("synced/gyro", 3),
            ("synced/acce", 3),
            ("synced/game_rv", 4),
            ("synced/linacce", 3),
            ("synced/magnet", 3),
            ("synced/grav", 3),
            ("synced/gravity", 3),
            ("pose/tango_pos", 3),
            ("pose/tango_ori", 4),
            ("pose/ekf_ori", 4),
        ]:
            assert key in f, key
            assert f[key].shape == ((n,) if width is None else (n, width)), key
            assert f[key].dtype == np.float64
        np.testing.assert_array_equal(f["synced/grav"], f["synced/gravity"])
        assert f["pose/ekf_ori"].attrs["placeholder"]
        time = np.asarray(f["synced/time"])
        assert time[0] == 0.0
        np.testing.assert_allclose(np.diff(time), 0.005, atol=1e-12)


def test_info_json_has_every_key_the_loader_reads(segment: CompiledSegment, tmp_path: Path) -> None:
    folder = write_all(segment, tmp_path / "c")
    info = json.loads((folder / "info.json").read_text())
    assert RONIN_INFO_KEYS <= set(info)
    assert info["start_calibration"] == [1.0, 0.0, 0.0, 0.0]
    # fitted against the ground truth (its accuracy: tests/test_clock_model.py)
    assert info["imu_acce_bias"] == segment.sync.acce_bias and info["imu_acce_scale"] == [1.0] * 3
    assert len(info["imu_init_gyro_bias"]) == 3
    assert info["length"] == pytest.approx((segment.t_ns[-1] - segment.t_ns[0]) / 1e9)
    RoninInfo.model_validate(info)
    # the loader's arithmetic on the gyro reproduces synced/gyro
    with h5py.File(folder / "data.hdf5", "r") as f:
        loader_gyro = f["synced/gyro_uncalib"] - np.array(info["imu_init_gyro_bias"])
        np.testing.assert_allclose(loader_gyro, f["synced/gyro"], atol=1e-12)


def test_imu_stays_in_the_device_frame(segment: CompiledSegment, tmp_path: Path) -> None:
    folder = write_all(segment, tmp_path / "c")
    with h5py.File(folder / "data.hdf5", "r") as f:
        acce = np.asarray(f["synced/acce"])
        grav = np.asarray(f["synced/grav"])
    # a phone held tilted in portrait: gravity mostly along device +Y/+Z, not a world axis
    np.testing.assert_allclose(acce.mean(0), grav.mean(0), atol=0.3)
    assert abs(acce.mean(0)[1]) > 3.0


def test_imu_only_output_has_no_pose(imu_only: CompiledSegment, tmp_path: Path) -> None:
    folder = write_all(imu_only, tmp_path / "c")
    with h5py.File(folder / "data.hdf5", "r") as f:
        assert "pose" not in f and "synced/gyro_uncalib" in f
    info = json.loads((folder / "info.json").read_text())
    assert info["ground_truth_source"] is None and info["grv_ori_error"] is None
    assert any("IMU-only" in n for n in info["notices"])
    cols = pd.read_csv(folder / "processed" / "data.csv", nrows=1).columns
    assert "pos_x" not in cols and "gyro_x" in cols


def test_parquet_metadata_and_columns_follow_the_schema(
    segment: CompiledSegment, tmp_path: Path
) -> None:
    folder = write_all(segment, tmp_path / "c")
    assert read_info(folder / "data.parquet") == json.loads((folder / "info.json").read_text())
    table = pq.read_table(folder / "data.parquet")
    fields = CompiledParquetRow.model_fields
    assert set(table.column_names) <= set(fields)
    required = {k for k, f in fields.items() if f.is_required()}
    assert required <= set(table.column_names)
    CompiledParquetRow.model_validate(table.slice(0, 1).to_pylist()[0])
    assert table.schema.field("t_ns").type == "int64"


def test_parquet_world_columns_equal_the_ronin_loader(
    segment: CompiledSegment, tmp_path: Path
) -> None:
    folder = write_all(segment, tmp_path / "c")
    loaded = ronin_glob_speed(folder)
    df = pq.read_table(folder / "data.parquet").to_pandas()
    world = df[[f"world_{g}_{a}" for g in ("gyro", "acce") for a in "xyz"]].to_numpy()
    np.testing.assert_allclose(world, loaded.features, atol=1e-9)
    ori = df[[f"world_ori_{a}" for a in "wxyz"]].to_numpy()
    np.testing.assert_allclose(np.abs(np.sum(ori * loaded.orientations, 1)), 1.0, atol=1e-9)


def test_csv_has_the_imunet_layout(segment: CompiledSegment, tmp_path: Path) -> None:
    folder = write_all(segment, tmp_path / "c")
    path = folder / "processed" / "data.csv"
    assert path.read_text().splitlines()[0].startswith(",time,gyro_x,gyro_y,gyro_z,acce_x")
    df = pd.read_csv(path)
    assert df.columns[0] == "Unnamed: 0"
    assert list(df.columns[1:]) == IMUNET_COLUMNS
    assert df["time"].dtype == np.int64
    np.testing.assert_array_equal(df["time"].to_numpy(), segment.t_ns)
    np.testing.assert_allclose(
        df[["gyro_x", "gyro_y", "gyro_z"]].to_numpy(), segment.imu["gyro"], atol=CSV_TOLERANCE
    )
    np.testing.assert_allclose(
        df[["rv_w", "rv_x", "rv_y", "rv_z"]].to_numpy(), segment.imu["game_rv"], atol=1e-8
    )


def test_csv_blocks_do_not_change_a_byte(
    segment: CompiledSegment, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The CSV is encoded in blocks two at a time: any block size gives the one-block bytes."""
    whole = (write_all(segment, tmp_path / "whole") / CSV_NAME).read_bytes()
    assert len(segment.t_ns) < blocks.BLOCK_ROWS  # one block: the plain encode
    for rows in (1000, 4097):
        monkeypatch.setattr(blocks, "BLOCK_ROWS", rows)
        in_blocks = (write_all(segment, tmp_path / f"b{rows}") / CSV_NAME).read_bytes()
        assert in_blocks == whole
    df = pd.read_csv(tmp_path / "b1000" / CSV_NAME, index_col=0)
    np.testing.assert_array_equal(df.index.to_numpy(), np.arange(len(segment.t_ns)))


def test_world_columns_in_blocks_do_not_change_a_byte(
    segment: CompiledSegment, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Parquet's world-frame columns are computed in row blocks: any block size, a last block
    of one row included, gives the bytes of the one-block computation (and the columns
    themselves, compared while the one-block ones are alive: a row no block wrote would not
    hold a freed copy's figures)."""
    parquet = get_writer("parquet")
    (tmp_path / "whole").mkdir()
    whole = parquet.write(segment, tmp_path / "whole")[0].read_bytes()
    whole_view = ronin_loader_view(segment)
    assert whole_view is not None
    n = len(segment.t_ns)
    assert n < blocks.BLOCK_ROWS  # one block: the plain computation
    for rows in (1000, n - 1):
        monkeypatch.setattr(blocks, "BLOCK_ROWS", rows)
        (tmp_path / f"b{rows}").mkdir()
        assert parquet.write(segment, tmp_path / f"b{rows}")[0].read_bytes() == whole
        view = ronin_loader_view(segment)
        assert view is not None
        for name in ("ori", "gyro", "acce"):
            np.testing.assert_array_equal(getattr(view, name), getattr(whole_view, name))


def test_unknown_format_lists_the_registered_ones() -> None:
    with pytest.raises(UsageError, match="ronin, parquet, imunet"):
        get_writer("matlab")


def test_output_contracts_are_registered_schemas() -> None:
    # tests/test_schemas.py keeps every registered schema file current
    reg = registry()
    assert reg["info.schema.json"] is RoninInfo
    assert reg["compiled_parquet.schema.json"] is CompiledParquetRow


def read_tum(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A TUM reader from the specification (FORMATS.md section 6), not from our writer: ``#``
    lines are comments, every other line is ``timestamp tx ty tz qx qy qz qw`` split on spaces."""
    rows = [
        [float(v) for v in line.split(" ")]
        for line in path.read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    table = np.array(rows)
    assert table.shape[1] == 8
    return table[:, 0], table[:, 1:4], table[:, 4:8]


def test_tum_poses_are_the_ronin_ground_truth(segment: CompiledSegment, tmp_path: Path) -> None:
    folder = write_all(segment, tmp_path / "c")
    text = (folder / "groundtruth.tum").read_text()
    assert text.startswith("# t x y z qx qy qz qw")
    t, pos, q_xyzw = read_tum(folder / "groundtruth.tum")
    with h5py.File(folder / "data.hdf5", "r") as f:
        tango_pos = np.asarray(f["pose/tango_pos"])
        tango_ori = np.asarray(f["pose/tango_ori"])  # w x y z
    assert len(t) == len(segment.t_ns)
    # seconds on the IMU clock, the grid itself
    np.testing.assert_allclose(t, segment.t_ns / 1e9, atol=1e-9, rtol=0)
    np.testing.assert_allclose(pos, tango_pos, atol=1e-6, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(q_xyzw, axis=1), 1.0, atol=1e-9)
    # the same rotation (1e-6 rad) in x y z w order
    q_wxyz = np.column_stack([q_xyzw[:, 3], q_xyzw[:, :3]])
    dot = np.clip(np.abs(np.sum(q_wxyz * tango_ori, axis=1)), 0.0, 1.0)
    assert np.max(2 * np.arccos(dot)) < 1e-6


# --- a writer checks what it writes ----------------------------------------------------------

#: Every built-in format: the file it writes (the one a consumer reads the poses from).
FORMAT_FILES = {
    "ronin": "data.hdf5",
    "parquet": "data.parquet",
    "imunet": CSV_NAME,
    "tum": "groundtruth.tum",
    "tlio": "imu0_resampled.npy",
}


@pytest.mark.parametrize("name", sorted(FORMAT_FILES))
def test_every_writer_refuses_a_non_finite_or_non_unit_output(
    segment: CompiledSegment, tmp_path: Path, name: str
) -> None:
    """Whatever produced the segment, no format is written holding NaN or a quaternion of norm
    0 or 2 (which turn every rotated vector a consumer computes into NaN, zeros or a scaled
    copy): one error naming the output file and the first bad row."""
    writer = get_writer(name)
    position = segment.position.copy()
    position[7, 1] = np.nan
    zero_q, double_q = segment.orientation.copy(), segment.orientation * 2.0
    zero_q[11] = 0.0
    for bad, needle in (
        ({"position": position}, "(the first at row 7)"),
        ({"orientation": zero_q}, "(the first at row 11, norm 0)"),
        ({"orientation": double_q}, "(the first at row 0, norm 2)"),
    ):
        folder = tmp_path / f"out{len(list(tmp_path.iterdir()))}"
        folder.mkdir()
        with pytest.raises(OutputError) as err:
            writer.write(replace(segment, **bad), folder)
        line = err.value.one_line()
        assert line.startswith(f"{segment.name}/{FORMAT_FILES[name]}: not written"), line
        assert needle in line, line


@pytest.mark.parametrize("name", ["imunet", "tlio"])
def test_a_finite_input_that_overflows_in_the_format_is_refused(
    segment: CompiledSegment, tmp_path: Path, name: str
) -> None:
    """1e308 is finite, but rounded to 9 decimals (imunet) or differentiated (TLIO's velocity)
    it is inf: the writer judges its own output, not only its input."""
    big = replace(segment, position=np.full_like(segment.position, 1e308))
    with pytest.raises(OutputError, match=r"would hold -?inf in column (pos_x|vel_World\[0\])"):
        get_writer(name).write(big, tmp_path)


#: Room left when data.hdf5 is written, as a fraction of its size: none, its superblock's page,
#: part of a dataset, most of the file.
HDF5_ROOM = (0.0, 0.001, 0.2, 0.9)


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 5 MiB file system (see mounted_tmpfs)."""
    yield from mounted_tmpfs(tmp_path, "5m")


@pytest.mark.parametrize("room", HDF5_ROOM)
def test_a_full_disk_under_hdf5_is_an_errno_whatever_the_write_it_hits(
    segment: CompiledSegment, small_disk: Path, tmp_path: Path, room: float
) -> None:
    """Whichever write the disk fills on, the writer raises an OSError with ENOSPC, so every
    command names the full disk in one line. (HDF5 reports a flush that fails while objects are
    still open on close as a RuntimeError with the errno only in its text, as a build worker
    met.)"""
    size = get_writer("ronin").write(segment, tmp_path)[0].stat().st_size
    assert size < shutil.disk_usage(small_disk).free
    with open(small_disk / "filler.bin", "wb") as fh:
        fh.write(b"\0" * (shutil.disk_usage(small_disk).free - int(room * size)))
    with pytest.raises(OSError) as raised:
        get_writer("ronin").write(segment, small_disk)
    assert raised.value.errno == errno.ENOSPC, raised.value
