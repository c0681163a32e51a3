"""The one reader of RoNIN's data.hdf5 (writers.ronin.hdf5.read_datasets): the contract loader of
the checks, the compiled input of collector convert and the dataset page's top views read through
it, with its shape checks, its thinned (strided) read and its hard links read once."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest

from collector.app.ingest import read_dump
from collector.app.pipeline import write_compiled
from collector.checks.loading import load_compiled
from collector.core.errors import RecordingError, ValidationError
from collector.io.formats.ronin.hdf5 import (
    DATASETS,
    matches_file,
    read_arrays,
    read_datasets,
    segment_datasets,
)
from collector.io.inputs.base import default_recipe
from collector.model.compiled import CompiledSegment
from collector.report import dataset_page
from collector.sync.compile import compile_recording
from collector.testing.simulate import simulate

pytestmark = pytest.mark.unit

#: The thinned read of a 1-million-row position may allocate this much at most (the full array
#: is 24 MB): it reads every k-th row from the file, never the whole dataset.
THIN_READ_MAX_BYTES = 1_000_000


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[CompiledSegment, Path]:
    """A compiled segment and the folder it was written into."""
    root = tmp_path_factory.mktemp("reader")
    simulate(root / "walk", minutes=0.25, seed=5, pose_hz=30)
    compiled = compile_recording(read_dump(root / "walk"), default_recipe("arcore-android"))
    [out] = write_compiled(compiled, root / "out", ("ronin",))
    return compiled.segments[0], out


@pytest.fixture(scope="module")
def folder(written: tuple[CompiledSegment, Path]) -> Path:
    return written[1]


def _copy_with(folder: Path, dest: Path, edit) -> Path:
    dest.mkdir()
    for f in folder.iterdir():
        if f.is_file():
            (dest / f.name).write_bytes(f.read_bytes())
    with h5py.File(dest / "data.hdf5", "r+") as f:
        edit(f)
    return dest


def test_every_dataset_is_read_as_written(folder: Path) -> None:
    found = read_datasets(folder)
    assert not found.problems
    with h5py.File(folder / "data.hdf5", "r") as f:
        assert found.absent == [name for name in DATASETS if name not in f]
        assert len(found.values) >= 12
        for name, values in found.values.items():
            np.testing.assert_array_equal(values, np.asarray(f[name][()]).reshape(values.shape))
            cols = DATASETS[name]
            assert values.shape == ((len(f["synced/time"]), cols) if cols else (len(values),))
    assert found.values["synced/gravity"] is found.values["synced/grav"]  # the hard link, once


def test_a_thinned_read_is_every_kth_row(folder: Path) -> None:
    full = read_datasets(folder, ["synced/time", "pose/tango_pos"]).values
    thin = read_datasets(folder, ["synced/time", "pose/tango_pos"], thin_to=100).values
    k = len(full["synced/time"]) // 100
    for name in thin:
        np.testing.assert_array_equal(thin[name], full[name][::k])
    assert 100 <= len(thin["pose/tango_pos"]) < 200
    only = read_datasets(folder, ["pose/tango_pos"], thin_to=100).values
    assert list(only) == ["pose/tango_pos"]  # synced/time only when asked for


def test_a_thinned_read_never_loads_the_whole_dataset(tmp_path: Path) -> None:
    n = 1_000_000
    with h5py.File(tmp_path / "data.hdf5", "w") as f:
        f["synced/time"] = np.arange(n) / 200.0
        f["pose/tango_pos"] = np.arange(3 * n, dtype=np.float64).reshape(n, 3)
    tracemalloc.start()
    try:
        found = read_datasets(tmp_path, ["pose/tango_pos"], thin_to=600)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    pos = found.values["pose/tango_pos"]
    assert len(pos) == 601 and pos[1, 0] == 3 * (n // 600)
    assert peak < THIN_READ_MAX_BYTES, f"{peak} bytes allocated for {pos.nbytes} read"


def test_misshapen_and_missing_datasets_are_reported_not_read(folder: Path, tmp_path: Path) -> None:
    def edit(f: h5py.File) -> None:
        del f["synced/acce"]
        f["synced/acce"] = np.zeros((len(f["synced/time"]), 2))
        del f["synced/magnet"]
        f.create_group("synced/magnet")
        del f["pose/tango_ori"]

    broken = _copy_with(folder, tmp_path / "broken", edit)
    found = read_datasets(broken)
    n = len(found.values["synced/time"])
    assert "pose/tango_ori" in found.absent and "synced/acce" not in found.absent
    assert found.problems == [
        f"synced/acce has shape {(n, 2)}, expected ({n}, 3)",
        f"synced/magnet has shape (a group), expected ({n}, 3)",
    ]
    assert "synced/acce" not in found.values and "synced/magnet" not in found.values
    comp = load_compiled(broken)  # the checks' loader notes them
    assert "pose/tango_ori missing" in comp.problems
    assert any(p.startswith("synced/acce has shape") for p in comp.problems)
    with pytest.raises(RecordingError, match="synced/acce has shape"):
        read_arrays(broken)  # the compiled input refuses them


def test_a_file_without_synced_time_is_refused_with_the_callers_error(
    folder: Path, tmp_path: Path
) -> None:
    broken = _copy_with(folder, tmp_path / "no_time", lambda f: f.__delitem__("synced/time"))
    with pytest.raises(RecordingError, match="has no synced/time"):
        read_datasets(broken)
    with pytest.raises(ValidationError, match="has no synced/time"):
        load_compiled(broken)
    assert dataset_page._positions(broken) is None


def test_the_dataset_page_reads_a_thinned_top_view(folder: Path) -> None:
    with h5py.File(folder / "data.hdf5", "r") as f:
        pos = f["pose/tango_pos"][()]
    k = max(1, len(pos) // dataset_page.TOP_VIEW_POINTS)
    np.testing.assert_array_equal(dataset_page._positions(folder), pos[::k, :2])


def test_the_written_segments_arrays_are_what_the_file_holds(
    written: tuple[CompiledSegment, Path],
) -> None:
    seg, folder = written
    handed = segment_datasets(seg)
    found = read_datasets(folder)
    assert list(handed) == list(found.values)  # the file's datasets, in its order
    for name, values in found.values.items():
        np.testing.assert_array_equal(handed[name], values, err_msg=name)
    assert matches_file(folder, handed) is None
    assert handed["synced/acce"] is seg.imu["acce"]  # the segment's own arrays, no copies
    from_memory, from_file = load_compiled(folder, seg), load_compiled(folder)
    assert from_memory.arrays.keys() == from_file.arrays.keys()
    for name, values in from_file.arrays.items():
        np.testing.assert_array_equal(from_memory.arrays[name], values, err_msg=name)
    np.testing.assert_array_equal(from_memory.time_s, from_file.time_s)
    assert from_memory.problems == from_file.problems == []


@pytest.mark.parametrize(
    ("edit", "differs"),
    [
        (lambda f: f["synced/acce"].__setitem__((-1, 0), 0.5), "synced/acce holds other values"),
        (lambda f: f.__delitem__("synced/magnet"), "datasets"),
        (lambda f: _reshape(f), "synced/gyro is"),
    ],
)
def test_a_file_that_does_not_hold_the_written_arrays_is_read_back(
    written: tuple[CompiledSegment, Path], tmp_path: Path, edit, differs: str
) -> None:
    seg, folder = written
    other = _copy_with(folder, tmp_path / "other", edit)
    assert differs in (matches_file(other, segment_datasets(seg)) or "")
    comp = load_compiled(other, seg)  # judged on what the file holds
    found = read_datasets(other)
    for name, values in found.values.items():
        if name != "synced/time":
            np.testing.assert_array_equal(comp.arrays[name], values, err_msg=name)
    assert comp.problems == load_compiled(other).problems


def _reshape(f: h5py.File) -> None:
    values = f["synced/gyro"][()]
    del f["synced/gyro"]
    f["synced/gyro"] = values[:, :2]
