"""The report's figures: matplotlib (Agg, no pyplot state) rendered to base64 PNG.

Long series are decimated before drawing so a 60-minute recording renders every figure in a
second or two; histograms are computed on all samples (cheap) and drawn as steps. Drawing costs
about the same whatever the recording's length (2.4 s of a core for the eight figures), and the
figures are independent: a forked child draws some while this process draws the others.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator
from PIL import Image

from collector.checks import Series, column_ranges, decimate_index
from collector.core import forked
from collector.model.report import Report
from collector.model.streams import STANDARD_GRAVITY, plausible

DPI = 100
#: zlib level of the PNGs: plots compress well at a low level, and encoding at 6 costs twice as much
PNG_LEVEL = 2
MAX_POINTS = 4000
COLORS = {"fail": "#c62828", "warn": "#e08600", "pass": "#2e7d32", "skip": "#888888"}
BLUE = "#3465a4"
GREY = "#9e9e9e"
AXES = ("#c62828", "#2e7d32", "#1f5fbf")  # x y z
#: Narrowest speed colour scale (m/s): a steady walk still shows its slow and fast stretches.
SPEED_MIN_RANGE = 0.3
#: Samples slower than this (m/s) are standing still and do not set the speed colour scale.
SPEED_MOVING = 0.2
#: Where a figure that cannot be drawn sends the reader: the checks that name the bad values.
SEE = "(see the quaternion_norm and non_finite checks)"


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
    """The figure as base64 PNG. Drawn once: ``savefig`` would first draw a laid-out figure
    unrendered only to run its layout engine, which the one draw runs anyway. Encoded as RGB (the
    figures are opaque: alpha is 255 everywhere) at zlib level 2: the same pixels, about the size
    of matplotlib's RGBA at level 6, in half the time."""
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)
    canvas.draw()
    w, h = canvas.get_width_height()
    rgba = Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
    buf = io.BytesIO()
    rgba.convert("RGB").save(buf, format="png", dpi=(DPI, DPI), compress_level=PNG_LEVEL)
    return base64.b64encode(buf.getvalue()).decode("ascii"), int(w), int(h)


def cannot_draw(fig_id: str, title: str, reason: str) -> Figure_:
    """The panel of a figure whose data cannot be drawn (nothing finite to plot): what it would
    have shown, and why it does not, so a missing figure is never silent."""
    fig, axes = _new(8.0, 1.2, layout=None)
    ax = axes[0, 0]
    ax.set_axis_off()
    ax.text(0.5, 0.5, f"cannot be drawn: {reason}", ha="center", va="center", fontsize=11,
            color=COLORS["fail"], wrap=True, transform=ax.transAxes)  # fmt: skip
    b64, w, h = _png(fig)
    return Figure_(fig_id, title, f"Not drawn: {reason}.", b64, w, h)


def finite_rows(*arrays: np.ndarray) -> np.ndarray:
    """Rows where every one of ``arrays`` (the same length) is finite: what a figure draws."""
    ok = np.ones(len(arrays[0]), dtype=bool)
    for a in arrays:
        ok &= np.isfinite(np.asarray(a, np.float64).reshape(len(a), -1)).all(axis=1)
    return ok


def _time_axis(t_end_s: float) -> tuple[float, str]:
    """Scale and label for a time axis: minutes for long recordings."""
    return (60.0, "min") if t_end_s > 600 else (1.0, "s")


def trajectory(series: Series, report: Report) -> Figure_ | None:
    tr = series.trajectory
    if tr is None:
        return None
    ok = plausible(tr["xy"], "position")
    if ok.sum() < 2:
        return None
    xy, speed, t = tr["xy"][ok], tr["speed"][ok], tr["t_s"][ok]
    idx = decimate_index(len(xy), MAX_POINTS)
    p, s, t = xy[idx], speed[idx], t[idx]
    ext = column_ranges(xy)
    # height / width of the data, bounded so a long thin walk neither towers nor vanishes
    aspect = float(np.clip((ext[1] + 1) / (ext[0] + 1), 0.4, 1.0))
    fig, axes = _new(9.0, 1.6 + 5.6 * aspect)
    ax = axes[0, 0]
    segs = np.stack([p[:-1], p[1:]], axis=1)
    # no line across a tracking gap
    keep = np.diff(t) <= max(2.0, 5 * float(np.median(np.diff(t))) if len(t) > 2 else 2.0)
    finite = s[np.isfinite(s)]
    # standing still (every walk may begin so) would pull the scale down to 0: one hue for a walk
    moving = finite[finite > SPEED_MOVING]
    scaled = moving if len(moving) else finite
    lo, hi = np.percentile(scaled, [2, 98]) if len(scaled) else (0.0, 1.0)
    if hi - lo < SPEED_MIN_RANGE:  # a steady walk: a narrow scale around its speed
        mid = (hi + lo) / 2
        lo, hi = max(0.0, mid - SPEED_MIN_RANGE / 2), mid + SPEED_MIN_RANGE / 2
    cmap = colormaps["viridis"].with_extremes(bad=GREY)
    lc = LineCollection(segs[keep], cmap=cmap, linewidths=2.2)
    lc.set_array(s[:-1][keep])
    lc.set_clim(float(lo), float(hi))
    ax.add_collection(lc)
    cb = fig.colorbar(lc, ax=ax, shrink=0.9, pad=0.01, extend="both")
    cb.set_label("speed over 1 s (m/s)")
    ax.plot(*xy[0], marker="o", color="#2e7d32", markersize=9, linestyle="", label="start")
    ax.plot(*xy[-1], marker="s", color="black", markersize=8, linestyle="", label="end")
    gap_xy = tr["gap_xy"]
    gap_xy = gap_xy[plausible(gap_xy.reshape(len(gap_xy), 4), "position")]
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
        jumps = series.jumps_xy[plausible(series.jumps_xy, "position")]
        ax.plot(
            jumps[:, 0],
            jumps[:, 1],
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
    # outside the axes: a legend inside always covers some walk
    fig.legend(loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    b64, w, h = _png(fig)
    n_gaps = len(gap_xy)
    cap = (
        f"Ground-truth positions seen from above, coloured by speed over 1 s (scale from the "
        f"2nd to the 98th percentile while moving, {lo:.2f}-{hi:.2f} m/s)."
    )
    if n_gaps:
        cap += f" Red dashed lines bridge {n_gaps} tracking gap(s)."
    if not ok.all():
        cap += f" {np.count_nonzero(~ok)} implausible position(s) left out (see non_finite)."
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
    spans = [s for s in series.spans if s.histogram is not None]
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
        hist = s.histogram
        assert hist is not None
        ax.stairs(
            np.maximum(hist.counts, 0.8),
            hist.edges_ms,
            fill=True,
            color=BLUE,
            alpha=0.85,
            baseline=0.8,
        )
        ax.set_yscale("log")
        ax.yaxis.set_minor_locator(NullLocator())  # minor log ticks cost more than the plot
        ax.yaxis.set_major_locator(LogLocator(numticks=5))
        ax.yaxis.set_major_formatter(FuncFormatter(_count_label))
        ax.axvline(hist.nominal_ms, color="black", linestyle="--", linewidth=1)
        title = f"{s.name}: median {hist.median_ms:.3g} ms"
        if hist.over_gap:
            title += f", {hist.over_gap} gap(s)"
        # at a fixed height: nothing sits above these axes to lift it past, and the automatic
        # placement measures every tick label to find that out
        ax.set_title(title, fontsize=10, color=COLORS["fail"] if hist.over_gap else "black", y=1.0)
        ax.tick_params(labelsize=8)
        ax.set_xlabel("interval (ms), last bin = longer", fontsize=8)
    b64, w, h = _png(fig)
    cap = (
        "Sample intervals per stream (log count); the dashed line is the recipe's nominal interval."
    )
    if series.segment is not None:
        cap += " Intervals of the whole source recording, before resampling."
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
        if x.get("used", True)
        else "Cross-correlation of IMU and ground-truth angular speed per candidate offset; "
        "its highest value in red, not used: no offset was estimated (see the clock_offset check)."
    )
    return Figure_("xcorr", "Clock offset", cap, b64, w, h)


def clock_model(series: Series, report: Report) -> Figure_ | None:
    """Chunk offsets with their own error bars, the applied clock model with its band of 3
    standard errors, and the candidate model it was chosen over."""
    x = series.clock_model
    if x is None or not len(x["t_s"]):
        return None
    fig, axes = _new(8.0, 3.4)
    ax = axes[0, 0]
    scale, unit = _time_axis(float(max(x["line_t_s"][-1], 1.0)))
    for a, b in x["segments_s"]:
        ax.axvspan(a / scale, b / scale, color="#f1f4f9", zorder=0)
    t, off, agree, err = x["t_s"] / scale, x["offset_ms"], x["agrees"], x["stderr_ms"]
    err = np.where(np.isfinite(err), err, 0.0)
    ax.errorbar(t[agree], off[agree], yerr=err[agree], fmt="o", color=BLUE, markersize=5,
                capsize=3, label="chunk estimate +- its standard error")  # fmt: skip
    if (~agree).any():
        ax.errorbar(t[~agree], off[~agree], yerr=err[~agree], fmt="x", color=COLORS["fail"],
                    markersize=7, capsize=3, label="chunk off the model (> 3 s.e.)")  # fmt: skip
    line_t = x["line_t_s"] / scale
    colour = COLORS["pass"] if x["reliable"] else COLORS["fail"]
    name = x["model"] or "clock model"
    ax.plot(line_t, x["line_ms"], color=colour, linewidth=1.6, label=f"applied: {name}")
    band = x["band_ms"]
    if len(band) == len(line_t) and np.isfinite(band).all():
        ax.fill_between(line_t, x["line_ms"] - 3 * band, x["line_ms"] + 3 * band, color=colour,
                        alpha=0.15, linewidth=0, label="3 standard errors")  # fmt: skip
    if x["rejected"] is not None:
        ax.plot(line_t, x["rejected"]["line_ms"], color=GREY, linewidth=1.0, linestyle="--",
                label=f"not chosen: {x['rejected']['model']}")  # fmt: skip
    if len(x["skipped_t_s"]):
        lo = float(np.min(off)) if len(off) else 0.0
        ax.plot(x["skipped_t_s"] / scale, np.full(len(x["skipped_t_s"]), lo), "|",
                color=GREY, markersize=10, label="chunk skipped")  # fmt: skip
    ax.set_xlabel(f"time since the first chunk ({unit})")
    ax.set_ylabel("pose clock - IMU clock (ms)")
    ax.legend(loc="best", fontsize=8, frameon=False)
    b64, w, h = _png(fig)
    drift = (
        f", drift {x['drift_ms_per_min']:+.2f} ms/min" if x["drift_ms_per_min"] else ", no drift"
    )
    stderr = f" +- {x['offset_stderr_ms']:.2f} ms" if np.isfinite(x["offset_stderr_ms"]) else ""
    tolerance = (
        f"; the band must stay within the {x['tolerance_ms']:g} ms tolerance"
        if np.isfinite(x["tolerance_ms"])
        else ""
    )
    cap = (
        "Offset estimated on independent chunks of the recording, each with the standard error "
        f"of its own data, and the clock model fitted through them, weighted by those errors "
        f"({x['method']}, {name}{stderr}{drift}); band: 3 standard errors of the applied model "
        f"along the walk{tolerance}; dashed: the candidate model not chosen; shaded: the "
        "compiled segments."
    )
    if not x["reliable"]:
        cap += " Not reliable: the ground truth is aligned at this unconfirmed estimate."
    return Figure_("clock_model", "Clock model", cap, b64, w, h)


def orientation_error(series: Series, report: Report) -> Figure_ | None:
    o = series.ori_error
    if o is None:
        return None
    title = "Orientation error over time"
    ok = finite_rows(o["t_s"], o["err_deg"])
    if ok.sum() < 2:
        return cannot_draw("orientation_error", title, f"no finite orientation error {SEE}")
    t_s, err, fit = o["t_s"][ok], o["err_deg"][ok], o["fit_deg"][ok]
    scale, unit = _time_axis(float(t_s[-1]))
    idx = decimate_index(len(t_s), MAX_POINTS)
    fig, axes = _new(11.0, 3.2)
    ax = axes[0, 0]
    t = t_s[idx] / scale
    ax.plot(t, err[idx], color=BLUE, linewidth=1.2, label="error")
    ax.plot(t, fit[idx], color="black", linestyle="--", linewidth=1, label="linear fit")
    ax.set_xlabel(f"time ({unit})")
    ax.set_ylabel("orientation error (deg)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=9, loc="upper left")
    b64, w, h = _png(fig)
    cap = (
        "Angle between the game rotation vector (aligned at the start, as RoNIN's loader "
        "does) and the ground-truth orientation."
    )
    if report.input_kind != "compiled":
        cap += (
            " Raw input: the pose clock is not yet aligned with the IMU clock, so while the "
            "phone turns this error includes the clock offset (about 1 deg per 17 ms at "
            "1 rad/s); the compiled recording's report measures it after synchronisation."
        )
    if not ok.all():
        cap += f" {np.count_nonzero(~ok)} rows without a finite error left out."
    return Figure_("orientation_error", title, cap, b64, w, h)


def world_frame(series: Series, report: Report) -> Figure_ | None:
    wd = series.world
    if wd is None or len(wd["t_s"]) < 2:
        return None
    title = "World-frame gravity check"
    judged = float(wd["judged_deg"])
    ok = finite_rows(wd["t_s"], wd["acce"])
    if ok.sum() < 2 or not np.isfinite(judged):
        reason = f"the accelerometer rotated into the world is not finite {SEE}"
        return cannot_draw("world_frame", title, reason)
    fig, axes = _new(11.0, 5.4, 2, 1)
    ax_a, ax_t = axes[:, 0]
    ax_t.sharex(ax_a)
    scale, unit = _time_axis(float(wd["t_s"][-1]))
    idx = decimate_index(len(wd["t_s"]), MAX_POINTS)
    t = wd["t_s"][idx] / scale
    up_k = 1 if series.world_up == "y" else 2
    up = "+Y" if up_k == 1 else "+Z"
    expected = ", ".join(f"{STANDARD_GRAVITY:.2f}" if k == up_k else "0" for k in range(3))
    for k, axis in enumerate("xyz"):
        ax_a.plot(t, wd["acce"][idx, k], color=AXES[k], linewidth=1.1, label=f"world {axis}")
    ax_a.axhline(STANDARD_GRAVITY, color="black", linestyle="--", linewidth=0.9)
    win = float(wd.get("window_s", 1.0))
    ax_a.set_ylabel(f"acce, {win:.3g} s means (m/s²)")
    ax_a.legend(fontsize=8, ncol=3, loc="center right")
    rt = wd["running_t_s"] / scale
    ax_t.plot(rt, wd["running_tilt_deg"], color=BLUE, linewidth=1.4, label="mean so far")
    t_end = float(rt[-1]) if len(rt) else float(t[-1])
    ax_t.plot([t_end], [judged], "o", color=BLUE, markersize=7)
    ax_t.annotate(
        f"judged {judged:.2f} deg",
        (t_end, judged),
        textcoords="offset points",
        xytext=(-8, 8),
        ha="right",
        color=BLUE,
        fontsize=10,
    )
    top = judged
    check = next((c for c in report.checks if c.id == "world_gravity"), None)
    if check is not None:
        for level, color in (("warn", COLORS["warn"]), ("fail", COLORS["fail"])):
            v = check.details.get(f"{level}_deg")
            if isinstance(v, int | float):
                top = max(top, float(v))
                ax_t.axhline(
                    v, color=color, linestyle="--", linewidth=1, label=f"{level} {v:g} deg"
                )
    ax_t.legend(fontsize=8, loc="upper right", ncol=3)
    ax_t.set_ylabel(f"mean acce to {up} (deg)")
    finite = wd["running_tilt_deg"][np.isfinite(wd["running_tilt_deg"])]
    peak = float(finite.max()) if len(finite) else top
    ax_t.set_ylim(0, 1.15 * max(top, min(peak, 3 * top)))
    ax_t.set_xlabel(f"time ({unit})")
    b64, w, h = _png(fig)
    cap = (
        f"The accelerometer rotated into the world frame should average ({expected}) m/s². "
        f"Top: its {win:.3g} s means per axis. Bottom: the angle to {up} of its mean from the "
        f"start up to each time; the check judges the final value ({judged:.2f} deg) against the "
        "dashed levels."
    )
    return Figure_("world_frame", title, cap, b64, w, h)


def world_gyro(series: Series, report: Report) -> Figure_ | None:
    wd = series.world_gyro
    if wd is None:
        return None
    title = "World-frame gyro"
    ok = finite_rows(wd["gyro_imu"], wd["gyro_gt"])
    if not ok.any():
        reason = f"no window where both angular velocities are finite {SEE}"
        return cannot_draw("world_gyro", title, reason)
    gi, gg = wd["gyro_imu"][ok], wd["gyro_gt"][ok]
    j = decimate_index(len(gi), 3000)
    lim = float(np.percentile(np.abs(gg[j]), 99.5)) * 1.1 + 1e-3
    fig, axes = _new(5.6, 5.2)
    ax = axes[0, 0]
    for k, axis in enumerate("xyz"):
        ax.plot(gg[j, k], gi[j, k], ".", color=AXES[k], markersize=2.5, alpha=0.5, label=axis)
    ax.plot([-lim, lim], [-lim, lim], color="black", linewidth=0.8)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("ground-truth angular velocity (rad/s)")
    ax.set_ylabel("world-frame gyro (rad/s)")
    ax.legend(fontsize=8, markerscale=4, loc="upper left")
    b64, w, h = _png(fig)
    cap = (
        "World-frame gyro against the ground truth's angular velocity (0.2 s windows, per axis): "
        "on the diagonal when frames and clocks agree."
    )
    if not ok.all():
        cap += f" {np.count_nonzero(~ok)} windows without finite values left out."
    return Figure_("world_gyro", title, cap, b64, w, h)


FigureFunction = Callable[[Series, Report], Figure_ | None]
FIGURES: tuple[FigureFunction, ...] = (
    trajectory,
    timeline,
    intervals,
    xcorr,
    clock_model,
    orientation_error,
    world_frame,
    world_gyro,
)


#: The figures a forked child draws while this process draws the others: about half the drawing
#: each (of a 60-minute run's 2.4 s of a core: intervals 0.86 s, timeline 0.21 s, xcorr 0.13 s).
FORKED_FIGURES = (intervals, timeline, xcorr)
#: The child's share where there are no interval histograms (a compiled folder validated on its
#: own: its raw stamps are gone): the world-frame figure instead, about as costly.
FORKED_WITHOUT_HISTOGRAMS = (world_frame, timeline, xcorr)
#: A child that has not answered by then is killed and its figures are drawn here.
FORK_TIMEOUT_S = 30.0

Drawn = list[tuple[int, Figure_]]


def draw_figures(series: Series, report: Report, makes: Sequence[FigureFunction]) -> Drawn:
    """The figures of ``makes`` that have data, each with its place in :data:`FIGURES`."""
    drawn = ((FIGURES.index(make), make(series, report)) for make in makes)
    return [(k, fig) for k, fig in drawn if fig is not None]


def forked_share(series: Series) -> tuple[FigureFunction, ...]:
    """The figures the child draws: :data:`FORKED_FIGURES`, or without interval histograms
    :data:`FORKED_WITHOUT_HISTOGRAMS`."""
    if any(s.histogram is not None for s in series.spans):
        return FORKED_FIGURES
    return FORKED_WITHOUT_HISTOGRAMS


def render_figures(series: Series, report: Report) -> list[Figure_]:
    """Every figure that has data, in :data:`FIGURES` order; those of :func:`forked_share` are
    drawn in a forked child (:mod:`collector.core.forked`) while this process draws the rest."""
    share = forked_share(series)
    with forked.start(lambda: draw_figures(series, report, share), FORK_TIMEOUT_S) as child:
        here = draw_figures(series, report, [f for f in FIGURES if f not in share])
        drawn = here + child.result()
    return [fig for _, fig in sorted(drawn, key=lambda kf: kf[0])]
