"""One stream catalogue (collector.model.streams): the parsers, recipes, sync, writers and checks
name only the streams and columns it defines, with its units."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import h5py
import pyarrow.parquet as pq
import pytest

from collector.app.ingest import read_dump
from collector.app.pipeline import run_job
from collector.checks import subjects
from collector.io.formats import imunet_csv, parquet
from collector.io.formats.base import get_writer
from collector.io.formats.ronin import SYNCED_NAME, in_file_order
from collector.io.formats.ronin.hdf5 import UNITS
from collector.io.formats.ronin.info import write_info
from collector.io.inputs import android
from collector.io.inputs.base import default_recipe, registered
from collector.model.compiled import CompiledSegment
from collector.model.recipe import rate_fields_problem
from collector.model.streams import (
    CATALOGUE,
    GROUND_TRUTH,
    IMU_REQUIRED,
    IMU_STREAMS,
    OPTIONAL_IMU,
    POSE_STREAMS,
    QUATERNION_STREAMS,
    STREAMS,
    Kind,
    by_short_name,
    in_stream_order,
    short_name,
)
from collector.sync.compile import compile_recording
from collector.testing.simulate import simulate
from tests.conftest import SAMPLE

#: Columns that are not a stream's: the grid's time and the CSV's unnamed row index.
TIME_COLUMNS = {"t_ns", "time", ""}


def _group_stream(group: str) -> str:
    """The catalogue stream an output column group stands for (``world_acce``: a world-frame
    copy of ``acce``; IMUNet's ``rv``: the game rotation vector)."""
    if group in parquet.WORLD_GROUPS:
        return parquet.WORLD_GROUPS[group][0]
    if group in imunet_csv.GROUPS:
        return imunet_csv.GROUPS[group]
    return by_short_name(group)


def _assert_columns_in_catalogue(columns: list[str], where: str) -> None:
    for col in columns:
        if col in TIME_COLUMNS:
            continue
        group, _, axis = col.rpartition("_")
        stream = _group_stream(group)
        assert stream in CATALOGUE, f"{where}: column {col} names no catalogue stream"
        assert axis in CATALOGUE[stream].columns, f"{where}: {col} is not a column of {stream}"


@pytest.mark.unit
def test_every_table_names_catalogue_streams_only() -> None:
    for backend in registered().values():
        layout = getattr(backend, "layout", None)
        if layout is not None:
            assert set(layout.files) <= set(STREAMS), backend.name
    assert set(SYNCED_NAME) == set(IMU_STREAMS)
    assert all(SYNCED_NAME[n] == short_name(n) for n in SYNCED_NAME)
    assert {*SYNCED_NAME.values(), "time", "tango_pos", "tango_ori", "ekf_ori"} == set(UNITS)
    assert set(parquet.STREAM_GROUPS) == {*IMU_STREAMS, *GROUND_TRUTH}
    for group, (width, unit, _text, _required) in parquet.GROUPS.items():
        stream = CATALOGUE[_group_stream(group)]
        assert (width, unit) == (len(stream.columns), stream.unit), group
    assert set(imunet_csv.GROUPS.values()) <= set(CATALOGUE)
    assert set(subjects.STREAM_DATASETS) <= set(STREAMS)
    for name, spec in STREAMS.items():
        assert spec.saturation_floor is None or spec.kind is Kind.VECTOR, name


@pytest.fixture(scope="module")
def compiled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("catalogue") / "ds"
    return Path(run_job(SAMPLE, out).outputs[0])


def test_written_files_and_reports_name_catalogue_streams_with_its_units(compiled: Path) -> None:
    with h5py.File(compiled / "data.hdf5", "r") as f:
        for group in ("synced", "pose"):
            for key, ds in f[group].items():
                if key == "time":
                    continue
                stream = {"tango_pos": "position", "tango_ori": "orientation"}.get(
                    key, "orientation" if key == "ekf_ori" else by_short_name(key)
                )
                assert stream in CATALOGUE, f"data.hdf5 {group}/{key}"
                assert ds.attrs["unit"] == CATALOGUE[stream].unit_text, f"{group}/{key}"
                assert ds.shape[1] == len(CATALOGUE[stream].columns), f"{group}/{key}"
    _assert_columns_in_catalogue(pq.read_schema(compiled / "data.parquet").names, "data.parquet")
    header = (compiled / "processed" / "data.csv").open().readline().strip().split(",")
    _assert_columns_in_catalogue(header, "processed/data.csv")
    # the checks judge catalogue streams (a pose's position or orientation part: pose_pos), and
    # a dataset that no stream covers (synced/gyro beside the raw gyro's synced/gyro_uncalib)
    # by its path in data.hdf5
    parts = {short_name(n) for n in GROUND_TRUTH}
    report = json.loads((compiled / "report.json").read_text())
    with h5py.File(compiled / "data.hdf5", "r") as f:
        datasets = {f"{g}/{k}" for g in ("synced", "pose") for k in f[g]}
    for check in report["checks"]:
        stream = check["stream"]
        if stream is None or stream in STREAMS or stream in datasets:
            continue
        head, _, part = stream.rpartition("_")
        assert head in POSE_STREAMS and part in parts, f"{check['id']} names stream {stream}"


@pytest.fixture(scope="module")
def segment(tmp_path_factory: pytest.TempPathFactory) -> CompiledSegment:
    dump = tmp_path_factory.mktemp("order") / "walk"
    simulate(dump, minutes=0.25, seed=5, pose_hz=30)
    return compile_recording(read_dump(dump), default_recipe("arcore-android")).segments[0]


@pytest.mark.unit
def test_one_stream_order_the_catalogues() -> None:
    order = list(STREAMS)
    assert in_stream_order(reversed(order)) == order
    assert in_stream_order(["magnet", "baro", "acce"]) == ["acce", "magnet", "baro"]
    for derived in (IMU_STREAMS, OPTIONAL_IMU, POSE_STREAMS, QUATERNION_STREAMS):
        assert list(derived) == in_stream_order(derived)
    assert list(OPTIONAL_IMU) == [n for n in IMU_STREAMS if n not in IMU_REQUIRED]
    assert android.ArcoreAndroid.layout.ground_truth == POSE_STREAMS


def test_a_compiled_segment_holds_its_streams_in_catalogue_order(segment: CompiledSegment) -> None:
    assert len(segment.imu) >= 6
    assert list(segment.imu) == in_stream_order(segment.imu)


def test_the_files_order_is_the_formats_whatever_the_segments(
    segment: CompiledSegment, tmp_path: Path
) -> None:
    """data.hdf5, info.json and data.parquet list the streams in RoNIN's synced/ order: the same
    bytes when the segment holds its streams in another order."""
    shuffled = replace(segment, imu=dict(reversed(segment.imu.items())))
    folders = []
    for name, seg in (("catalogue", segment), ("reversed", shuffled)):
        folder = tmp_path / name
        folder.mkdir()
        write_info(seg, folder)
        for fmt in ("ronin", "parquet"):
            get_writer(fmt).write(seg, folder)
        folders.append(folder)
    for file in ("data.hdf5", "info.json", "data.parquet"):
        assert (folders[0] / file).read_bytes() == (folders[1] / file).read_bytes(), file
    info = json.loads((folders[0] / "info.json").read_text())
    assert info["synced_streams"][1:] == [SYNCED_NAME[n] for n in in_file_order(segment.imu)]
    assert in_file_order(reversed(SYNCED_NAME)) == list(SYNCED_NAME)


def test_the_report_lists_streams_in_catalogue_order(compiled: Path) -> None:
    report = json.loads((compiled / "report.json").read_text())
    per_check: dict[str, list[str]] = {}
    for check in report["checks"]:
        if check["stream"] is not None:
            stream = check["stream"]
            base = stream if stream in STREAMS else stream.rpartition("_")[0]  # pose_sensor_pos
            per_check.setdefault(check["id"], [])
            if base not in per_check[check["id"]]:
                per_check[check["id"]].append(base)
    listed = per_check["rate"]
    assert len(listed) >= 6, listed
    for check_id, streams in per_check.items():
        assert streams == in_stream_order(streams), check_id


@pytest.mark.unit
def test_recipe_rates_are_checked_against_the_catalogue() -> None:
    assert rate_fields_problem() is None
    assert "without a [rates] field: baro" in str(rate_fields_problem((*STREAMS, "baro")))
    assert "does not define: magnet" in str(
        rate_fields_problem([n for n in STREAMS if n != "magnet"])
    )
    assert "required when the stream is optional or the reverse: gyro" in str(
        rate_fields_problem(required=("acce",))
    )
    rates = default_recipe("tango").rates
    assert rates.of("acce") == 200.0 and rates.of("pose_sensor") is None  # tango has no such pose
    assert rates.of("position") is None  # not an input stream
