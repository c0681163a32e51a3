"""The report as a person sees it: rendered offline by headless Chromium to a PNG.

Skipped when Chromium is not installed (Debian package ``chromium``; ``.ci/run`` installs it).
The check is on pixels: the page is not blank, the red verdict banner is at the top, and the
figures (viridis trajectory, blue timeline bars) were drawn, so the embedded images decoded.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from collector.app.validate import validate_path
from collector.model.report import REPORT_HTML, Report
from collector.testing.simulate import simulate

CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)
WINDOW = (1280, 3000)
RENDER_TIMEOUT_S = 90
FAIL_RED = np.array([0xC6, 0x28, 0x28]) / 255
TIMELINE_BLUE = np.array([0x34, 0x65, 0xA4]) / 255
COLOUR_TOLERANCE = 0.06
#: No figure is drawn taller than this (a long walk's top view used to reach ~1,400 px).
MAX_FIGURE_PX = 800

pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="headless Chromium not installed (apt-get install -y chromium; .ci/run installs it)",
)


def screenshot(html: Path, png: Path, profile: Path) -> np.ndarray:
    assert CHROMIUM is not None
    cmd = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--hide-scrollbars", f"--user-data-dir={profile}",
        f"--screenshot={png}", f"--window-size={WINDOW[0]},{WINDOW[1]}", html.resolve().as_uri(),
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=RENDER_TIMEOUT_S)
    assert png.is_file(), f"chromium wrote no screenshot (rc {done.returncode}): {done.stderr}"
    return np.asarray(mpimg.imread(png))[..., :3]


def near(img: np.ndarray, colour: np.ndarray) -> np.ndarray:
    return np.all(np.abs(img - colour) < COLOUR_TOLERANCE, axis=-1)


def test_failing_report_renders_readably_in_chromium(tmp_path: Path) -> None:
    dump = tmp_path / "walk"
    simulate(dump, minutes=0.5, seed=5, imu_hz=500.0)
    gyro = dump / "gyro.txt"
    lines = gyro.read_text().splitlines(keepends=True)
    t0 = int(lines[1].split()[0])
    gyro.write_text(
        "".join(lines[:1] + [r for r in lines[1:] if not 0 <= int(r.split()[0]) - t0 - 15e9 < 1e9])
    )
    report = validate_path(dump, tmp_path / "report")
    assert isinstance(report, Report) and report.status == "fail"

    img = screenshot(tmp_path / "report" / REPORT_HTML, tmp_path / "page.png", tmp_path / "prof")
    assert img.shape[:2] == (WINDOW[1], WINDOW[0])
    assert float(img.std()) > 0.05, "the page is blank"
    q = (img * 31).round().astype(np.int32)  # 5 bits per channel
    levels = len(np.unique((q[..., 0] * 32 + q[..., 1]) * 32 + q[..., 2]))
    assert levels > 200, f"only {levels} distinct colours: figures missing?"
    banner = near(img[:200], FAIL_RED)
    assert banner.mean() > 0.2, "no red FAIL banner at the top of the page"
    viridis_yellow = (img[..., 0] > 0.75) & (img[..., 1] > 0.8) & (img[..., 2] < 0.35)
    assert viridis_yellow.sum() > 200, "the trajectory figure did not render"
    assert near(img, TIMELINE_BLUE).sum() > 5000, "the stream timeline did not render"


# --- every figure, as Chromium decodes it ----------------------------------------------------

#: Appended to a copy of a page: lists what Chromium made of every image and link.
PROBE = (
    "<script>const out = document.createElement('pre'); out.id = 'probe'; "
    "out.textContent = JSON.stringify({images: [...document.images].map(i => [i.alt, "
    "i.naturalWidth, i.naturalHeight, i.getBoundingClientRect().height]), links: "
    "[...document.links].map(a => a.getAttribute('href')), overflow_px: "
    "document.documentElement.scrollWidth - window.innerWidth}); document.body.append(out);"
    "</script>"
)


def browser_probe(html: Path, profile: Path, width: int = WINDOW[0]) -> dict:
    """Chromium's view of a page ``width`` px wide: each image's alt text, decoded size and drawn
    height, every link, and how far the page overflows sideways. The page is scriptless: a copy
    with :data:`PROBE` appended is what Chromium loads."""
    import json
    import re

    assert CHROMIUM is not None
    probe = html.with_name(f".probe-{html.name}")
    probe.write_text(html.read_text().replace("</body>", PROBE + "</body>"))
    cmd = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={profile}", f"--window-size={width},{WINDOW[1]}", "--dump-dom",
        probe.resolve().as_uri(),
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=RENDER_TIMEOUT_S)
    probe.unlink()
    found = re.search(r'<pre id="probe">(.*?)</pre>', done.stdout, re.S)
    assert found, f"chromium ran no script (rc {done.returncode}): {done.stderr[-500:]}"
    from html import unescape

    return json.loads(unescape(found.group(1)))


def test_run_report_draws_every_figure_in_chromium(tmp_path: Path) -> None:
    """``collector run`` on a simulated walk: every figure of report.json decodes in Chromium at
    a bounded height, the interval histograms (raw stamps) are among them, passes are folded."""
    from typer.testing import CliRunner

    from collector.cli import app

    dump = tmp_path / "walk"
    simulate(dump, minutes=0.5, seed=6, imu_hz=500.0)
    done = CliRunner().invoke(app, ["run", str(dump), "-o", str(tmp_path / "ds")])
    assert done.exit_code == 0, done.output
    folder = tmp_path / "ds" / "walk"
    report = Report.load(folder / "report.json")
    assert {"trajectory", "timeline", "intervals", "world_frame", "world_gyro"} <= set(
        report.figures
    )
    page = browser_probe(folder / REPORT_HTML, tmp_path / "prof")
    titles = {alt: (w, h, drawn) for alt, w, h, drawn in page["images"]}
    assert len(titles) == len(report.figures)
    for alt, (w, h, drawn) in titles.items():
        assert w > 300 and h > 200, f"{alt} did not decode ({w} x {h})"
        assert 0 < drawn <= MAX_FIGURE_PX, f"{alt} drawn {drawn} px tall"
    assert page["overflow_px"] <= 0
    narrow = browser_probe(folder / REPORT_HTML, tmp_path / "prof", width=700)
    assert narrow["overflow_px"] <= 0, "the report does not reflow at 700 px"
    html = (folder / REPORT_HTML).read_text()
    assert "passed</summary>" in html  # passes folded away
    # streams by their catalogue names; a dataset no stream covers (synced/gyro, the calibrated
    # gyro beside the raw one) is judged under its own path, and is the only path shown
    listed = html.split('id="all"')[1]
    for check in report.checks:
        if check.stream and "/" in check.stream:
            listed = listed.replace(check.stream, "")
    assert "m/s^2" not in html and "synced/" not in listed
