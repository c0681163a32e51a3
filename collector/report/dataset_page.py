"""``index.html`` of a dataset folder: one self-contained page over every compiled recording.

Written by ``collector build`` at the end of a build and by ``collector validate DATASET``, from
what is already on disk or in memory: ``dataset.json`` (splits, hours, devices, layouts, the
recordings that failed to build) and each folder's ``report.json``. No check is re-run; the only
data read are the ground-truth positions of each ``data.hdf5``, decimated, for the top views.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from html import escape
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from collector.checks.registry import load_report
from collector.core.errors import RecordingError
from collector.io.formats.ronin.hdf5 import read_datasets
from collector.io.fsutil import write_files_together
from collector.model.dataset import (
    DATASET_JSON,
    SPLITS,
    DatasetIndex,
    RecordingEntry,
    SegmentEntry,
    Totals,
)
from collector.model.report import (
    INDEX_HTML,
    REPORT_HTML,
    REPORT_JSON,
    STATUS_ORDER,
    Check,
    Report,
    verdict,
)
from collector.model.streams import plausible
from collector.report.page import check_title, page
from collector.report.plots import BLUE, COLORS, GREY, Figure_, _new, _png

#: Top views drawn as small multiples; a larger dataset shows the first ones by verdict, then name.
MAX_TOP_VIEWS = 48
TOP_VIEW_COLS = 6
TOP_VIEW_POINTS = 600
#: Recordings labelled by name in the clock-offset figure; more are drawn as a histogram.
MAX_OFFSET_ROWS = 40
NOT_VALIDATED = "not validated"
VERDICT_GROUPS = (
    ("fail", "Failed validation"),
    ("warn", "Usable, with warnings"),
    ("pass", "Passed"),
    (NOT_VALIDATED, "Not validated"),
)
DATASET_VERDICT = {
    "pass": "PASS — every compiled folder ready for training",
    "warn": "WARN — usable, read the warnings",
    "fail": "FAIL — some recordings failed: see below",
}
SPLIT_COLORS = {"train": BLUE, "val": "#e08600", "test": "#7b3fa0", None: GREY}


@dataclass
class FolderRow:
    """One compiled folder of the dataset, with what its report says."""

    folder: str
    recording: str
    split: str | None
    device: str | None
    layout: str | None
    segments: int
    hours: float
    report: Report | None
    href: str | None  # the folder's report.html, relative to the page

    @property
    def verdict(self) -> str:
        return self.report.status if self.report is not None else NOT_VALIDATED

    def detail(self, check_id: str, key: str) -> float | None:
        check = self._check(check_id)
        v = check.details.get(key) if check is not None else None
        return float(v) if isinstance(v, int | float) else None

    def value(self, check_id: str) -> float | None:
        check = self._check(check_id)
        return (
            float(check.value)
            if check is not None and isinstance(check.value, int | float)
            else None
        )

    def _check(self, check_id: str) -> Check | None:
        if self.report is None:
            return None
        return next(
            (c for c in self.report.checks if c.id == check_id and c.status != "skip"), None
        )


# --- gathering -------------------------------------------------------------------------------


def load_index(dataset_dir: Path) -> DatasetIndex | None:
    """``dataset.json`` when ``collector build`` wrote one and it reads, else None."""
    if not (Path(dataset_dir) / DATASET_JSON).is_file():
        return None
    try:
        return DatasetIndex.load(dataset_dir)
    except (OSError, ValueError):
        return None


def gather_rows(
    dataset_dir: Path,
    index: DatasetIndex | None,
    reports: Mapping[str, Report] | None = None,
    report_dirs: Mapping[str, Path] | None = None,
    page_dir: Path | None = None,
) -> list[FolderRow]:
    """A row per compiled folder: from ``index`` when given (its folders, splits, devices),
    else every folder in ``reports``. ``reports`` (folder -> report) default to each folder's
    ``report.json``; ``report_dirs`` (folder -> where its report was written) to the folder."""
    dataset_dir = Path(dataset_dir)
    page_dir = Path(page_dir or dataset_dir)
    reports = dict(reports or {})
    report_dirs = dict(report_dirs or {})
    entries: dict[str, tuple[RecordingEntry | None, int]] = {}
    if index is not None:
        for e in index.recordings:
            if e.compiled:
                for segment in e.segments:
                    entries[segment.name] = (e, len(e.segments))
    for name in reports:
        entries.setdefault(name, (None, 1))
    rows = []
    for folder, (entry, n_segments) in entries.items():
        where = report_dirs.get(folder, dataset_dir / folder)
        report = reports.get(folder) or _read_report(where)
        seg: SegmentEntry | None = None
        if entry is not None:
            seg = next((s for s in entry.segments if s.name == folder), None)
        hours = (
            seg.hours if seg is not None else (report.duration_s or 0.0) / 3600 if report else 0.0
        )
        href = None
        if (where / REPORT_HTML).is_file():
            href = Path(os.path.relpath(where / REPORT_HTML, page_dir)).as_posix()
        rows.append(
            FolderRow(
                folder=folder,
                recording=entry.name if entry else (report.recording if report else folder),
                split=entry.split if entry else None,
                device=entry.device if entry else None,
                layout=entry.layout if entry else (report.layout if report else None),
                segments=n_segments,
                hours=hours,
                report=report,
                href=href,
            )
        )
    return sorted(rows, key=lambda r: (_verdict_rank(r.verdict), r.folder))


def _read_report(folder: Path) -> Report | None:
    try:
        return load_report(folder / REPORT_JSON)
    except (OSError, ValueError):
        return None


def _verdict_rank(v: str) -> int:
    return STATUS_ORDER.get(v, len(STATUS_ORDER))


def _positions(folder: Path) -> np.ndarray | None:
    """Decimated ``pose/tango_pos`` top view (x, y) of a compiled folder, or None."""
    try:
        found = read_datasets(folder, ["pose/tango_pos"], thin_to=TOP_VIEW_POINTS)
    except RecordingError:
        return None
    if "pose/tango_pos" not in found.values:
        return None
    xy = found.values["pose/tango_pos"][:, :2]
    xy = xy[plausible(xy, "position")]
    return xy if len(xy) >= 2 else None


# --- figures ---------------------------------------------------------------------------------


def overview_figure(rows: Sequence[FolderRow], failed_builds: int) -> Figure_:
    fig, axes = _new(11.0, 3.2, 1, 2)
    ax_v, ax_l = axes[0]
    labels = ["pass", "warn", "fail", NOT_VALIDATED, "build failed"]
    counts = [sum(r.verdict == v for r in rows) for v in labels[:4]] + [failed_builds]
    colors = [COLORS["pass"], COLORS["warn"], COLORS["fail"], GREY, "#5d4037"]
    y = np.arange(len(labels))[::-1]
    ax_v.barh(y, counts, color=colors)
    ax_v.set_yticks(y, labels)
    for yy, n in zip(y, counts, strict=True):
        ax_v.annotate(str(n), (n, yy), xytext=(4, 0), textcoords="offset points", va="center")
    ax_v.set_xlim(0, max([*counts, 1]) * 1.15)
    ax_v.set_xlabel("compiled folders (build failures: recordings)")
    ax_v.grid(False, axis="y")
    minutes = np.array([r.hours * 60 for r in rows])
    if len(minutes):
        edges = np.histogram_bin_edges(minutes, bins=min(20, max(4, len(minutes))))
        bottom = np.zeros(len(edges) - 1)
        for split in (*SPLITS, None):
            part = minutes[[r.split == split for r in rows]]
            if len(part):
                counts_s, _ = np.histogram(part, edges)
                ax_l.bar(
                    edges[:-1],
                    counts_s,
                    width=np.diff(edges),
                    bottom=bottom,
                    align="edge",
                    color=SPLIT_COLORS[split],
                    edgecolor="white",
                    label=split or "no split",
                )
                bottom += counts_s
        ax_l.legend(fontsize=8, frameon=False)
    ax_l.set_xlabel("length (min)")
    ax_l.set_ylabel("folders")
    b64, w, h = _png(fig)
    cap = (
        "Left: verdict of every compiled folder's report, and recordings that did not build. "
        "Right: lengths of the compiled folders, stacked by split."
    )
    return Figure_("overview", "Verdicts and lengths", cap, b64, w, h)


def offset_figure(rows: Sequence[FolderRow]) -> Figure_ | None:
    data = [
        (r, off * 1e3, (r.detail("clock_offset", "offset_stderr_s") or 0.0) * 1e3)
        for r in rows
        if (off := r.detail("clock_offset", "offset_s")) is not None
    ]
    if not data:
        return None
    if len(data) > MAX_OFFSET_ROWS:
        fig, axes = _new(11.0, 3.2)
        ax = axes[0, 0]
        ax.hist([d[1] for d in data], bins=40, color=BLUE)
        ax.set_xlabel("pose clock - IMU clock (ms)")
        ax.set_ylabel("folders")
        cap = "Clock offset estimated for each compiled folder."
    else:
        data.sort(key=lambda d: d[1])
        fig, axes = _new(11.0, 1.0 + 0.28 * len(data))
        ax = axes[0, 0]
        y = np.arange(len(data))
        for k, (r, off, se) in enumerate(data):
            color = COLORS.get(r.verdict, GREY)
            ax.errorbar(off, k, xerr=se, fmt="o", color=color, markersize=6, capsize=3)
        ax.set_yticks(y, [d[0].folder for d in data], fontsize=8)
        ax.set_xlabel("pose clock - IMU clock (ms)")
        ax.grid(False, axis="y")
        cap = (
            "Clock offset of each compiled folder with its standard error where the estimate "
            "gives one (from the spread of independent chunks), coloured by verdict."
        )
    b64, w, h = _png(fig)
    return Figure_("offsets", "Clock offsets", cap, b64, w, h)


def top_views_figure(rows: Sequence[FolderRow], dataset_dir: Path) -> Figure_ | None:
    shown: list[tuple[FolderRow, np.ndarray]] = []
    for r in rows:
        if len(shown) == MAX_TOP_VIEWS:
            break
        xy = _positions(Path(dataset_dir) / r.folder)
        if xy is not None:
            shown.append((r, xy))
    if not shown:
        return None
    cols = min(TOP_VIEW_COLS, len(shown))
    n_rows = -(-len(shown) // cols)
    fig = Figure(figsize=(1.85 * cols, 2.05 * n_rows), dpi=100, layout="constrained")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(n_rows, cols, squeeze=False).ravel())
    for ax in axes[len(shown) :]:
        ax.set_visible(False)
    for ax, (r, xy) in zip(axes, shown, strict=False):
        color = COLORS.get(r.verdict, GREY)
        ax.plot(xy[:, 0], xy[:, 1], color=BLUE, linewidth=1.0)
        ax.plot(*xy[0], "o", color=COLORS["pass"], markersize=4)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_color(color)
            spine.set_linewidth(2.0)
        ext = np.ptp(xy, axis=0)
        ax.set_title(f"{_short(r.folder)}\n{ext[0]:.0f} x {ext[1]:.0f} m", fontsize=8)
    b64, w, h = _png(fig)
    cap = (
        "Ground-truth top view of each compiled folder (start dot green), framed by its verdict"
        + (f"; the first {MAX_TOP_VIEWS} by verdict then name." if len(rows) > len(shown) else ".")
    )
    return Figure_("top_views", "Walks from above", cap, b64, w, h)


#: The page's figures in page order, and the order to hand them out in (costliest first: the
#: top views and the overview take about 0.23 s each, the clock offsets half that).
FIGURES = ("overview", "offsets", "top_views")
BY_COST = ("top_views", "overview", "offsets")


def draw_figure(
    name: str, rows: Sequence[FolderRow], failed_builds: int, dataset_dir: Path
) -> Figure_ | None:
    """One of :data:`FIGURES` (a module-level function, so a process pool can run it)."""
    if name == "overview":
        return overview_figure(rows, failed_builds)
    if name == "offsets":
        return offset_figure(rows)
    return top_views_figure(rows, dataset_dir)


def draw_figures(
    rows: Sequence[FolderRow],
    failed_builds: int,
    dataset_dir: Path,
    helpers: Executor | None = None,
    n_helpers: int = 0,
) -> list[Figure_]:
    """The page's figures in page order. With ``helpers``, a process pool with ``n_helpers``
    idle workers that have matplotlib loaded, the costliest figures are drawn there while this
    process draws the others (the same figures: each is drawn from the same rows); one a
    helper cannot draw (its worker died) is drawn here."""
    sent: dict[str, Future[Figure_ | None]] = {}
    if helpers is not None:
        for name in BY_COST[: min(n_helpers, len(BY_COST) - 1)]:
            sent[name] = helpers.submit(draw_figure, name, rows, failed_builds, dataset_dir)
    drawn = {
        name: draw_figure(name, rows, failed_builds, dataset_dir)
        for name in BY_COST
        if name not in sent
    }
    for name, fut in sent.items():
        try:
            drawn[name] = fut.result()
        except Exception:  # the worker died or the pool broke: draw it here
            drawn[name] = draw_figure(name, rows, failed_builds, dataset_dir)
    return [f for name in FIGURES if (f := drawn[name]) is not None]


def _short(name: str, n: int = 22) -> str:
    return name if len(name) <= n else name[: n - 1] + "…"


# --- the page --------------------------------------------------------------------------------


def _totals_table(title: str, rows: Mapping[str, Totals]) -> str:
    body = "".join(
        f"<tr><td>{escape(k)}</td><td class='num'>{t.recordings}</td>"
        f"<td class='num'>{t.segments}</td><td class='num'>{t.hours:.3f}</td></tr>"
        for k, t in rows.items()
    )
    return (
        f"<table class='totals'><tr><th>{escape(title)}</th><th>recordings</th><th>folders</th>"
        f"<th>hours</th></tr>{body}</table>"
    )


def _summary_from_rows(rows: Sequence[FolderRow], key: str) -> dict[str, Totals]:
    out: dict[str, Totals] = {}
    seen: dict[str, set[str]] = {}
    for r in rows:
        k = getattr(r, key) or "unknown"
        t = out.setdefault(k, Totals())
        t.segments += 1
        t.hours += r.hours
        seen.setdefault(k, set()).add(r.recording)
        t.recordings = len(seen[k])
    return out


def _cell_offset(r: FolderRow) -> str:
    off = r.detail("clock_offset", "offset_s")
    if off is None:
        return "–"
    se = r.detail("clock_offset", "offset_stderr_s")
    return f"{off * 1e3:+.1f} ± {se * 1e3:.2f} ms" if se is not None else f"{off * 1e3:+.1f} ms"


def _row_html(r: FolderRow) -> str:
    name = escape(r.folder)
    link = f'<a href="{escape(r.href, quote=True)}">{name}</a>' if r.href else name
    gravity = r.value("world_gravity")
    problems = []
    if r.report is not None:
        problems = [f"{check_title(c.id)} ({c.label})" for c in r.report.failed()] + [
            f"{check_title(c.id)} ({c.label})" for c in r.report.warned()
        ]
    pill = r.verdict if r.verdict != NOT_VALIDATED else "skip"
    return (
        f'<tr class="{escape(r.verdict)}"><td><span class="pill {pill}">'
        f"{escape(r.verdict if r.verdict != NOT_VALIDATED else '–')}</span></td>"
        f"<td>{link}</td><td>{escape(r.recording)}</td><td>{escape(r.split or '–')}</td>"
        f"<td class='num'>{r.hours * 60:.1f}</td><td class='num'>{r.segments}</td>"
        f"<td class='num'>{escape(_cell_offset(r))}</td>"
        f"<td class='num'>{'–' if gravity is None else f'{gravity:.2f}°'}</td>"
        f"<td>{escape('; '.join(problems) or '–')}</td></tr>"
    )


ROW_HEAD = (
    "<tr><th>verdict</th><th>folder (report)</th><th>recording</th><th>split</th><th>min</th>"
    "<th>segments</th><th>clock offset</th><th>world gravity</th><th>failed / warned checks</th>"
    "</tr>"
)


def render_page(
    dataset_dir: Path,
    rows: Sequence[FolderRow],
    index: DatasetIndex | None,
    *,
    generated_at: str,
    tool_version: str,
    helpers: Executor | None = None,
    n_helpers: int = 0,
) -> str:
    failed_builds = [e for e in index.recordings if e.status == "failed"] if index else []
    statuses = [r.verdict for r in rows if r.verdict != NOT_VALIDATED]
    status = verdict(statuses + (["fail"] if failed_builds else []))
    hours = sum(r.hours for r in rows)
    n_rec = len({r.recording for r in rows})
    counts = " · ".join(
        f"{sum(r.verdict == v for r in rows)} {label.lower()}"
        for v, label in VERDICT_GROUPS
        if any(r.verdict == v for r in rows)
    )
    b = [
        f'<div class="banner {status}"><div class="verdict">{escape(DATASET_VERDICT[status])}'
        f'</div><div class="counts">{n_rec} recordings · {len(rows)} compiled folders · '
        f"{hours:.2f} h · {escape(counts)}"
        + (f" · {len(failed_builds)} did not build" if failed_builds else "")
        + "</div></div>"
    ]
    meta = {"dataset": str(Path(dataset_dir).resolve())}
    if index is not None:
        meta["raw root"] = index.raw_root
        fr = ", ".join(f"{k} {v:g}" for k, v in index.split.fractions.items())
        meta["splits"] = f"{fr} (seed {index.split.seed}, drawn per recording)"
        meta["built"] = f"{index.generated_at} by collector {index.tool_version}"
    meta["page"] = f"{generated_at} by collector {tool_version}"
    b.append(
        '<dl class="meta">'
        + "".join(f"<dt>{escape(k)}</dt><dd>{escape(v)}</dd>" for k, v in meta.items())
        + "</dl>"
    )
    b.append("<h2>Hours</h2><div class='grid'>")
    if index is not None:
        s = index.summary
        b.append(
            _totals_table(
                "split", {f"{k} ({index.split.lists[k]})": v for k, v in s.splits.items()}
            )
        )
        b.append(_totals_table("device", s.devices))
        b.append(_totals_table("layout", s.layouts))
    else:
        b.append(_totals_table("layout", _summary_from_rows(rows, "layout")))
    b.append("</div>")

    figures = draw_figures(rows, len(failed_builds), dataset_dir, helpers, n_helpers)
    b.append("<h2>Figures</h2>")
    for f in figures:
        b.append(
            f'<figure id="fig-{escape(f.id)}"><img alt="{escape(f.title)}" width="{f.width_px}" '
            f'height="{f.height_px}" src="data:image/png;base64,{f.png_b64}">'
            f"<figcaption><b>{escape(f.title)}.</b> {escape(f.caption)}</figcaption></figure>"
        )

    b.append(f"<h2 id='recordings'>Compiled folders ({len(rows)})</h2>")
    for v, label in VERDICT_GROUPS:
        part = [r for r in rows if r.verdict == v]
        if part:
            b.append(
                f"<h3 id='{escape(v.replace(' ', '-'))}'>{escape(label)} ({len(part)})</h3>"
                f"<div class='scroll'><table>{ROW_HEAD}{''.join(_row_html(r) for r in part)}"
                "</table></div>"
            )
    if failed_builds:
        b.append(f"<h2 id='failed'>Did not build ({len(failed_builds)})</h2><table>")
        b.append("<tr><th>recording</th><th>dump</th><th>why</th></tr>")
        b += [
            f"<tr class='fail'><td>{escape(e.name)}</td><td>{escape(e.path)}</td>"
            f"<td>{escape(e.reason or '')}</td></tr>"
            for e in failed_builds
        ]
        b.append("</table>")
    b.append(
        f"<footer>collector {escape(tool_version)} · each folder's own {REPORT_HTML} has its "
        "figures and every check; dataset.json holds the build's numbers.</footer>"
    )
    return page(f"{status.upper()} dataset {Path(dataset_dir).name} — collector", "".join(b))


def write_dataset_page(
    dataset_dir: Path,
    index: DatasetIndex | None = None,
    *,
    reports: Mapping[str, Report] | None = None,
    report_dirs: Mapping[str, Path] | None = None,
    out_dir: Path | None = None,
    generated_at: str,
    tool_version: str,
    helpers: Executor | None = None,
    n_helpers: int = 0,
    together: Sequence[tuple[Path, str]] = (),
    before_placing: Callable[[], None] | None = None,
) -> Path:
    """Write ``index.html`` into ``out_dir`` (default: the dataset folder), atomically; the
    figures partly in ``helpers`` (see :func:`draw_figures`). The files ``together`` (path,
    text) are placed with it, all or none, after it (see
    :func:`~collector.io.fsutil.write_files_together`, whose ``before_placing`` this is)."""
    dataset_dir = Path(dataset_dir)
    out_dir = Path(out_dir or dataset_dir)
    rows = gather_rows(dataset_dir, index, reports, report_dirs, out_dir)
    html = render_page(
        dataset_dir,
        rows,
        index,
        generated_at=generated_at,
        tool_version=tool_version,
        helpers=helpers,
        n_helpers=n_helpers,
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / INDEX_HTML
    write_files_together([(path, html), *together], before_placing=before_placing)
    return path
