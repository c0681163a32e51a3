"""``collector validate``: detect what PATH is, load it in memory, run the checks, write the report.

PATH may be a raw dump (parsed in memory with :func:`collector.ingest.read_dump`, never written
to), an ingested recording (``manifest.json``), a compiled recording (``data.hdf5`` +
``info.json``, with ``sync.json`` and ``manifest.json`` when the pipeline wrote them) or a
dataset folder whose subfolders are compiled recordings.

Reports go to ``report_dir`` when given. Otherwise: into the recording folder for ingested and
compiled recordings (and into the dataset folder plus each recording's folder for a dataset);
for a raw dump into ``./<dump name>_report`` in the current directory, because inputs are never
modified and raw dumps often sit on read-only or shared storage.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np

from collector import __version__, quat
from collector.errors import CollectorError, ValidationError
from collector.fsutil import write_text_atomic
from collector.inputs.base import looks_like_dump
from collector.inputs.base import names as layout_names
from collector.models import MANIFEST_NAME, Manifest, StreamManifest
from collector.recipe import Recipe, default_recipe, load_recipe
from collector.recording import Recording, is_recording, load_recording
from collector.streams import POSE_STREAMS
from collector.sync.models import SYNC_NAME, SegmentSpan, SyncDiagnostics
from collector.validate import checks as ck
from collector.validate.models import (
    REPORT_HTML,
    REPORT_JSON,
    Check,
    DatasetReport,
    InputKind,
    RecordingSummary,
    Report,
    verdict,
)
from collector.writers.ronin.loader_view import ronin_orientation

PathKind = Literal["raw_dump", "recording", "compiled", "dataset"]

DATA_H5 = "data.hdf5"
INFO_JSON = "info.json"
#: Datasets RoNIN's loader reads, with their column counts.
REQUIRED_DATASETS = {
    "synced/time": 0,
    "synced/gyro_uncalib": 3,
    "synced/gyro": 3,
    "synced/acce": 3,
    "synced/game_rv": 4,
    "pose/tango_pos": 3,
    "pose/tango_ori": 4,
}
OPTIONAL_DATASETS = {
    "synced/grav": 3,
    "synced/gravity": 3,
    "synced/linacce": 3,
    "synced/magnet": 3,
    "synced/rv": 4,
    "pose/ekf_ori": 4,
}
REQUIRED_INFO = (
    "imu_init_gyro_bias",
    "imu_acce_bias",
    "imu_acce_scale",
    "start_calibration",
    "gyro_integration_error",
    "grv_ori_error",
    "ekf_ori_error",
    "device",
)
#: Canonical source stream -> compiled dataset holding it (first present wins).
STREAM_DATASETS = {
    "acce": ("synced/acce",),
    "gyro": ("synced/gyro_uncalib", "synced/gyro"),
    "gyro_uncalib": ("synced/gyro_uncalib",),
    "linacce": ("synced/linacce",),
    "gravity": ("synced/grav", "synced/gravity"),
    "magnet": ("synced/magnet",),
    "game_rv": ("synced/game_rv",),
    "rv": ("synced/rv",),
}
STREAM_ORDER = (
    "acce",
    "gyro",
    "gyro_uncalib",
    "game_rv",
    "rv",
    "linacce",
    "gravity",
    "magnet",
    *POSE_STREAMS,
)


@dataclass
class Evaluation:
    """Everything a report is made of, before it is written."""

    kind: InputKind
    name: str
    path: Path
    layout: str | None
    checks: list[Check]
    series: ck.Series
    notes: list[str] = field(default_factory=list)
    duration_s: float | None = None


# --- what is PATH ----------------------------------------------------------------------------


def is_compiled(folder: Path) -> bool:
    return (folder / DATA_H5).is_file() and (folder / INFO_JSON).is_file()


def detect_kind(path: Path) -> PathKind:
    path = Path(path)
    if not path.exists():
        raise ValidationError(
            "no such file or folder",
            path=path,
            expected="a raw dump, recording, compiled recording or dataset",
        )
    if not path.is_dir():
        if looks_like_dump(path):  # a single-file dump (a ULog)
            return "raw_dump"
        raise ValidationError(
            "not a folder, nor a single-file dump of a registered layout",
            path=path,
            expected="a raw dump, recording, compiled recording or dataset folder",
        )
    if is_compiled(path):
        return "compiled"
    if is_recording(path):
        return "recording"
    if looks_like_dump(path):
        return "raw_dump"
    if any(is_compiled(p) for p in _children(path)):
        return "dataset"
    names = sorted(p.name[:30] for p in path.iterdir())
    shown = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
    raise ValidationError(
        f"not a raw dump, ingested recording, compiled recording or dataset (holds "
        f"{shown or 'nothing'})",
        path=path,
        expected="a raw dump of a registered layout (" + ", ".join(layout_names()) + "), "
        "manifest.json, data.hdf5 + info.json, or subfolders with data.hdf5 + info.json",
        hint="point PATH at one of those",
    )


def _children(path: Path) -> list[Path]:
    try:
        return sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError:
        return []


def default_report_dir(path: Path, kind: PathKind) -> Path:
    if kind == "raw_dump":
        return Path.cwd() / f"{Path(path).resolve().name}_report"
    return Path(path)


def _recipe_for(recipe: Recipe | Path | str | None, layout: str | None) -> Recipe:
    if isinstance(recipe, Recipe):
        return recipe
    if recipe is not None:
        return load_recipe(Path(recipe))
    return default_recipe(layout or "arcore-android")


# --- public entry points -----------------------------------------------------------------------


def validate_path(
    path: Path | str,
    report_dir: Path | str | None = None,
    recipe: Recipe | Path | str | None = None,
    *,
    write: bool = True,
    force: bool = False,
) -> Report | DatasetReport:
    """Validate ``path`` (any supported kind) and write ``report.json`` + ``report.html``.

    Returns the report; its ``status`` is ``fail`` when any check failed. Bad input (PATH is none
    of the supported kinds, an unreadable recipe) raises :class:`ValidationError`. The report of
    another input already in the report folder is replaced only with ``force``.
    """
    path = Path(path)
    kind = detect_kind(path)
    out = Path(report_dir) if report_dir is not None else default_report_dir(path, kind)
    if kind == "raw_dump" and _inside(out, path):
        raise ValidationError(
            "the report folder is inside the raw dump",
            path=out,
            expected="a folder outside the dump (inputs are never modified)",
            hint="pass -o REPORT_DIR elsewhere",
        )
    if write:
        _check_report_of(out, path, force=force)
    if kind == "dataset":
        return validate_dataset(path, report_dir=out, recipe=recipe, write=write)
    ev = evaluate(path, kind, recipe)
    report = build_report(ev, _provenance(recipe, ev.layout))
    if write:
        write_report(report, ev.series, out)
    return report


def validate_outputs(
    outputs: Sequence[Path | str],
    recipe: Recipe | Path | str | None = None,
    histograms: Mapping[str, ck.IntervalHistogram] | None = None,
) -> list[Report]:
    """Validate the compiled folders ``collector run`` just wrote, each report into its folder.

    For the end of ``collector run``: print :func:`summary_text` of each and exit 1 when any
    report's status is ``fail``. ``histograms``: the source's sample intervals per stream
    (:func:`collector.validate.checks.interval_histograms`), which only the raw stamps give.
    """
    return [validate_output(Path(folder), recipe, histograms) for folder in outputs]


def validate_output(
    folder: Path,
    recipe: Recipe | Path | str | None = None,
    histograms: Mapping[str, ck.IntervalHistogram] | None = None,
    *,
    final: Path | None = None,
) -> Report:
    """Validate one compiled folder and write its report into it (see :func:`validate_outputs`).

    ``final``: where the folder is renamed to afterwards, when it is validated while still
    staged (``collector run`` checks the RoNIN files while its last writers run); the report
    names that place.
    """
    if not is_compiled(folder):
        raise ValidationError(
            "not a compiled recording",
            path=final or folder,
            expected="data.hdf5 + info.json written by the pipeline",
        )
    comp = load_compiled(folder)
    if final is not None:
        comp = replace(comp, path=Path(final))
    layout = comp.manifest.layout if comp.manifest is not None else None
    ev = evaluate_compiled(comp, _recipe_for(recipe, layout))
    for span in ev.series.spans:
        span.histogram = (histograms or {}).get(span.name)
    report = build_report(ev, _provenance(recipe, ev.layout))
    write_report(report, ev.series, folder)
    return report


def validate_dataset(
    path: Path,
    report_dir: Path | None = None,
    recipe: Recipe | Path | str | None = None,
    *,
    write: bool = True,
) -> DatasetReport:
    path = Path(path)
    out = Path(report_dir) if report_dir is not None else path
    folders = [p for p in _children(path) if is_compiled(p)]
    if not folders:
        raise ValidationError(
            "no compiled recordings in the dataset folder",
            path=path,
            expected="subfolders holding data.hdf5 + info.json",
        )
    summaries: list[RecordingSummary] = []
    reports: list[Report] = []
    report_dirs: dict[str, Path] = {}
    for folder in folders:
        rec_out = folder if report_dir is None else out / folder.name
        try:
            ev = evaluate(folder, "compiled", recipe)
            report = build_report(ev, _provenance(recipe, ev.layout))
            series = ev.series
        except CollectorError as exc:
            report = unreadable_report(folder, exc)
            series = ck.Series()
        if write:
            write_report(report, series, rec_out)
        reports.append(report)
        report_dirs[folder.name] = rec_out
        rel = Path(
            rec_out.resolve().relative_to(out.resolve())
            if _inside(rec_out, out)
            else rec_out.resolve()
        )
        summaries.append(
            RecordingSummary(
                name=report.recording,
                status=report.status,
                report=str(rel / REPORT_HTML),
                duration_s=report.duration_s,
                failed=[c.label for c in report.failed()],
                warned=[c.label for c in report.warned()],
            )
        )
    statuses: list[str] = [s.status for s in summaries]
    ds = DatasetReport(
        status=verdict(statuses),
        dataset=str(path.resolve()),
        generated_at=_now(),
        tool_version=__version__,
        counts={s: statuses.count(s) for s in ("pass", "warn", "fail")},
        recordings=summaries,
    )
    ds._reports = reports
    if write:
        from collector.validate.dataset_page import load_index, write_dataset_page

        try:
            out.mkdir(parents=True, exist_ok=True)
            ds.save(out)
            write_dataset_page(
                path,
                load_index(path),
                reports={f.name: r for f, r in zip(folders, reports, strict=True)},
                report_dirs=report_dirs,
                out_dir=out,
                generated_at=ds.generated_at,
                tool_version=__version__,
            )
        except OSError as exc:
            raise ValidationError(
                f"cannot write the report: {exc.strerror or exc}",
                path=out,
                hint="pass -o REPORT_DIR somewhere writable",
            ) from None
    return ds


def evaluate(path: Path, kind: PathKind, recipe: Recipe | Path | str | None = None) -> Evaluation:
    """Load ``path`` in memory and run every check (no files written)."""
    if kind == "raw_dump":
        from collector.ingest import read_dump

        rec = read_dump(path)
        return evaluate_recording(rec, _recipe_for(recipe, rec.manifest.layout), "raw_dump")
    if kind == "recording":
        rec = load_recording(path)
        return evaluate_recording(rec, _recipe_for(recipe, rec.manifest.layout), "recording")
    if kind == "compiled":
        comp = load_compiled(path)
        layout = comp.manifest.layout if comp.manifest is not None else None
        return evaluate_compiled(comp, _recipe_for(recipe, layout))
    raise ValidationError(f"cannot evaluate a {kind} directly", path=path)


# --- raw and ingested recordings -------------------------------------------------------------


def evaluate_recording(rec: Recording, recipe: Recipe, kind: InputKind) -> Evaluation:
    cs = recipe.checks
    streams = rec.streams
    layout = rec.manifest.layout
    series = ck.Series()
    checks: list[Check] = []
    t0 = min(int(streams[n].t_ns[0]) for n in ("acce", "gyro") if n in streams)
    t_end = max(int(streams[n].t_ns[-1]) for n in ("acce", "gyro") if n in streams)

    def rel(t_ns: np.ndarray) -> np.ndarray:
        return (t_ns - t0).astype(np.float64) / 1e9

    clocks = ck.shared_pose_clocks(rec.manifest.streams)
    for name in _ordered(streams):
        s = streams[name]
        c, span = ck.raw_stream_checks(
            name,
            rel(s.t_ns),
            s.values,
            rec.manifest.streams.get(name),
            getattr(recipe.rates, name, None),
            cs,
            clocks,
        )
        checks += c
        series.spans.append(span)

    # implausible samples were named by non_finite: the other checks and figures skip them
    streams = {n: replace(s, values=ck.masked(s.values, n)) for n, s in streams.items()}
    acce, gyro = streams["acce"], streams["gyro"]
    gyro_src = streams.get("gyro_uncalib") or gyro
    still = ck.find_stillness(rel(acce.t_ns), acce.values, rel(gyro_src.t_ns), gyro_src.values, cs)
    series.static_s = still.static_start_s
    checks += ck.imu_checks(still, acce.values, gyro_src.values, gyro_src.name, cs)

    gt_name = next((n for n in POSE_STREAMS if n in streams), None)
    checks.append(ck.gt_source_check(gt_name, layout))
    imu_span = (0.0, (t_end - t0) / 1e9)
    up = _pose_up_axis(layout, streams)
    raw_note = " (raw input: clock offset not corrected)"
    if gt_name is None:
        for cid in (
            "gt_tracking_gaps",
            "gt_jumps",
            "gt_speed",
            "gt_path_length",
            "grv_drift",
            "world_gravity",
        ):
            checks.append(ck.skip(cid, "no ground truth"))
    else:
        gt = streams[gt_name]
        t_gt = rel(gt.t_ns)
        checks += ck.ground_truth_checks(gt_name, t_gt, gt.values[:, :3], up, imu_span, cs, series)
        sensor_frame = gt_name == "pose_sensor"
        q_gt = gt.values[:, 3:7]
        grv = streams.get("game_rv")
        inside = (gt.t_ns >= acce.t_ns[0]) & (gt.t_ns <= acce.t_ns[-1])
        if not sensor_frame:
            why = f"ground truth {gt_name} is not the IMU's frame; {ck.NOT_COMPILED}"
            checks += [ck.skip("grv_drift", why), ck.skip("world_gravity", why)]
        else:
            if grv is None:
                checks.append(ck.skip("grv_drift", "no game rotation vector"))
            else:
                ok = (gt.t_ns >= grv.t_ns[0]) & (gt.t_ns <= grv.t_ns[-1])
                if ok.sum() < 10:
                    checks.append(
                        ck.skip("grv_drift", "game rotation vector and ground truth do not overlap")
                    )
                else:
                    q_grv = quat.slerp(grv.t_ns, grv.values, gt.t_ns[ok])
                    q_ref = q_gt[ok]
                    init = quat.multiply(q_ref[0], quat.conjugate(q_grv[0]))
                    err = ck.orientation_error_deg(quat.multiply(init, q_grv), q_ref)
                    checks.append(ck.grv_drift_check(t_gt[ok], err, cs, series, note=raw_note))
            if inside.sum() < 10:
                checks.append(ck.skip("world_gravity", "IMU and ground truth do not overlap"))
            else:
                a = np.column_stack(
                    [np.interp(gt.t_ns[inside], acce.t_ns, acce.values[:, k]) for k in range(3)]
                )
                # in the Z-up world the compiled recording uses, so both reports read the same
                world = ck.to_z_up(quat.rotate(q_gt[inside], a), up)
                checks.append(
                    ck.world_gravity_check(
                        t_gt[inside],
                        world,
                        "z",
                        cs,
                        series,
                        note=" (raw input: rotated by the ground-truth orientation"
                        + (", ARCore's Y-up world turned Z-up)" if up == "y" else ")"),
                    )
                )
    checks.append(ck.skip("world_gyro", ck.NOT_COMPILED))
    checks += ck.sync_file_checks(None, cs, series)
    notes = list(rec.manifest.warnings)
    if rec.manifest.absent_streams:
        notes.append("absent streams: " + ", ".join(rec.manifest.absent_streams))
    return Evaluation(
        kind,
        rec.manifest.name,
        rec.path,
        layout,
        checks,
        series,
        notes,
        duration_s=(t_end - t0) / 1e9,
    )


def _pose_up_axis(layout: str, streams: dict[str, Any]) -> str:
    """The pose world's up axis: ARCore's is +Y by definition; for other layouts the axis along
    which a walk's positions vary least (Z or Y), when the walk is long enough to tell."""
    if layout == "arcore-android":
        return "y"
    gt = next((streams[n] for n in POSE_STREAMS if n in streams), None)
    if gt is None or len(gt) < 10:
        return "z"
    spread = np.ptp(gt.values[:, :3], axis=0)
    if max(spread[0], spread[1], spread[2]) < 3.0:
        return "z"
    return "y" if spread[1] < spread[2] else "z"


def _ordered(names: Any) -> list[str]:
    names = list(names)
    return [n for n in STREAM_ORDER if n in names] + [n for n in names if n not in STREAM_ORDER]


# --- compiled recordings ---------------------------------------------------------------------


@dataclass
class Compiled:
    path: Path
    time_s: np.ndarray
    arrays: dict[str, np.ndarray]
    info: dict[str, Any]
    sync: SyncDiagnostics | None
    manifest: Manifest | None
    problems: list[str]
    notes: list[str]

    def get(self, *names: str) -> np.ndarray | None:
        for n in names:
            if n in self.arrays:
                return self.arrays[n]
        return None


def load_compiled(folder: Path) -> Compiled:
    """Read a compiled recording fully into memory and note every contract problem."""
    import h5py

    folder = Path(folder)
    problems: list[str] = []
    notes: list[str] = []
    arrays: dict[str, np.ndarray] = {}
    try:
        with h5py.File(folder / DATA_H5, "r") as f:
            if "synced/time" not in f:
                raise ValidationError(
                    "data.hdf5 has no synced/time",
                    path=folder / DATA_H5,
                    expected="a RoNIN compiled recording (see docs/outputs.md)",
                )
            time_s = np.asarray(f["synced/time"][()], dtype=np.float64).ravel()
            n = len(time_s)
            for name, cols in {**REQUIRED_DATASETS, **OPTIONAL_DATASETS}.items():
                if name == "synced/time":
                    continue
                if name not in f:
                    if name in REQUIRED_DATASETS:
                        problems.append(f"{name} missing")
                    continue
                a = np.asarray(f[name][()], dtype=np.float64)
                if a.shape != (n, cols):
                    problems.append(f"{name} has shape {a.shape}, expected ({n}, {cols})")
                    continue
                arrays[name] = a
            if "synced/grav" not in f and "synced/gravity" not in f:
                problems.append("synced/grav missing (write synced/grav and synced/gravity)")
    except OSError as exc:
        raise ValidationError(f"unreadable {DATA_H5}: {exc}", path=folder / DATA_H5) from None
    if n < 2:
        raise ValidationError("synced/time has fewer than 2 rows", path=folder / DATA_H5)
    try:
        info = json.loads((folder / INFO_JSON).read_text())
    except (OSError, ValueError) as exc:
        raise ValidationError(f"unreadable {INFO_JSON}: {exc}", path=folder / INFO_JSON) from None
    if not isinstance(info, dict):
        raise ValidationError(f"{INFO_JSON} is not a JSON object", path=folder / INFO_JSON)
    problems += [f"info.json key {k} missing" for k in REQUIRED_INFO if k not in info]
    sync = None
    if (folder / SYNC_NAME).is_file():
        try:
            sync = SyncDiagnostics.model_validate_json((folder / SYNC_NAME).read_text())
        except ValueError as exc:
            notes.append(
                f"sync.json unreadable, its checks are skipped: {str(exc).splitlines()[0]}"
            )
    else:
        notes.append("no sync.json: synchronisation checks are skipped")
    manifest = None
    if (folder / MANIFEST_NAME).is_file():
        try:
            manifest = Manifest.load(folder)
        except ValueError as exc:
            notes.append(f"manifest.json unreadable: {str(exc).splitlines()[0]}")
    else:
        notes.append("no manifest.json: source stream timing is not checked")
    return Compiled(folder, time_s, arrays, info, sync, manifest, problems, notes)


def _info_vec(info: dict[str, Any], key: str, n: int, default: float) -> np.ndarray:
    try:
        v = np.asarray(info.get(key, [default] * n), dtype=np.float64).reshape(n)
    except (TypeError, ValueError):
        v = np.full(n, default)
    return v if np.all(np.isfinite(v)) else np.full(n, default)


def _segment(comp: Compiled) -> SegmentSpan | None:
    if comp.sync is None:
        return None
    for want in (comp.sync.segment, comp.path.name):
        for seg in comp.sync.segments:
            if seg.name == want:
                return seg
    return comp.sync.segments[0] if len(comp.sync.segments) == 1 else None


def evaluate_compiled(comp: Compiled, recipe: Recipe) -> Evaluation:
    cs = recipe.checks
    series = ck.Series()
    checks: list[Check] = []
    t = comp.time_s - comp.time_s[0]
    dt = np.diff(comp.time_s)
    n = len(t)

    status: ck.Status = "fail" if comp.problems else "pass"
    msg = (
        "; ".join(comp.problems)
        if comp.problems
        else f"all datasets RoNIN reads present with {n} rows; info.json complete"
    )
    imu_only = comp.sync is not None and comp.sync.ground_truth_source is None
    if imu_only and all(p.startswith("pose/") for p in comp.problems):
        # an IMU-only recording by design: valid for inference, RoNIN cannot train on it
        status = "info"
        msg = (
            f"IMU-only recording (no ground truth): every synced/ dataset RoNIN reads present "
            f"with {n} rows and info.json complete, for inference; without pose/ it cannot be "
            "used to train"
        )
    checks.append(
        ck.make_check(
            "compiled_contract",
            status,
            msg,
            value=0 if status == "info" else len(comp.problems),
            threshold=0,
            unit="problems",
            problems=comp.problems,
        )
    )
    hz_expected = comp.sync.grid_hz if comp.sync is not None else 1.0 / float(np.median(dt))
    dev = float(np.max(np.abs(dt - 1.0 / hz_expected)))
    g_status: ck.Status = "fail" if (dev > 1e-6 or np.any(dt <= 0)) else "pass"
    step_err = "below 1 ns" if dev < 1e-9 else f"{dev * 1e6:.3g} us"
    g_msg = f"{n} rows at {hz_expected:g} Hz, largest step error {step_err}"
    if g_status == "pass" and abs(hz_expected / recipe.resample.hz - 1.0) > 1e-3:
        g_status = "warn"
        g_msg += f"; the recipe asks for {recipe.resample.hz:g} Hz"
    checks.append(
        ck.make_check(
            "grid_uniform",
            g_status,
            g_msg,
            value=round(dev * 1e6, 6),
            threshold=1.0,
            unit="us",
            hz=hz_expected,
        )
    )

    # per stream: source timing from the manifest, gaps from sync.json, data on the grid
    seg = _segment(comp)
    splits = comp.sync.splits if comp.sync is not None else []
    offset_ns = round(comp.sync.time_offset_s * 1e9) if comp.sync is not None else 0
    gt_source = comp.sync.ground_truth_source if comp.sync is not None else None
    mstreams: dict[str, StreamManifest] = comp.manifest.streams if comp.manifest else {}
    if gt_source is None and mstreams:
        gt_source = next((p for p in POSE_STREAMS if p in mstreams), None)
    names = list(mstreams) or [
        s for s, ds in STREAM_DATASETS.items() if any(d in comp.arrays for d in ds)
    ]
    clocks = ck.shared_pose_clocks(mstreams)
    for name in _ordered(names):
        ds = next((d for d in STREAM_DATASETS.get(name, ()) if d in comp.arrays), None)
        values = comp.arrays[ds] if ds else None
        if name in POSE_STREAMS and name == gt_source and "pose/tango_ori" in comp.arrays:
            ds = "pose/tango_pos, pose/tango_ori"
            values = np.hstack(
                [comp.arrays.get("pose/tango_pos", np.zeros((n, 3))), comp.arrays["pose/tango_ori"]]
            )
        mine = [p for p in splits if _split_applies(p.stream, name)]
        if seg is not None:
            inside = [p for p in mine if p.end_ns > seg.start_ns and p.start_ns < seg.end_ns]
        else:
            inside = []
        outside = [p for p in mine if p not in inside]
        checks += ck.compiled_stream_checks(
            name,
            mstreams.get(name),
            values,
            ds,
            getattr(recipe.rates, name, None),
            cs,
            inside,
            outside,
            comp.sync is not None,
            segment_start_ns=seg.start_ns if seg is not None else None,
            clocks=clocks,
            t_s=t,
        )
    _compiled_timeline(comp, seg, mstreams, offset_ns, cs, series)
    # implausible samples were named by non_finite: the other checks and figures skip them
    comp.arrays = {k: ck.masked(v, k) for k, v in comp.arrays.items()}

    # IMU sanity on the grid
    acce = comp.get("synced/acce")
    gyro_raw = comp.get("synced/gyro_uncalib", "synced/gyro")
    if acce is not None and gyro_raw is not None:
        still = ck.find_stillness(t, acce, t, gyro_raw, cs)
        series.static_s = still.static_start_s
        info_bias = comp.info.get("imu_init_gyro_bias")
        checks += ck.imu_checks(
            still,
            acce,
            gyro_raw,
            "gyro_uncalib",
            cs,
            info_bias=info_bias if isinstance(info_bias, list) else None,
        )
        if seg is not None and comp.sync is not None and comp.sync.segments[0] != seg:
            checks = [
                ck.skip(
                    "static_start",
                    f"segment {seg.name} starts mid-recording, after a gap; the still start "
                    f"belongs to {comp.sync.segments[0].name}",
                )
                if c.id == "static_start"
                else c
                for c in checks
            ]
    else:
        checks += [
            ck.skip(c, "no synced/acce or synced/gyro_uncalib")
            for c in ("gravity_at_rest", "static_start", "gyro_bias")
        ]

    # ground truth
    pos = comp.get("pose/tango_pos")
    ori = comp.get("pose/tango_ori")
    checks.append(
        ck.gt_source_check(
            gt_source if pos is not None else None, comp.manifest.layout if comp.manifest else None
        )
    )
    pose_splits = [p for p in splits if p.stream in POSE_STREAMS]
    if pos is not None:
        checks += ck.ground_truth_checks(
            gt_source or "pose",
            t,
            pos,
            "z",
            (0.0, float(t[-1])),
            cs,
            series,
            split_gaps=pose_splits,
        )
    else:
        checks += [
            ck.skip(c, "no pose/tango_pos")
            for c in ("gt_tracking_gaps", "gt_jumps", "gt_speed", "gt_path_length")
        ]

    # synchronisation and world frame, as RoNIN's loader computes its features
    checks += ck.sync_file_checks(comp.sync, cs, series)
    grv = comp.get("synced/game_rv")
    if ori is None or grv is None or acce is None or gyro_raw is None:
        checks += [
            ck.skip(c, "needs pose/tango_ori, synced/game_rv, synced/acce and gyro")
            for c in ("grv_drift", "world_gravity", "world_gyro")
        ]
    else:
        start_cal = _info_vec(comp.info, "start_calibration", 4, 0.0)
        if not np.any(start_cal):
            start_cal = quat.IDENTITY.copy()
        start_cal = quat.normalize(start_cal)
        ori_n = quat.normalize(ori)
        q_gt = quat.multiply(ori_n, start_cal)
        q_est = ronin_orientation(ori_n, start_cal, quat.normalize(grv))
        idx = ck.decimate_index(n, 20_000)
        err = ck.orientation_error_deg(q_est[idx], q_gt[idx])
        checks.append(ck.grv_drift_check(t[idx], err, cs, series))
        gyro_u = comp.get("synced/gyro_uncalib")
        if gyro_u is not None:
            gyro_cal = gyro_u - _info_vec(comp.info, "imu_init_gyro_bias", 3, 0.0)
        else:
            gyro_cal = comp.arrays["synced/gyro"]
        acce_cal = _info_vec(comp.info, "imu_acce_scale", 3, 1.0) * (
            acce - _info_vec(comp.info, "imu_acce_bias", 3, 0.0)
        )
        checks.append(
            ck.world_gravity_check(
                t, quat.rotate(q_est, acce_cal), "z", cs, series, note=" (RoNIN features)"
            )
        )
        # rotated with the ground truth itself, so the game rotation vector's slow yaw drift
        # (judged by grv_drift) does not hide or fake a clock or frame error
        checks.append(ck.world_gyro_check(t, quat.rotate(q_gt, gyro_cal), q_gt, cs, series))

    notes = list(comp.notes)
    if comp.sync is not None:
        notes += comp.sync.notices
        if seg is not None:
            notes.append(
                f"segment {seg.name}: {seg.rows} rows of the source recording {comp.sync.recording}"
            )
    if comp.manifest is not None:
        notes += comp.manifest.warnings
    name = comp.path.name
    layout = comp.manifest.layout if comp.manifest else None
    return Evaluation(
        "compiled", name, comp.path, layout, checks, series, notes, duration_s=float(t[-1])
    )


def _split_applies(split_stream: str, name: str) -> bool:
    """Pose streams come from the same tracked frames: a ground-truth split (the sync stage names
    it after any pose stream) is a gap of all of them."""
    return split_stream == name or (split_stream in POSE_STREAMS and name in POSE_STREAMS)


def _compiled_timeline(
    comp: Compiled,
    seg: SegmentSpan | None,
    mstreams: dict[str, StreamManifest],
    offset_ns: int,
    cs: Any,
    series: ck.Series,
) -> None:
    """Source coverage per stream (IMU clock, from the first IMU sample) and this segment."""
    if not mstreams:
        t = comp.time_s - comp.time_s[0]
        series.spans.append(ck.StreamSpan("grid", 0.0, float(t[-1]), np.zeros((0, 2)), 0.0))
        series.segment = (0.0, float(t[-1]))
        return
    imu = [mstreams[n].start_ns for n in ("acce", "gyro") if n in mstreams]
    ref = min(imu) if imu else min(s.start_ns for s in mstreams.values())
    splits = comp.sync.splits if comp.sync is not None else []
    for name in _ordered(mstreams):
        s = mstreams[name]
        shift = offset_ns if name in POSE_STREAMS else 0
        gaps = np.array(
            [[(p.start_ns - ref) / 1e9, p.gap_s] for p in splits if _split_applies(p.stream, name)]
        )
        series.spans.append(
            ck.StreamSpan(
                name,
                (s.start_ns - shift - ref) / 1e9,
                (s.end_ns - shift - ref) / 1e9,
                gaps.reshape(-1, 2),
                ck.gap_threshold(name, cs),
            )
        )
    if seg is not None:
        series.segment = ((seg.start_ns - ref) / 1e9, (seg.end_ns - ref) / 1e9)


# --- reports ---------------------------------------------------------------------------------


def _provenance(recipe: Recipe | Path | str | None, layout: str | None) -> tuple[str, str]:
    """Name (the file, for ``--recipe FILE``) and sha256 of the recipe whose thresholds apply."""
    effective = _recipe_for(recipe, layout)
    name = effective.name if isinstance(recipe, Recipe) or recipe is None else str(recipe)
    return name, effective.sha256()


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def build_report(ev: Evaluation, recipe: tuple[str, str]) -> Report:
    """The report of ``ev``; ``recipe`` is the name and sha256 of the recipe applied."""
    return Report(
        status=verdict([c.status for c in ev.checks]),
        recording=ev.name,
        input_kind=ev.kind,
        input_path=str(Path(ev.path).resolve()),
        layout=ev.layout,
        recipe=recipe[0],
        recipe_sha256=recipe[1],
        generated_at=_now(),
        tool_version=__version__,
        duration_s=ev.duration_s,
        counts=ck.status_counts(ev.checks),
        checks=ev.checks,
        notes=ev.notes,
    )


def unreadable_report(folder: Path, exc: CollectorError) -> Report:
    c = ck.make_check("readable", "fail", exc.one_line())
    return Report(
        status="fail",
        recording=folder.name,
        input_kind="compiled",
        input_path=str(folder.resolve()),
        recipe="-",
        generated_at=_now(),
        tool_version=__version__,
        counts=ck.status_counts([c]),
        checks=[c],
    )


def write_report(report: Report, series: ck.Series, out: Path) -> tuple[Path, Path]:
    """Render the figures and write ``report.json`` and ``report.html`` into ``out``."""
    from collector.validate.plots import render_figures
    from collector.validate.report import render_html

    t = time.perf_counter()
    figures = render_figures(series, report)
    report.figures = [f.id for f in figures]
    html = render_html(report, figures, elapsed_s=time.perf_counter() - t)
    path_html = out / REPORT_HTML
    try:
        out.mkdir(parents=True, exist_ok=True)
        path_json = report.save(out)
        write_text_atomic(path_html, html)
    except OSError as exc:
        raise ValidationError(
            f"cannot write the report: {exc.strerror or exc}",
            path=out,
            hint="pass -o REPORT_DIR somewhere writable",
        ) from None
    return path_json, path_html


def _check_report_of(out: Path, path: Path, *, force: bool) -> None:
    """Refuse to overwrite the report of another input without ``force`` (re-validating the
    same input is fine), and a ``report.json`` we did not write in any case."""
    file = out / REPORT_JSON
    if not file.exists():
        return
    try:
        old = json.loads(file.read_text())
        subject = old.get("input_path") or old.get("dataset")
    except (OSError, ValueError, AttributeError):
        subject = None
    if not isinstance(subject, str):
        raise ValidationError(
            f"the report folder holds a {REPORT_JSON} not written by collector",
            path=file,
            hint="choose another -o, or move the file away",
        )
    if not force and Path(subject) != path.resolve():
        raise ValidationError(
            f"the report folder holds the report of another input ({subject})",
            path=out / REPORT_JSON,
            hint="choose another -o, or pass --force to replace it",
        )


def _inside(child: Path, parent: Path) -> bool:
    try:
        Path(child).resolve().relative_to(Path(parent).resolve())
        return True
    except ValueError:
        return False


__all__ = [
    "REPORT_JSON",
    "detect_kind",
    "evaluate",
    "validate_dataset",
    "validate_output",
    "validate_outputs",
    "validate_path",
]
