"""``collector ingest``: a raw phone dump in, a canonical recording out.

:func:`read_dump` parses a dump into memory (used by ``collector run`` directly);
:func:`ingest` also writes it as a canonical recording folder, atomically.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from collector import __version__, quat
from collector.errors import IngestError
from collector.fsutil import (
    atomic_dir,
    check_not_input,
    check_output,
    check_path,
    require_utf8,
    shown,
)
from collector.inputs.base import detect, get_backend, looks_like_dump
from collector.models import MANIFEST_NAME, Manifest, StreamManifest
from collector.recording import Recording, Stream, write_stream
from collector.streams import (
    IMU_REQUIRED,
    PLAUSIBLE_LIMIT,
    STREAMS,
    Kind,
    StreamKind,
    limit_kind,
    plausible_rows,
)
from collector.textparse import ParsedText, RowFilter, parse_stream_text
from collector.timing import (
    CONFLICTING_STAMP_FRACTION,
    NS_PER_MS,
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

if TYPE_CHECKING:
    from collector.inputs.android import TextLayout

#: Rotation-vector and pose quaternions further than this from unit norm are corrupt rows.
QUATERNION_NORM_TOLERANCE = 0.05


def check_dump(dump: Path) -> None:
    """Refuse a dump path that is missing, unreadable or an empty folder (before detection)."""
    require_utf8(dump.resolve(), "dump")
    if not dump.exists():
        raise IngestError("no such file or folder", path=dump, expected="a raw dump")
    if not dump.is_dir():
        if not dump.is_file():
            raise IngestError("not a file or folder", path=dump, expected="a raw dump")
        return  # a single-file dump (a ULog): its backend reads it, detection names it
    try:
        empty = not any(dump.iterdir())
    except OSError as exc:
        raise IngestError(
            f"cannot be read ({exc.strerror or exc})",
            path=dump,
            hint="check the folder's permissions",
        ) from None
    if empty:
        raise IngestError(
            "empty folder", path=dump, expected="a raw dump folder holding acce.txt, gyro.txt, ..."
        )


def read_dump(dump: Path, layout: str = "auto") -> Recording:
    """Parse the raw dump ``dump`` into memory with the backend of ``layout`` (``auto``:
    detected); the manifest's ``parquet`` names are planned."""
    dump = Path(dump)
    check_dump(dump)
    if layout == "auto":
        backend = detect(dump)
    else:
        backend = get_backend(layout, dump)
        if dump.is_file() and not backend.can_open(dump):
            raise IngestError(
                f"layout {layout} does not read a single file",
                path=dump,
                expected="a raw dump folder",
                hint="pass the dump's folder, or another --layout",
            )
    rec = backend.open(dump)
    rec.manifest.layout_detected = layout == "auto"
    return rec


def read_text_dump(dump: Path, name: str, layout: TextLayout) -> Recording:
    """Parse every stream file of an Android text recorder's dump folder."""
    if not dump.is_dir():
        raise IngestError(
            "not a folder",
            path=dump,
            expected=f"a {name} dump folder holding acce.txt, gyro.txt, ...",
        )
    files = layout.resolve(dump)
    warnings: list[str] = []
    streams: dict[str, Stream] = {}
    infos: dict[str, StreamManifest] = {}
    absent: list[str] = []
    # Streams are independent; pyarrow and numpy release the GIL, so two threads overlap the
    # parse of one file with the post-processing of another.
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {
            stream: pool.submit(_read_stream, stream, STREAMS[stream], path, dump)
            for stream, path in files.items()
        }
    for stream in layout.files:
        path = files.get(stream)
        if path is None:
            absent.append(stream)
            continue
        result, stream_warnings = futures[stream].result()
        warnings += stream_warnings
        if result is None:
            absent.append(stream)
            warnings.append(f"{path.name}: no usable rows, stream {stream} treated as absent")
            continue
        streams[stream], infos[stream] = result
    for stream in IMU_REQUIRED:
        if stream not in streams:
            file = layout.files[stream][0]
            reason = "is missing" if stream not in files else "holds no usable rows"
            raise IngestError(
                f"required stream {stream} {reason}",
                path=dump / file,
                expected=f"{file} with rows 't x y z'",
                hint="this dump cannot be used for inertial navigation without it",
            )
    warnings += _dropped_warnings(infos, "implausible", _implausible)
    warnings += _dropped_warnings(infos, "duplicate_timestamp", _conflicting_stamps)
    warnings += _unit_warnings(infos)
    warnings += _clock_warnings(infos)
    used = {p.name for p in files.values()}
    others = [p for p in dump.iterdir() if p.name not in used]
    ignored = sorted(shown(p.name) + ("/" if p.is_dir() else "") for p in others)
    unknown = sorted(
        shown(p.name) for p in others if p.is_file() and p.name not in layout.byproducts
    )
    if unknown:
        warnings.append("ignored files not part of layout " + name + ": " + ", ".join(unknown))
    manifest = Manifest(
        tool_version=__version__,
        name=dump.resolve().name,
        source=str(dump.resolve()),
        layout=name,
        layout_detected=False,
        streams=infos,
        ignored_files=ignored,
        absent_streams=absent,
        warnings=warnings,
    )
    return Recording(dump, manifest, streams)


def ingest(dump: Path, out: Path, *, layout: str = "auto", force: bool = False) -> Recording:
    """Ingest ``dump`` into the canonical recording folder ``out``.

    ``out`` may not be, hold or sit inside the dump; ``force`` replaces only an ingested
    recording (checked before any work).
    """
    dump, out = Path(dump), Path(out)
    check_path(dump, "DUMP")
    check_path(out, "-o")
    check_dump(dump)
    check_not_input(dump, replaced=[out])
    check_output(out, force=force, ours=is_ingested_recording)
    rec = read_dump(dump, layout)
    with atomic_dir(out, force=force, ours=is_ingested_recording) as tmp:
        write_recording_files(rec, tmp)
    return Recording(out, rec.manifest, rec.streams)


def is_ingested_recording(folder: Path) -> bool:
    """Whether ``folder`` holds a recording written by ``collector ingest`` (and no raw dump)."""
    try:
        fmt = json.loads((folder / MANIFEST_NAME).read_text()).get("format")
    except (OSError, ValueError, AttributeError):
        return False
    return fmt == "collector-recording" and not looks_like_dump(folder)


def write_recording_files(rec: Recording, folder: Path) -> None:
    for name, stream in rec.streams.items():
        write_stream(folder, stream, rec.manifest.streams[name].unit)
    rec.manifest.save(folder)


def _read_stream(
    name: str, kind: StreamKind, path: Path, dump: Path
) -> tuple[tuple[Stream, StreamManifest] | None, list[str]]:
    """The stream of ``path`` and its manifest entry (``None`` without usable rows), and the
    warnings about its file."""
    n_keep = len(kind.columns)
    parsed = parse_stream_text(path, kind.value_counts, n_keep, _usable_rows(name, kind))
    binary_at = parsed.binary_at
    dropped = Counter(parsed.dropped)
    input_rows = parsed.rows + sum(v for k, v in dropped.items() if k != "truncated_line")
    warnings = [] if binary_at is None else [_binary_warning(path, dump, parsed, input_rows)]
    t_int, t_frac, values = parsed.t_int, parsed.t_frac_e9, parsed.values
    if len(t_int) == 0:
        return None, warnings

    unit = detect_unit(parsed.t_float(UNIT_SAMPLE_ROWS), kind.typical_hz)
    _refuse_unit_change(path, parsed, kind.typical_hz)
    if not all_representable(t_int, unit):
        fits = representable(t_int, unit)
        dropped["bad_timestamp"] += int(np.count_nonzero(~fits))
        t_int, values = t_int[fits], values[fits]
        t_frac = None if t_frac is None else t_frac[fits]
        if len(t_int) == 0:
            return None, warnings
    first_stamp = t_int[0]
    t_ns = to_ns(t_int, t_frac, unit, overwrite=True)  # t_int is ours, and no longer needed
    del t_int, parsed
    if t_ns.min() == t_ns.max():
        raise IngestError(
            f"all {len(t_ns)} usable rows have the same timestamp {first_stamp}"
            if len(t_ns) > 1
            else "only one usable row",
            path=path,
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
    _refuse_conflicting_stamps(path, cleaned.duplicate_timestamp, n_rows)
    stats = timing_stats(t_ns, cleaned.median_step_ns, steps=cleaned.steps_ns)
    cleaned.steps_ns = None
    stream = Stream(name, t_ns, values, kind.columns)
    info = StreamManifest(
        file=str(path.relative_to(dump)),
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
        binary_from_byte=binary_at,
    )
    return (stream, info), warnings


def _binary_warning(path: Path, dump: Path, parsed: ParsedText, rows: int) -> str:
    return (
        f"{path.relative_to(dump)}: binary bytes (NUL or no text) from byte {parsed.binary_at} "
        f"on, {parsed.binary_bytes} bytes to the end of the file: reading stopped there and "
        f"the {rows} rows before were read; the recorder was cut off or the file was "
        "overwritten, check the copy from the phone"
    )


def _refuse_unit_change(path: Path, parsed: ParsedText, nominal_hz: float) -> None:
    """Refuse a file whose stamps change unit part-way (see :func:`find_unit_change`): read in
    one unit, the other part would land days or milliseconds away and drop out of the
    recording unseen."""
    change = find_unit_change(parsed.t_float(), nominal_hz)
    if change is None:
        return
    units = (
        f"{change.unit} after {change.before_unit}"
        if change.unit != change.before_unit
        else f"a factor {change.step / change.before_step:.3g} apart"
    )
    raise IngestError(
        f"timestamps change unit at row {change.row + 1} (stamp {change.stamp:.15g}): "
        f"{change.rows} of {parsed.rows} rows step by {change.step:.6g} where the others "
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


def _usable_rows(name: str, kind: StreamKind) -> RowFilter:
    """The row checks of stream ``name``, applied to each block of parsed rows: finite values
    within the stream's :data:`PLAUSIBLE_LIMIT`, and quaternions near unit norm (reordered to
    w x y z and normalised)."""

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
            values, norm_ok = _reorder_quaternion(kind.kind, values)
            bad = keep & ~norm_ok
            dropped["bad_norm"] += int(np.count_nonzero(bad))
            keep &= norm_ok
        if not keep.all():
            t_int, values = t_int[keep], values[keep]
            t_frac = None if t_frac is None else t_frac[keep]
        return t_int, t_frac, values, dropped

    return usable


def _reorder_quaternion(kind: Kind, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x y z w -> w x y z (the only place this happens), normalise, flag bad norms.

    Works in place: ``values`` is the freshly parsed array, owned by the caller.
    """
    q_slice = slice(0, 4) if kind is Kind.QUATERNION else slice(3, 7)
    q = quat.xyzw_to_wxyz(values[:, q_slice])
    norm = quat.row_norm(q)
    ok = np.abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / norm[:, None]
    values[:, q_slice] = q
    return values, ok


def _dropped_warnings(
    infos: dict[str, StreamManifest], reason: str, say: Callable[[str, StreamManifest, int], str]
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


def _unit_warnings(infos: dict[str, StreamManifest]) -> list[str]:
    imu_units = {n: i.time_unit for n, i in infos.items() if not n.startswith("pose")}
    if len(set(imu_units.values())) > 1:
        shown = ", ".join(f"{n}={u}" for n, u in sorted(imu_units.items()))
        return [f"IMU streams disagree on the timestamp unit ({shown}); check the files"]
    return []


def _clock_warnings(infos: dict[str, StreamManifest]) -> list[str]:
    return [
        f"{i.file}: clock resolution {i.clock_resolution_ns / NS_PER_MS:g} ms is coarse for "
        f"{i.rate_hz:.0f} Hz; {i.timestamps_reconstructed} stamps reconstructed from sample order"
        for i in infos.values()
        if i.timestamps_reconstructed
    ]
