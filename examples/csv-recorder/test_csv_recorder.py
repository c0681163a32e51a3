"""The example plug-in, tested the way its author would: collector's contract suite on a
recording of the format, then the walk compiled and validated, against the simulator's truth.

The recordings are written from a walk collector's simulator makes with exact truth: the
simulated ARCore dump is read, and its streams written again in this recorder's own files
(epoch seconds, the accelerometer in g, the camera pose in its Y-up world).
"""

from __future__ import annotations

import json
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
import pytest

from collector.app.ingest import read_dump
from collector.model.manifest import Manifest
from collector.model.streams import STANDARD_GRAVITY
from collector.testing.contract import check_input_backend
from collector.testing.simulate import simulate

if not any(ep.name == "csv-recorder" for ep in entry_points(group="collector.inputs")):
    pytest.skip(
        "the example plug-in is not installed (pip install -e examples/csv-recorder)",
        allow_module_level=True,
    )

from collector_csv_recorder import FILES, CsvRecorder

#: Where the recorder's epoch-seconds clock stands at the simulated uptime clock's zero.
EPOCH_S = 1_700_000_000
#: The offset found may differ from the injected one by this much: the chunks' stated error
#: on a 30 s walk is about 0.1 ms; the stamps are rounded to 1 us.
OFFSET_TOLERANCE_MS = 0.5


def write_csv_recording(dump: Path, out: Path, *, attitude: bool = True) -> None:
    rec = read_dump(dump)
    out.mkdir()
    sources = {"acce": 1.0 / STANDARD_GRAVITY, "gyro": 1.0, "pose": 1.0}
    if attitude:
        sources["game_rv"] = 1.0
    for file, (stream, header, _) in FILES.items():
        if stream not in sources:
            continue
        s = rec.streams[stream]
        values = s.values * sources[stream] if stream == "acce" else s.values
        t_s = EPOCH_S + s.t_ns / 1e9
        rows = np.column_stack([t_s, values])
        np.savetxt(out / file, rows, delimiter=",", header=header, comments="",
                   fmt=["%.6f"] + ["%.9g"] * values.shape[1])  # fmt: skip


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    """A 30 s walk in the recorder's files, and the clock offset the simulator injected (ms)."""
    root = tmp_path_factory.mktemp("csv")
    truth = simulate(root / "sim", minutes=0.5, seed=11, imu_hz=100.0, pose_hz=60.0)
    write_csv_recording(root / "sim", root / "walk")
    return root / "walk", truth.time_offset_ns / 1e6


def collector(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "collector", *map(str, args)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def test_the_backend_keeps_collectors_contract(walk: tuple[Path, float]) -> None:
    rec = check_input_backend(CsvRecorder(), walk[0])
    manifest = rec.manifest
    assert manifest.streams["acce"].time_unit == "s" and manifest.streams["acce"].unit == "m/s^2"
    rows = len((walk[0] / "accel.csv").read_text().splitlines()) - 1
    assert manifest.streams["acce"].input_rows == rows
    g = np.linalg.norm(rec.streams["acce"].values[:50], axis=1).mean()
    assert abs(g - STANDARD_GRAVITY) < 0.5  # g converted to m/s^2 (the walk starts still)


@pytest.mark.parametrize("formats", ["parquet", "ronin,parquet,imunet"])
def test_a_walk_compiles_and_passes(walk: tuple[Path, float], tmp_path: Path, formats: str) -> None:
    folder, injected_ms = walk
    done = collector("run", folder, "-o", tmp_path / "ds", "--formats", formats)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "ds" / folder.name
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "pass", [c for c in report["checks"] if c["status"] != "pass"]
    sync = json.loads((out / "sync.json").read_text())
    assert abs(sync["time_offset_s"] * 1e3 - injected_ms) < OFFSET_TOLERANCE_MS
    assert sync["ground_truth_source"] == "pose" and sync["camera_to_imu_wxyz"] is not None
    assert Manifest.load(out).layout == "csv-recorder"


def test_shuffled_rows_are_sorted_and_counted(walk: tuple[Path, float], tmp_path: Path) -> None:
    shuffled = tmp_path / "walk"
    shuffled.mkdir()
    for f in walk[0].iterdir():
        lines = f.read_text().splitlines(keepends=True)
        if f.name == "gyro.csv":
            lines[10], lines[11] = lines[11], lines[10]
        (shuffled / f.name).write_text("".join(lines))
    rec = check_input_backend(CsvRecorder(), shuffled)
    assert rec.manifest.streams["gyro"].reordered == 1


def test_without_an_attitude_one_is_computed_and_said_so(
    walk: tuple[Path, float], tmp_path: Path
) -> None:
    bare = tmp_path / "walk"
    bare.mkdir()
    for f in walk[0].iterdir():
        if f.name != "attitude.csv":
            (bare / f.name).write_bytes(f.read_bytes())
    done = collector("run", bare, "-o", tmp_path / "ds")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "synced/game_rv computed by Madgwick's filter" in done.stdout  # its warnings
    info = json.loads((tmp_path / "ds" / "walk" / "info.json").read_text())
    assert "computed" in info["derived_streams"]["game_rv"]  # never passed off as logged


def test_a_row_it_cannot_parse_is_one_line(walk: tuple[Path, float], tmp_path: Path) -> None:
    broken = tmp_path / "walk"
    broken.mkdir()
    for f in walk[0].iterdir():
        text = f.read_text()
        (broken / f.name).write_text(text + "not,a,row\n" if f.name == "gyro.csv" else text)
    done = collector("run", broken, "-o", tmp_path / "ds")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "csv-recorder input backend (a plug-in) cannot read it" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
