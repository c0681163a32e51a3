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

from collector.simulate import simulate
from collector.validate import Report, validate_path
from collector.validate.models import REPORT_HTML

CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)
WINDOW = (1280, 3000)
RENDER_TIMEOUT_S = 90
FAIL_RED = np.array([0xC6, 0x28, 0x28]) / 255
TIMELINE_BLUE = np.array([0x34, 0x65, 0xA4]) / 255
COLOUR_TOLERANCE = 0.06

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
