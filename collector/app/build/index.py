"""The dataset folder's index: ``dataset.json``, the split lists and ``dataset_summary.txt``.

All of them are written together and atomically (:func:`write_index`), after every recording.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path

from collector.core.errors import BuildError
from collector.io.fsutil import write_files_together
from collector.io.store import LocalStore, Store
from collector.model.dataset import (
    BIAS_SPREAD_MIN_RECORDINGS,
    DATASET_JSON,
    SPLITS,
    DatasetIndex,
    DatasetSummary,
    DeviceBias,
    RecordingEntry,
    SplitName,
    Totals,
)

LIST_FILES: dict[SplitName, str] = {
    "train": "list_train.txt",
    "val": "list_val.txt",
    "test": "list_test.txt",
}
#: TLIO's names for the same lists, written beside RoNIN's when a recording has format tlio.
TLIO_LIST_FILES: dict[SplitName, str] = {
    "train": "train_list.txt",
    "val": "val_list.txt",
    "test": "test_list.txt",
}
SUMMARY_TXT = "dataset_summary.txt"


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def summarise(entries: Sequence[RecordingEntry]) -> DatasetSummary:
    def add(totals: Totals, e: RecordingEntry) -> None:
        totals.recordings += 1
        totals.segments += len(e.segments)
        totals.hours = round(totals.hours + e.hours, 9)

    total = Totals()
    splits = {s: Totals() for s in SPLITS}
    devices: dict[str, Totals] = {}
    layouts: dict[str, Totals] = {}
    for e in entries:
        if not e.compiled:
            continue
        add(total, e)
        assert e.split is not None
        add(splits[e.split], e)
        add(devices.setdefault(e.device or "unknown", Totals()), e)
        add(layouts.setdefault(e.layout or "unknown", Totals()), e)
    return DatasetSummary(
        total=total,
        splits=splits,
        devices=dict(sorted(devices.items())),
        layouts=dict(sorted(layouts.items())),
        acce_bias=device_biases(entries),
    )


#: A recording's accelerometer bias further than this (m/s^2), and than BIAS_SPREADS spreads,
#: from its device's median on some axis is flagged.
BIAS_DISAGREE = 0.05
BIAS_SPREADS = 3.0


def device_biases(entries: Sequence[RecordingEntry]) -> dict[str, DeviceBias]:
    """Median and robust spread of the fitted biases per device; recordings that disagree."""
    import numpy as np

    by_device: dict[str, list[RecordingEntry]] = {}
    for e in entries:
        if e.compiled and e.acce_bias is not None:
            by_device.setdefault(e.device or "unknown", []).append(e)
    out = {}
    for device, group in sorted(by_device.items()):
        b = np.array([e.acce_bias for e in group])
        median = np.median(b, axis=0)
        spread, flagged = None, []
        if len(b) >= BIAS_SPREAD_MIN_RECORDINGS:
            spread = 1.4826 * np.median(np.abs(b - median), axis=0)
            far = np.abs(b - median) > np.maximum(BIAS_DISAGREE, BIAS_SPREADS * spread)
            flagged = [e.name for e, f in zip(group, far.any(axis=1), strict=True) if f]
        out[device] = DeviceBias(
            recordings=len(group),
            median=[round(float(x), 6) for x in median],
            spread=None if spread is None else [round(float(x), 6) for x in spread],
            disagreeing=flagged,
        )
    return out


def list_names(entries: Iterable[RecordingEntry], split: SplitName) -> list[str]:
    """Folder names of a split's list file, sorted: every segment of its compiled recordings."""
    return sorted(
        seg.name for e in entries if e.compiled and e.split == split for seg in e.segments
    )


def write_index(store: Store, index: DatasetIndex) -> None:
    """Write the lists, the summary and ``dataset.json`` together: all of them to temporary
    files first, renamed into place only once every one is written, so a full disk or a write
    error leaves the previous index whole (lists and ``dataset.json`` always agree). On a file
    system without rename each file is written whole, ``dataset.json`` last."""
    lists = list(LIST_FILES.items())
    if any(e.settings and "tlio" in e.settings.formats for e in index.recordings):
        lists += TLIO_LIST_FILES.items()  # the same lists under TLIO's names
    texts = {
        filename: "".join(n + "\n" for n in list_names(index.recordings, split))
        for split, filename in lists
    }
    texts[SUMMARY_TXT] = summary_text(index, store.shown) + "\n"
    texts[DATASET_JSON] = index.text()  # renamed last
    try:
        if isinstance(store, LocalStore):
            write_files_together([(store.root / name, text) for name, text in texts.items()])
        else:
            for name, text in texts.items():
                store.write_text(name, text)
    except OSError as exc:
        raise BuildError(
            f"cannot write the dataset index ({exc.strerror or exc}); the previous "
            f"{DATASET_JSON} and lists are left as they were",
            path=store.shown,
            hint="free some space or fix the folder's permissions, then run the same command",
        ) from None


def _table(title: str, rows: dict[str, Totals]) -> list[str]:
    lines = [f"  {title:<22} {'recordings':>10} {'segments':>9} {'hours':>9}"]
    for key, t in rows.items():
        lines.append(f"  {key:<22} {t.recordings:>10} {t.segments:>9} {t.hours:>9.3f}")
    return lines


def bias_text(device: str, db: DeviceBias) -> str:
    """One device's accelerometer biases in words; a spread not computed says so (a measured
    zero would claim the recordings agree)."""
    spread = (
        f"spread ({', '.join(f'{x:.3f}' for x in db.spread)})"
        if db.spread is not None
        else f"spread not computed (needs {BIAS_SPREAD_MIN_RECORDINGS} recordings)"
    )
    return (
        f"accelerometer bias {device}: median ({', '.join(f'{x:+.3f}' for x in db.median)})"
        f" m/s^2, {spread} over {db.recordings} recording(s)"
        + (f"; disagreeing: {', '.join(db.disagreeing)}" if db.disagreeing else "")
    )


def summary_text(index: DatasetIndex, dataset_dir: Path | str | None = None) -> str:
    c = index.counts
    where = f" {dataset_dir}" if dataset_dir is not None else ""
    s = index.summary
    failed = [e for e in index.recordings if e.status == "failed"]
    if failed and not any(e.compiled for e in index.recordings):
        return "\n".join(
            [
                f"dataset{where}: none of {len(index.recordings)} recording(s) compiled: no "
                "dataset (no folder listed, no page)",
                "failed:",
                *(f"  {e.path}: {e.reason}" for e in failed),
            ]
        )
    lines = [
        f"dataset{where}: {len(index.recordings)} recording(s): {c.get('ok', 0)} built, "
        f"{c.get('skipped', 0)} up to date, {c.get('failed', 0)} failed"
        + (f", {c['pending']} not processed (interrupted)" if c.get("pending") else ""),
        f"compiled: {s.total.recordings} recording(s), {s.total.segments} folder(s), "
        f"{s.total.hours:.3f} h",
    ]
    lines += _table("split", {f"{k} ({LIST_FILES[k]})": v for k, v in s.splits.items()})
    lines += _table("device", s.devices)
    lines += _table("layout", s.layouts)
    lines += [f"  {bias_text(device, db)}" for device, db in s.acce_bias.items()]
    empty = [k for k, v in s.splits.items() if v.recordings == 0 and index.split.fractions[k] > 0]
    if empty and s.total.recordings:
        lines.append(
            f"note: no recording fell into {', '.join(empty)} (splits are drawn per "
            "recording; small datasets can leave a split empty)"
        )
    if failed:
        lines.append("failed:")
        lines += [f"  {e.path}: {e.reason}" for e in failed]
    bad = [e for e in index.recordings if e.compiled and e.validation == "fail"]
    if bad:
        lines.append("failed validation (compiled and listed; see each folder's report.html):")
        lines += [f"  {e.name}: {', '.join(e.validation_failed)}" for e in bad]
    return "\n".join(lines)
