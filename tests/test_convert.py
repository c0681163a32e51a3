"""``collector convert``: a compiled RoNIN-layout dataset to other formats, without the raw dumps.

Judged against ``collector build`` writing the same formats from the raw dumps: the arrays of
``tlio`` and ``parquet`` are the same floats (exact equality: convert copies the compiled arrays
and redoes no arithmetic the writers do not do themselves). A RoNIN-style folder (our output
with the keys and files RoNIN's own writer does not produce deleted) converts with every absence
stated, and RoNIN's ``start_calibration`` is applied to its orientations.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from collector.app.build import build_dataset
from collector.app.convert import ConvertIndex
from collector.app.options import JobOptions
from collector.app.pipeline import run_pipeline
from collector.cli import app
from collector.core import quat
from collector.io.formats.tlio import NPY_NAME
from collector.io.formats.tum import TUM_NAME
from collector.testing.simulate import simulate
from tests.conftest import REAL_DATA, REAL_NS, assert_one_line_error, real_recording, tree_digest

runner = CliRunner()
#: The keys of RoNIN's own info.json (FORMATS.md section 3) that a RoNIN-style folder keeps.
RONIN_OWN_KEYS = (
    "imu_init_gyro_bias",
    "start_calibration",
    "gyro_integration_error",
    "grv_ori_error",
    "ekf_ori_error",
    "device",
    "start_frame",
    "length",
    "date",
    "type",
)
KNOWN_OFFSET_MS = 25.0
#: Orientation tolerance after applying a start_calibration and undoing it (float rounding).
QUAT_TOLERANCE = 1e-12


def cli(*args: object):  # type: ignore[no-untyped-def]
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One raw root built twice by `collector build`: RoNIN's format only, and tlio + parquet
    (the clock offset given, as --time-offset: one-minute walks, and the clock model is not
    what this tests)."""
    root = tmp_path_factory.mktemp("convert")
    raw = root / "raw"
    simulate(raw / "walk_a", minutes=1.0, seed=21, pose_hz=30, time_offset_ms=KNOWN_OFFSET_MS)
    simulate(raw / "walk_b", minutes=1.0, seed=22, pose_hz=60, time_offset_ms=KNOWN_OFFSET_MS)
    out = {}
    for key, formats in (("ronin", "ronin"), ("direct", "tlio,parquet")):
        options = JobOptions(formats=formats, validation=False, time_offset_s=KNOWN_OFFSET_MS / 1e3)
        result = build_dataset(raw, root / key, options, workers=1)
        assert result.exit_code == 0, [e.reason for e in result.entries]
        out[key] = root / key
    return out


def folders(dataset: Path) -> list[str]:
    return sorted(p.name for p in dataset.iterdir() if (p / "info.json").is_file())


def test_convert_of_a_build_gives_the_arrays_of_building_those_formats_directly(
    built: dict[str, Path], tmp_path: Path
) -> None:
    before = tree_digest(built["ronin"])
    converted = tmp_path / "converted"
    result = cli("convert", built["ronin"], "-o", converted, "--formats", "tlio,parquet")
    assert result.exit_code == 0, result.output
    assert tree_digest(built["ronin"]) == before  # the input is never modified
    names = folders(built["direct"])
    assert folders(converted) == names and len(names) == 2
    for name in names:
        direct, conv = built["direct"] / name, converted / name
        np.testing.assert_array_equal(np.load(conv / NPY_NAME), np.load(direct / NPY_NAME))
        for meta in ("imu0_resampled_description.json", "calibration.json"):
            assert json.loads((conv / meta).read_text()) == json.loads((direct / meta).read_text())
        a, b = pq.read_table(conv / "data.parquet"), pq.read_table(direct / "data.parquet")
        assert a.column_names == b.column_names
        for col in a.column_names:
            np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy(), err_msg=col)
        assert (conv / "sync.json").read_bytes() == (direct / "sync.json").read_bytes()
    for split in ("train", "val", "test"):  # the split lists, in RoNIN's and TLIO's names
        ronin_list = (built["direct"] / f"list_{split}.txt").read_text()
        assert (converted / f"list_{split}.txt").read_text() == ronin_list
        assert (converted / f"{split}_list.txt").read_text() == (
            built["direct"] / f"{split}_list.txt"
        ).read_text()
    index = ConvertIndex.load(converted)
    assert index.formats == ["tlio", "parquet"]
    assert all(f.written_by == "collector" and not f.absent for f in index.folders)


def _ronin_style(source: Path, folder: Path, drop_more: tuple[str, ...] = ()) -> dict:
    """Our compiled folder as RoNIN's own writer leaves it: data.hdf5 and an info.json with
    RoNIN's keys only (minus ``drop_more``); no sync.json, no manifest.json."""
    folder.mkdir(parents=True)
    shutil.copy(source / "data.hdf5", folder / "data.hdf5")
    info = json.loads((source / "info.json").read_text())
    kept = {k: info[k] for k in RONIN_OWN_KEYS if k in info and k not in drop_more}
    (folder / "info.json").write_text(json.dumps(kept))
    return info


def test_a_ronin_style_folder_lacking_keys_converts_and_says_what_is_missing(
    built: dict[str, Path], tmp_path: Path
) -> None:
    name = folders(built["ronin"])[0]
    src = tmp_path / "theirs" / name
    ours = _ronin_style(built["ronin"] / name, src, drop_more=("device",))
    result = cli("convert", src.parent, "-o", tmp_path / "out", "--formats", "tlio,parquet")
    assert result.exit_code == 0, result.output
    assert f"note: {name}: without" in result.stdout
    [entry] = ConvertIndex.load(tmp_path / "out").folders
    assert entry.written_by == "other"
    expected_absent = {
        "imu_acce_bias": "no accelerometer bias removed",
        "imu_acce_scale": "no accelerometer scale applied",
        "imu_time_offset": "no clock model",
        "imu_reference_time": "not on the device clock",
        "device": "device unknown",
        "grid_hz": "measured from synced/time",
        "sync.json": "no sync diagnostics",
        "manifest.json": "TLIO's velocity window assumes poses at the grid rate",
    }
    assert set(entry.absent) == set(expected_absent)
    for key, meaning in expected_absent.items():
        assert meaning in entry.absent[key], key
    out = tmp_path / "out" / name
    assert not (out / "sync.json").exists() and not (out / "manifest.json").exists()
    info = json.loads((out / "info.json").read_text())  # the absences, not invented values
    assert info["imu_acce_bias"] == [0.0, 0.0, 0.0] and info["imu_acce_bias_stderr"] is None
    assert info["imu_time_offset_method"] == "none" and info["device"] == "unknown"
    assert any("without imu_acce_bias" in n for n in info["notices"])
    assert info["imu_init_gyro_bias"] == ours["imu_init_gyro_bias"]  # what was given is kept

    rows = np.load(out / NPY_NAME)
    with h5py.File(src / "data.hdf5") as f:
        acce, ori = np.asarray(f["synced/acce"]), np.asarray(f["pose/tango_ori"])
        pos, time_s = np.asarray(f["pose/tango_pos"]), np.asarray(f["synced/time"])
    np.testing.assert_array_equal(rows[:, 4:7], quat.rotate(ori, acce))  # raw: no calibration
    np.testing.assert_array_equal(rows[:, 11:14], pos)
    np.testing.assert_allclose(rows[:, 0], time_s * 1e6, rtol=0, atol=1e-3)  # from 0, in us
    direct = np.load(built["direct"] / name / NPY_NAME)
    np.testing.assert_array_equal(rows[:, 1:4], direct[:, 1:4])  # the given gyro bias applied
    assert not np.array_equal(rows[:, 14:], direct[:, 14:])  # another velocity window, stated


def test_ronins_start_calibration_is_applied_to_its_orientations(
    built: dict[str, Path], tmp_path: Path
) -> None:
    """RoNIN's tango_ori may be another frame's: tango_ori * start_calibration is the IMU's."""
    name = folders(built["ronin"])[0]
    src = tmp_path / "theirs" / name
    _ronin_style(built["ronin"] / name, src)
    q_cal = quat.from_axis_angle([0.3, -0.2, 0.9], 0.7)
    info = json.loads((src / "info.json").read_text())
    info["start_calibration"] = [float(x) for x in q_cal]
    (src / "info.json").write_text(json.dumps(info))
    with h5py.File(src / "data.hdf5", "r+") as f:
        imu_ori = np.asarray(f["pose/tango_ori"])
        f["pose/tango_ori"][...] = quat.multiply(imu_ori, quat.conjugate(q_cal))
    result = cli("convert", src, "-o", tmp_path / "out", "--formats", "tlio")
    assert result.exit_code == 0, result.output
    q = np.load(tmp_path / "out" / name / NPY_NAME)[:, 7:11]  # x y z w
    back = np.column_stack([q[:, 3], q[:, :3]])
    same_sign = np.sign(np.sum(back * imu_ori, axis=1))[:, None]
    np.testing.assert_allclose(back * same_sign, imu_ori, atol=QUAT_TOLERANCE)
    info = json.loads((tmp_path / "out" / name / "info.json").read_text())
    assert info["start_calibration"] == [1.0, 0.0, 0.0, 0.0]  # applied, so identity now


def test_bad_input_is_one_line_and_exit_2(built: dict[str, Path], tmp_path: Path) -> None:
    ds = built["ronin"]
    one = ds / folders(ds)[0]
    raw = tmp_path / "raw_dump"
    raw.mkdir()
    for f in ("acce.txt", "gyro.txt"):
        (raw / f).write_text("# Created at 0\n")
    out = tmp_path / "out"
    assert_one_line_error(
        cli("convert", raw, "-o", out, "--formats", "tlio"), "not a RoNIN dataset"
    )
    assert_one_line_error(
        cli("convert", tmp_path / "nope", "-o", out, "--formats", "tlio"), "no such"
    )
    assert_one_line_error(
        cli("convert", ds, "-o", out, "--formats", "tlio,matlab"), "unknown format 'matlab'"
    )
    for source, bad in ((ds, ds), (ds, one), (ds, ds.parent), (one, one / "x")):
        assert_one_line_error(  # equal to, inside, holding the input
            cli("convert", source, "-o", bad, "--formats", "tum"),
            "would overwrite or write into the input",
        )
    assert not out.exists()
    assert cli("convert", one, "-o", out, "--formats", "tum").exit_code == 0
    assert_one_line_error(cli("convert", one, "-o", out, "--formats", "tum"), "already exists")
    assert cli("convert", one, "-o", out, "--formats", "tum", "--force").exit_code == 0
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("keep\n")
    assert_one_line_error(
        cli("convert", one, "-o", foreign, "--formats", "tum", "--force"), "not written by"
    )
    assert (foreign / "mine.txt").read_text() == "keep\n"


def test_a_dataset_holding_nan_is_refused_naming_it(built: dict[str, Path], tmp_path: Path) -> None:
    """NaN in a foreign folder's data would reach every format written from it."""
    one = tmp_path / "nan_walk"
    shutil.copytree(built["ronin"] / folders(built["ronin"])[0], one)
    with h5py.File(one / "data.hdf5", "r+") as f:
        acce = f["synced/acce"][()]
        acce[[5, 9], 1] = np.nan
        f["synced/acce"][...] = acce
    before = tree_digest(one)
    assert_one_line_error(
        cli("convert", one, "-o", tmp_path / "out", "--formats", "tum"),
        "synced/acce has 2 rows that are not finite numbers (the first is row 5)",
    )
    assert not (tmp_path / "out").exists() and tree_digest(one) == before


def test_convert_of_a_real_recording_gives_the_arrays_of_running_those_formats(
    tmp_path: Path,
) -> None:
    dump = real_recording(REAL_NS)
    compiled = run_pipeline(dump, tmp_path / "ronin", JobOptions(formats="ronin"))
    direct = run_pipeline(dump, tmp_path / "direct", JobOptions(formats="tlio,parquet"))
    result = cli(
        "convert", tmp_path / "ronin", "-o", tmp_path / "conv", "--formats", "tlio,parquet"
    )
    assert result.exit_code == 0, result.output
    assert compiled.names == direct.names
    for name in direct.names:
        a, b = tmp_path / "conv" / name, tmp_path / "direct" / name
        np.testing.assert_array_equal(np.load(a / NPY_NAME), np.load(b / NPY_NAME))
        assert pq.read_table(a / "data.parquet").equals(pq.read_table(b / "data.parquet"))


def _edited(built: dict[str, Path], tmp_path: Path, info=None, datasets=None) -> Path:  # type: ignore[no-untyped-def]
    """A copy of a built folder with ``info`` keys set (``...`` deletes one) and ``datasets``
    edited (name -> function of the array)."""
    one = tmp_path / "src" / folders(built["ronin"])[0]
    shutil.copytree(built["ronin"] / one.name, one)
    if info:
        text = json.loads((one / "info.json").read_text())
        text.update(info)
        (one / "info.json").write_text(json.dumps(text))
    with h5py.File(one / "data.hdf5", "r+") as f:
        for name, edit in (datasets or {}).items():
            f[name][...] = edit(f[name][()])
    return one


def _zero_row(k: int):  # type: ignore[no-untyped-def]
    def edit(a: np.ndarray) -> np.ndarray:
        a[k] = 0.0
        return a

    return edit


@pytest.mark.parametrize(
    ("info", "datasets", "needles"),
    [
        ({"start_calibration": [0, 0, 0, 0]}, None,
         ["info.json: start_calibration is [0, 0, 0, 0]: norm 0, not a unit quaternion"]),
        ({"start_calibration": [2.0, 0, 0, 0]}, None, ["start_calibration is [2.0, 0, 0, 0]"]),
        (None, {"pose/tango_ori": lambda a: a * 0.0},
         ["data.hdf5: pose/tango_ori has", "off unit norm (the first is row 0, norm 0)"]),
        (None, {"pose/tango_ori": lambda a: a * 2.0}, ["pose/tango_ori", "norm 2"]),
        (None, {"synced/game_rv": _zero_row(40)}, ["synced/game_rv has 1 quaternions", "row 40"]),
        (None, {"pose/tango_pos": lambda a: a * 0.0 + 1e308},
         ["pose/tango_pos has", "values no sensor produces", "1e+308"]),
    ],
)  # fmt: skip
def test_zero_or_non_unit_quaternions_and_implausible_values_are_refused(
    built: dict[str, Path],
    tmp_path: Path,
    info,
    datasets,
    needles: list[str],  # type: ignore[no-untyped-def]
) -> None:
    """A zero quaternion gives all-zero world IMU in TLIO and norm-0 TUM poses; 1e308 positions
    give inf in processed/data.csv. What validate fails, convert refuses, naming the file and the
    key or dataset; nothing is written and the input is untouched."""
    one = _edited(built, tmp_path, info, datasets)
    before = tree_digest(one)
    out = tmp_path / "out"
    assert_one_line_error(cli("convert", one, "-o", out, "--formats", "tlio,tum,imunet"), *needles)
    assert not out.exists() and tree_digest(one) == before


@pytest.mark.parametrize(
    ("dataset", "edit", "failed"),
    [
        ("synced/acce", lambda a: a * 0.0, "gravity_at_rest"),
        ("synced/acce", lambda a: a / 9.81, "gravity_at_rest"),  # in g
        ("synced/acce", lambda a: -a, "world_gravity"),  # Core Motion's sign
        ("synced/gyro", lambda a: a * 0.0, "gyro_calibrated"),
        ("synced/gyro", lambda a: -a, "gyro_calibrated"),
    ],
    ids=["acce-zero", "acce-in-g", "acce-negated", "gyro-zero", "gyro-negated"],
)  # fmt: skip
def test_data_that_validate_fails_are_refused_unless_told(
    built: dict[str, Path], tmp_path: Path, dataset: str, edit, failed: str
) -> None:
    """Finite, plausible in range, and wrong: convert wrote them as they were, exit 0, while
    validate failed the same folder. Now the same verdict, exit 1, one line naming the folder
    and the check; --no-validate converts them as they are."""
    one = _edited(built, tmp_path, None, {dataset: edit})
    before = tree_digest(one)
    report = cli("validate", one, "-o", tmp_path / "report")
    assert report.exit_code == 1 and f"FAIL    {failed}" in report.output, report.output
    out = tmp_path / "out"
    result = cli("convert", one, "-o", out, "--formats", "tlio,tum,imunet")
    assert_one_line_error(result, f"{one}: fails the check", failed, "--no-validate", code=1)
    assert not out.exists() and tree_digest(one) == before
    result = cli("convert", one, "-o", out, "--formats", "tum", "--no-validate")
    assert result.exit_code == 0, result.output
    assert (out / one.name / TUM_NAME).is_file()


@pytest.mark.parametrize(
    "edits",
    [
        {"synced/gyro": lambda a: np.roll(a, 1, axis=0)},  # 5 ms behind, at 200 Hz
        {  # a still phone: two streams of sensor noise
            "synced/gyro": lambda a: np.random.default_rng(1).normal(0, 0.005, a.shape),
            "synced/gyro_uncalib": lambda a: np.random.default_rng(2).normal(0, 0.005, a.shape),
        },
    ],
    ids=["one-row-behind", "still-noise"],
)
def test_two_gyro_streams_of_one_motion_pass_gyro_calibrated(
    built: dict[str, Path], tmp_path: Path, edits
) -> None:
    """Recorders that log both gyros log two sensor streams: Core Motion's calibrated gyro lags
    its raw one by a sample (the shared iPhone recording), and a still phone's two differ by
    their noise. Good data, not a failed check."""
    from collector.app.validate import evaluate

    one = _edited(built, tmp_path, {"imu_init_gyro_bias": [0.0, 0.0, 0.0]}, edits)
    [check] = [c for c in evaluate(one, "compiled").checks if c.id == "gyro_calibrated"]
    assert check.status == "pass", check


def test_the_shared_iphone_recordings_two_gyros_pass_gyro_calibrated(tmp_path: Path) -> None:
    """Its Core Motion gyros are two streams a sample apart (7 % of the gyro's RMS): a check
    that compared them row by row failed this real recording."""
    from collector.app.validate import evaluate

    dump = REAL_DATA / "real" / "ios-coremotion-arkit" / "20190621173834"
    if not dump.is_dir():
        pytest.skip(f"shared real iPhone recording not present at {dump}")
    result = run_pipeline(dump, tmp_path / "out", JobOptions(formats="ronin", validation=False))
    [name] = result.names
    [check] = [c for c in evaluate(tmp_path / "out" / name, "compiled").checks
               if c.id == "gyro_calibrated"]  # fmt: skip
    assert check.status == "pass" and 0.02 < float(check.details["fraction"]) < 0.2, check


def test_a_gyro_calibrated_online_passes_gyro_calibrated(
    built: dict[str, Path], tmp_path: Path
) -> None:
    """RoNIN's own writer takes the phone's calibrated gyro, whose bias estimate moves slowly
    away from imu_init_gyro_bias: a ramp to 0.02 rad/s is good data, not a failed check."""
    from collector.app.validate import evaluate

    def ramp(a: np.ndarray) -> np.ndarray:
        return a + np.linspace(0.0, 0.02, len(a))[:, None] * np.array([0.6, -0.8, 0.0])

    one = _edited(built, tmp_path, None, {"synced/gyro": ramp})
    [check] = [c for c in evaluate(one, "compiled").checks if c.id == "gyro_calibrated"]
    assert check.status == "pass" and 0.011 < float(check.value or 0) < 0.012, check


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("start_calibration", [1, 0], "start_calibration is [1, 0]: list should have at least 4"),
        ("start_calibration", "x", 'start_calibration is "x": input should be a valid list'),
        ("imu_init_gyro_bias", [0.0, "0", 0.0], 'imu_init_gyro_bias is [0.0, "0", 0.0]: item 1'),
        ("imu_acce_bias", [float("nan"), 0, 0], "imu_acce_bias is [NaN, 0, 0]"),
        ("imu_acce_scale", [0, 0, 0], "imu_acce_scale is [0, 0, 0]: a scale of 0 or less"),
        ("grid_hz", 0, "grid_hz is 0: input should be greater than 0"),
        ("imu_time_offset", "25 ms", 'imu_time_offset is "25 ms"'),
        ("segment", 1.5, "segment is 1.5"),
        ("device", 5, "device is 5: input should be a valid string (expected a string)"),
    ],
)
def test_info_keys_of_a_wrong_type_or_shape_are_refused_naming_key_value_and_expected(
    built: dict[str, Path], tmp_path: Path, key: str, value: object, needle: str
) -> None:
    one = _edited(built, tmp_path, {key: value})
    before = tree_digest(one)
    out = tmp_path / "out"
    assert_one_line_error(
        cli("convert", one, "-o", out, "--formats", "tum"),
        f"{one / 'info.json'}: {needle}",
        "expected",
    )
    assert not out.exists() and tree_digest(one) == before


def test_a_null_key_is_an_absent_one(built: dict[str, Path], tmp_path: Path) -> None:
    """A null is what the folder does not say: stated as absent, never a traceback."""
    nulls = {"start_calibration": None, "segment": None, "notices": None, "grid_hz": None}
    one = _edited(built, tmp_path, nulls)
    result = cli("convert", one, "-o", tmp_path / "out", "--formats", "tum")
    assert result.exit_code == 0, result.output
    [entry] = ConvertIndex.load(tmp_path / "out").folders
    assert {"start_calibration", "grid_hz"} <= set(entry.absent)


def test_a_start_frame_at_or_past_the_row_count_is_refused(
    built: dict[str, Path], tmp_path: Path
) -> None:
    """RoNIN's loader slices [start_frame:]: at the row count or past it, it reads no row."""
    one = _edited(built, tmp_path)
    with h5py.File(one / "data.hdf5", "r") as f:
        rows = len(f["synced/time"])
    for start in (rows, 999999):
        text = json.loads((one / "info.json").read_text())
        text["start_frame"] = start
        (one / "info.json").write_text(json.dumps(text))
        before = tree_digest(one)
        out = tmp_path / f"out{start}"
        assert_one_line_error(
            cli("convert", one, "-o", out, "--formats", "tlio"),
            f"{one / 'info.json'}: start_frame is {start}: not below the {rows} rows",
            f"expected an integer of at least 0 and below {rows}",
        )
        assert not out.exists() and tree_digest(one) == before
    text["start_frame"] = rows - 1  # one row left: read as before
    (one / "info.json").write_text(json.dumps(text))
    assert cli("convert", one, "-o", tmp_path / "last", "--formats", "tlio").exit_code == 0
