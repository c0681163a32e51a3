"""``report.html`` (one self-contained page: inline CSS, PNGs as data URIs, no scripts, no external
fonts) and the terminal summary printed by ``collector validate``.

Every piece of text from the data is escaped. The page reads top-down: a verdict banner, what
needs attention (failed, then warned checks), the figures, then every check by section.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Mapping
from html import escape
from pathlib import Path
from typing import TYPE_CHECKING, Any

from collector.checks import CHECKS
from collector.model.report import (
    INDEX_HTML,
    REPORT_HTML,
    STATUS_ORDER,
    Check,
    DatasetReport,
    Report,
)
from collector.report.text import table

if TYPE_CHECKING:  # matplotlib is imported where the figures are drawn, not to write text
    from collector.report.plots import Figure_

VERDICT_TEXT = {
    "pass": "PASS — ready for training",
    "warn": "WARN — usable, read the warnings",
    "fail": "FAIL — not usable as it is",
}
KIND_TEXT = {
    "raw_dump": "raw dump",
    "recording": "ingested recording",
    "compiled": "compiled recording",
}
SECTION_TEXT = {
    "input": "Input files",
    "stream": "Streams",
    "imu": "IMU sanity",
    "ground_truth": "Ground truth",
    "sync": "Synchronisation and world frame",
}

CSS = """
*{box-sizing:border-box}
body{margin:0;background:#f4f5f7;color:#1d1f23;
 font:15px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",Arial,sans-serif}
main{max-width:1180px;margin:0 auto;padding:20px 24px 48px}
h1{font-size:26px;margin:0 0 4px}
h2{font-size:19px;margin:30px 0 10px;padding-bottom:4px;border-bottom:2px solid #dfe2e6}
h3{font-size:16px;margin:18px 0 6px;color:#3b3f45}
.banner{border-radius:10px;padding:18px 22px;color:#fff;margin-bottom:14px}
.banner.fail{background:#c62828}.banner.warn{background:#b86e00}.banner.pass{background:#2e7d32}
.banner .verdict{font-size:30px;font-weight:700;letter-spacing:.3px}
.banner .counts{font-size:16px;margin-top:4px;opacity:.95}
.meta{display:grid;grid-template-columns:max-content 1fr;gap:2px 14px;font-size:13.5px;
 background:#fff;border:1px solid #dfe2e6;border-radius:8px;padding:10px 14px}
.meta dt{color:#5b6068}.meta dd{margin:0;word-break:break-all}
table{border-collapse:collapse;width:100%;background:#fff;font-size:13.5px;
 border:1px solid #dfe2e6}
th,td{text-align:left;padding:6px 9px;border-bottom:1px solid #eceef1;vertical-align:top}
th{background:#eef0f3;font-weight:600;white-space:nowrap}
td.num{text-align:right;white-space:nowrap;font-variant-numeric:tabular-nums}
td.check{white-space:nowrap}
.id{display:block;font-family:ui-monospace,"DejaVu Sans Mono",Menlo,monospace;font-size:11.5px;
 color:#6b7079}
details.passed{margin:6px 0 0}details.passed summary{cursor:pointer;font-size:13.5px;
 color:#2e7d32;padding:6px 2px;font-weight:600}
details.passed table{margin-top:4px}
tr.fail td{background:#fdecea}tr.warn td{background:#fff6e5}
.pill{display:inline-block;min-width:44px;text-align:center;border-radius:10px;padding:1px 8px;
 font-size:12px;font-weight:700;color:#fff;text-transform:uppercase}
.pill.fail{background:#c62828}.pill.warn{background:#d98200}.pill.pass{background:#2e7d32}
.pill.skip{background:#9e9e9e}.pill.info{background:#1f6fb2}
tr.info td{background:#eef5fc}
.ok{background:#fff;border:1px solid #dfe2e6;border-radius:8px;padding:12px 14px}
figure{margin:0 0 18px;background:#fff;border:1px solid #dfe2e6;border-radius:8px;padding:12px}
figure img{display:block;max-width:100%;height:auto;margin:0 auto}
figcaption{font-size:13px;color:#4a4f57;margin-top:6px}
figcaption b{color:#1d1f23}
.notes li{margin:2px 0;font-size:13.5px}
.hint{font-size:13px;color:#5b6068;margin:-4px 0 12px}
.toc{font-size:13.5px;margin:10px 0 0}.toc a{margin-right:14px}
a{color:#1f5fbf}
footer{margin-top:36px;font-size:12px;color:#7a7f87}
.scroll{overflow-x:auto}
.grid{display:flex;flex-wrap:wrap;gap:14px}.grid table.totals{width:auto;min-width:300px}
"""


#: What each check is called on the page (the id stays in report.json and beside the title).
COUNT_UNITS = ("jumps", "steps", "rows", "values", "problems")
#: One spelling of each unit on the page and in the terminal (report.json keeps ASCII): a
#: pattern, matched after a number or at the start of a unit field, and its shown form.
UNIT_TEXT = ((re.compile(r"m/s\^2"), "m/s²"), (re.compile(r"(?:(?<=\d )|^)us\b"), "µs"))


def pretty(text: str) -> str:
    for pattern, shown in UNIT_TEXT:
        text = pattern.sub(shown, text)
    return text


def check_title(check_id: str) -> str:
    spec = CHECKS.get(check_id)
    return spec.title if spec is not None else check_id


def _fmt(v: float | int | str | None, unit: str = "") -> str:
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    if isinstance(v, int) and not isinstance(v, bool):
        s = str(v)
    elif v == 0:
        s = "0"
    elif abs(v) >= 1000 or abs(v) < 0.001:
        s = f"{v:.3g}"
    else:
        s = f"{v:.4g}"
    if unit == "fraction" and isinstance(v, float):
        return f"{100 * v:.3g}%"
    if unit in COUNT_UNITS and v == 1:
        unit = unit[:-1]  # 1 value, 1 jump
    return pretty(f"{s} {unit}".strip()) if unit not in ("", "fraction") else s


def _threshold(c: Check) -> str:
    if c.threshold is None:
        return "–"
    if c.unit == "fraction":
        return f"{100 * c.threshold:.3g}%"
    unit = c.unit if c.unit not in COUNT_UNITS else ""
    return _fmt(c.threshold, unit)


def _row(c: Check) -> str:
    cells = [
        f'<td><span class="pill {c.status}">{c.status}</span></td>',
        f'<td class="check">{escape(check_title(c.id))}<span class="id">{escape(c.id)}</span></td>',
        f"<td>{escape(c.stream or '')}</td>",
        f'<td class="num">{escape(_fmt(c.value, c.unit))}</td>',
        f'<td class="num">{escape(_threshold(c))}</td>',
        f"<td>{escape(pretty(c.message))}</td>",
    ]
    return f'<tr class="{c.status}">' + "".join(cells) + "</tr>"


HEAD = (
    "<tr><th>status</th><th>check</th><th>stream</th><th>value</th><th>threshold</th>"
    "<th>what it means</th></tr>"
)


def _checks_table(checks: list[Check]) -> str:
    return "<table>" + HEAD + "".join(_row(c) for c in checks) + "</table>"


def _section_table(checks: list[Check]) -> str:
    """Checks needing a look in full; passes and skips folded into one line that opens."""
    shown = [c for c in _sorted(checks) if c.status in ("fail", "warn", "info")]
    folded = [c for c in _sorted(checks) if c.status in ("pass", "skip")]
    out = _checks_table(shown) if shown else ""
    if folded:
        n_pass = sum(c.status == "pass" for c in folded)
        n_skip = len(folded) - n_pass
        label = ", ".join(
            part
            for part in (
                f"{n_pass} passed" if n_pass else "",
                f"{n_skip} skipped" if n_skip else "",
            )
            if part
        )
        out += (
            f'<details class="passed"><summary>{escape(label)}</summary>'
            f"{_checks_table(folded)}</details>"
        )
    return out


def _sorted(checks: list[Check]) -> list[Check]:
    return sorted(checks, key=lambda c: STATUS_ORDER[c.status])


def page(title: str, body: str) -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{escape(title)}</title><style>{CSS}</style></head>"
        f"<body><main>{body}</main></body></html>\n"
    )


def verdict_text(report: Report) -> str:
    """The banner: an IMU-only recording that passes is ready for inference, not training."""
    imu_only = any(c.id == "gt_source" and c.status == "skip" for c in report.checks)
    if report.status == "pass" and imu_only:
        return "PASS — ready for inference (IMU only: no ground truth to train on)"
    return VERDICT_TEXT[report.status]


def plural(n: int, word: str, many: str | None = None) -> str:
    """``1 warning``, ``2 warnings``."""
    return f"{n} {word if n == 1 else many or word + 's'}"


def _counts_line(counts: Mapping[Any, int]) -> str:
    parts = [
        f"{counts.get('fail', 0)} failed",
        plural(counts.get("warn", 0), "warning"),
        f"{counts.get('pass', 0)} passed",
    ]
    if counts.get("info"):
        parts.append(plural(counts["info"], "note"))
    if counts.get("skip"):
        parts.append(f"{counts['skip']} skipped")
    return " · ".join(parts)


def render_html(report: Report, figures: list[Figure_], *, elapsed_s: float | None = None) -> str:
    r = report
    kind = KIND_TEXT.get(r.input_kind, r.input_kind)
    b = [
        f'<div class="banner {r.status}"><div class="verdict">{escape(verdict_text(r))}'
        f'</div><div class="counts">{escape(r.recording)} · {escape(kind)} · '
        f"{escape(_counts_line(r.counts))}</div></div>"
    ]
    meta = {
        "recording": r.recording,
        "input": f"{kind}: {r.input_path}",
        "layout": r.layout or "–",
        "recipe": r.recipe,
        "length": f"{r.duration_s / 60:.1f} min ({r.duration_s:.0f} s)" if r.duration_s else "–",
        "generated": f"{r.generated_at} by collector {r.tool_version}",
    }
    b.append(
        '<dl class="meta">'
        + "".join(f"<dt>{escape(k)}</dt><dd>{escape(v)}</dd>" for k, v in meta.items())
        + "</dl>"
    )
    toc = ['<a href="#attention">Needs attention</a>'] if r.failed() or r.warned() else []
    toc += [f'<a href="#fig-{escape(f.id)}">{escape(f.title)}</a>' for f in figures]
    toc.append(f'<a href="#all">All {len(r.checks)} checks</a>')
    b.append('<nav class="toc">' + "".join(toc) + "</nav>")

    attention = [c for c in r.checks if c.status == "fail"] + [
        c for c in r.checks if c.status == "warn"
    ]
    b.append('<h2 id="attention">Needs attention</h2>')
    if attention:
        b.append(_checks_table(attention))
    else:
        b.append('<div class="ok">Every check passed.</div>')
    if r.advised():
        b.append(
            '<h3>Advice</h3><p class="hint">Not defects: these never change the verdict.</p>'
            + _checks_table(r.advised())
        )
    if r.notes:
        b.append(
            '<h3>Notes</h3><ul class="notes">'
            + "".join(f"<li>{escape(n)}</li>" for n in r.notes)
            + "</ul>"
        )

    if figures:
        b.append("<h2>Figures</h2>")
    if r.input_kind == "compiled" and figures and not any(f.id == "intervals" for f in figures):
        b.append(
            '<p class="hint">Sample-interval histograms need the raw timestamps, which a '
            "compiled recording does not keep: <code>collector run</code> and validating the "
            "raw dump or the ingested recording show them.</p>"
        )
    for f in figures:
        b.append(
            f'<figure id="fig-{escape(f.id)}"><img alt="{escape(f.title)}" width="{f.width_px}" '
            f'height="{f.height_px}" src="data:image/png;base64,{f.png_b64}">'
            f"<figcaption><b>{escape(f.title)}.</b> {escape(f.caption)}</figcaption></figure>"
        )

    b.append(f'<h2 id="all">All {len(r.checks)} checks</h2>')
    for section, label in SECTION_TEXT.items():
        part = [c for c in r.checks if c.section == section]
        if part:
            b.append(f"<h3>{escape(label)}</h3>" + _section_table(part))
    foot = f"collector {escape(r.tool_version)}"
    if elapsed_s is not None:
        foot += f" · figures rendered in {elapsed_s:.1f} s"
    b.append(f"<footer>{foot} · report.json beside this page holds the same checks.</footer>")
    return page(f"{r.status.upper()} {r.recording} — collector validate", "".join(b))


# --- terminal --------------------------------------------------------------------------------


def _clip(s: str, n: int) -> str:
    return s if len(s) <= n else s[: n - 1] + "…"


def summary_text(report: Report, report_dir: Path | None = None, *, width: int = 100) -> str:
    r = report
    kind = KIND_TEXT.get(r.input_kind, r.input_kind)
    lines = [
        f"{r.recording} ({kind}{', ' + r.layout if r.layout else ''}): "
        f"{r.status.upper()}  {_counts_line(r.counts)}"
    ]
    shown = [c for c in _sorted(r.checks) if c.status in ("fail", "warn", "info")]
    if shown:
        rows = [
            [c.status.upper(), c.label, _fmt(c.value, c.unit), _threshold(c), pretty(c.message)]
            for c in shown
        ]
        used = (
            sum(
                max(len(r[i]) for r in [*rows, ["status", "check", "value", "threshold"]])
                for i in range(4)
            )
            + 8
        )
        if sys.stdout.isatty():  # a log file gets whole messages
            room = max(40, width - used - 1)
            for row in rows:
                row[4] = _clip(row[4], room)
        lines.append(
            table(["status", "check", "value", "threshold", "message"], rows, align="llrrl")
        )
    if report_dir is not None:
        lines.append(f"report: {report_dir / REPORT_HTML}")
    return "\n".join(lines)


def dataset_summary_text(ds: DatasetReport, report_dir: Path | None = None) -> str:
    lines = [
        f"dataset {ds.dataset}: {ds.status.upper()}  {len(ds.recordings)} recordings, "
        f"{ds.counts.get('fail', 0)} failed, {ds.counts.get('warn', 0)} with warnings"
    ]
    rows = [
        [
            s.status.upper(),
            s.name,
            f"{s.duration_s / 60:.1f}" if s.duration_s else "-",
            _clip(", ".join(s.failed) or "-", 40 if sys.stdout.isatty() else 10_000),
            _clip(", ".join(s.warned) or "-", 40 if sys.stdout.isatty() else 10_000),
        ]
        for s in sorted(ds.recordings, key=lambda s: (STATUS_ORDER[s.status], s.name))
    ]
    lines.append(table(["status", "recording", "min", "failed", "warnings"], rows, align="llrll"))
    if report_dir is not None:
        lines.append(f"dataset page: {report_dir / INDEX_HTML}")
    return "\n".join(lines)
