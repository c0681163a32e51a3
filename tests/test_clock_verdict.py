"""The clock verdict follows the data's own uncertainty: the same at every shift of the pose clock,
not vetoed by uninformative chunks, a drift kept only where the data support it.

The clock stage is run as ``collector run`` runs it (:func:`clock_diagnostics`) on the shared
real walks with their pose streams shifted in memory by known amounts, on a truncated real walk,
and on simulated walks of the hard shapes: short, slow, on an epoch-millisecond clock.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from collector.app.ingest import read_dump
from collector.cli import app
from collector.io.inputs.base import default_recipe
from collector.model.diagnostics import SyncDiagnostics
from collector.model.recording import Recording, Stream
from collector.model.streams import POSE_STREAMS
from collector.sync import clock
from collector.sync.compile import clock_diagnostics
from collector.testing.simulate import SimulationTruth, simulate
from tests.conftest import REAL_MS, REAL_NS, real_recording

#: Twenty shifts of the pose clock across +-400 ms (the search is +-1 s), in whole ms so that
#: an epoch-millisecond clock can carry them.
SHIFTS_MS = np.round(np.linspace(-400.0, 400.0, 20)).astype(int)
#: Offset minus shift against the unshifted offset, at every shift (issue: 0.05 ms).
SHIFT_INVARIANCE_S = 0.05e-3
#: Seconds of REAL_NS kept for the truncated case (the walk is 32 s long).
TRUNCATED_S = 20.0
#: The recipes' tolerance (resample.clock_tolerance_ms).
TOLERANCE_S = default_recipe("arcore-android").resample.clock_tolerance_ms * 1e-3

runner = CliRunner()


def shifted(rec: Recording, shift_ns: int) -> Recording:
    """``rec`` with every pose stream's stamps moved by ``shift_ns`` (the others untouched)."""
    streams = dict(rec.streams)
    for name in POSE_STREAMS:
        if name in streams:
            s = streams[name]
            streams[name] = Stream(s.name, s.t_ns + np.int64(shift_ns), s.values, s.columns)
    return Recording(rec.path, rec.manifest, streams)


def truncated(rec: Recording, seconds: float) -> Recording:
    """The first ``seconds`` of every stream of ``rec``, from the gyro's first stamp."""
    cut = int(rec.streams["gyro"].t_ns[0]) + round(seconds * 1e9)
    streams = {}
    for name, s in rec.streams.items():
        keep = s.t_ns < cut
        streams[name] = Stream(s.name, s.t_ns[keep], s.values[keep], s.columns)
    return Recording(rec.path, rec.manifest, streams)


def verdict(rec: Recording) -> SyncDiagnostics:
    sync = clock_diagnostics(rec, default_recipe(rec.manifest.layout))
    assert sync is not None
    return sync


def accepted(sync: SyncDiagnostics) -> bool:
    return sync.time_offset_method == "xcorr" and sync.time_offset_reliable


@pytest.mark.parametrize("case", [REAL_NS, REAL_MS, f"{REAL_NS} first 20 s"])
def test_the_verdict_and_the_offset_minus_the_shift_do_not_depend_on_the_shift(case: str) -> None:
    name = case.split()[0]
    rec = read_dump(real_recording(name), "auto")
    if "first" in case:
        rec = truncated(rec, TRUNCATED_S)
    base = verdict(rec)
    assert accepted(base), base.time_offset_note
    for shift_ms in SHIFTS_MS:
        sync = verdict(shifted(rec, int(shift_ms) * 1_000_000))
        assert accepted(sync) == accepted(base), (shift_ms, sync.time_offset_note)
        assert sync.time_offset_model == base.time_offset_model, shift_ms
        moved = sync.time_offset_s - shift_ms * 1e-3 - base.time_offset_s
        assert abs(moved) <= SHIFT_INVARIANCE_S, f"{shift_ms:+} ms: {moved * 1e3:+.4f} ms"
        assert sync.time_offset_chunks_used == base.time_offset_chunks_used


def simulated(tmp_path: Path, **spec: object) -> tuple[SimulationTruth, Recording]:
    dump = tmp_path / "walk"
    truth = simulate(dump, **spec)  # type: ignore[arg-type]
    return truth, read_dump(dump, "auto")


def worst_error_and_band(truth: SimulationTruth, sync: SyncDiagnostics) -> tuple[float, float]:
    """The applied model's worst error against the truth along its band, and the ratio of that
    error to the band (the model's own standard error) at the worst point."""
    t = np.array([b.t_ns for b in sync.time_offset_band], float)
    sigma = np.array([b.stderr_s for b in sync.time_offset_band])
    true = (truth.time_offset_ns + truth.clock_drift * (t - truth.t0_ns)) / 1e9
    ref = sync.time_offset_reference_ns
    model = sync.time_offset_s + sync.time_drift * (t - ref) / 1e9
    err = np.abs(model - true)
    return float(err.max()), float(np.max(err / sigma))


def test_a_short_walk_with_an_insignificant_drift_is_accepted_as_constant(tmp_path: Path) -> None:
    """48 s, no drift: the fitted drift is not significant, the constant is applied, and its
    error band (with the drift the walk is too short to measure) is well within the tolerance
    (the old model refused such walks for an unpinned drift)."""
    truth, rec = simulated(tmp_path, minutes=0.8, seed=3, time_offset_ms=0.4)
    sync = verdict(rec)
    assert accepted(sync), sync.time_offset_note
    assert sync.time_offset_model == "constant" and sync.time_drift == 0.0
    (_constant, line) = sync.time_offset_fits
    assert abs(line.drift) < clock.DRIFT_SIGMAS * line.drift_stderr  # recorded, not applied
    worst, ratio = worst_error_and_band(truth, sync)
    assert worst < TOLERANCE_S and ratio <= clock.BOUND_SIGMAS


@pytest.mark.parametrize("shift_ms", [-180, -40, 0, 150])
def test_an_epoch_millisecond_walk_gets_one_verdict_at_every_shift(
    tmp_path: Path, shift_ms: int
) -> None:
    """25 s on an epoch-millisecond clock: accepted at its own offset and at every shift, the
    stamps' 1 ms resolution counted in the band."""
    truth, rec = simulated(tmp_path, minutes=25 / 60, seed=7, time_offset_ms=20.0,
                           clock="epoch-ms")  # fmt: skip
    assert rec.manifest.streams["gyro"].clock_resolution_ns == 1_000_000
    sync = verdict(shifted(rec, shift_ms * 1_000_000))
    assert accepted(sync), sync.time_offset_note
    truth.time_offset_ns += shift_ms * 1_000_000
    worst, ratio = worst_error_and_band(truth, sync)
    assert worst < TOLERANCE_S and ratio <= clock.BOUND_SIGMAS
    resolution_floor = 1e-3 / np.sqrt(12)
    assert min(b.stderr_s for b in sync.time_offset_band) >= resolution_floor


def test_a_slow_walk_is_not_vetoed_by_its_uninformative_chunks(tmp_path: Path) -> None:
    """4 minutes of slow turns at -60 ms: chunks with little turning carry wide errors and
    widen nothing; the walk is accepted within its stated band."""
    truth, rec = simulated(tmp_path, minutes=4, seed=2, motion="slow", time_offset_ms=-60.0)
    sync = verdict(rec)
    assert accepted(sync), sync.time_offset_note
    worst, ratio = worst_error_and_band(truth, sync)
    assert worst < TOLERANCE_S and ratio <= clock.BOUND_SIGMAS


def chunks_at(offsets_s: list[float], stderrs_s: list[float]) -> list[clock.ChunkEstimate]:
    return [
        clock.ChunkEstimate(
            t_ns=round(10e9 * k), span_s=10.0, status="disagrees", offset_s=d, stderr_s=e
        )
        for k, (d, e) in enumerate(zip(offsets_s, stderrs_s, strict=True))
    ]


def test_an_uninformative_chunk_vetoes_nothing_and_a_tight_outlier_refuses() -> None:
    """Seven chunks at 25 ms (+- 0.3 ms) and one 6 ms away: with a 10 ms error of its own it
    moves and widens nothing; with 0.3 ms it is named and no clock is confirmed."""
    rng = np.random.default_rng(1)
    good = list(0.025 + rng.normal(0, 0.3e-3, 7))
    span = (0.0, 80.0)
    loose = clock._clock_model(chunks_at([*good, 0.031], [0.3e-3] * 7 + [10e-3]), span,
                               TOLERANCE_S, 0.0)  # fmt: skip
    alone = clock._clock_model(chunks_at(good, [0.3e-3] * 7), span, TOLERANCE_S, 0.0)
    assert loose.reliable and loose.consistent and loose.chosen is not None
    assert alone.chosen is not None
    assert loose.chosen.offset_s == pytest.approx(alone.chosen.offset_s, abs=0.01e-3)
    assert loose.error_s == pytest.approx(alone.error_s, rel=0.05)
    tight = clock._clock_model(chunks_at([*good, 0.031], [0.3e-3] * 8), span, TOLERANCE_S, 0.0)
    assert not tight.consistent and not tight.reliable
    assert "the chunk at 70.0 s gives +31.00" in tight.why


def test_a_drifting_clock_is_followed_and_the_choice_recorded(tmp_path: Path) -> None:
    truth, rec = simulated(tmp_path, minutes=3, seed=5, time_offset_ms=80.0,
                           clock_drift_ms_per_min=3.0)  # fmt: skip
    sync = verdict(rec)
    assert accepted(sync), sync.time_offset_note
    assert sync.time_offset_model == "drift" and sync.time_drift * 6e4 == pytest.approx(3, abs=0.3)
    assert [f.model for f in sync.time_offset_fits] == ["drift", "constant"]
    worst, ratio = worst_error_and_band(truth, sync)
    assert worst < TOLERANCE_S and ratio <= clock.BOUND_SIGMAS


def test_a_chunk_that_disagrees_tightly_refuses_the_walk_naming_it(tmp_path: Path) -> None:
    """The pose clock jumps by 20 ms in the middle of a brisk walk: the chunks after the jump
    are tight and 20 ms off those before; no one clock explains them, and nothing is written."""
    _truth, rec = simulated(tmp_path, minutes=1.5, seed=9, time_offset_ms=30.0)
    streams = dict(rec.streams)
    for name in POSE_STREAMS:
        s = streams[name]
        jump = np.where(s.t_ns > s.t_ns[0] + (s.t_ns[-1] - s.t_ns[0]) // 2, 20_000_000, 0)
        streams[name] = Stream(s.name, s.t_ns + jump, s.values, s.columns)
    sync = verdict(Recording(rec.path, rec.manifest, streams))
    assert sync.time_offset_method == "none" and not sync.time_offset_reliable
    note = sync.time_offset_note
    assert "not consistent with one clock" in note and "the chunk at" in note, note
    assert "--time-offset" in note


def test_a_tighter_recipe_tolerance_refuses_what_the_default_accepts(tmp_path: Path) -> None:
    _truth, rec = simulated(tmp_path, minutes=3, seed=31, motion="slow", time_offset_ms=150.0)
    shipped = default_recipe("arcore-android")
    assert accepted(clock_diagnostics(rec, shipped))
    tight = shipped.model_copy(
        update={"resample": shipped.resample.model_copy(update={"clock_tolerance_ms": 0.2})}
    )
    sync = clock_diagnostics(rec, tight)
    assert sync is not None and sync.time_offset_method == "none"
    assert "over the 0.2 ms tolerance (resample.clock_tolerance_ms" in sync.time_offset_note
    # a refused walk records the drift its chunks gave, as its fits do (it said 0)
    [line] = [f for f in sync.time_offset_fits or [] if f.model == "drift"]
    assert sync.time_drift_fitted == line.drift != 0.0


def test_validate_of_the_raw_folder_and_run_give_the_same_clock_verdict(tmp_path: Path) -> None:
    """A walk run refuses on its clock is failed by validate of the raw folder too."""
    dump = tmp_path / "raw" / "still"
    simulate(dump, minutes=0.5, seed=38, motion="still")
    ran = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
    assert ran.exit_code == 1
    checked = runner.invoke(app, ["validate", str(dump), "-o", str(tmp_path / "rep")])
    assert checked.exit_code == 1, checked.output
    report = json.loads((tmp_path / "rep" / "report.json").read_text())
    (check,) = [c for c in report["checks"] if c["id"] == "clock_offset"]
    ran_report = json.loads((tmp_path / "ds" / "still" / "report.json").read_text())
    (ran_check,) = [c for c in ran_report["checks"] if c["id"] == "clock_offset"]
    assert check["status"] == ran_check["status"] == "fail"
    # and a walk run accepts passes the raw folder's clock check
    good = tmp_path / "raw2" / "brisk"
    simulate(good, minutes=0.75, seed=36)
    checked = runner.invoke(app, ["validate", str(good), "-o", str(tmp_path / "rep2")])
    report = json.loads((tmp_path / "rep2" / "report.json").read_text())
    (check,) = [c for c in report["checks"] if c["id"] == "clock_offset"]
    assert check["status"] == "pass", check["message"]


def test_validate_of_a_raw_folder_fails_the_clock_run_refuses(tmp_path: Path) -> None:
    """Pose files of another recording never overlap the IMU: run refuses them (exit 2), and
    validate of the raw folder fails clock_offset with run's reason instead of skipping it."""
    simulate(tmp_path / "other", minutes=1, seed=7)
    dump = tmp_path / "raw" / "walk"
    simulate(dump, minutes=1, seed=8)
    for name in ("pose.txt", "android_sensor_pose.txt", "display_oriented_pose.txt"):
        (dump / name).write_bytes((tmp_path / "other" / name).read_bytes())
    ran = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
    assert ran.exit_code == 2 and "never overlaps the IMU" in ran.stderr
    checked = runner.invoke(app, ["validate", str(dump), "-o", str(tmp_path / "rep")])
    assert checked.exit_code == 1, checked.output
    report = json.loads((tmp_path / "rep" / "report.json").read_text())
    (check,) = [c for c in report["checks"] if c["id"] == "clock_offset"]
    assert check["status"] == "fail" and "never overlaps the IMU" in check["message"]


def test_a_sync_json_of_an_older_version_is_judged_by_the_default_tolerance() -> None:
    """Files written before the tolerance was recorded still warn of a segment whose chunks sit
    off the clock model (they fell back to no limit at all)."""
    from collector.model.diagnostics import SegmentSpan

    seg = SegmentSpan(name="w_s1", start_ns=0, end_ns=10**10, rows=2000, chunk_residual_s=4e-3)
    sync = SyncDiagnostics(
        recording="w", grid_hz=200.0, time_offset_s=0.02, time_offset_method="xcorr",
        time_offset_confidence=0.9, time_offset_reliable=True, ground_truth_source="pose",
        segments=[seg],
    )  # fmt: skip
    assert sync.time_offset_tolerance_s is None
    assert sync.clock_tolerance_s == TOLERANCE_S
    assert sync.segments_off_model() == [(seg, 4e-3)]
