"""Plain-text summaries printed by the commands."""

from __future__ import annotations

from pathlib import Path

from collector.model.manifest import Manifest
from collector.report.text import table


def ingest_summary(manifest: Manifest, out: Path) -> str:
    rows = []
    for name, s in manifest.streams.items():
        dropped = ", ".join(f"{k} {v}" for k, v in s.dropped.items()) or "-"
        rows.append(
            [
                name,
                s.file,
                f"{s.rows}",
                f"{s.rate_hz:.1f}",
                s.time_unit,
                f"{s.duration_s:.1f}",
                f"{s.reordered}",
                f"{s.timestamps_reconstructed}",
                dropped,
            ]
        )
    lines = [
        f"ingested {manifest.name} ({manifest.layout}"
        f"{', detected' if manifest.layout_detected else ''}) -> {out}",
        table(
            ["stream", "file", "rows", "Hz", "unit", "span s", "reordered", "rebuilt", "dropped"],
            rows,
            align="llrrlrrrl",
        ),
    ]
    if manifest.absent_streams:
        lines.append("absent streams: " + ", ".join(manifest.absent_streams))
    if manifest.ignored_files:
        lines.append("ignored files: " + ", ".join(manifest.ignored_files))
    lines += [f"warning: {w}" for w in manifest.warnings]
    return "\n".join(lines)
