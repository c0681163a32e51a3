"""The report's figures draw what the checks judge, and one corrupt sample never stops the report
(issue: a pose x of 1e300 raised OverflowError in the trajectory; 1.7e308 accelerometer values
sprayed RuntimeWarnings and printed "nan deg")."""

from __future__ import annotations

import base64
import io
import os
import re
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Literal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from matplotlib.figure import Figure
from PIL import Image

from collector import checks as ck
from collector.app.ingest import ingest
from collector.app.pipeline import run_pipeline
from collector.app.validate import evaluate, validate_outputs, validate_path
from collector.model.report import REPORT_HTML, Report
from collector.report import plots
from collector.report.plots import render_figures, trajectory
from collector.testing.simulate import simulate
from tests.conftest import REAL_MS, REAL_NS, real_recording

#: Raw and compiled reports of one real walk judge world gravity within this of each other: the
#: raw one rotates by the ground truth, the compiled one by RoNIN's game-rotation-vector
#: orientation with info.json's calibration (0.64 and 0.00 deg apart on the two shared walks).
RAW_VS_COMPILED_GRAVITY_DEG = 1.0
MAX_FIGURE_PX = 800


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("figures")


@pytest.fixture(scope="module")
def sim_dump(work: Path) -> Path:
    dump = work / "walk"
    simulate(dump, minutes=0.5, seed=2, imu_hz=500.0, junk_rows=False)
    return dump


def _corrupt(src: Path, dst: Path, stream: str, rows: list[int], value: float) -> Path:
    """Ingest ``src`` into ``dst``, then set the first two value columns of the given rows of
    ``stream`` to ``value``: ingest drops such rows (``implausible``), so they reach the
    validator only in a recording written by other means."""
    ingest(src, dst)
    path = dst / f"{stream}.parquet"
    table = pq.read_table(path)
    for col in table.column_names[1:3]:
        values = table[col].to_numpy().copy()
        values[rows] = value
        table = table.set_column(table.column_names.index(col), col, pa.array(values))
    pq.write_table(table, path)
    return dst


def _by(report: Report, check_id: str, stream: str | None = None) -> ck.Check:
    (found,) = [c for c in report.checks if c.id == check_id and c.stream == stream]
    return found


def test_a_pose_at_1e300_is_named_and_the_report_renders(work: Path, sim_dump: Path) -> None:
    dump = _corrupt(sim_dump, work / "walk_pose", "pose_sensor", [300], 1e300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report = validate_path(dump, work / "rep_pose")
    assert isinstance(report, Report) and report.status == "fail"
    bad = _by(report, "non_finite", "pose_sensor")
    assert bad.status == "fail" and "1e+300" in bad.message and "implausible" in bad.message
    assert "trajectory" in report.figures
    assert [c.label for c in report.failed()] == ["pose_sensor non_finite"]
    assert (work / "rep_pose" / REPORT_HTML).stat().st_size > 50_000


def test_accelerometer_at_1_7e308_is_named_without_warnings(work: Path, sim_dump: Path) -> None:
    dump = _corrupt(sim_dump, work / "walk_acce", "acce", [3000, 3001, 5000], 1.7e308)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report = validate_path(dump, work / "rep_acce")
    assert isinstance(report, Report)
    assert [c.label for c in report.failed()] == ["acce non_finite"]
    assert "3 implausible rows" in _by(report, "non_finite", "acce").message
    gravity = _by(report, "world_gravity")
    assert isinstance(gravity.value, float) and gravity.value < 2.5  # not "nan deg"
    assert "nan deg" not in (work / "rep_acce" / REPORT_HTML).read_text()


@pytest.mark.parametrize("name", [REAL_NS, REAL_MS])
def test_gravity_figure_draws_what_is_judged(name: str, work: Path) -> None:
    """Raw (ARCore's Y-up world turned Z-up) and compiled reports: the figure's last running
    value is the judged value, gravity lies along +Z in both, and the raw report says how its
    figure differs (ground-truth orientation, not RoNIN's game-rotation-vector features)."""
    dump = real_recording(name)
    raw = evaluate(dump, "raw_dump")
    result = run_pipeline(dump, work / f"ds_{name}")
    compiled = evaluate(Path(result.outputs[0]), "compiled")
    judged = []
    for ev in (raw, compiled):
        check = next(c for c in ev.checks if c.id == "world_gravity")
        world = ev.series.world
        assert world is not None
        assert float(world["judged_deg"]) == pytest.approx(check.value, abs=1e-6)
        assert float(world["running_tilt_deg"][-1]) == pytest.approx(check.value, abs=0.05)
        assert int(np.argmax(np.abs(check.details["mean"]))) == 2  # type: ignore[arg-type]
        judged.append(check)
    assert "ground-truth orientation" in judged[0].message
    assert "RoNIN features" in judged[1].message
    assert judged[0].value == pytest.approx(judged[1].value, abs=RAW_VS_COMPILED_GRAVITY_DEG)


def test_trajectory_height_is_bounded_and_speed_scale_fits_the_walk(work: Path) -> None:
    """A real walk that never stops: the colour scale starts near its slowest speed, not 0."""
    dump = real_recording(REAL_MS)
    ev = evaluate(dump, "raw_dump")
    report = Report.model_validate(
        {**_stub(ev.name), "checks": [c.model_dump() for c in ev.checks]}
    )
    fig = trajectory(ev.series, report)
    assert fig is not None and fig.height_px <= MAX_FIGURE_PX
    assert _speed_scale(fig.caption)[0] > 0.1
    # a walk 50 m long and 2 m wide: the figure stays a figure, not a tower
    assert ev.series.trajectory is not None
    t = np.linspace(0, 60, 1800)
    ev.series.trajectory = {
        "t_s": t,
        "xy": np.column_stack([np.sin(t), 50 * t / 60]),
        "speed": np.full(len(t), 1.0),
        "gap_xy": np.zeros((0, 2, 2)),
    }
    tall = trajectory(ev.series, report)
    assert tall is not None and tall.height_px <= MAX_FIGURE_PX


def _speed_scale(caption: str) -> tuple[float, float]:
    m = re.search(r"percentile[^,]*, ([0-9.]+)-([0-9.]+) m/s", caption)
    assert m, caption
    return float(m.group(1)), float(m.group(2))


def test_speed_scale_ignores_standing_still(work: Path, sim_dump: Path) -> None:
    """The simulated walk stands still for 5 s first: the scale still spans the walking speeds."""
    ev = evaluate(sim_dump, "raw_dump")
    report = Report.model_validate(
        {**_stub(ev.name), "checks": [c.model_dump() for c in ev.checks]}
    )
    fig = trajectory(ev.series, report)
    assert fig is not None
    lo, hi = _speed_scale(fig.caption)
    assert lo > 0.5 and hi < 2.0  # the simulator walks at about 0.8-1.4 m/s


def test_run_report_has_interval_histograms(work: Path, sim_dump: Path) -> None:
    from collector.io.inputs.base import default_recipe

    kept: dict[str, ck.IntervalHistogram] = {}
    rows: dict[str, int] = {}
    recipe = default_recipe("arcore-android")

    def keep(rec) -> None:  # type: ignore[no-untyped-def]
        stamps = {n: s.t_ns for n, s in rec.streams.items()}
        rows.update({n: len(t) for n, t in stamps.items()})
        kept.update(ck.interval_histograms(stamps, recipe.rates, recipe.checks))

    result = run_pipeline(sim_dump, work / "ds_hist", inspect=keep)
    (report,) = validate_outputs(result.outputs, histograms=kept)
    assert "intervals" in report.figures
    acce = kept["acce"]
    assert acce.counts.sum() == rows["acce"] - 1  # every interval of the source, binned
    assert acce.median_ms == pytest.approx(2.0, rel=0.01)  # 500 Hz
    assert acce.over_gap == 0


def _stub(name: str) -> dict:
    return {
        "status": "pass",
        "recording": name,
        "input_kind": "raw_dump",
        "input_path": "/",
        "recipe": "arcore-android",
        "generated_at": "now",
        "tool_version": "0",
        "counts": {},
    }


def test_every_figure_renders_for_the_clean_walk(work: Path, sim_dump: Path) -> None:
    ev = evaluate(sim_dump, "raw_dump")
    report = validate_path(sim_dump, work / "rep_clean")
    assert isinstance(report, Report)
    figures = render_figures(ev.series, report)
    assert {f.id for f in figures} >= {"trajectory", "timeline", "intervals", "world_frame"}
    assert all(f.height_px <= MAX_FIGURE_PX for f in figures)


def _sample_figure(layout: Literal["constrained"] | None) -> Figure:
    fig, axes = plots._new(6.0, 3.0, layout=layout)
    ax = axes[0, 0]
    ax.plot(np.arange(50.0), np.sin(np.arange(50.0) / 5), color=plots.BLUE, label="sine")
    ax.set_title("a title", y=1.0)
    ax.set_ylabel("value (m/s²)")
    fig.legend(loc="outside lower center" if layout else "lower center", frameon=False)
    return fig


@pytest.mark.parametrize("layout", ["constrained", None])
def test_figure_png_holds_the_pixels_savefig_draws(layout: Literal["constrained"] | None) -> None:
    """One draw and an RGB encoding give the picture of matplotlib's own savefig (a layout pass
    and an RGBA encoding) to the pixel, and the alpha it leaves out is opaque everywhere."""
    b64, w, h = plots._png(_sample_figure(layout))
    ours = np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))))
    buf = io.BytesIO()
    _sample_figure(layout).savefig(buf, format="png", dpi=plots.DPI, metadata={"Software": None})
    theirs = np.asarray(Image.open(buf))
    assert ours.shape == (h, w, 3) and theirs.shape == (h, w, 4)
    assert (theirs[..., 3] == 255).all()
    np.testing.assert_array_equal(ours, theirs[..., :3])


def _pngs(figures: list[plots.Figure_]) -> list[tuple[str, str]]:
    return [(f.id, f.png_b64) for f in figures]


@pytest.fixture(scope="module")
def compiled_walk(work: Path, sim_dump: Path) -> tuple[ck.Series, Report]:
    """The series and report of a compiled walk with its source's interval histograms: every
    figure has data."""
    from collector.io.inputs.base import default_recipe

    recipe = default_recipe("arcore-android")
    kept: dict[str, ck.IntervalHistogram] = {}

    def keep(rec) -> None:  # type: ignore[no-untyped-def]
        stamps = {n: s.t_ns for n, s in rec.streams.items()}
        kept.update(ck.interval_histograms(stamps, recipe.rates, recipe.checks))

    result = run_pipeline(sim_dump, work / "ds_forked", inspect=keep)
    ev = evaluate(Path(result.outputs[0]), "compiled")
    for span in ev.series.spans:
        span.histogram = kept.get(span.name)
    report = Report.model_validate(
        {**_stub(ev.name), "checks": [c.model_dump() for c in ev.checks]}
    )
    return ev.series, report


def test_figures_drawn_in_a_child_are_those_drawn_inline(
    compiled_walk: tuple[ck.Series, Report], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The child's figures come back byte for byte, in the report's order among the others."""
    series, report = compiled_walk
    enabled = plots.forked.ENABLED
    children: list[bool] = []
    start = plots.forked.start

    def spy(fn, timeout_s):  # type: ignore[no-untyped-def]
        job = start(fn, timeout_s)
        children.append(job.in_child)
        return job

    monkeypatch.setattr(plots.forked, "start", spy)
    split = render_figures(series, report)
    monkeypatch.setattr(plots.forked, "ENABLED", False)
    inline = render_figures(series, report)
    assert children == [enabled, False]
    assert [f.id for f in inline] == [m.__name__ for m in plots.FIGURES]
    assert _pngs(split) == _pngs(inline)


def test_without_interval_histograms_the_child_draws_figures_that_have_data(
    compiled_walk: tuple[ck.Series, Report], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A compiled folder validated on its own has no raw stamps: the child then draws another
    costly figure in the histograms' place, not nothing, and the report is the same."""
    series, report = compiled_walk
    bare = replace(series, spans=[replace(s, histogram=None) for s in series.spans])
    share = plots.forked_share(bare)
    assert plots.intervals not in share and len(share) == len(plots.FORKED_FIGURES)
    assert all(make(bare, report) is not None for make in share)
    split = render_figures(bare, report)
    monkeypatch.setattr(plots.forked, "ENABLED", False)
    assert _pngs(split) == _pngs(render_figures(bare, report))
    assert [f.id for f in split] == [m.__name__ for m in plots.FIGURES if m is not plots.intervals]


def test_figures_of_a_child_that_dies_are_drawn_here(
    compiled_walk: tuple[ck.Series, Report], monkeypatch: pytest.MonkeyPatch
) -> None:
    series, report = compiled_walk
    expected = _pngs(render_figures(series, report))
    parent = os.getpid()

    def dies_in_a_child(s: ck.Series, r: Report) -> plots.Figure_ | None:
        if os.getpid() != parent:
            os._exit(1)
        return plots.intervals(s, r)

    def swap(makes: tuple[plots.FigureFunction, ...]) -> tuple[plots.FigureFunction, ...]:
        return tuple(dies_in_a_child if m is plots.intervals else m for m in makes)

    monkeypatch.setattr(plots, "FIGURES", swap(plots.FIGURES))
    monkeypatch.setattr(plots, "FORKED_FIGURES", swap(plots.FORKED_FIGURES))
    assert _pngs(render_figures(series, report)) == expected
