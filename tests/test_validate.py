"""``collector validate``: checks, verdicts, report files, exit codes, inputs left untouched.

Small simulations (1 minute) shared per module; compiled recordings come from the real pipeline
when it is importable and from :mod:`tests.compiled_fixture` (FORMATS.md section 3) otherwise.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from collector import checks as ck
from collector.app.schemas import packaged, render
from collector.app.validate import default_report_dir, detect_kind, validate_outputs, validate_path
from collector.checks import CHECKS
from collector.cli import app
from collector.core.errors import ValidationError
from collector.io.inputs.base import default_recipe
from collector.model.recipe import CheckSettings, load_recipe
from collector.model.report import (
    INDEX_HTML,
    REPORT_HTML,
    REPORT_JSON,
    Check,
    DatasetReport,
    Report,
)
from collector.report.page import render_html, summary_text
from collector.testing.simulate import DEFAULT_TIME_OFFSET_MS, simulate
from tests.compiled_fixture import make_compiled
from tests.conftest import REAL_MS, REAL_NS, real_recording, tree_digest

runner = CliRunner()

#: Where the injected gyro hole starts and how long it is (s after the first IMU sample).
HOLE_AT_S, HOLE_S = 30.0, 1.0
#: Every DUP_EVERY-th accelerometer row is written twice (10 %: over the 5 % fail level).
DUP_EVERY = 10
SIM_MINUTES = 1.0


def _have_pipeline() -> bool:
    try:
        import collector.app.pipeline  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("validate")


@pytest.fixture(scope="module")
def sim_dump(work: Path) -> Path:
    dump = work / "walk"
    simulate(dump, minutes=SIM_MINUTES, seed=3, imu_hz=500.0)
    return dump


def _edit_rows(path: Path, edit) -> None:  # type: ignore[no-untyped-def]
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + "".join(edit(lines[1:])))


@pytest.fixture(scope="module")
def bad_dump(work: Path, sim_dump: Path) -> Path:
    """The clean dump with a 1 s hole in gyro.txt and duplicated rows in acce.txt."""
    dump = work / "walk_bad"
    shutil.copytree(sim_dump, dump, ignore=shutil.ignore_patterns("truth"))
    t0 = int((dump / "gyro.txt").read_text().splitlines()[1].split()[0])
    lo, hi = t0 + int(HOLE_AT_S * 1e9), t0 + int((HOLE_AT_S + HOLE_S) * 1e9)
    _edit_rows(
        dump / "gyro.txt", lambda rows: [r for r in rows if not lo <= int(r.split()[0]) < hi]
    )
    _edit_rows(
        dump / "acce.txt",
        lambda rows: [r for i, r in enumerate(rows) for _ in range(2 if i % DUP_EVERY == 0 else 1)],
    )
    return dump


@pytest.fixture(scope="module")
def compiled(work: Path, sim_dump: Path) -> Path:
    """A compiled recording of the clean walk: pipeline output when available, else fixture."""
    if _have_pipeline():
        from collector.app.pipeline import run_pipeline

        result = run_pipeline(sim_dump, work / "dataset")
        return Path(result.outputs[0])
    return make_compiled(sim_dump, work / "dataset" / sim_dump.name)


@pytest.fixture(scope="module")
def fixture_dataset(work: Path, sim_dump: Path) -> Path:
    """Two hand-built compiled recordings: one right, one with orientations left in Y-up."""
    root = work / "fixture_dataset"
    make_compiled(sim_dump, root / "good")
    make_compiled(sim_dump, root / "frame_bug", frame_bug=True)
    return root


@pytest.fixture(scope="module")
def clean_report(work: Path, sim_dump: Path) -> Report:
    report = validate_path(sim_dump, work / "reports" / "clean")
    assert isinstance(report, Report)
    return report


@pytest.fixture(scope="module")
def bad_report(work: Path, bad_dump: Path) -> tuple[Report, Path]:
    out = work / "reports" / "bad"
    report = validate_path(bad_dump, out)
    assert isinstance(report, Report)
    return report, out


def _by(report: Report, check_id: str, stream: str | None = None) -> Check:
    found = [c for c in report.checks if c.id == check_id and c.stream == stream]
    assert len(found) == 1, (check_id, stream, [c.label for c in report.checks])
    return found[0]


def _bad(report: Report) -> list[str]:
    return [f"{c.label}: {c.message}" for c in report.checks if c.status in ("fail", "warn")]


# --- verdicts ---------------------------------------------------------------------------------


def test_clean_simulated_dump_passes(clean_report: Report) -> None:
    assert clean_report.status == "pass", _bad(clean_report)
    assert clean_report.input_kind == "raw_dump"
    for stream in ("acce", "gyro", "game_rv", "pose_sensor"):
        assert _by(clean_report, "gaps", stream).status == "pass"
        assert _by(clean_report, "rate", stream).status == "pass"
    assert _by(clean_report, "static_start").value == pytest.approx(5.0, abs=0.6)
    assert _by(clean_report, "gravity_at_rest").value == pytest.approx(9.81, abs=0.2)
    assert _by(clean_report, "world_gravity").status == "pass"
    assert _by(clean_report, "gt_source").value == "pose_sensor"
    # the clock is judged as collector run judges it; the other sync checks need a compiled
    # recording
    clock = _by(clean_report, "clock_offset")
    assert clock.status == "pass", clock.message
    assert clock.details["offset_s"] == pytest.approx(DEFAULT_TIME_OFFSET_MS / 1e3, abs=1e-3)
    assert _by(clean_report, "camera_to_imu").status == "skip"


def test_clean_compiled_recording_passes(compiled: Path) -> None:
    report = validate_path(compiled)
    assert isinstance(report, Report)
    assert report.input_kind == "compiled"
    assert report.status in ("pass", "warn") and not report.failed(), _bad(report)
    for cid in (
        "compiled_contract",
        "grid_uniform",
        "world_gravity",
        "world_gyro",
        "grv_drift",
        "clock_offset",
    ):
        assert _by(report, cid).status == "pass", _by(report, cid).message
    assert _by(report, "clock_offset").details["offset_s"] == pytest.approx(0.023, abs=0.003)
    assert (compiled / REPORT_JSON).is_file() and (compiled / REPORT_HTML).is_file()


def test_gyro_hole_and_duplicated_acce_rows_fail_with_those_reasons(
    bad_report: tuple[Report, Path],
) -> None:
    report, _ = bad_report
    assert report.status == "fail"
    failed = {(c.id, c.stream) for c in report.failed()}
    assert failed == {("gaps", "gyro"), ("duplicates", "acce")}, _bad(report)
    gap = _by(report, "gaps", "gyro")
    assert gap.value == pytest.approx(HOLE_S, abs=0.01)
    where = gap.details["where"]
    assert isinstance(where, list) and len(where) == 1
    assert where[0][0] == pytest.approx(HOLE_AT_S, abs=0.05)  # type: ignore[index]
    dup = _by(report, "duplicates", "acce")
    assert dup.value == pytest.approx(1 / (DUP_EVERY + 1), abs=0.01)
    assert _by(report, "gaps", "acce").status == "pass"


def test_tracking_gap_warns_once_and_is_split_out_by_the_pipeline(work: Path) -> None:
    dump = work / "walk_gap"
    simulate(dump, minutes=0.75, seed=4, imu_hz=500.0, gap_s=2.0)
    report = validate_path(dump, work / "reports" / "gap")
    assert isinstance(report, Report)
    assert report.status == "warn"
    assert [c.label for c in report.warned()] == ["pose_sensor gt_tracking_gaps"], _bad(report)
    assert _by(report, "gt_tracking_gaps", "pose_sensor").value == pytest.approx(2.0, abs=0.1)
    assert _by(report, "gaps", "pose_sensor").details["count"] == 1
    if not _have_pipeline():
        return
    from collector.app.pipeline import run_pipeline

    result = run_pipeline(dump, work / "gap_dataset")
    assert len(result.outputs) == 2
    first, second = (validate_path(Path(p)) for p in result.outputs)
    assert isinstance(first, Report) and isinstance(second, Report)
    assert first.status == second.status == "pass", _bad(first) + _bad(second)
    assert _by(second, "static_start").status == "skip"
    assert "split out" in _by(second, "gt_tracking_gaps", "pose_sensor").message


def test_frame_mistake_fails_world_gravity(fixture_dataset: Path) -> None:
    good = validate_path(fixture_dataset / "good")
    bad = validate_path(fixture_dataset / "frame_bug")
    assert isinstance(good, Report) and isinstance(bad, Report)
    assert good.status == "pass", _bad(good)
    assert _by(bad, "world_gravity").status == "fail"
    assert _by(bad, "world_gravity").value == pytest.approx(90.0, abs=2.0)


def test_accelerometer_axes_that_do_not_match_the_poses_fail_world_gravity(
    sim_dump: Path, tmp_path: Path
) -> None:
    """acce.txt with its x and y swapped: its gravity is then far from every axis of the pose
    world, so the output world's vertical comes from the accelerometer itself and its world
    gravity looks perfect; the check fails and says why."""
    dump = tmp_path / "raw" / "swapped"
    shutil.copytree(sim_dump, dump)
    rows = (dump / "acce.txt").read_text().splitlines()
    swap = [" ".join([p[0], p[2], p[1], p[3]]) if len(p := ln.split()) == 4 and ln[0] != "#"
            else ln for ln in rows]  # fmt: skip
    (dump / "acce.txt").write_text("\n".join(swap) + "\n")
    res = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
    assert res.exit_code == 1, res.output
    report = json.loads((tmp_path / "ds" / "swapped" / REPORT_JSON).read_text())
    check = next(c for c in report["checks"] if c["id"] == "world_gravity")
    assert check["status"] == "fail" and check["value"] < 2.5  # level only by construction
    assert "acce.txt's axes do not match the gyroscope and the poses" in check["message"]
    sync = json.loads((tmp_path / "ds" / "swapped" / "sync.json").read_text())
    assert sync["up_axis_tilt_deg"] == 0.0  # not snapped to a pose-world axis: as measured
    unchecked = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "nv"), "--no-validate"])
    assert unchecked.exit_code == 1, unchecked.output  # not a success without the checks either
    assert "measured up direction is more than" in unchecked.output
    built = runner.invoke(app, ["build", str(dump.parent), "-o", str(tmp_path / "built")])
    assert built.exit_code == 1, built.output  # a dataset does not take it in
    (entry,) = json.loads((tmp_path / "built" / "dataset.json").read_text())["recordings"]
    assert entry["status"] == "failed" and "acce.txt's axes" in entry["reason"]


def test_missing_info_key_breaks_the_contract(work: Path, sim_dump: Path) -> None:
    folder = make_compiled(sim_dump, work / "broken" / "no_bias")
    info = json.loads((folder / "info.json").read_text())
    del info["grv_ori_error"]
    (folder / "info.json").write_text(json.dumps(info))
    with h5py.File(folder / "data.hdf5", "a") as f:
        del f["synced/game_rv"]
    report = validate_path(folder)
    assert isinstance(report, Report)
    contract = _by(report, "compiled_contract")
    assert contract.status == "fail"
    assert "grv_ori_error" in contract.message and "synced/game_rv" in contract.message
    assert _by(report, "grv_drift").status == "skip"


def test_nan_rows_fail_only_non_finite_without_sync_or_manifest(work: Path, sim_dump: Path) -> None:
    folder = make_compiled(sim_dump, work / "broken" / "nan_rows")
    (folder / "sync.json").unlink()
    (folder / "manifest.json").unlink()
    with h5py.File(folder / "data.hdf5", "a") as f:
        acce = f["synced/acce"][()]
        acce[3000:3010] = np.nan
        del f["synced/acce"]
        f["synced/acce"] = acce
    report = validate_path(folder)
    assert isinstance(report, Report)
    assert [c.label for c in report.failed()] == ["acce non_finite"], _bad(report)
    assert not report.warned(), _bad(report)
    assert _by(report, "clock_offset").status == "skip"
    assert any("no sync.json" in n for n in report.notes)


@pytest.mark.parametrize("name", ["sync.json", "manifest.json"])
def test_a_damaged_sync_or_manifest_is_refused_not_skipped(
    compiled: Path, tmp_path: Path, name: str
) -> None:
    """Skipping the checks of a damaged file would pass the folder unseen: one line naming the
    file, and the two ways out (removing it validates without its checks)."""
    folder = tmp_path / compiled.name
    shutil.copytree(compiled, folder)
    for report_file in (REPORT_JSON, REPORT_HTML):
        (folder / report_file).unlink(missing_ok=True)
    (folder / name).write_text('{"recording": 5')
    res = runner.invoke(app, ["validate", str(folder)])
    assert res.exit_code == 2, res.output
    (line,) = res.stderr.strip().splitlines()
    assert f"{folder / name}: {name} is damaged" in line and f"remove {name}" in line
    assert not (folder / REPORT_JSON).exists()
    (folder / name).unlink()
    assert runner.invoke(app, ["validate", str(folder)]).exit_code == 0


def test_gap_bridged_inside_a_compiled_segment_fails(work: Path, sim_dump: Path) -> None:
    from collector.model.diagnostics import SplitPoint, SyncDiagnostics

    folder = make_compiled(sim_dump, work / "broken" / "bridged")
    sync = SyncDiagnostics.load(folder)
    seg = sync.segments[0]
    start = seg.start_ns + 20_000_000_000
    sync.splits = [SplitPoint(stream="gyro", start_ns=start, end_ns=start + 400_000_000, gap_s=0.4)]
    sync.save(folder)
    report = validate_path(folder)
    assert isinstance(report, Report)
    gap = _by(report, "gaps", "gyro")
    assert gap.status == "fail" and gap.value == pytest.approx(0.4)
    assert "at 20.0 s" in gap.message and "bridged" in gap.message


def test_dataset_folder_summarises_and_links(fixture_dataset: Path, work: Path) -> None:
    out = work / "reports" / "dataset"
    ds = validate_path(fixture_dataset, out)
    assert isinstance(ds, DatasetReport)
    assert ds.status == "fail"
    assert {s.name: s.status for s in ds.recordings} == {"frame_bug": "fail", "good": "pass"}
    assert ds.recordings[0].failed == ["world_gravity"]
    page = (out / INDEX_HTML).read_text()  # the same dataset page collector build writes
    for s in ds.recordings:
        assert f'href="{s.report}"' in page
        assert (out / s.report).is_file()
    assert DatasetReport.load(out / REPORT_JSON).recordings == ds.recordings


def test_recipe_thresholds_override_defaults(work: Path, bad_dump: Path) -> None:
    recipe = work / "lenient.toml"
    recipe.write_text(
        'name = "lenient"\nlayout = "arcore-android"\n[rates]\nacce = 500.0\n'
        "gyro = 500.0\n[checks]\nimu_gap_fail_s = 2.0\n"
        "duplicate_fail_fraction = 0.5\n"
    )
    report = validate_path(bad_dump, work / "reports" / "lenient", recipe)
    assert isinstance(report, Report)
    assert report.recipe.endswith("lenient.toml")
    assert _by(report, "gaps", "gyro").status == "pass"
    assert _by(report, "duplicates", "acce").status == "warn"
    assert load_recipe(recipe).checks.imu_gap_fail_s == 2.0


def test_shipped_recipes_state_the_issue_defaults() -> None:
    cs = default_recipe("arcore-android").checks
    assert cs.imu_gap_fail_s == 0.1
    assert cs.duplicate_warn_fraction == 0.01
    assert cs.world_gravity_fail_deg == 5.0
    assert CheckSettings().offset_confidence_warn == 0.5


# --- inputs untouched, report location --------------------------------------------------------


def test_raw_dump_is_byte_for_byte_unchanged(work: Path, sim_dump: Path) -> None:
    before = tree_digest(sim_dump)
    validate_path(sim_dump, work / "reports" / "untouched")
    assert tree_digest(sim_dump) == before


def test_compiled_recording_only_gains_the_report(compiled: Path) -> None:
    before = {k: v for k, v in tree_digest(compiled).items() if k not in (REPORT_JSON, REPORT_HTML)}
    validate_path(compiled)
    after = tree_digest(compiled)
    assert {k: v for k, v in after.items() if k not in (REPORT_JSON, REPORT_HTML)} == before
    assert set(after) - set(before) == {REPORT_JSON, REPORT_HTML}


def test_raw_dump_report_defaults_beside_the_cwd_never_inside(
    work: Path, sim_dump: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(work)
    assert default_report_dir(sim_dump, "raw_dump") == work / f"{sim_dump.name}_report"
    with pytest.raises(ValidationError, match="inside the raw dump"):
        validate_path(sim_dump, sim_dump / "report")
    assert not (sim_dump / "report").exists()


def test_detect_kind(work: Path, sim_dump: Path, compiled: Path, fixture_dataset: Path) -> None:
    assert detect_kind(sim_dump) == "raw_dump"
    assert detect_kind(compiled) == "compiled"
    assert detect_kind(fixture_dataset) == "dataset"
    with pytest.raises(ValidationError, match="not a raw dump"):
        detect_kind(work / "reports")


def test_ingested_recording_is_validated(work: Path, sim_dump: Path) -> None:
    from collector.app.ingest import ingest

    rec = work / "ingested"
    ingest(sim_dump, rec)
    before = tree_digest(rec)
    report = validate_path(rec)
    assert isinstance(report, Report)
    assert report.input_kind == "recording" and report.status == "pass", _bad(report)
    after = tree_digest(rec)
    assert {k: after[k] for k in before} == before


def test_validate_outputs_reports_each_compiled_folder(compiled: Path) -> None:
    (report,) = validate_outputs([compiled])
    assert report.recording == compiled.name
    assert Report.load(compiled / REPORT_JSON).status == report.status


# --- the report files -------------------------------------------------------------------------


def test_report_json_follows_the_exported_schema(bad_report: tuple[Report, Path]) -> None:
    report, out = bad_report
    schema_file = packaged() / "report.schema.json"
    assert schema_file.read_text() == render(Report), "run python -m collector.app.schemas"
    assert (packaged() / "dataset_report.schema.json").read_text() == render(DatasetReport)
    schema = json.loads(schema_file.read_text())
    data = json.loads((out / REPORT_JSON).read_text())
    assert set(schema["required"]) <= set(data)
    check_required = schema["$defs"]["Check"]["required"]
    assert all(set(check_required) <= set(c) for c in data["checks"])
    assert Report.model_validate(data) == report.model_copy(update={"figures": data["figures"]})
    assert data["counts"]["fail"] == 2


def test_check_ids_are_a_closed_documented_set(clean_report: Report) -> None:
    for cid, spec in CHECKS.items():
        for function in spec.functions.values():
            doc = sys.modules[function.__module__].__doc__ or ""
            assert f"``{cid}``" in doc, f"{cid} is not documented in {function.__module__}"
    for c in clean_report.checks:
        assert c.section == CHECKS[c.id].section
    with pytest.raises(ValueError, match="unknown check id"):
        ck.make_check("no_such_check", "pass", "x")


def test_html_is_self_contained_and_orders_failures_first(bad_report: tuple[Report, Path]) -> None:
    report, out = bad_report
    page = (out / REPORT_HTML).read_text()
    assert "<script" not in page and "<link" not in page and "@import" not in page
    assert "http://" not in page and "https://" not in page
    assert page.count('src="data:image/png;base64,') == len(report.figures) >= 5
    assert set(report.figures) >= {
        "trajectory",
        "timeline",
        "intervals",
        "orientation_error",
        "world_frame",
    }
    attention = page.index('id="attention"')
    assert attention < page.index("gaps") < page.index("<figure")
    assert page.index("FAIL") < attention


def test_html_escapes_text(clean_report: Report) -> None:
    evil = clean_report.model_copy(
        update={
            "recording": "<script>alert(1)</script>",
            "checks": [
                ck.make_check("gaps", "fail", 'x <img src=x onerror="alert(2)">', stream="gyro")
            ],
        }
    )
    page = render_html(evil, [])
    assert "<script>alert" not in page and "<img src=x" not in page
    assert "&lt;script&gt;" in page


def test_terminal_summary_names_the_failures(bad_report: tuple[Report, Path]) -> None:
    report, out = bad_report
    text = summary_text(report, out)
    assert text.splitlines()[0].startswith("walk_bad (raw dump, arcore-android): FAIL")
    assert "gyro gaps" in text and "acce duplicates" in text
    assert str(out / REPORT_HTML) in text


# --- pure checks -------------------------------------------------------------------------------


def test_graded_levels() -> None:
    assert ck.graded(0.5, 1.0, 2.0) == ("pass", 1.0)
    assert ck.graded(1.5, 1.0, 2.0) == ("warn", 1.0)
    assert ck.graded(2.5, 1.0, 2.0) == ("fail", 2.0)
    assert ck.graded(float("nan"), 1.0, 2.0)[0] == "fail"


def test_saturation_finds_a_clipped_accelerometer() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(10_000) / 200.0
    acce = 25.0 * np.sin(2 * np.pi * t)[:, None] + rng.normal(0, 0.05, (len(t), 3))
    cs = CheckSettings()
    check = ck.saturation_check("acce", acce, cs)
    assert check is not None and check.status == "pass"
    clipped = np.clip(acce, -19.6, 19.6)  # a 2 g sensor range
    check = ck.saturation_check("acce", clipped, cs)
    assert check is not None and check.status in ("warn", "fail")
    assert "19.6" in check.message


# --- real recordings --------------------------------------------------------------------------


@pytest.mark.parametrize("name", [REAL_NS, REAL_MS])
def test_real_recordings_produce_a_report(name: str, work: Path) -> None:
    dump = real_recording(name)
    before = tree_digest(dump)
    out = work / "reports" / f"real_{name}"
    report = validate_path(dump, out)
    assert isinstance(report, Report)
    assert (out / REPORT_HTML).stat().st_size > 50_000
    assert _by(report, "gt_source").value == "pose_sensor"
    assert not report.failed(), _bad(report)
    if _have_pipeline():
        from collector.app.pipeline import run_pipeline

        result = run_pipeline(dump, work / "real_dataset")
        ds = validate_path(work / "real_dataset")
        assert isinstance(ds, DatasetReport)
        for folder in result.outputs:
            rep = Report.load(Path(folder) / REPORT_JSON)
            assert not rep.failed(), _bad(rep)
            assert _by(rep, "world_gravity").status == "pass"
    assert tree_digest(dump) == before


# --- CLI ---------------------------------------------------------------------------------------


def test_cli_exit_codes(work: Path, sim_dump: Path, bad_dump: Path) -> None:
    ok = runner.invoke(app, ["validate", str(sim_dump), "-o", str(work / "cli" / "ok")])
    assert ok.exit_code == 0, ok.output
    assert "PASS" in ok.output and (work / "cli" / "ok" / REPORT_HTML).is_file()
    bad = runner.invoke(app, ["validate", str(bad_dump), "-o", str(work / "cli" / "bad")])
    assert bad.exit_code == 1, bad.output
    assert "gyro gaps" in bad.output and "acce duplicates" in bad.output
    missing = runner.invoke(app, ["validate", str(work / "nope")])
    assert missing.exit_code == 2 and "no such file" in missing.output
    (work / "cli" / "empty").mkdir()
    other = runner.invoke(app, ["validate", str(work / "cli" / "empty")])
    assert other.exit_code == 2 and "not a raw dump" in other.output
    recipe = runner.invoke(
        app,
        [
            "validate",
            str(sim_dump),
            "-o",
            str(work / "cli" / "r"),
            "--recipe",
            str(work / "missing.toml"),
        ],
    )
    assert recipe.exit_code == 2 and "recipe file not found" in recipe.output
    (work / "cli" / "a_file").write_text("")
    unwritable = runner.invoke(app, ["validate", str(sim_dump), "-o", str(work / "cli" / "a_file")])
    assert unwritable.exit_code == 2 and "cannot write the report" in unwritable.output


def test_cli_help_has_examples() -> None:
    result = runner.invoke(app, ["validate", "--help"])
    assert result.exit_code == 0
    assert "Example" in result.output and "REPORT_DIR" in result.output


# --- every value a consumer reads is judged ---------------------------------------------------


def _hostile_copy(compiled: Path, tmp_path: Path, *, sidecars: bool = True) -> Path:
    """A copy of the compiled walk without its reports (``sidecars=False``: without sync.json
    and manifest.json either, like RoNIN's own folders)."""
    folder = tmp_path / compiled.name
    shutil.copytree(compiled, folder)
    names = [REPORT_JSON, REPORT_HTML] + ([] if sidecars else ["sync.json", "manifest.json"])
    for name in names:
        (folder / name).unlink(missing_ok=True)
    return folder


def _set(folder: Path, name: str, edit) -> None:  # type: ignore[no-untyped-def]
    with h5py.File(folder / "data.hdf5", "r+") as f:
        f[name][...] = edit(f[name][()])


def _nan_row(a: np.ndarray) -> np.ndarray:
    a[100, 1] = np.nan
    return a


@pytest.mark.parametrize(
    ("dataset", "edit", "sidecars", "failed"),
    [
        ("synced/gyro", _nan_row, True, "synced/gyro non_finite"),
        ("synced/gyro", _nan_row, False, "gyro non_finite"),
        ("pose/tango_pos", _nan_row, False, "pose/tango_pos non_finite"),
        ("pose/tango_ori", lambda a: a * 2.0, False, "pose/tango_ori quaternion_norm"),
        ("pose/ekf_ori", lambda a: a * 0.0, True, "pose/ekf_ori quaternion_norm"),
    ],
)
def test_every_dataset_a_consumer_reads_is_judged(
    compiled: Path,
    tmp_path: Path,
    dataset: str,
    edit,
    sidecars: bool,
    failed: str,  # type: ignore[no-untyped-def]
) -> None:
    """synced/gyro used to go unjudged beside synced/gyro_uncalib, and without a manifest the
    poses too: RoNIN's loader reads each of them."""
    folder = _hostile_copy(compiled, tmp_path, sidecars=sidecars)
    _set(folder, dataset, edit)
    report = validate_path(folder)
    assert isinstance(report, Report)
    assert failed in [c.label for c in report.failed()], _bad(report)


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("start_calibration", [1, 0], "start_calibration is [1, 0]: list should have at least 4"),
        ("start_calibration", "x", 'start_calibration is "x": input should be a valid list'),
        ("start_calibration", [0, 0, 0, 0], "start_calibration is [0, 0, 0, 0]: norm 0, not a"),
        ("start_calibration", None, "start_calibration is null: RoNIN's loader reads it"),
        ("imu_acce_scale", [0, 0, 0], "imu_acce_scale is [0, 0, 0]: a scale of 0 or less"),
        ("ekf_ori_error", "1e6", 'ekf_ori_error is "1e6": input should be a valid number'),
    ],
)
def test_info_keys_a_consumer_reads_are_type_and_shape_checked(
    compiled: Path, tmp_path: Path, key: str, value: object, needle: str
) -> None:
    """validate used to pass what convert choked on: the key, its value and what is expected."""
    folder = _hostile_copy(compiled, tmp_path)
    info = json.loads((folder / "info.json").read_text())
    info[key] = value
    (folder / "info.json").write_text(json.dumps(info))
    report = validate_path(folder)
    assert isinstance(report, Report)
    contract = _by(report, "compiled_contract")
    assert contract.status == "fail" and f"info.json {needle}" in contract.message
    assert "(expected " in contract.message


@pytest.mark.parametrize("sidecars", [True, False])
def test_an_all_zero_orientation_fails_with_a_report_not_a_traceback(
    compiled: Path, tmp_path: Path, sidecars: bool
) -> None:
    """Its world-frame figures have nothing finite to draw: each says so in its panel."""
    folder = _hostile_copy(compiled, tmp_path, sidecars=sidecars)
    _set(folder, "pose/tango_ori", lambda a: a * 0.0)
    out = tmp_path / "report"
    result = runner.invoke(app, ["validate", str(folder), "-o", str(out)])
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    report = Report.model_validate_json((out / REPORT_JSON).read_text())
    stream = "pose_sensor" if sidecars else "pose/tango_ori"
    assert _by(report, "quaternion_norm", stream).status == "fail"
    html = (out / REPORT_HTML).read_text()
    assert "Not drawn: no window where both angular velocities are finite" in html


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda t: np.where(np.arange(len(t)) == 100, np.nan, t), "synced/time at row 100 is nan"),
        (lambda t: t[::-1].copy(), "synced/time at row 1 is"),
        (lambda t: t * 0.0, "synced/time at row 1 is 0 s, not after row 0's 0 s"),
    ],
)
def test_a_time_axis_that_places_no_sample_is_refused_in_one_line(
    compiled: Path,
    tmp_path: Path,
    edit,
    needle: str,  # type: ignore[no-untyped-def]
) -> None:
    folder = _hostile_copy(compiled, tmp_path)
    _set(folder, "synced/time", edit)
    result = runner.invoke(app, ["validate", str(folder), "-o", str(tmp_path / "report")])
    assert result.exit_code == 2, result.output
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"collector: error: {folder / 'data.hdf5'}: {needle}"), line


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("imu_init_gyro_bias", [0.1, None, 0.2]),
        ("imu_init_gyro_bias", [0.1, "x", 0.2]),
        ("imu_init_gyro_bias", [[0.1], [0.0], [0.2]]),
        ("imu_acce_bias", ["0", 0, 0]),
        ("imu_acce_scale", [1, True, 1]),
        ("start_calibration", [[1], [0], [0], [0]]),
        ("imu_time_offset", "25 ms"),
    ],
)
def test_an_info_key_of_a_wrong_type_is_absent_to_the_other_checks(
    compiled: Path, tmp_path: Path, key: str, value: object
) -> None:
    """A badly typed item (None, a string) in imu_init_gyro_bias used to raise in gyro_bias: the
    key compiled_contract fails is read by no other check, and the report is still written."""
    folder = _hostile_copy(compiled, tmp_path)
    info = json.loads((folder / "info.json").read_text())
    info[key] = value
    (folder / "info.json").write_text(json.dumps(info))
    out = tmp_path / "report"
    result = runner.invoke(app, ["validate", str(folder), "-o", str(out)])
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert isinstance(result.exception, SystemExit), result.exception
    report = Report.model_validate_json((out / REPORT_JSON).read_text())
    contract = _by(report, "compiled_contract")
    assert contract.status == "fail" and f"info.json {key} is " in contract.message
    assert [c.label for c in report.failed()] == ["compiled_contract"], _bad(report)
    if key == "imu_init_gyro_bias":
        assert "info.json" not in _by(report, "gyro_bias").message


@pytest.mark.parametrize("past", [0, 1, 999999])
def test_a_start_frame_at_or_past_the_last_row_breaks_the_contract(
    compiled: Path, tmp_path: Path, past: int
) -> None:
    """RoNIN's loader slices [start_frame:]: at or past the row count it reads no row."""
    folder = _hostile_copy(compiled, tmp_path)
    with h5py.File(folder / "data.hdf5", "r") as f:
        rows = len(f["synced/time"])
    start = rows + past if past < 999999 else past
    info = json.loads((folder / "info.json").read_text())
    info["start_frame"] = start
    (folder / "info.json").write_text(json.dumps(info))
    report = validate_path(folder)
    assert isinstance(report, Report)
    contract = _by(report, "compiled_contract")
    assert contract.status == "fail", contract.message
    assert f"info.json start_frame is {start}: not below the {rows} rows of synced/time" in (
        contract.message
    )
