"""The one cleaning stage of every input backend: raw stamps and values in, a
:class:`~collector.model.recording.Recording` with an honest manifest out.

A backend parses its files and hands each stream over as a :class:`RawStream`, declaring what
it knows: the stamps' unit (or ``"detect"``), the values' unit and the accelerometer's sign
convention, the quaternion order. This stage does the rest, the same way for every recorder:

* the stamp unit from the sampling interval, and a file whose stamps change unit refused;
* stamps that do not fit int64 nanoseconds dropped and counted;
* values converted to the catalogue's units (``collector.model.streams``), quaternions to w x y z;
* implausible, non-finite and non-unit rows dropped and counted;
* a stable sort, exact duplicates dropped, repeated stamps on a coarse clock reconstructed and
  conflicting ones counted (refused past :data:`~collector.core.timing.CONFLICTING_STAMP_FRACTION`);
* the manifest: rows in and kept, every drop by reason, the unit read, the clock's resolution,
  and one warning per problem, naming its file.

Android's text files go through the same steps: :mod:`collector.io.inputs.android` parses them in
blocks (applying :func:`usable_rows` while it parses) and calls :func:`finish_stream`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from collector import __version__
from collector.core import quat
from collector.core.errors import IngestError
from collector.core.timing import (
    CONFLICTING_STAMP_FRACTION,
    NS_PER_MS,
    NS_PER_S,
    UNIT_NS,
    UNIT_SAMPLE_ROWS,
    all_representable,
    clean_times,
    detect_unit,
    find_unit_change,
    representable,
    timing_stats,
    to_ns,
)
from collector.io.inputs.base import recording_name
from collector.io.textparse import RowFilter
from collector.model.manifest import Manifest, StreamManifest
from collector.model.recording import Recording, Stream
from collector.model.streams import (
    IMU_REQUIRED,
    PLAUSIBLE_LIMIT,
    STANDARD_GRAVITY,
    STREAMS,
    Kind,
    StreamKind,
    limit_kind,
    plausible_rows,
)

#: Rotation-vector and pose quaternions further than this from unit norm are corrupt rows.
QUATERNION_NORM_TOLERANCE = 0.05
#: A declared value unit -> its factor to the catalogue's unit (``StreamKind.unit``).
UNIT_FACTORS: dict[str, tuple[str, float]] = {
    "m/s^2": ("m/s^2", 1.0),
    "g": ("m/s^2", STANDARD_GRAVITY),
    "rad/s": ("rad/s", 1.0),
    "deg/s": ("rad/s", np.pi / 180.0),
    "uT": ("uT", 1.0),
    "1": ("1", 1.0),
    "m, 1": ("m, 1", 1.0),
}
#: The streams whose sign ``accel_sign`` turns: the accelerometer and its gravity and
#: gravity-free parts.
SPECIFIC_FORCE = ("acce", "gravity", "linacce")
TimeUnitSpec = Literal["detect", "ns", "us", "ms", "s"]
QuaternionOrder = Literal["wxyz", "xyzw"]


@dataclass
class RawStream:
    """One stream as a backend read it from ``file``, and what the backend declares of it.

    ``t``: the stamps as written, integers or floats (epoch seconds with their microseconds
    are exact in float64); ``values``: the stream's columns (a pose: position, then the
    quaternion in ``quaternion_order``). ``unit``: the values' unit, one of
    :data:`UNIT_FACTORS` (``None``: the catalogue's). ``accel_sign``: -1 for a recorder whose
    accelerometer and gravity read the direction of gravity (Core Motion: -1 g up at rest)
    rather than Android's reaction to it (+9.81 m/s^2 up at rest). ``input_rows`` and
    ``dropped``: rows of the file and what the backend's own parser dropped (by reason), so
    that the manifest counts from the file, not from what was handed over."""

    file: Path
    t: np.ndarray
    values: np.ndarray
    time_unit: TimeUnitSpec = "detect"
    unit: str | None = None
    accel_sign: float = 1.0
    quaternion_order: QuaternionOrder = "wxyz"
    input_rows: int | None = None
    dropped: Mapping[str, int] = field(default_factory=dict)


def clean_recording(
    path: Path,
    layout: str,
    streams: Mapping[str, RawStream],
    *,
    absent: Iterable[str] = (),
    ignored_files: Iterable[str] = (),
    warnings: Iterable[str] = (),
) -> Recording:
    """The :class:`Recording` of ``streams`` (canonical name -> what the backend read), each
    cleaned by :func:`clean_stream`; a stream without usable rows is absent, with a warning.
    ``path``: the recording (a folder, or a single file); files are named relative to it."""
    path = Path(path)
    root = path if path.is_dir() else path.parent
    cleaned: dict[str, tuple[Stream, StreamManifest] | None] = {}
    notes: list[str] = list(warnings)
    for name, raw in streams.items():
        cleaned[name] = clean_stream(name, raw, root)
        if cleaned[name] is None:
            notes.append(f"{_relative(raw.file, root)}: no usable rows, stream {name} treated "
                         "as absent")  # fmt: skip
    return assemble(path, layout, cleaned, absent=absent, ignored_files=ignored_files,
                    warnings=notes)  # fmt: skip


def clean_stream(name: str, raw: RawStream, root: Path) -> tuple[Stream, StreamManifest] | None:
    """One stream of :func:`clean_recording`: its values in the catalogue's units and order,
    the rows fit to use, its stamps in nanoseconds on one clock (``None``: no usable row)."""
    kind = _kind(name, raw.file)
    values = np.array(raw.values, dtype=np.float64, ndmin=2)
    t = np.asarray(raw.t).reshape(-1)
    if len(values) != len(t) or values.shape[1] != len(kind.columns):
        raise IngestError(
            f"stream {name}: {len(t)} stamps and values of shape {values.shape}",
            path=raw.file,
            expected=f"one stamp per row and {len(kind.columns)} columns "
            f"({' '.join(kind.columns)})",
            hint="the input backend hands over one row of values per stamp",
        )
    values = to_catalogue_units(name, kind, values, raw.unit, raw.accel_sign, raw.file)
    t_int, t_frac = _split_stamps(t)
    t_int, t_frac, values, dropped = usable_rows(name, kind, raw.quaternion_order)(
        t_int, t_frac, values
    )
    dropped.update({k: v for k, v in raw.dropped.items() if v})
    input_rows = raw.input_rows if raw.input_rows is not None else len(t)
    return finish_stream(
        name, kind, raw.file, root, t_int, t_frac, values, raw.time_unit, dropped, input_rows
    )


def finish_stream(
    name: str,
    kind: StreamKind,
    file: Path,
    root: Path,
    t_int: np.ndarray,
    t_frac: np.ndarray | None,
    values: np.ndarray,
    time_unit: TimeUnitSpec,
    dropped: Counter[str],
    input_rows: int,
    binary_from_byte: int | None = None,
) -> tuple[Stream, StreamManifest] | None:
    """The common end of every stream's cleaning, from the rows :func:`usable_rows` kept, in
    file order: stamps split into an int64 integer part (``t_int``, the caller's, overwritten)
    and fraction * 1e9 (``t_frac``, ``None``: integers)."""
    if len(t_int) == 0:
        return None
    unit: str = time_unit
    if time_unit == "detect":
        unit = detect_unit(_as_float(t_int[:UNIT_SAMPLE_ROWS], t_frac), kind.typical_hz)
        _refuse_unit_change(file, _as_float(t_int, t_frac), kind.typical_hz)
    if not all_representable(t_int, unit):
        fits = representable(t_int, unit)
        dropped["bad_timestamp"] += int(np.count_nonzero(~fits))
        t_int, values = t_int[fits], values[fits]
        t_frac = None if t_frac is None else t_frac[fits]
        if len(t_int) == 0:
            return None
    first_stamp = t_int[0]
    t_ns = to_ns(t_int, t_frac, unit, overwrite=True)
    del t_int
    if t_ns.min() == t_ns.max():
        raise IngestError(
            f"all {len(t_ns)} usable rows have the same timestamp {first_stamp}"
            if len(t_ns) > 1
            else "only one usable row",
            path=file,
            expected="a stream with at least two distinct timestamps",
            hint="the recorder wrote no usable clock here; remove the file or re-record",
        )
    n_rows = len(t_ns)
    cleaned = clean_times(t_ns, values, UNIT_NS[unit])
    if cleaned.order is not None:  # rows were reordered or dropped
        values = values[cleaned.order]
    t_ns = cleaned.t_ns
    dropped["duplicate"] += cleaned.duplicate
    dropped["duplicate_timestamp"] += cleaned.duplicate_timestamp
    _refuse_conflicting_stamps(file, cleaned.duplicate_timestamp, n_rows)
    stats = timing_stats(t_ns, cleaned.median_step_ns, steps=cleaned.steps_ns)
    cleaned.steps_ns = None
    stream = Stream(name, t_ns, values, kind.columns)
    info = StreamManifest(
        file=_relative(file, root),
        parquet=f"{name}.parquet",
        kind=kind.kind.value,
        columns=list(kind.columns),
        unit=kind.unit,
        rows=len(t_ns),
        input_rows=input_rows,
        dropped={k: v for k, v in sorted(dropped.items()) if v},
        time_unit=unit,
        reordered=cleaned.reordered,
        clock_resolution_ns=cleaned.clock_resolution_ns,
        coarse_clock=cleaned.coarse_clock,
        timestamps_reconstructed=cleaned.reconstructed,
        start_ns=stats.start_ns,
        end_ns=stats.end_ns,
        duration_s=stats.duration_s,
        rate_hz=stats.rate_hz,
        jitter_ms=stats.jitter_ms,
        longest_gap_s=stats.longest_gap_s,
        binary_from_byte=binary_from_byte,
    )
    return stream, info


def assemble(
    path: Path,
    layout: str,
    cleaned: Mapping[str, tuple[Stream, StreamManifest] | None],
    *,
    absent: Iterable[str] = (),
    ignored_files: Iterable[str] = (),
    warnings: list[str],
) -> Recording:
    """The recording of the cleaned streams: the required IMU streams present, and the
    manifest with one warning per problem found on the way."""
    streams: dict[str, Stream] = {}
    infos: dict[str, StreamManifest] = {}
    missing = list(absent)
    for name, result in cleaned.items():
        if result is None:
            missing.append(name)
            continue
        streams[name], infos[name] = result
    for name in IMU_REQUIRED:
        if name not in streams:
            raise IngestError(
                f"required stream {name} "
                + ("holds no usable rows" if name in cleaned else "is missing"),
                path=path,
                expected=f"a recording with a {name} stream",
                hint="this recording cannot be used for inertial navigation without it",
            )
    warnings = list(warnings)
    warnings += _dropped_warnings(infos, "implausible", _implausible)
    warnings += _dropped_warnings(infos, "duplicate_timestamp", _conflicting_stamps)
    warnings += _unit_warnings(infos)
    warnings += _clock_warnings(infos)
    manifest = Manifest(
        tool_version=__version__,
        name=recording_name(path),
        source=str(Path(path).resolve()),
        layout=layout,
        layout_detected=False,
        streams=infos,
        ignored_files=sorted(ignored_files),
        absent_streams=[n for n in dict.fromkeys(missing)],
        warnings=warnings,
    )
    return Recording(Path(path), manifest, streams)


def usable_rows(name: str, kind: StreamKind, order: QuaternionOrder = "wxyz") -> RowFilter:
    """The row checks of stream ``name``, applied to each block of parsed rows: finite values
    within the stream's :data:`PLAUSIBLE_LIMIT`, and quaternions near unit norm (reordered
    from ``order`` to w x y z and normalised)."""

    def usable(
        t_int: np.ndarray, t_frac: np.ndarray | None, values: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, Counter[str]]:
        dropped: Counter[str] = Counter()
        # Plausible rows are finite: only the few others are told apart, non-finite or wild.
        keep = plausible_rows(values, limit_kind(name))
        failed = np.flatnonzero(~keep)
        non_finite = int(np.count_nonzero(~np.all(np.isfinite(values[failed]), axis=1)))
        dropped["non_finite"] += non_finite
        dropped["implausible"] += len(failed) - non_finite
        if kind.kind is not Kind.VECTOR:
            values, norm_ok = _unit_quaternions(kind.kind, values, order)
            bad = keep & ~norm_ok
            dropped["bad_norm"] += int(np.count_nonzero(bad))
            keep &= norm_ok
        if not keep.all():
            t_int, values = t_int[keep], values[keep]
            t_frac = None if t_frac is None else t_frac[keep]
        return t_int, t_frac, values, dropped

    return usable


def _unit_quaternions(
    kind: Kind, values: np.ndarray, order: QuaternionOrder
) -> tuple[np.ndarray, np.ndarray]:
    """The quaternion columns in w x y z (the only place an order is changed), normalised, and
    which rows were near unit norm. Works in place: ``values`` is the caller's own copy."""
    q_slice = slice(0, 4) if kind is Kind.QUATERNION else slice(3, 7)
    q = values[:, q_slice]
    if order == "xyzw":
        q = quat.xyzw_to_wxyz(q)
    norm = quat.row_norm(q)
    ok = np.abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / norm[:, None]
    values[:, q_slice] = q
    return values, ok


def _relative(file: Path, root: Path) -> str:
    return Path(file).relative_to(root).as_posix()


def _kind(name: str, file: Path) -> StreamKind:
    kind = STREAMS.get(name)
    if kind is None:
        raise IngestError(
            f"unknown stream {name!r}",
            path=file,
            expected="one of the catalogue's streams: " + ", ".join(STREAMS),
            hint="the input backend names each stream as collector.model.streams does",
        )
    return kind


def to_catalogue_units(
    name: str, kind: StreamKind, values: np.ndarray, unit: str | None, accel_sign: float,
    file: Path,
) -> np.ndarray:  # fmt: skip
    """``values`` (the caller's own array, changed in place) in the catalogue's unit of ``kind``
    and Android's accelerometer sign (see :class:`RawStream`)."""
    if unit is not None:
        target, factor = UNIT_FACTORS.get(unit, (None, 0.0))
        if target != kind.unit:
            known = [u for u, (t, _) in UNIT_FACTORS.items() if t == kind.unit]
            raise IngestError(
                f"stream {name}: values declared in {unit!r}",
                path=file,
                expected="one of " + ", ".join(known),
                hint="the input backend declares a unit collector converts from",
            )
        if factor != 1.0:
            values *= factor
    if accel_sign not in (1.0, -1.0):
        raise IngestError(f"stream {name}: accel_sign {accel_sign!r}", path=file,
                          expected="1 or -1")  # fmt: skip
    if accel_sign == -1.0 and name in SPECIFIC_FORCE:
        values *= -1.0
    return values


def _split_stamps(t: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Stamps as (int64 integer part, int64 fraction * 1e9 or ``None``), as the text parser
    gives them: integers exactly, floats to the nanosecond of their float64 value."""
    if np.issubdtype(t.dtype, np.integer):
        return t.astype(np.int64, copy=True), None
    t = t.astype(np.float64)
    finite = np.isfinite(t)
    whole = np.floor(np.where(finite, t, 0.0))
    frac = np.round((np.where(finite, t, 0.0) - whole) * NS_PER_S).astype(np.int64)
    carry = frac >= NS_PER_S
    whole += carry
    frac[carry] -= int(NS_PER_S)
    t_int = whole.astype(np.int64)
    t_int[~finite] = np.iinfo(np.int64).min  # not representable: dropped as bad_timestamp
    return t_int, frac if np.any(frac) else None


def _as_float(t_int: np.ndarray, t_frac: np.ndarray | None) -> np.ndarray:
    """Stamps as floats (the first ``len(t_int)`` of ``t_frac``)."""
    t = t_int.astype(np.float64)
    return t if t_frac is None else t + t_frac[: len(t_int)] / NS_PER_S


def _refuse_unit_change(path: Path, t_raw: np.ndarray, nominal_hz: float) -> None:
    """Refuse a file whose stamps change unit part-way (see :func:`find_unit_change`): read in
    one unit, the other part would land days or milliseconds away and drop out of the
    recording unseen."""
    change = find_unit_change(t_raw, nominal_hz)
    if change is None:
        return
    units = (
        f"{change.unit} after {change.before_unit}"
        if change.unit != change.before_unit
        else f"a factor {change.step / change.before_step:.3g} apart"
    )
    raise IngestError(
        f"timestamps change unit at row {change.row + 1} (stamp {change.stamp:.15g}): "
        f"{change.rows} of {len(t_raw)} rows step by {change.step:.6g} where the others "
        f"step by {change.before_step:.6g} ({units})",
        path=path,
        expected="one timestamp unit throughout the file",
        hint="another app build or a conversion wrote those rows; rewrite them in the "
        "unit of the others, or cut the file where the unit changes",
    )


def _refuse_conflicting_stamps(path: Path, conflicting: int, rows: int) -> None:
    """Refuse a stream where more than :data:`CONFLICTING_STAMP_FRACTION` of its ``rows``
    repeat a stamp with other values (on a clock fine enough to tell samples apart)."""
    if conflicting <= CONFLICTING_STAMP_FRACTION * rows:
        return
    raise IngestError(
        f"{conflicting} of {rows} rows ({conflicting / rows:.1%}) repeat the "
        "timestamp of another row with other values: two writers or a corrupted copy, not "
        f"one sensor's record (more than {CONFLICTING_STAMP_FRACTION:.0%} is refused)",
        path=path,
        expected="one row per timestamp",
        hint="remove the rows that do not belong to the recording, or re-copy the file "
        "from the phone",
    )


def _dropped_warnings(
    infos: Mapping[str, StreamManifest],
    reason: str,
    say: Callable[[str, StreamManifest, int], str],
) -> list[str]:
    """One warning for each stream that dropped rows for ``reason``: its file, then what
    ``say`` tells of its stream name, manifest entry and count."""
    return [
        f"{info.file}: {say(name, info, n)}"
        for name, info in infos.items()
        if (n := info.dropped.get(reason, 0))
    ]


def _implausible(name: str, info: StreamManifest, n: int) -> str:
    kind = limit_kind(name)
    what = "position" if kind == "position" else "value"
    unit = "m" if kind == "position" else info.unit
    return (
        f"{n} row{'s' if n > 1 else ''} with a {what} no phone produces "
        f"(|{what}| over {PLAUSIBLE_LIMIT[kind]:g} {unit}) dropped as implausible; "
        "check the recorder"
    )


def _conflicting_stamps(name: str, info: StreamManifest, n: int) -> str:
    return (
        f"{n} row{'s' if n > 1 else ''} repeat{'' if n > 1 else 's'} the "
        "timestamp of an earlier row with other values; the first row of each stamp "
        "kept, the others dropped"
    )


def _unit_warnings(infos: Mapping[str, StreamManifest]) -> list[str]:
    imu_units = {n: i.time_unit for n, i in infos.items() if not n.startswith("pose")}
    if len(set(imu_units.values())) > 1:
        shown = ", ".join(f"{n}={u}" for n, u in sorted(imu_units.items()))
        return [f"IMU streams disagree on the timestamp unit ({shown}); check the files"]
    return []


def _clock_warnings(infos: Mapping[str, StreamManifest]) -> list[str]:
    return [
        f"{i.file}: clock resolution {i.clock_resolution_ns / NS_PER_MS:g} ms is coarse for "
        f"{i.rate_hz:.0f} Hz; {i.timestamps_reconstructed} stamps reconstructed from sample order"
        for i in infos.values()
        if i.timestamps_reconstructed
    ]
