"""Per-stream checks: timing, gaps, lost rows, values (one result per stream and check).

``rate``               measured rate against the recipe's nominal ``[rates]``: slower by more
                       than ``rate_tolerance`` warns (faster is an ``info`` note), IMU below
                       ``rate_fail_fraction`` fails
``jitter``             robust std of the sample interval over ``jitter_warn_fraction`` of
                       the interval warns, unless no larger than the clock's resolution
                       (quantisation); pose streams sharing one clock are judged once
``gaps``               intervals > ``imu_gap_fail_s`` fail (IMU streams); count, longest and
                       where; pose streams list theirs (> ``pose_gap_warn_s``) and leave the
                       verdict to ``gt_tracking_gaps``
``duplicates``         repeated rows dropped at ingest: > ``duplicate_warn_fraction`` warns,
                       > ``duplicate_fail_fraction`` fails
``backwards``          backward time steps > ``backwards_warn_fraction`` warns
``dropped``            unusable rows (by reason) > ``dropped_warn_fraction`` warns, and so
                       does a file whose text gives way to binary bytes; rows of
                       other streams interleaved in a file are reported, not judged
``non_finite``         NaN/inf in the data fails; non-finite rows dropped at ingest warn
``saturation``         ``saturation_min_run`` samples in a row stuck at the extreme: warns,
                       over ``saturation_fail_fraction`` of the samples fails
``quaternion_norm``    written quaternions off unit norm by > ``quaternion_norm_tolerance``
                       fail; bad-norm rows dropped at ingest warn
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from collector.checks.measure import (
    gap_threshold,
    is_pose,
    pct,
    plausible_rows,
)
from collector.checks.registry import Outcome, declare, graded, make_check, outcome
from collector.core.quat import row_norm
from collector.core.timing import NS_PER_MS, NS_PER_S
from collector.io.formats.ronin.hdf5 import QUATERNION_DATASETS
from collector.model.manifest import StreamManifest
from collector.model.recipe import CheckSettings
from collector.model.report import Check, Status
from collector.model.streams import PLAUSIBLE_LIMIT, STREAMS, Kind, limit_key
from collector.sync.stillness import runs

if TYPE_CHECKING:
    from collector.checks.subjects import CompiledStream, RawStream

#: Reasons a row is dropped that are judged by their own check, or not a lost sample at all.
OWN_CHECK_REASONS = {"duplicate", "duplicate_timestamp", "non_finite", "implausible", "bad_norm"}
FOREIGN_ROW_REASONS = {"wrong_column_count"}
#: Jitter up to this many ticks of the stream's clock is quantisation, not irregular sampling.
JITTER_TICKS = 1.5
GAP_DETAIL_LIMIT = 10


def rate_check(
    name: str, measured_hz: float, nominal_hz: float | None, cs: CheckSettings, *, source: str = ""
) -> Check:
    if nominal_hz is None or nominal_hz <= 0:
        return make_check(
            "rate",
            "pass",
            f"{source}{measured_hz:.1f} Hz (no nominal rate in the recipe)",
            stream=name,
            value=measured_hz,
            unit="Hz",
        )
    rel = measured_hz / nominal_hz - 1.0
    status: Status = "pass"
    if rel < -cs.rate_tolerance:
        status = "warn"
    elif rel > cs.rate_tolerance:
        status = "info"  # more samples than the recipe expects: another device, not a defect
    if not is_pose(name) and measured_hz < cs.rate_fail_fraction * nominal_hz:
        status = "fail"
    msg = f"{source}{measured_hz:.1f} Hz against {nominal_hz:g} Hz nominal ({rel:+.0%})"
    if status == "info":
        msg += "; faster than the recipe expects (set [rates] in a recipe for this device)"
    elif status in ("warn", "fail"):
        msg += (
            "; slower than the recipe expects: samples lost, or a device that records at this"
            " rate (then set [rates] in a recipe for it and pass --recipe FILE)"
        )
    return make_check(
        "rate",
        status,
        msg,
        stream=name,
        value=measured_hz,
        unit="Hz",
        threshold=nominal_hz,
        tolerance=cs.rate_tolerance,
    )


def jitter_check(
    name: str,
    jitter_ms: float,
    rate_hz: float,
    cs: CheckSettings,
    *,
    resolution_ns: int | None = None,
    shared_with: Sequence[str] = (),
    source: str = "",
) -> Check:
    """Jitter judged against the stream's own interval: 4 ms is noise at 30 Hz, a defect at 500 Hz.

    Jitter of at most :data:`JITTER_TICKS` clock ticks is the clock's quantisation (a millisecond
    clock at 500 Hz gives intervals of 1, 2 and 3 ms), not irregular sampling.
    """
    period_ms = 1e3 / rate_hz if rate_hz > 0 else float("nan")
    limit_ms = cs.jitter_warn_fraction * period_ms
    tick_ms = resolution_ns / NS_PER_MS if resolution_ns else 0.0
    quantised = 0 < jitter_ms <= JITTER_TICKS * tick_ms
    status: Status = "warn" if not quantised and jitter_ms > limit_ms else "pass"
    frac = jitter_ms / period_ms if period_ms > 0 else float("nan")
    msg = (
        f"{source}sample interval jitter {jitter_ms:.3g} ms, {pct(frac)} of the "
        f"{period_ms:.3g} ms interval"
    )
    if quantised:
        msg += f" (the quantisation of a {tick_ms:g} ms clock)"
    elif status == "warn":
        msg += f", over {pct(cs.jitter_warn_fraction)}: irregular sample stamps"
    if shared_with:
        msg += f"; {', '.join(shared_with)} share this clock"
    return make_check(
        "jitter",
        status,
        msg,
        stream=name,
        value=jitter_ms,
        unit="ms",
        threshold=limit_ms,
        fraction=frac,
        clock_resolution_ms=tick_ms or None,
        shared_with=list(shared_with),
    )


def gaps_check(
    name: str, gaps: np.ndarray, cs: CheckSettings, *, longest_s: float, note: str = ""
) -> Check:
    """``gaps`` (k, 2) of [start_s, length_s] already above the stream's threshold."""
    thr = gap_threshold(name, cs)
    n = len(gaps)
    if n == 0:
        msg = f"no gap over {thr:g} s (longest interval {longest_s:.3g} s){note}"
        return make_check(
            "gaps", "pass", msg, stream=name, value=longest_s, threshold=thr, unit="s", count=0
        )
    # pose gaps are tracking loss, judged once for the ground truth by gt_tracking_gaps
    status: Status = "pass" if is_pose(name) else "fail"
    if is_pose(name):
        note += "; judged by gt_tracking_gaps"
    longest = float(gaps[:, 1].max())
    at = float(gaps[int(np.argmax(gaps[:, 1])), 0])
    where = ", ".join(f"{s:.1f} s" for s in gaps[:3, 0]) + (" ..." if n > 3 else "")
    if n == 1:
        msg = f"a {longest:.3g} s gap at {at:.1f} s (over {thr:g} s){note}"
    else:
        msg = (
            f"{n} gaps over {thr:g} s, longest {longest:.3g} s at {at:.1f} s, total "
            f"{gaps[:, 1].sum():.3g} s (at {where}){note}"
        )
    return make_check(
        "gaps",
        status,
        msg,
        stream=name,
        value=longest,
        threshold=thr,
        unit="s",
        count=n,
        total_s=float(gaps[:, 1].sum()),
        where=gaps[:GAP_DETAIL_LIMIT],
    )


def duplicates_check(name: str, info: StreamManifest, cs: CheckSettings) -> Check:
    dup = info.dropped.get("duplicate", 0) + info.dropped.get("duplicate_timestamp", 0)
    frac = dup / max(info.input_rows, 1)
    status, thr = graded(frac, cs.duplicate_warn_fraction, cs.duplicate_fail_fraction)
    msg = (
        f"{dup} of {info.input_rows} rows duplicated ({pct(frac)}), dropped at ingest"
        if dup
        else "no duplicated rows"
    )
    return make_check(
        "duplicates",
        status,
        msg,
        stream=name,
        value=frac,
        unit="fraction",
        threshold=thr,
        rows=dup,
        exact=info.dropped.get("duplicate", 0),
        same_stamp=info.dropped.get("duplicate_timestamp", 0),
    )


def backwards_check(name: str, info: StreamManifest, cs: CheckSettings) -> Check:
    frac = info.reordered / max(info.input_rows, 1)
    status: Status = "warn" if frac > cs.backwards_warn_fraction else "pass"
    msg = (
        f"{info.reordered} backward time steps ({pct(frac)}), fixed by sorting at ingest"
        if info.reordered
        else "timestamps never step backwards"
    )
    return make_check(
        "backwards",
        status,
        msg,
        stream=name,
        value=frac,
        threshold=cs.backwards_warn_fraction,
        unit="fraction",
        steps=info.reordered,
    )


def dropped_check(name: str, info: StreamManifest, cs: CheckSettings) -> Check:
    lost = {
        k: v
        for k, v in info.dropped.items()
        if k not in OWN_CHECK_REASONS and k not in FOREIGN_ROW_REASONS
    }
    foreign = sum(v for k, v in info.dropped.items() if k in FOREIGN_ROW_REASONS)
    n_lost = sum(lost.values())
    frac = n_lost / max(info.input_rows, 1)
    status: Status = "warn" if frac > cs.dropped_warn_fraction else "pass"
    parts = [f"{k} {v}" for k, v in sorted(lost.items())]
    msg = (
        f"{n_lost} unusable rows dropped ({pct(frac)}: {', '.join(parts)})"
        if n_lost
        else "no unusable rows"
    )
    if info.binary_from_byte is not None:  # whatever followed is unknown: never a pass
        status = "warn"
        msg += (
            f"; {info.file} turns to binary bytes at byte {info.binary_from_byte} and was read "
            "up to there (the recorder was cut off or the file overwritten: check the copy)"
        )
    if foreign:
        msg += (
            f"; {foreign} rows of another width in {info.file} skipped (rows of other streams "
            "interleaved by the recorder, or lines cut short)"
        )
    return make_check(
        "dropped",
        status,
        msg,
        stream=name,
        value=frac,
        unit="fraction",
        threshold=cs.dropped_warn_fraction,
        by_reason=dict(info.dropped),
    )


def non_finite_check(
    name: str,
    values: np.ndarray | None,
    info: StreamManifest | None,
    *,
    where: str = "",
    t_s: np.ndarray | None = None,
) -> Check:
    """NaN/inf, and finite values no sensor produces (:data:`PLAUSIBLE_LIMIT`), fail."""
    bad = 0
    wild = np.zeros(0, bool)
    usable = plausible_rows(values, name) if values is not None and len(values) else None
    if values is not None and usable is not None and not usable.all():
        # only then is any value non-finite or beyond the limit (a plausible row is finite)
        finite = np.isfinite(values.reshape(len(values), -1))
        bad = int(finite.size - np.count_nonzero(finite))
        wild = np.all(finite, axis=1) & ~usable
    nan_rows = info.dropped.get("non_finite", 0) if info is not None else 0
    wild_rows = info.dropped.get("implausible", 0) if info is not None else 0
    if bad or wild.any():
        parts = [f"{bad} non-finite values"] if bad else []
        if wild.any():
            assert values is not None
            v = values.reshape(len(values), -1)[wild]
            first = int(np.flatnonzero(wild)[0])
            at = f" at {t_s[first]:.1f} s" if t_s is not None else f" (row {first})"
            limit = PLAUSIBLE_LIMIT[limit_key(name)]
            parts.append(
                f"{int(wild.sum())} implausible rows{where} (|value| up to "
                f"{np.abs(v).max():.3g}, over {limit:g}; first{at}), left out of the other "
                "checks and the figures"
            )
        elif where:
            parts[0] += where
        return make_check(
            "non_finite",
            "fail",
            "; ".join(parts),
            stream=name,
            value=bad + int(wild.sum()),
            threshold=0,
            unit="values",
        )
    if nan_rows or wild_rows:
        dropped = [f"{nan_rows} rows with NaN/inf"] if nan_rows else []
        dropped += [f"{wild_rows} implausible rows"] if wild_rows else []
        return make_check(
            "non_finite",
            "warn",
            f"{' and '.join(dropped)} dropped at ingest",
            stream=name,
            value=nan_rows + wild_rows,
            threshold=0,
            unit="rows",
        )
    return make_check(
        "non_finite",
        "pass",
        f"all values finite{where}",
        stream=name,
        value=0,
        threshold=0,
        unit="values",
    )


def saturation_check(name: str, values: np.ndarray, cs: CheckSettings) -> Check | None:
    floor = STREAMS[name].saturation_floor if name in STREAMS else None
    if floor is None or len(values) == 0:
        return None
    stuck = 0
    worst: tuple[int, float] | None = None
    for k in range(values.shape[1]):
        col = values[:, k]
        a = np.abs(col)
        peak = float(np.nanmax(a)) if np.isfinite(a).any() else 0.0
        if peak < floor:
            continue
        _, lengths = runs(a >= peak * (1 - 1e-9))
        long = lengths >= cs.saturation_min_run
        n = int(lengths[long].sum())
        if n:
            stuck += n
            worst = (k, peak)
    frac = stuck / (len(values) * values.shape[1])
    unit = STREAMS[name].unit
    if not stuck:
        return make_check(
            "saturation",
            "pass",
            f"no samples stuck at a limit (runs of {cs.saturation_min_run})",
            stream=name,
            value=0.0,
            unit="fraction",
            threshold=cs.saturation_fail_fraction,
        )
    assert worst is not None
    status: Status = "fail" if frac > cs.saturation_fail_fraction else "warn"
    msg = (
        f"{stuck} samples stuck at +-{worst[1]:.4g} {unit} on axis {'xyz'[worst[0]]} "
        f"({pct(frac)}): the sensor range is exceeded"
    )
    return make_check(
        "saturation",
        status,
        msg,
        stream=name,
        value=frac,
        unit="fraction",
        threshold=cs.saturation_fail_fraction,
        samples=stuck,
    )


def quaternion_norm_check(
    name: str, q: np.ndarray | None, info: StreamManifest | None, cs: CheckSettings
) -> Check:
    if q is not None and len(q):
        dev = float(np.nanmax(np.abs(row_norm(q) - 1.0)))
        status: Status = "fail" if not dev <= cs.quaternion_norm_tolerance else "pass"
        return make_check(
            "quaternion_norm",
            status,
            f"largest |norm - 1| {dev:.2g}",
            stream=name,
            value=dev,
            threshold=cs.quaternion_norm_tolerance,
        )
    bad = info.dropped.get("bad_norm", 0) if info is not None else 0
    status = "warn" if bad else "pass"
    msg = (
        f"{bad} rows with a non-unit quaternion dropped at ingest"
        if bad
        else "every quaternion unit norm (rows were normalised at ingest)"
    )
    return make_check(
        "quaternion_norm", status, msg, stream=name, value=bad, unit="rows", threshold=0
    )


# --- the registered checks -------------------------------------------------------------------

SOURCE = "source "  # a compiled recording's timing is its source stream's


def _timed_with_another(s: RawStream | CompiledStream) -> bool:
    """A pose stream whose clock is judged on another pose stream (:func:`shared_pose_clocks`)."""
    return is_pose(s.name) and s.name not in s.clocks


def rate_of_raw(s: RawStream) -> Outcome:
    if s.info is None:
        return outcome(rate_check(s.name, s.stats.rate_hz, s.nominal_hz, s.cs))
    if _timed_with_another(s):
        return outcome()
    return outcome(rate_check(s.name, s.info.rate_hz, s.nominal_hz, s.cs))


def rate_of_compiled(s: CompiledStream) -> Outcome:
    if s.info is None or _timed_with_another(s):
        return outcome()
    return outcome(rate_check(s.name, s.info.rate_hz, s.nominal_hz, s.cs, source=SOURCE))


def _jitter_of(s: RawStream | CompiledStream, info: StreamManifest, source: str) -> Check:
    return jitter_check(
        s.name,
        info.jitter_ms,
        info.rate_hz,
        s.cs,
        resolution_ns=info.clock_resolution_ns,
        shared_with=list(s.clocks.get(s.name, ())),
        source=source,
    )


def jitter_of_raw(s: RawStream) -> Outcome:
    if s.info is None:
        return outcome(jitter_check(s.name, s.stats.jitter_ms, s.stats.rate_hz, s.cs))
    if _timed_with_another(s):
        return outcome()
    return outcome(_jitter_of(s, s.info, ""))


def jitter_of_compiled(s: CompiledStream) -> Outcome:
    if s.info is None or _timed_with_another(s):
        return outcome()
    return outcome(_jitter_of(s, s.info, SOURCE))


def gaps_of_raw(s: RawStream) -> Outcome:
    return outcome(gaps_check(s.name, s.gaps, s.cs, longest_s=s.stats.longest_gap_s))


def gaps_of_compiled(s: CompiledStream) -> Outcome:
    """Gaps from sync.json's split points: inside this segment (bridged by the grid), or split
    out of it; without sync.json a long source gap cannot be placed."""
    info, cs, name = s.info, s.cs, s.name
    if info is None:
        return outcome()
    thr = gap_threshold(name, cs)
    if s.inside:
        t0 = s.segment_start_ns if s.segment_start_ns is not None else s.inside[0].start_ns
        gaps = np.array([[(p.start_ns - t0) / NS_PER_S, p.gap_s] for p in s.inside])
        return outcome(
            gaps_check(
                name,
                gaps,
                cs,
                longest_s=info.longest_gap_s,
                note=" inside this compiled segment, bridged by the grid",
            )
        )
    if not s.sync_known and info.longest_gap_s > thr:
        return outcome(
            make_check(
                "gaps",
                "warn",
                f"source has a {info.longest_gap_s:.3g} s gap and sync.json is "
                "missing: cannot tell whether this segment contains it",
                stream=name,
                value=info.longest_gap_s,
                threshold=thr,
                unit="s",
            )
        )
    note = ""
    if s.outside:
        longest = max(p.gap_s for p in s.outside)
        note = (
            f"; {len(s.outside)} source gap(s) up to {longest:.3g} s were split out of the segments"
        )
    return outcome(
        make_check(
            "gaps",
            "pass",
            f"no gap over {thr:g} s inside this segment{note}",
            stream=name,
            value=0.0,
            threshold=thr,
            unit="s",
            source_longest_s=info.longest_gap_s,
        )
    )


def duplicates(s: RawStream | CompiledStream) -> Outcome:
    return outcome(None if s.info is None else duplicates_check(s.name, s.info, s.cs))


def backwards(s: RawStream | CompiledStream) -> Outcome:
    return outcome(None if s.info is None else backwards_check(s.name, s.info, s.cs))


def dropped(s: RawStream | CompiledStream) -> Outcome:
    return outcome(None if s.info is None else dropped_check(s.name, s.info, s.cs))


def non_finite_of_raw(s: RawStream) -> Outcome:
    return outcome(non_finite_check(s.name, s.values, s.info, t_s=s.t_s))


def non_finite_of_compiled(s: CompiledStream) -> Outcome:
    if not s.parts:
        return outcome()
    where = " in data.hdf5" if s.dataset else ""
    return outcome(non_finite_check(s.name, s.values, None, where=where, t_s=s.t_s))


def _kind(name: str) -> Kind:
    """A stream's kind; a dataset judged under its own name (``pose/tango_ori``) is a
    quaternion when it holds them."""
    if name in QUATERNION_DATASETS:
        return Kind.QUATERNION
    return STREAMS[name].kind if name in STREAMS else Kind.VECTOR


def saturation(s: RawStream | CompiledStream) -> Outcome:
    if _kind(s.name) is not Kind.VECTOR or s.values is None:
        return outcome()
    return outcome(saturation_check(s.name, s.values, s.cs))


def quaternion_norm_of_raw(s: RawStream) -> Outcome:
    """Rows were normalised at ingest: the manifest's count of bad-norm rows is judged."""
    if _kind(s.name) is Kind.VECTOR:
        return outcome()
    return outcome(quaternion_norm_check(s.name, None, s.info, s.cs))


def quaternion_norm_of_compiled(s: CompiledStream) -> Outcome:
    if not s.parts or _kind(s.name) is Kind.VECTOR:
        return outcome()
    return outcome(quaternion_norm_check(s.name, s.parts[-1][:, -4:], s.info, s.cs))


declare(
    "rate", "stream", "Sampling rate", raw=rate_of_raw, compiled=rate_of_compiled, per_stream=True
)
declare(
    "jitter",
    "stream",
    "Timing jitter",
    raw=jitter_of_raw,
    compiled=jitter_of_compiled,
    per_stream=True,
)
declare("gaps", "stream", "Gaps", raw=gaps_of_raw, compiled=gaps_of_compiled, per_stream=True)
declare(
    "duplicates", "stream", "Duplicated rows", raw=duplicates, compiled=duplicates, per_stream=True
)
declare(
    "backwards", "stream", "Backward stamps", raw=backwards, compiled=backwards, per_stream=True
)
declare("dropped", "stream", "Unusable rows", raw=dropped, compiled=dropped, per_stream=True)
declare(
    "non_finite",
    "stream",
    "Corrupt values",
    raw=non_finite_of_raw,
    compiled=non_finite_of_compiled,
    per_stream=True,
)
declare("saturation", "stream", "Saturation", raw=saturation, compiled=saturation, per_stream=True)
declare(
    "quaternion_norm",
    "stream",
    "Quaternion norm",
    raw=quaternion_norm_of_raw,
    compiled=quaternion_norm_of_compiled,
    per_stream=True,
)
