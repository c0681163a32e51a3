"""Build progress: a line per finished recording with its verdict, a final line with counts and
rate; on a terminal rich's bar (rate, time left) over the same lines."""

from __future__ import annotations

import io
import re

from collector.app.progress import BarProgress, LineProgress, make_progress
from collector.model.dataset import RecordingEntry, SegmentEntry


def _entry(name: str, status: str, validation: str | None = "pass", **kw: object) -> RecordingEntry:
    segs = [SegmentEntry(name=name, hours=0.05, rows=36_000)] if status != "failed" else []
    return RecordingEntry(
        name=name,
        path=name,
        source=f"/raw/{name}",
        status=status,  # type: ignore[arg-type]
        hours=0.05 if segs else 0.0,
        segments=segs,
        validation=validation if segs else None,  # type: ignore[arg-type]
        seconds=2.0,
        **kw,  # type: ignore[arg-type]
    )


def _run(progress: LineProgress) -> None:
    progress.begin(4, 3)
    progress.finished(_entry("old", "skipped"))
    for name in ("a", "b", "c"):
        progress.started(name)
    progress.tick({"a": 0.0, "b": 0.0})
    progress.finished(_entry("a", "ok"))
    progress.finished(_entry("b", "ok", "fail", validation_failed=["b: world_gravity"]))
    progress.finished(_entry("c", "failed", reason="acce.txt: no usable rows"))
    progress.end()


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_lines_name_each_recording_verdict_and_end_with_a_summary() -> None:
    out = io.StringIO()
    progress = make_progress(out)
    assert type(progress) is LineProgress  # not a terminal: plain lines
    _run(progress)
    lines = out.getvalue().splitlines()
    assert "\x1b" not in out.getvalue()
    assert "[2/4] ok      a: 1 segment, 3.00 min in 2.0 s; validation PASS" in lines
    assert any("b:" in ln and "validation FAILED (b: world_gravity)" in ln for ln in lines)
    assert "[4/4] failed  c: acce.txt: no usable rows" in lines
    final = lines[-1]
    assert re.match(
        r"build: 4 recording\(s\) done in [\d.]+ s: 2 built, 1 up to date, 1 failed", final
    )
    assert "recordings/min" in final and "x real time" in final


def test_terminal_gets_rich_bar_with_rate_and_time_left() -> None:
    out = _Tty()
    progress = make_progress(out)
    assert isinstance(progress, BarProgress)
    _run(progress)
    text = out.getvalue()
    assert "left" in text and "rec/min" in text and "3/3" in text  # skipped ones do not count
    assert "validation PASS" in text and "build: 4 recording(s) done" in text
    assert make_progress(_Tty(), quiet=True).__class__ is LineProgress
