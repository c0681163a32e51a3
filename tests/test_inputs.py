"""Input backends: the registry (built-ins and the ``collector.io.inputs`` entry points), detection
by score, a camera-pose-only ARCore dump, the refusal of a pose-bearing recorder's dump without
its ground truth, and the build fingerprint over every file a backend reads (subfolders too).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from collector.app.build import Source, find_recordings, input_digest
from collector.app.build.plan import inspect_source
from collector.app.ingest import read_dump
from collector.app.options import JobOptions
from collector.cli import app
from collector.core.errors import IngestError, UsageError
from collector.io.inputs.base import (
    BUILTIN,
    ENTRY_POINT_GROUP,
    detect,
    get_backend,
    names,
    registered,
)
from collector.io.registry import PluginWarning
from collector.model.manifest import Manifest
from collector.testing.simulate import FILES, LAYOUTS, simulate
from tests.conftest import (
    REAL_NS,
    assert_one_line_error,
    imu_rows,
    make_dump,
    pose_rows,
    real_recording,
    write_rows,
)

runner = CliRunner()
#: Files of the ARCore app besides the streams: they mark its dumps even without pose files.
ARCORE_BYPRODUCTS = ("estimated.txt", "acce_down.txt", "gyro_down.txt", "ori_down.txt")
ARCORE_POSES = ("pose.txt", "android_sensor_pose.txt", "display_oriented_pose.txt")

#: A toy plug-in in one module: an EuRoC-like tree (mav0/imu0/data.csv) and the same rows as a
#: single file (*.toylog), both cleaned by the library's one cleaning stage (clean_recording).
TOY_MODULE = """
from pathlib import Path

import numpy as np

from collector.io.inputs.clean import RawStream, clean_recording
from collector.model.recipe import Recipe, StreamRates

CSV = Path("mav0") / "imu0" / "data.csv"


def read_rows(csv: Path, path: Path, layout: str):
    t_ns = np.loadtxt(csv, delimiter=",", usecols=0, dtype=np.int64, ndmin=1)
    values = np.loadtxt(csv, delimiter=",", usecols=range(1, 11), ndmin=2)
    streams = {
        "gyro": RawStream(csv, t_ns, values[:, :3], time_unit="ns"),
        "acce": RawStream(csv, t_ns, values[:, 3:6], time_unit="ns"),
        "game_rv": RawStream(csv, t_ns, values[:, 6:], time_unit="ns"),
    }
    return clean_recording(path, layout, streams)


class ToyEuroc:
    name = "toy-euroc"
    description = "EuRoC-like tree: mav0/imu0/data.csv (t_ns, gyro, acce, game_rv w x y z)"

    def can_open(self, path):
        return 1.0 if (Path(path) / CSV).is_file() else 0.0

    def inputs(self, path):
        return [Path(path) / CSV]

    def open(self, path):
        return read_rows(Path(path) / CSV, Path(path), self.name)

    def recipe(self):
        rates = StreamRates(acce=400.0, gyro=400.0, game_rv=400.0)
        return Recipe(name=self.name, layout=self.name, rates=rates)


class ToyLog(ToyEuroc):
    name = "toy-log"
    description = "one .toylog file of the same rows"

    def can_open(self, path):
        return 1.0 if Path(path).suffix == ".toylog" and Path(path).is_file() else 0.0

    def inputs(self, path):
        return [Path(path)]

    def open(self, path):
        return read_rows(Path(path), Path(path), self.name)


class NotABackend:
    name = "broken"
"""


@pytest.fixture
def toy_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A distribution declaring input backends in the entry-point group, found on sys.path as
    an installed one would be (a ``.dist-info`` beside its module), without installing it."""
    site = tmp_path / "site"
    dist = site / "collector_toy_inputs-0.1.dist-info"
    dist.mkdir(parents=True)
    (site / "collector_toy_inputs.py").write_text(TOY_MODULE)
    (dist / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: collector-toy-inputs\nVersion: 0.1\n"
    )
    (dist / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\ntoy-euroc = collector_toy_inputs:ToyEuroc\n"
        "toy-log = collector_toy_inputs:ToyLog\n"
    )
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "collector_toy_inputs", raising=False)
    return site


def toy_rows(sim_dump: Path) -> str:
    """The simulated IMU like EuRoC's imu0/data.csv: t_ns, gyro x y z, acce x y z, and the game
    rotation vector w x y z (RoNIN's contract needs it), on the accelerometer's stamps."""
    rec = read_dump(sim_dump)
    t = rec.streams["acce"].t_ns

    def at_t(name: str) -> np.ndarray:
        s = rec.streams[name]
        return np.column_stack([np.interp(t, s.t_ns, col) for col in s.values.T])

    q = at_t("game_rv")  # the 200 Hz quaternion, interpolated: near enough for a toy
    values = np.hstack(
        [at_t("gyro"), rec.streams["acce"].values, q / np.linalg.norm(q, axis=1)[:, None]]
    )
    lines = [
        f"{ti}," + ",".join(f"{x:.9f}" for x in row)
        for ti, row in zip(t.tolist(), values, strict=True)
    ]
    return "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z,q_w,q_x,q_y,q_z\n" + "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def sim_dump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dump = tmp_path_factory.mktemp("sim") / "walk"
    simulate(dump, minutes=0.25, seed=5, pose_hz=30)
    return dump


@pytest.fixture(scope="module")
def toy_csv(sim_dump: Path) -> str:
    return toy_rows(sim_dump)


def test_a_backend_from_an_entry_point_is_detected_and_compiled_by_run(
    toy_plugin: Path, toy_csv: str, tmp_path: Path
) -> None:
    entry_points = toy_plugin / "collector_toy_inputs-0.1.dist-info" / "entry_points.txt"
    good = entry_points.read_text()
    entry_points.write_text(good + "broken = collector_toy_inputs:NotABackend\n")
    with pytest.warns(PluginWarning, match=r"skipped: input backend 'broken'.*is not an input"):
        served = list(registered())  # the others serve (and any plug-in installed beside)
    assert served[: len(BUILTIN)] == list(BUILTIN) and {"toy-euroc", "toy-log"} <= set(served)
    with pytest.raises(UsageError, match=r"'broken'.*is not an input backend"):
        get_backend("broken")
    entry_points.write_text(good)
    listed = names()
    assert listed[: len(BUILTIN)] == list(BUILTIN)  # built-ins first
    assert min(listed.index("toy-euroc"), listed.index("toy-log")) >= len(BUILTIN)
    assert JobOptions(layout="toy-euroc").layout == "toy-euroc"

    tree = tmp_path / "raw" / "euroc_walk"
    (tree / "mav0" / "imu0").mkdir(parents=True)
    (tree / "mav0" / "imu0" / "data.csv").write_text(toy_csv)
    log = tmp_path / "raw" / "phone" / "log_walk.toylog"
    log.parent.mkdir()
    log.write_text(toy_csv)
    assert detect(tree).name == "toy-euroc" and detect(log).name == "toy-log"

    for dump, layout in ((tree, "toy-euroc"), (log, "toy-log")):
        result = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
        assert result.exit_code == 0, result.output
        folder = tmp_path / "ds" / dump.stem
        manifest = Manifest.load(folder)
        assert manifest.layout == layout and manifest.layout_detected
        rows = len(toy_csv.splitlines()) - 1
        with h5py.File(folder / "data.hdf5") as f:
            assert "pose" not in f  # no ground truth: IMU-only, as the data say
            t = np.asarray(f["synced/time"])
        assert abs(len(t) / 200.0 - rows / 400.0) < 0.1  # the 400 Hz rows on the 200 Hz grid
    assert manifest.streams["acce"].file == "log_walk.toylog"


def test_the_fingerprint_covers_the_files_a_backend_reads_in_subfolders(
    toy_plugin: Path, toy_csv: str, tmp_path: Path
) -> None:
    raw = tmp_path / "raw"
    tree = raw / "euroc_walk"
    csv = tree / "mav0" / "imu0" / "data.csv"
    csv.parent.mkdir(parents=True)
    csv.write_text(toy_csv)
    (raw / "log_walk.toylog").write_text(toy_csv)
    (raw / "notes").mkdir()
    (raw / "notes" / "readme.txt").write_text("not a recording\n")
    assert find_recordings(raw) == [tree, raw / "log_walk.toylog"]

    digest, layout, problem = inspect_source(Source("euroc_walk", "euroc_walk", tree))
    assert layout == "toy-euroc" and problem is None and digest is not None
    assert digest.files == 1 and digest.bytes == len(toy_csv.encode())
    csv.write_text(toy_csv.replace("1", "2", 1))  # same size, other content, two levels down
    assert input_digest(tree).sha256 != digest.sha256


# --- the Android text family -------------------------------------------------------------------


def test_a_camera_pose_only_arcore_dump_is_arcore(tmp_path: Path) -> None:
    """pose.txt + display_oriented_pose.txt without android_sensor_pose.txt: ARCore's camera
    and display poses (Tango writes no display pose); it used to match no layout at all."""
    dump = tmp_path / "camera_only"
    dump.mkdir()
    rows = {"acce": imu_rows(500), "gyro": imu_rows(500)}
    rows |= {"pose": pose_rows(30), "display_oriented_pose": pose_rows(30)}
    for name, r in rows.items():
        write_rows(dump / f"{name}.txt", r)
    rec = read_dump(dump)
    assert rec.manifest.layout == "arcore-android"
    assert set(rec.streams) == {"acce", "gyro", "pose", "pose_display"}
    (dump / "display_oriented_pose.txt").unlink()
    assert detect(dump).name == "tango"  # pose.txt alone is Tango's, as before


@pytest.mark.unit
@pytest.mark.parametrize(
    ("extra", "layout"),
    [
        ({"android_sensor_pose.txt"}, "arcore-android"),
        ({"display_oriented_pose.txt"}, "arcore-android"),
        ({"pose.txt", "estimated.txt"}, "arcore-android"),
        ({"pose.txt"}, "tango"),
        ({"pose.txt", "game_rv.txt", "pose_adf.txt"}, "tango"),
        ({"gyro_uncalib.txt", "step.txt"}, "ronin-android"),
        ({"orientation.txt", "magnet.txt"}, "ronin-android"),
        ({"acce_down.txt"}, "arcore-android"),
    ],
)
def test_detection_takes_the_most_specific_recorder(
    tmp_path: Path, extra: set[str], layout: str
) -> None:
    for name in {"acce.txt", "gyro.txt", *extra}:
        (tmp_path / name).write_text("# Created at 0\n")
    assert detect(tmp_path).name == layout


def _without_poses(src: Path, dump: Path) -> Path:
    shutil.copytree(src, dump)
    for name in ARCORE_POSES:
        (dump / name).unlink()
    return dump


def test_an_arcore_dump_without_its_poses_is_refused_not_compiled_imu_only(
    sim_dump: Path, tmp_path: Path
) -> None:
    """The ARCore app's by-products show whose dump it is: without its pose files it has no
    ground truth, and `run` must not report success ("ready for inference") to someone who
    meant to build training data. --layout ronin-android compiles it IMU-only on purpose."""
    dump = _without_poses(sim_dump, tmp_path / "walk")
    for name in ARCORE_BYPRODUCTS:
        (dump / name).write_text("# Created at 1724919365238\n")
    result = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
    assert_one_line_error(
        result,
        str(dump),
        "ARCore recorder",
        "pose.txt missing",
        "android_sensor_pose.txt missing",
        "display_oriented_pose.txt missing",
        "--layout ronin-android",
    )
    assert not (tmp_path / "ds").exists()
    forced = runner.invoke(
        app, ["run", str(dump), "-o", str(tmp_path / "ds"), "--layout", "ronin-android"]
    )
    assert forced.exit_code == 0, forced.output
    assert "ground truth: none (IMU-only)" in forced.stdout


@pytest.mark.parametrize("missing", ["gyro.txt", "acce.txt"])
def test_a_dump_missing_an_imu_file_is_refused_naming_it(
    sim_dump: Path, tmp_path: Path, missing: str
) -> None:
    """The recorder's own files identify the dump; the refusal names the file it lacks instead
    of saying that no layout recognises the folder."""
    dump = tmp_path / "walk"
    shutil.copytree(sim_dump, dump)
    (dump / missing).unlink()
    result = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
    assert_one_line_error(result, str(dump), "ARCore recorder", f"without {missing}")
    assert not (tmp_path / "ds").exists()
    for name in ARCORE_POSES[1:]:  # pose.txt alone marks a Tango recorder's dump
        (dump / name).unlink()
    result = runner.invoke(app, ["ingest", str(dump), "-o", str(tmp_path / "rec")])
    assert_one_line_error(result, "Tango recorder (recognised by pose.txt)", f"without {missing}")
    (dump / "pose.txt").unlink()  # nothing left that names a recorder: no layout at all
    result = runner.invoke(app, ["ingest", str(dump), "-o", str(tmp_path / "rec")])
    assert_one_line_error(result, "no known recorder layout recognises this")


def test_pose_files_without_usable_rows_are_refused_too(tmp_path: Path) -> None:
    dump = make_dump(tmp_path / "d", android_sensor_pose="# Created at 0\n", pose="# x\n")
    result = runner.invoke(app, ["ingest", str(dump), "-o", str(tmp_path / "rec")])
    assert_one_line_error(
        result,
        "android_sensor_pose.txt holds no usable rows",
        "pose.txt holds no usable rows",
        "display_oriented_pose.txt missing",
    )
    tango = tmp_path / "tango"
    tango.mkdir()
    for name in ("acce", "gyro"):
        write_rows(tango / f"{name}.txt", imu_rows(500))
    (tango / "pose_adf.txt").write_text("# Created at 0\n")
    with pytest.raises(IngestError, match=r"Tango recorder .*ground truth: pose\.txt missing"):
        read_dump(tango)


def test_a_real_arcore_dump_without_its_poses_is_refused(tmp_path: Path) -> None:
    dump = _without_poses(real_recording(REAL_NS), tmp_path / "real")
    result = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds"), "--no-validate"])
    assert_one_line_error(result, "recognised by estimated.txt", "--layout ronin-android")


@pytest.mark.unit
def test_a_file_no_backend_reads_is_one_line(tmp_path: Path) -> None:
    f = tmp_path / "acce.txt"
    f.write_text("# Created at 0\n")
    result = runner.invoke(app, ["run", str(f), "-o", str(tmp_path / "ds")])
    assert_one_line_error(result, "not a folder", "no registered input layout")
    with pytest.raises(IngestError, match="unknown layout 'arkit'"):
        get_backend("arkit", tmp_path)


@pytest.mark.unit
def test_the_simulated_layouts_are_registered_backends_with_the_files_they_read() -> None:
    for layout in LAYOUTS:
        backend = get_backend(layout)
        readable = {n for names_ in backend.layout.files.values() for n in names_}  # type: ignore[attr-defined]
        assert set(FILES[layout]) <= readable, layout
