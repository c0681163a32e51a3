"""One stream catalogue (collector.streams): the parsers, recipes, sync, writers and checks name
only the streams and columns it defines, with its units."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pyarrow.parquet as pq
import pytest

from collector.inputs.base import registered
from collector.pipeline import run_job
from collector.recipe import StreamRates
from collector.streams import (
    CATALOGUE,
    GROUND_TRUTH,
    IMU_REQUIRED,
    IMU_STREAMS,
    POSE_STREAMS,
    STREAMS,
    Kind,
    by_short_name,
    short_name,
)
from collector.sync import compile as sync_compile
from collector.validate.checks import subjects
from collector.writers import imunet_csv, parquet
from collector.writers.ronin import SYNCED_NAME
from collector.writers.ronin.hdf5 import UNITS

SAMPLE = Path(__file__).resolve().parent.parent / "sample_data" / "walk_arcore"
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
    assert set(StreamRates.model_fields) == set(STREAMS)  # a recipe rate per input stream
    assert {n for n, f in StreamRates.model_fields.items() if f.is_required()} == set(IMU_REQUIRED)
    for backend in registered().values():
        layout = getattr(backend, "layout", None)
        if layout is not None:
            assert set(layout.files) <= set(STREAMS), backend.name
    assert {*IMU_REQUIRED, *sync_compile.OPTIONAL_IMU} == set(IMU_STREAMS)
    assert set(SYNCED_NAME) == set(IMU_STREAMS)
    assert all(SYNCED_NAME[n] == short_name(n) for n in SYNCED_NAME)
    assert {*SYNCED_NAME.values(), "time", "tango_pos", "tango_ori", "ekf_ori"} == set(UNITS)
    assert set(parquet.STREAM_GROUPS) == {*IMU_STREAMS, *GROUND_TRUTH}
    for group, (width, unit, _text, _required) in parquet.GROUPS.items():
        stream = CATALOGUE[_group_stream(group)]
        assert (width, unit) == (len(stream.columns), stream.unit), group
    assert set(imunet_csv.GROUPS.values()) <= set(CATALOGUE)
    assert set(subjects.STREAM_DATASETS) <= set(STREAMS)
    assert set(subjects.STREAM_ORDER) == set(STREAMS)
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
    # the checks judge catalogue streams (a pose's position or orientation part: pose_pos)
    parts = {short_name(n) for n in GROUND_TRUTH}
    report = json.loads((compiled / "report.json").read_text())
    for check in report["checks"]:
        stream = check["stream"]
        if stream is None or stream in STREAMS:
            continue
        head, _, part = stream.rpartition("_")
        assert head in POSE_STREAMS and part in parts, f"{check['id']} names stream {stream}"
