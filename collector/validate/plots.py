"""The report's figures: matplotlib (Agg, no pyplot state) rendered to base64 PNG.

Long series are decimated before drawing so a 60-minute recording renders every figure in a
second or two; histograms are computed on all samples (cheap) and drawn as steps.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

from collector.validate.checks import Series, decimate_index
from collector.validate.models import Report

DPI = 100
MAX_POINTS = 4000
COLORS = {"fail": "#c62828", "warn": "#e08600", "pass": "#2e7d32", "skip": "#888888"}
BLUE = "#3465a4"
GREY = "#9e9e9e"
AXES = ("#c62828", "#2e7d32", "#1f5fbf")  # x y z


@dataclass
class Figure_:
    id: str
    title: str
    caption: str
    png_b64: str
    width_px: int
    height_px: int


def _new(
    w_in: float,
    h_in: float,
    rows: int = 1,
    cols: int = 1,
    *,
    layout: Literal["constrained"] | None = "constrained",
) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(w_in, h_in), dpi=DPI, layout=layout)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.ravel():
        ax.grid(True, color="#e5e5e5", linewidth=0.8)
        ax.set_axisbelow(True)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
    return fig, axes


def _png(fig: Figure) -> tuple[str, int, int]:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    w, h = fig.canvas.get_width_height()
    return base64.b64encode(buf.getvalue()).decode("ascii"), int(w), int(h)


def _time_axis(t_end_s: float) -> tuple[float, str]:
    """Scale and label for a time axis: minutes for long recordings."""
    return (60.0, "min") if t_end_s > 600 else (1.0, "s")


def trajectory(series: Series, report: Report) -> Figure_ | None:
    tr = series.trajectory
    if tr is None or len(tr["xy"]) < 2:
        return None
    xy, speed = tr["xy"], tr["speed"]
    idx = decimate_index(len(xy), MAX_POINTS)
    p, s = xy[idx], np.nan_to_num(speed[idx], nan=0.0)
    t = tr["t_s"][idx]
    ext = np.ptp(xy, axis=0)
    aspect = float(np.clip((ext[1] + 1) / (ext[0] + 1), 0.5, 1.4))
    fig, axes = _new(8.0, 1.0 + 6.4 * aspect)
    ax = axes[0, 0]
    segs = np.stack([p[:-1], p[1:]], axis=1)
    # no line across a tracking gap
    keep = np.diff(t) <= max(2.0, 5 * float(np.median(np.diff(t))) if len(t) > 2 else 2.0)
    vmax = max(0.5, float(np.percentile(s, 99)))
    lc = LineCollection(segs[keep], cmap="viridis", linewidths=2.2)
    lc.set_array(s[:-1][keep])
    lc.set_clim(0.0, vmax)
    ax.add_collection(lc)
    cb = fig.colorbar(lc, ax=ax, shrink=0.8, pad=0.01)
    cb.set_label("speed (m/s)")
    ax.plot(*xy[0], marker="o", color="#2e7d32", markersize=9, linestyle="", label="start")
    ax.plot(*xy[-1], marker="s", color="black", markersize=8, linestyle="", label="end")
    gap_xy = tr["gap_xy"]
    for k, g in enumerate(gap_xy):
        ax.plot(
            g[:, 0],
            g[:, 1],
            color=COLORS["fail"],
            linestyle="--",
            linewidth=1.5,
            marker="o",
            markersize=5,
            label="tracking gap" if k == 0 else None,
        )
    if series.jumps_xy is not None and len(series.jumps_xy):
        ax.plot(
            series.jumps_xy[:, 0],
            series.jumps_xy[:, 1],
            "x",
            color=COLORS["fail"],
            markersize=11,
            markeredgewidth=2.5,
            label="jump",
            linestyle="",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=9, framealpha=0.9)
    b64, w, h = _png(fig)
    n_gaps = len(gap_xy)
    cap = "Ground-truth positions seen from above, coloured by speed over 1 s."
    if n_gaps:
        cap += f" Red dashed lines bridge {n_gaps} tracking gap(s)."
    return Figure_("trajectory", "Trajectory (top view)", cap, b64, w, h)


def timeline(series: Series, report: Report) -> Figure_ | None:
    spans = series.spans
    if not spans:
        return None
    end = max(s.end_s for s in spans)
    scale, unit = _time_axis(end)
    fig, axes = _new(11.0, 1.3 + 0.42 * len(spans))
    ax = axes[0, 0]
    ax.grid(False, axis="y")
    if series.segment is not None:
        a, b = series.segment
        ax.axvspan(a / scale, b / scale, color="#d8efd9", zorder=0, label="this compiled segment")
    if series.static_s:
        ax.axvspan(0, series.static_s / scale, color="#e6e6e6", zorder=0.5, label="phone still")
    for k, s in enumerate(spans):
        y = len(spans) - 1 - k
        ax.broken_barh(
            [(s.start_s / scale, (s.end_s - s.start_s) / scale)],
            (y - 0.3, 0.6),
            color=BLUE if not s.name.startswith("pose") else "#6a8fc7",
            zorder=2,
        )
        if len(s.gaps):
            g = s.gaps
            ax.broken_barh(
                [(a / scale, max(b / scale, end / scale / 400)) for a, b in g],
                (y - 0.38, 0.76),
                color=COLORS["fail"],
                zorder=3,
            )
            ax.plot(
                (g[:, 0] + g[:, 1] / 2) / scale,
                np.full(len(g), y + 0.45),
                "v",
                color=COLORS["fail"],
                markersize=6,
                zorder=4,
                linestyle="",
            )
    ax.set_yticks(range(len(spans)), [s.name for s in reversed(spans)])
    ax.set_ylim(-0.7, len(spans) - 0.2)
    ax.set_xlim(min(0.0, min(s.start_s for s in spans) / scale), end / scale * 1.005)
    ref = "source IMU start" if series.segment is not None else "first IMU sample"
    ax.set_xlabel(f"time since the {ref} ({unit})")
    handles, labels = ax.get_legend_handles_labels()
    from matplotlib.patches import Patch

    handles.append(Patch(color=COLORS["fail"]))
    labels.append("gap over threshold")
    ax.legend(
        handles,
        labels,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.35 if len(spans) < 4 else -0.12),
        ncol=3,
        fontsize=9,
        frameon=False,
    )
    b64, w, h = _png(fig)
    cap = (
        "Coverage of every stream; red marks a gap longer than the stream's threshold "
        "(IMU 0.1 s, poses 0.5 s by default)."
    )
    return Figure_("timeline", "Stream timeline", cap, b64, w, h)


def _count_label(v: float, _pos: int) -> str:
    return f"{v:.0f}" if v < 1e4 else f"{v:.0e}".replace("e+0", "e")


def intervals(series: Series, report: Report) -> Figure_ | None:
    spans = [s for s in series.spans if s.intervals_ms is not None and len(s.intervals_ms) > 1]
    if not spans:
        return None
    cols = 3
    rows = -(-len(spans) // cols)
    height = 0.5 + 2.3 * rows
    fig, axes = _new(11.0, height, rows, cols, layout=None)  # constrained layout is slow here
    fig.subplots_adjust(
        left=0.06,
        right=0.99,
        top=1 - 0.35 / height,
        bottom=0.55 / height,
        wspace=0.22,
        hspace=0.75 if rows > 1 else 0.2,
    )
    for ax in axes.ravel()[len(spans) :]:
        ax.set_visible(False)
    for ax, s in zip(axes.ravel(), spans, strict=False):
        d = s.intervals_ms
        assert d is not None
        med = float(np.median(d))
        nominal = 1e3 / s.nominal_hz if s.nominal_hz else med
        hi = max(2.5 * max(med, nominal), float(np.percentile(d, 99.5)))
        counts, edges = np.histogram(np.clip(d, 0, hi), bins=80, range=(0, hi))
        ax.stairs(np.maximum(counts, 0.8), edges, fill=True, color=BLUE, alpha=0.85, baseline=0.8)
        ax.set_yscale("log")
        ax.yaxis.set_minor_locator(NullLocator())  # minor log ticks cost more than the plot
        ax.yaxis.set_major_locator(LogLocator(numticks=5))
        ax.yaxis.set_major_formatter(FuncFormatter(_count_label))
        ax.axvline(nominal, color="black", linestyle="--", linewidth=1)
        over = int(np.count_nonzero(d > s.gap_threshold_s * 1e3))
        title = f"{s.name}: median {med:.3g} ms"
        if over:
            title += f", {over} gap(s)"
        ax.set_title(title, fontsize=10, color=COLORS["fail"] if over else "black")
        ax.tick_params(labelsize=8)
        ax.set_xlabel("interval (ms), last bin = longer", fontsize=8)
    b64, w, h = _png(fig)
    cap = (
        "Sample intervals per stream (log count); the dashed line is the recipe's nominal interval."
    )
    return Figure_("intervals", "Sample-interval histograms", cap, b64, w, h)


def xcorr(series: Series, report: Report) -> Figure_ | None:
    x = series.xcorr
    if x is None or len(x["lags_s"]) < 2:
        return None
    fig, axes = _new(8.0, 3.4)
    ax = axes[0, 0]
    lags = x["lags_s"] * 1e3
    ax.plot(lags, x["values"], color=BLUE, linewidth=1.6)
    chosen = x["chosen_s"] * 1e3
    ax.axvline(chosen, color=COLORS["fail"], linestyle="--", linewidth=1.2)
    peak = float(np.interp(chosen, lags, x["values"]))
    ax.plot([chosen], [peak], "o", color=COLORS["fail"], markersize=7)
    ax.annotate(
        f"{chosen:+.1f} ms",
        (chosen, peak),
        textcoords="offset points",
        xytext=(8, -4),
        color=COLORS["fail"],
        fontsize=10,
    )
    ax.set_xlabel("pose clock - IMU clock (ms)")
    ax.set_ylabel("correlation")
    b64, w, h = _png(fig)
    cap = (
        f"Cross-correlation of IMU and ground-truth angular speed per candidate offset; the "
        f"chosen peak (confidence {x['confidence']:.2f}) in red."
    )
    return Figure_("xcorr", "Clock offset", cap, b64, w, h)


def orientation_error(series: Series, report: Report) -> Figure_ | None:
    o = series.ori_error
    if o is None:
        return None
    scale, unit = _time_axis(float(o["t_s"][-1]))
    idx = decimate_index(len(o["t_s"]), MAX_POINTS)
    fig, axes = _new(11.0, 3.2)
    ax = axes[0, 0]
    t = o["t_s"][idx] / scale
    ax.plot(t, o["err_deg"][idx], color=BLUE, linewidth=1.2, label="error")
    ax.plot(t, o["fit_deg"][idx], color="black", linestyle="--", linewidth=1, label="linear fit")
    ax.set_xlabel(f"time ({unit})")
    ax.set_ylabel("orientation error (deg)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=9, loc="upper left")
    b64, w, h = _png(fig)
    cap = (
        "Angle between the game rotation vector (aligned at the start, as RoNIN's loader "
        "does) and the ground-truth orientation."
    )
    return Figure_("orientation_error", "Orientation error over time", cap, b64, w, h)


def world_frame(series: Series, report: Report) -> Figure_ | None:
    wd = series.world
    if wd is None or len(wd["t_s"]) < 2:
        return None
    gyro = "gyro_imu" in wd
    fig = Figure(figsize=(11.0, 6.2 if gyro else 5.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    if gyro:
        gs = fig.add_gridspec(2, 3)
        ax_a = fig.add_subplot(gs[0, :2])
        ax_t = fig.add_subplot(gs[1, :2], sharex=ax_a)
        ax_g = fig.add_subplot(gs[:, 2])
        axes = [ax_a, ax_t, ax_g]
    else:
        ax_a, ax_t = fig.subplots(2, 1, sharex=True)
        axes = [ax_a, ax_t]
    for ax in axes:
        ax.grid(True, color="#e5e5e5", linewidth=0.8)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
    scale, unit = _time_axis(float(wd["t_s"][-1]))
    idx = decimate_index(len(wd["t_s"]), MAX_POINTS)
    t = wd["t_s"][idx] / scale
    names = ("x", "y", "z")
    for k in range(3):
        ax_a.plot(t, wd["acce"][idx, k], color=AXES[k], linewidth=1.1, label=f"world {names[k]}")
    up = "+Y" if series.world_up == "y" else "+Z"
    ax_a.axhline(9.81, color="black", linestyle="--", linewidth=0.9)
    win = float(wd.get("window_s", 1.0))
    ax_a.set_ylabel(f"acce, {win:.3g} s means (m/s²)")
    ax_a.legend(fontsize=8, ncol=3, loc="center right")
    ax_t.plot(t, wd["tilt_deg"][idx], color=BLUE, linewidth=1.1)
    check = next((c for c in report.checks if c.id == "world_gravity"), None)
    if check is not None:
        for level, color in (("warn", COLORS["warn"]), ("fail", COLORS["fail"])):
            v = check.details.get(f"{level}_deg")
            if isinstance(v, int | float):
                ax_t.axhline(
                    v, color=color, linestyle="--", linewidth=1, label=f"{level} {v:g} deg"
                )
        ax_t.legend(fontsize=8, loc="upper right")
    ax_t.set_ylabel(f"angle to {up} (deg)")
    ax_t.set_ylim(bottom=0)
    ax_t.set_xlabel(f"time ({unit})")
    if gyro:
        gi, gg = wd["gyro_imu"], wd["gyro_gt"]
        j = decimate_index(len(gi), 3000)
        lim = float(np.percentile(np.abs(gg[j]), 99.5)) * 1.1 + 1e-3
        for k in range(3):
            ax_g.plot(
                gg[j, k], gi[j, k], ".", color=AXES[k], markersize=2.5, alpha=0.5, label=names[k]
            )
        ax_g.plot([-lim, lim], [-lim, lim], color="black", linewidth=0.8)
        ax_g.set_xlim(-lim, lim)
        ax_g.set_ylim(-lim, lim)
        ax_g.set_aspect("equal")
        ax_g.set_xlabel("ground-truth angular velocity (rad/s)")
        ax_g.set_ylabel("world-frame gyro (rad/s)")
        ax_g.legend(fontsize=8, markerscale=4, loc="upper left")
    b64, w, h = _png(fig)
    cap = (
        f"Accelerometer rotated into the world frame should average (0, 0, 9.81): its "
        f"{win:.3g} s means and their angle to {up} (the check judges the mean over the whole "
        "recording against the dashed levels; short windows of walking and turning stray "
        "further)"
        + (
            "; right, world-frame gyro against the ground truth's angular velocity (0.2 s "
            "windows), on the diagonal when frames and clocks agree."
            if gyro
            else "."
        )
    )
    return Figure_("world_frame", "World-frame gravity check", cap, b64, w, h)


FIGURES: tuple[Callable[[Series, Report], Figure_ | None], ...] = (
    trajectory,
    timeline,
    intervals,
    xcorr,
    orientation_error,
    world_frame,
)


def render_figures(series: Series, report: Report) -> list[Figure_]:
    out = []
    for make in FIGURES:
        fig = make(series, report)
        if fig is not None:
            out.append(fig)
    return out
