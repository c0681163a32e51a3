"""The clock model on hard walks: chunk estimates, drift, loud failure, shifted real recordings.

Simulated walks with slow turns and a steady hand, a drifting camera clock, and a phone that
never moves; the shared real recordings with their pose files shifted by known amounts.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from collector.app.build import device_biases
from collector.app.ingest import read_dump
from collector.app.options import JobOptions
from collector.app.pipeline import PipelineResult, run_job, run_pipeline
from collector.cli import app
from collector.core import quat
from collector.core.errors import ClockOffsetError, SyncError
from collector.io.inputs.base import default_recipe
from collector.model.dataset import RecordingEntry
from collector.model.diagnostics import SyncDiagnostics
from collector.model.recording import Stream
from collector.sync import clock
from collector.sync.compile import compile_recording
from collector.testing.simulate import SimulationTruth, load_truth_table, simulate
from tests.conftest import REAL_MS, REAL_NS, real_recording
from tests.loaders import gravity_angle_deg, imunet_proposed, ronin_glob_speed

#: Brisk walks: the model against the simulator's truth, anywhere along the walk (1 ms).
OFFSET_TOLERANCE_S = 1e-3
#: The recipes' clock tolerance: no walk exits 0 further than this from the truth.
CLOCK_TOLERANCE_S = default_recipe("arcore-android").resample.clock_tolerance_ms * 1e-3
#: A shift of the pose files moves the reported offset by the shift within this (0.05 ms).
SHIFT_TOLERANCE_S = 0.05e-3
#: Segments of one recording agree within this (issue: 1 ms).
SEGMENT_AGREEMENT_S = 1e-3
#: Drift recovered within this (ms per minute), against 3 ms/min injected.
DRIFT_TOLERANCE_MS_PER_MIN = 0.3
SHIFTS_MS = (-180, -40, 25, 150)
POSE_FILES = ("pose.txt", "android_sensor_pose.txt", "display_oriented_pose.txt")
#: Pose-file time unit of each shared recording, in nanoseconds per stamp unit (FORMATS.md).
STAMP_NS = {REAL_NS: 1, REAL_MS: 1_000_000}

runner = CliRunner()


@dataclass
class Walk:
    truth: SimulationTruth
    dump: Path
    result: PipelineResult


@pytest.fixture(scope="module")
def walks(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Walk]:
    root = tmp_path_factory.mktemp("clock")
    specs = {
        "slow": dict(minutes=3, seed=31, motion="slow", time_offset_ms=150.0),
        "drift": dict(
            minutes=6, seed=32, clock_drift_ms_per_min=3.0, time_offset_ms=-40.0, acce_bias=0.25
        ),
        "gap": dict(minutes=3, seed=34, time_offset_ms=-25.0, gap_s=2.0),
        # chunk errors that wander over a few ms: a line through them once looked like a drift
        "slow_wander": dict(minutes=3, seed=42, motion="slow", time_offset_ms=25.0),
    }
    out = {}
    for name, spec in specs.items():
        dump = root / "raw" / name
        truth = simulate(dump, **spec)  # type: ignore[arg-type]
        out[name] = Walk(truth, dump, run_pipeline(dump, root / "ds"))
    return out


def truth_offset_s(truth: SimulationTruth, t_ns: np.ndarray) -> np.ndarray:
    return (truth.time_offset_ns + truth.clock_drift * (t_ns - truth.t0_ns)) / 1e9


def model_offset_s(folder: Path, t_ns: np.ndarray) -> np.ndarray:
    info = json.loads((folder / "info.json").read_text())
    start = info["imu_reference_time"]
    return info["imu_time_offset"] + info["imu_time_drift"] * (t_ns - start) / 1e9


#: Walks whose clock model the data pin (brisk turns); a 3-minute slow walk may not be.
PINNED = ("drift", "gap")


@pytest.mark.parametrize("name", ["slow", "drift", "gap", "slow_wander"])
def test_every_walk_exits_0_only_within_its_stated_band(walks: dict[str, Walk], name: str) -> None:
    """Exit 0 only within 3 of the model's own standard errors of the truth and within the
    tolerance, all along the walk (brisk walks within 1 ms); else a loud, reasoned failure."""
    walk = walks[name]
    for folder in map(Path, walk.result.outputs):
        sync = SyncDiagnostics.load(folder)
        if name not in PINNED and not sync.time_offset_reliable:
            # (an unreliable offset fails clock_offset: test_a_phone_that_never_moves_...)
            assert "not pinned along the whole walk" in sync.time_offset_note
            assert "--time-offset" in sync.time_offset_note
            # what the data suggest is still close: the refusal is about the guarantee
            assert sync.time_offset_estimate_s is not None
            truth = truth_offset_s(walk.truth, np.array([walk.truth.t0_ns]))[0]
            assert abs(sync.time_offset_estimate_s - truth) < 3 * OFFSET_TOLERANCE_S
            continue
        note = sync.time_offset_note
        assert sync.time_offset_method == "xcorr" and sync.time_offset_reliable, note
        span = sync.segments[[s.name for s in sync.segments].index(folder.name)]
        t = np.linspace(span.start_ns, span.end_ns, 20).astype(np.int64)
        err = np.abs(model_offset_s(folder, t) - truth_offset_s(walk.truth, t))
        band_t = np.array([b.t_ns for b in sync.time_offset_band], float)
        sigma = np.interp(t, band_t, [b.stderr_s for b in sync.time_offset_band])
        assert np.all(err <= clock.BOUND_SIGMAS * sigma), (err / sigma).max()
        assert err.max() < CLOCK_TOLERANCE_S, f"{folder.name}: {err.max() * 1e3:.3f} ms off"
        if name in PINNED:
            assert err.max() < OFFSET_TOLERANCE_S, f"{folder.name}: {err.max() * 1e3:.3f} ms off"
        assert sync.time_offset_stderr_s is not None and sync.time_offset_stderr_s < 1e-3
        assert sync.time_offset_chunks_agreeing >= clock.MIN_CHUNKS


def test_drifting_camera_clock_is_modelled(walks: dict[str, Walk]) -> None:
    walk = walks["drift"]
    folder = Path(walk.result.outputs[0])
    sync = SyncDiagnostics.load(folder)
    assert sync.time_drift * 6e4 == pytest.approx(3.0, abs=DRIFT_TOLERANCE_MS_PER_MIN)
    info = json.loads((folder / "info.json").read_text())
    assert info["imu_time_drift"] == sync.time_drift
    assert info["imu_time_drift_stderr"] < sync.time_drift / clock.DRIFT_SIGMAS
    # the chunk estimates themselves follow the truth (they are what the report plots)
    chunks = [c for c in sync.time_offset_chunks if c.offset_s is not None]
    assert len(chunks) >= 20
    t = np.array([c.t_ns for c in chunks])
    d = np.array([c.offset_s for c in chunks])
    assert np.median(np.abs(d - truth_offset_s(walk.truth, t))) < OFFSET_TOLERANCE_S


@pytest.mark.parametrize("name", ["slow", "slow_wander"])
def test_constant_clock_is_not_given_a_drift(walks: dict[str, Walk], name: str) -> None:
    sync = SyncDiagnostics.load(Path(walks[name].result.outputs[0]))
    assert sync.time_drift == 0.0 and sync.time_drift_fitted is not None


def test_segments_of_one_recording_share_the_clock_model(walks: dict[str, Walk]) -> None:
    result = walks["gap"].result
    assert result.segments == 2
    offsets = [json.loads((Path(f) / "info.json").read_text())["imu_time_offset"]
               for f in result.outputs]  # fmt: skip
    assert max(offsets) - min(offsets) < SEGMENT_AGREEMENT_S
    for seg in SyncDiagnostics.load(Path(result.outputs[0])).segments:
        assert seg.chunk_residual_s is not None and abs(seg.chunk_residual_s) < 1e-3


#: Files of a dataset: none may be written for a recording whose clocks cannot be aligned.
DATASET_FILES = ("data.hdf5", "info.json", "data.parquet", "sync.json", "processed", "tlio",
                 "tum")  # fmt: skip
#: An unconfirmed model (the data's own estimate) is still this close to the truth on a slow
#: drifting walk: what the files are aligned at is what the data say, not a default.
UNRELIABLE_TOLERANCE_S = 2e-3
#: A recipe tolerance (ms) the slow drifting walk below misses but is within four times of: the
#: shipped 2.5 ms accepts it.
TIGHT_TOLERANCE_MS = 1.0


def tight_recipe(tmp_path: Path, tolerance_ms: float = TIGHT_TOLERANCE_MS) -> Path:
    """The shipped ARCore recipe with resample.clock_tolerance_ms set to ``tolerance_ms``."""
    text = (Path(__file__).resolve().parents[1] / "pipelines" / "arcore-android.toml").read_text()
    assert "clock_tolerance_ms = 2.5\n" in text
    path = tmp_path / "tight.toml"
    path.write_text(
        text.replace("clock_tolerance_ms = 2.5\n", f"clock_tolerance_ms = {tolerance_ms}\n")
    )
    return path


#: The simulator's pose position noise times this bounds the ground truth's position error once
#: aligned (as in the accuracy tests); 60 ms of misalignment on this walk is about 14 times it.
POSITION_RMSE_NOISE_FACTOR = 1.5


def test_a_phone_that_never_moves_writes_no_dataset_and_says_why(tmp_path: Path) -> None:
    """Too still to estimate an offset: no alignment to write, only the report; exit 1."""
    dump = tmp_path / "raw" / "still"
    simulate(dump, minutes=1, seed=33, motion="still", time_offset_ms=25.0)
    res = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
    assert res.exit_code == 1, res.output
    (line,) = res.stderr.strip().splitlines()  # the reason, in one line
    assert "too still" in line and "--time-offset" in line and "no dataset written" in line
    folder = tmp_path / "ds" / "still"
    assert sorted(p.name for p in folder.iterdir()) == ["report.html", "report.json"]
    assert str(folder / "report.html") in line
    report = json.loads((folder / "report.json").read_text())
    assert report["status"] == "fail" and report["input_kind"] == "raw_dump"
    assert report["notes"][0].startswith("no dataset written")
    check = next(c for c in report["checks"] if c["id"] == "clock_offset")
    assert check["status"] == "fail" and check["details"]["offset_s"] is None
    assert "too still" in check["message"] and "--time-offset" in check["message"]
    assert "record again turning the phone" in check["message"]  # the fix for a still walk
    # the recording's own checks still ran on the raw streams
    assert any(c["id"] == "rate" and c["status"] == "pass" for c in report["checks"])
    # the report alone is not replaced without --force; --time-offset then gives the alignment
    again = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds"), "--time-offset",
                                "0.025"])  # fmt: skip
    assert again.exit_code == 2 and "--force" in again.stderr
    forced = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds"), "--time-offset",
                                 "0.025", "--force"])  # fmt: skip
    assert forced.exit_code == 0, forced.output
    info = json.loads((folder / "info.json").read_text())
    assert info["imu_time_offset_method"] == "override" and info["imu_time_offset"] == 0.025
    assert info["imu_time_offset_confidence"] == 0.0 and info["imu_time_offset_estimate"] is None
    sync = SyncDiagnostics.load(folder)
    assert "the data gave no estimate" in sync.time_offset_note


def test_a_still_phone_without_validation_prints_the_reason_and_writes_nothing(
    tmp_path: Path,
) -> None:
    dump = tmp_path / "raw" / "still"
    simulate(dump, minutes=0.5, seed=38, motion="still")
    res = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds"), "--no-validate"])
    assert res.exit_code == 1, res.output
    (line,) = res.stderr.strip().splitlines()
    assert "too still" in line and "--time-offset" in line and "report" not in line
    assert not (tmp_path / "ds").exists()


def test_an_unconfirmed_offset_without_validation_exits_1_with_the_files_written(
    tmp_path: Path,
) -> None:
    """Skipping the checks does not turn an offset the data do not confirm into a success."""
    dump = tmp_path / "raw" / "slow"
    simulate(dump, minutes=1, seed=4, motion="slow", time_offset_ms=150.0)
    res = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds"), "--no-validate"])
    assert res.exit_code == 1, res.output
    assert "clock offset not reliable" in res.output and "NOT RELIABLE" in res.stdout
    info = json.loads((tmp_path / "ds" / "slow" / "info.json").read_text())
    assert info["imu_time_offset_reliable"] is False
    # a dataset build without validation places nothing and records the recording as failed
    built = runner.invoke(app, ["build", str(dump.parent), "-o", str(tmp_path / "built"),
                                "--no-validate"])  # fmt: skip
    assert built.exit_code == 1, built.output
    (entry,) = json.loads((tmp_path / "built" / "dataset.json").read_text())["recordings"]
    assert entry["status"] == "failed" and "clock offset not reliable" in entry["reason"]
    assert entry["reason"].count("--time-offset") == 1  # the fix is named once
    assert not (tmp_path / "built" / "slow").exists()


def test_an_unconfirmed_offset_is_written_at_the_datas_own_estimate(tmp_path: Path) -> None:
    """A slow 4-minute walk drifting 3 ms/min: its chunks cannot pin the model to a 1 ms
    tolerance, so the run fails, but the files are aligned at the data's estimate, close to the
    truth."""
    dump = tmp_path / "raw" / "slow_drift"
    truth = simulate(dump, minutes=4, seed=4242, motion="slow", time_offset_ms=-60.0,
                     clock_drift_ms_per_min=3.0, imu_hz=500.0)  # fmt: skip
    res = runner.invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds"), "--recipe",
                              str(tight_recipe(tmp_path))])  # fmt: skip
    assert res.exit_code == 1, res.output
    assert "NOT RELIABLE" in res.stdout and "xcorr_unreliable" in res.stdout
    folder = tmp_path / "ds" / "slow_drift"
    assert all((folder / f).exists() for f in DATASET_FILES[:5])
    info = json.loads((folder / "info.json").read_text())
    assert info["imu_time_offset_method"] == "xcorr_unreliable"
    assert info["imu_time_offset_reliable"] is False
    assert info["imu_time_offset_stderr"] is not None and info["imu_time_offset_stderr"] < 1e-3
    sync = SyncDiagnostics.load(folder)
    assert "not pinned along the whole walk" in sync.time_offset_note
    t = np.linspace(sync.segments[0].start_ns, sync.segments[0].end_ns, 20).astype(np.int64)
    err = np.abs(model_offset_s(folder, t) - truth_offset_s(truth, t))
    assert err.max() < UNRELIABLE_TOLERANCE_S, f"{err.max() * 1e3:.2f} ms off the truth"
    # the data themselves are aligned so: ground-truth positions against the simulator's
    data = ronin_glob_speed(folder)
    t_ns = data.info["imu_reference_time"] + np.round(data.ts * 1e9).astype(np.int64)
    table = load_truth_table(dump)
    pos = np.column_stack([np.interp(t_ns, table["t_ns"].to_numpy(), table[f"pos_{a}"].to_numpy())
                           for a in "xyz"])  # fmt: skip
    q_x90 = quat.from_axis_angle([1.0, 0.0, 0.0], math.pi / 2)  # Y-up pose world -> Z-up
    expect = quat.rotate(quat.multiply(q_x90, truth.q_aw_wxyz), pos) + quat.rotate(
        q_x90, np.array(truth.o_a)
    )
    rmse = float(np.sqrt(np.mean((data.gt_pos - expect) ** 2)))
    assert rmse <= POSITION_RMSE_NOISE_FACTOR * truth.pose_pos_noise, f"{rmse * 1e3:.1f} mm"
    report = json.loads((folder / "report.json").read_text())
    check = next(c for c in report["checks"] if c["id"] == "clock_offset")
    assert check["status"] == "fail" and "--time-offset" in check["message"]
    assert "data's own estimate" in check["message"]


def test_override_is_recorded_with_the_datas_estimate(walks: dict[str, Walk], tmp_path) -> None:
    result = run_pipeline(walks["slow"].dump, tmp_path / "ds", JobOptions(time_offset_s=0.15))
    sync = SyncDiagnostics.load(Path(result.outputs[0]))
    assert sync.time_offset_method == "override" and sync.time_offset_confidence == 0.0
    assert sync.time_offset_estimate_s == pytest.approx(0.150, abs=OFFSET_TOLERANCE_S)
    assert "the data suggest +149" in sync.time_offset_note


@pytest.mark.parametrize("stream", ["pose_sensor", "gyro"])
def test_all_equal_stamps_are_a_sync_error_naming_the_file(
    walks: dict[str, Walk], stream: str
) -> None:
    """The sync side of all-equal stamps (whatever ingest lets through): one line, exit 2."""
    rec = read_dump(walks["slow"].dump, "auto")
    s = rec.streams[stream]
    rec.streams[stream] = Stream(s.name, np.full_like(s.t_ns, s.t_ns[0]), s.values, s.columns)
    with pytest.raises(SyncError, match="distinct timestamp") as err:
        compile_recording(rec, default_recipe("arcore-android"))
    assert err.value.exit_code == 2 and err.value.path is not None
    assert err.value.path.name == rec.manifest.streams[stream].file


def test_too_few_distinct_stamps_is_a_sync_error() -> None:
    t = np.full(100, 10**15, dtype=np.int64)
    with pytest.raises(SyncError, match="1 distinct timestamp"):
        clock.check_stamps(t, "gyro")


# --- the shared real recordings, pose clocks shifted by known amounts ----------------------------


def shifted_copy(dump: Path, out: Path, shift_ms: int, stamp_ns: int) -> Path:
    """The dump with its three pose files' stamps moved by ``shift_ms`` (in the file's unit);
    every other file a symbolic link to the original (never copied, never modified)."""
    out.mkdir(parents=True)
    delta = shift_ms * 1_000_000 // stamp_ns
    for src in dump.iterdir():
        if src.name not in POSE_FILES:
            (out / src.name).symlink_to(src)
            continue
        lines = []
        for line in src.read_text().splitlines():
            head, sep, rest = line.partition(" ")
            lines.append(f"{int(head) + delta}{sep}{rest}" if head.isdigit() else line)
        (out / src.name).write_text("\n".join(lines) + "\n")
    return out


@pytest.mark.parametrize("name", [REAL_NS, REAL_MS])
def test_shifted_real_pose_clocks_move_the_offset_by_the_shift(name: str, tmp_path: Path) -> None:
    dump = real_recording(name)
    base = run_pipeline(dump, tmp_path / "base")
    assert base.time_offset_method == "xcorr" and base.time_offset_reliable
    for shift in SHIFTS_MS:
        copy = shifted_copy(dump, tmp_path / f"raw{shift}" / name, shift, STAMP_NS[name])
        result = run_pipeline(copy, tmp_path / f"ds{shift}")
        assert result.time_offset_method == "xcorr" and result.time_offset_reliable, result
        moved = result.time_offset_s - base.time_offset_s
        assert abs(moved - shift / 1e3) < SHIFT_TOLERANCE_S, f"{shift:+} ms: moved {moved * 1e3}"
        offsets = [json.loads((Path(f) / "info.json").read_text())["imu_time_offset"]
                   for f in result.outputs]  # fmt: skip
        assert max(offsets) - min(offsets) < SEGMENT_AGREEMENT_S


def test_build_fails_the_still_recording_and_builds_the_others(tmp_path: Path) -> None:
    simulate(tmp_path / "raw" / "moving", minutes=0.75, seed=36)
    simulate(tmp_path / "raw" / "still", minutes=0.75, seed=37, motion="still")
    res = runner.invoke(app, ["build", str(tmp_path / "raw"), "-o", str(tmp_path / "ds")])
    assert res.exit_code == 1, res.output
    index = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    status = {e["name"]: e for e in index["recordings"]}
    assert status["moving"]["status"] == "ok"
    still = status["still"]
    assert still["status"] == "failed" and "too little rotation" in still["reason"]
    assert "no dataset written" in still["reason"] and "--time-offset" in still["reason"]
    assert not (tmp_path / "ds" / "still").exists()
    listed = "".join((tmp_path / "ds" / f).read_text() for f in ("list_train.txt", "list_val.txt",
                                                                  "list_test.txt"))  # fmt: skip
    assert "still" not in listed
    info = json.loads((tmp_path / "ds" / "moving" / "info.json").read_text())
    (device,) = index["summary"]["acce_bias"]
    assert index["summary"]["acce_bias"][device]["recordings"] == 1
    assert index["summary"]["acce_bias"][device]["median"] == pytest.approx(info["imu_acce_bias"])
    assert status["moving"]["acce_bias"] == info["imu_acce_bias"]


def cut_copy(dump: Path, out: Path, seconds: float, shift_ms: int, stamp_ns: int) -> Path:
    """The first ``seconds`` of every file of ``dump`` (from the gyro's first stamp), the pose
    files' stamps moved by ``shift_ms``: a short real walk whose true offset moved by a known
    amount (written into ``out``; the original is only read)."""
    out.mkdir(parents=True)
    lines_of = {f.name: f.read_text().splitlines() for f in dump.iterdir() if f.is_file()}
    t0 = int(next(x for x in lines_of["gyro.txt"] if x[:1].isdigit()).split()[0])
    cut = t0 + round(seconds * 1e9) // stamp_ns
    delta = shift_ms * 1_000_000 // stamp_ns
    for name, lines in lines_of.items():
        move = delta if name in POSE_FILES else 0
        kept = [
            f"{int(head) + move}{sep}{rest}" if head.isdigit() else line
            for line in lines
            for head, sep, rest in [line.partition(" ")]
            if not head.isdigit() or int(head) < cut
        ]
        (out / name).write_text("\n".join(kept) + "\n")
    return out


#: Seconds of the real walk kept: 10 s give two chunks, one cross-check, a model within the
#: tolerance; 8 s leave too little ground truth inside the lags evaluated for any estimate.
SHORT_REAL_S = 10.0
TOO_SHORT_REAL_S = 8.0
SHORT_REAL_SHIFT_MS = 40


def test_a_short_real_walk_is_written_at_its_own_estimate_not_at_0(tmp_path: Path) -> None:
    dump = real_recording(REAL_NS)
    whole = run_pipeline(dump, tmp_path / "whole", JobOptions(formats=("ronin",)))
    assert whole.time_offset_reliable  # the reference: the whole walk's confirmed offset
    shipped = default_recipe("arcore-android")  # its 10 s segments would drop the cut
    recipe = shipped.model_copy(
        update={"resample": shipped.resample.model_copy(update={"min_segment_s": 5.0})}
    )
    expected = whole.time_offset_s + SHORT_REAL_SHIFT_MS / 1e3
    short = cut_copy(dump, tmp_path / "raw" / REAL_NS, SHORT_REAL_S, SHORT_REAL_SHIFT_MS,
                     STAMP_NS[REAL_NS])  # fmt: skip
    job = run_job(short, tmp_path / "ds", JobOptions(recipe=recipe))
    assert job.verdict == "pass" and job.pipeline.time_offset_reliable, job
    info = json.loads((tmp_path / "ds" / REAL_NS / "info.json").read_text())
    assert info["imu_time_offset_method"] == "xcorr"
    assert info["imu_time_offset_chunks_used"] == 2
    err = abs(info["imu_time_offset"] - expected)
    assert err < 3 * info["imu_time_offset_stderr"] + 0.1e-3, info["imu_time_offset"]
    # shorter still: no estimate, nothing written, and the reason (never a made-up 0)
    shorter = cut_copy(dump, tmp_path / "raw2" / REAL_NS, TOO_SHORT_REAL_S, SHORT_REAL_SHIFT_MS,
                       STAMP_NS[REAL_NS])  # fmt: skip
    with pytest.raises(ClockOffsetError, match=r"no dataset written: only 3\.9 s of ground truth"):
        run_job(shorter, tmp_path / "ds2", JobOptions(recipe=recipe))
    assert not (tmp_path / "ds2" / REAL_NS / "info.json").exists()


def entry(name: str, bias: list[float] | None, device: str = "Pixel 7") -> RecordingEntry:
    return RecordingEntry(name=name, path=name, source=f"/raw/{name}", status="ok", split="train",
                          device=device, acce_bias=bias)  # fmt: skip


def test_device_bias_summary_flags_the_recording_that_disagrees() -> None:
    rng = np.random.default_rng(0)
    same = [entry(f"w{k}", list(np.array([-0.15, -0.07, 0.09]) + rng.normal(0, 0.005, 3)))
            for k in range(5)]  # fmt: skip
    odd = entry("loose_mount", [0.10, -0.07, 0.09])
    other = [entry("tab", [0.3, 0.3, 0.3], device="Tab"), entry("nofit", None)]
    summary = device_biases([*same, odd, *other])
    pixel = summary["Pixel 7"]
    assert pixel.recordings == 6 and pixel.disagreeing == ["loose_mount"]
    np.testing.assert_allclose(pixel.median, [-0.15, -0.07, 0.09], atol=0.01)
    assert all(0 < s < 0.02 for s in pixel.spread)
    assert summary["Tab"].recordings == 1 and summary["Tab"].disagreeing == []


# --- accelerometer bias from the ground truth ----------------------------------------------------

#: Recovered accelerometer bias against the simulator's, per axis (issue: 0.03 m/s^2).
ACCE_BIAS_TOLERANCE = 0.03
#: Calibrated world gravity off +Z on the simulations (the raw one is 0.3-0.7 deg).
CALIBRATED_GRAVITY_DEG = 0.2
#: The same through the loaders (the accuracy goal of tests/test_sync_accuracy.py).
LOADER_GRAVITY_DEG = 1.0


@pytest.mark.parametrize("name", ["slow", "drift", "gap"])
def test_accelerometer_bias_is_recovered(walks: dict[str, Walk], name: str) -> None:
    walk = walks[name]
    for folder in map(Path, walk.result.outputs):
        info = json.loads((folder / "info.json").read_text())
        np.testing.assert_allclose(
            info["imu_acce_bias"], walk.truth.acce_bias, atol=ACCE_BIAS_TOLERANCE
        )
        sync = SyncDiagnostics.load(folder)
        assert sync.acce_bias_stderr is not None and max(sync.acce_bias_stderr) < 0.01
        assert sync.world_gravity_after_deg < CALIBRATED_GRAVITY_DEG
        assert sync.world_gravity_after_deg < sync.world_gravity_before_deg
        # what the consumers compute (RoNIN applies the bias itself, IMUNet gets it applied);
        # their orientation is the game rotation vector aligned at the first row, whose own
        # tilt error adds to this
        for loaded in (ronin_glob_speed(folder), imunet_proposed(folder)):
            assert gravity_angle_deg(loaded.features[:, 3:]) < LOADER_GRAVITY_DEG


def test_parquet_world_acce_is_calibrated(walks: dict[str, Walk]) -> None:
    folder = Path(walks["drift"].result.outputs[0])
    info = json.loads((folder / "info.json").read_text())
    table = pq.read_table(folder / "data.parquet").to_pandas()
    acce = table[["acce_x", "acce_y", "acce_z"]].to_numpy()
    ori = table[["world_ori_w", "world_ori_x", "world_ori_y", "world_ori_z"]].to_numpy()
    world = table[["world_acce_x", "world_acce_y", "world_acce_z"]].to_numpy()
    calibrated = np.array(info["imu_acce_scale"]) * (acce - np.array(info["imu_acce_bias"]))
    np.testing.assert_allclose(world, quat.rotate(ori, calibrated), atol=1e-9)


def test_real_recording_bias_is_fitted_and_levels_gravity() -> None:
    dump = real_recording(REAL_NS)
    rec = read_dump(dump, "auto")
    sync = compile_recording(rec, default_recipe("arcore-android")).sync
    assert sync.acce_bias is not None and sync.acce_bias_stderr is not None
    assert max(sync.acce_bias_stderr) < 0.02
    # the independent least squares on this walk: about (-0.15, -0.07, 0.09) m/s^2
    np.testing.assert_allclose(sync.acce_bias, [-0.15, -0.07, 0.09], atol=ACCE_BIAS_TOLERANCE)
    assert sync.world_gravity_after_deg < 0.3 < sync.world_gravity_before_deg


def test_report_draws_the_clock_model(walks: dict[str, Walk], tmp_path: Path) -> None:
    folder = Path(walks["drift"].result.outputs[0])
    res = runner.invoke(app, ["validate", str(folder), "-o", str(tmp_path / "rep")])
    assert res.exit_code == 0, res.output
    html = (tmp_path / "rep" / "report.html").read_text()
    assert 'alt="Clock model"' in html or ">Clock model<" in html
    assert re.search(r"drift \+[23]\.\d\d ms/min", html)  # the caption names the fitted drift
    report = json.loads((tmp_path / "rep" / "report.json").read_text())
    check = next(c for c in report["checks"] if c["id"] == "acce_calibration")
    assert check["status"] == "pass" and "after" in check["message"]


# --- a fast subset of bench/sweep_clock.py -------------------------------------------------------

#: (motion, minutes, drift ms/min, clock) of the subset: short and slow drifting walks, a constant
#: slow walk, brisk walks on both clocks.
SWEEP_SUBSET = [("slow", 1.0, 3.0, "uptime-ns"), ("slow", 2.0, -3.0, "epoch-ms"),
                ("slow", 2.0, 0.0, "uptime-ns"), ("walk", 0.4, 3.0, "epoch-ms"),
                ("walk", 1.0, 0.0, "uptime-ns"), ("walk", 2.0, -3.0, "uptime-ns")]  # fmt: skip


def test_sweep_subset_exits_0_only_within_its_band_and_the_tolerance() -> None:
    from bench.sweep_clock import sweep

    walks = sweep(1, 1000, SWEEP_SUBSET)
    for walk in walks:
        if walk.reliable:
            assert walk.worst_s < walk.tolerance_s == CLOCK_TOLERANCE_S, walk
            assert walk.worst_z <= clock.BOUND_SIGMAS, walk
        else:
            assert "--time-offset" in walk.note, walk.note
    # brisk walks are pinned, drifting or not, even over 24 s on a millisecond clock
    assert all(w.reliable for w in walks if w.motion == "walk")
