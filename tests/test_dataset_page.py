"""The dataset page: ``collector build`` writes ``index.html`` from dataset.json and the folders'
reports; ``collector validate DATASET`` writes the same page. Checked in headless Chromium: every
figure decodes, every link leads to an existing report, the hours per split are the grids' own."""

from __future__ import annotations

import re
from collections.abc import Callable
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import h5py
import pytest

from collector.app.build import build_dataset
from collector.app.validate import validate_path
from collector.model.dataset import SPLITS, DatasetIndex
from collector.model.report import INDEX_HTML
from collector.report.dataset_page import draw_figures, gather_rows
from collector.testing.simulate import simulate
from tests.test_validate_browser import CHROMIUM, browser_probe

#: Six walks: four plain, one with a tracking gap (two folders), one with a relocalisation jump.
WALKS = {"w1": 0.5, "w2": 0.6, "w3": 0.7, "w4": 0.5, "gap": 0.8, "jump": 0.5}
#: Hours on the page are printed to 3 decimals.
HOURS_TOLERANCE = 0.0006


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("page")
    raw = root / "raw"
    for k, (name, minutes) in enumerate(WALKS.items()):
        gap_s = 2.0 if name == "gap" else 0.0
        simulate(raw / name, minutes=minutes, seed=20 + k, gap_s=gap_s, imu_hz=500.0)
    pose = raw / "jump" / "android_sensor_pose.txt"
    lines = pose.read_text().splitlines()
    t0 = int(lines[1].split()[0])
    for i, line in enumerate(lines[1:], start=1):
        fields = line.split()
        if len(fields) == 8 and int(fields[0]) - t0 > 20e9:  # 3.5 m along x at once: 35 m/s
            fields[1] = f"{float(fields[1]) + 3.5:.6f}"
            lines[i] = " ".join(fields)
    pose.write_text("\n".join(lines) + "\n")
    (raw / "broken").mkdir()
    for name in ("acce", "gyro", "android_sensor_pose"):
        (raw / "broken" / f"{name}.txt").write_text("# Created at 1\nnot numbers\n")
    build_dataset(raw, root / "ds", workers=2)
    return root / "ds"


def _grid_hours(folder: Path) -> float:
    with h5py.File(folder / "data.hdf5", "r") as f:
        t = f["synced/time"][()]
    return float(t[-1] - t[0]) / 3600


def test_build_writes_a_self_contained_page(dataset: Path) -> None:
    html = (dataset / INDEX_HTML).read_text()
    assert "<script" not in html and "http://" not in html and "https://" not in html
    assert html.count('src="data:image/png;base64,') == 3  # overview, offsets, top views
    index = DatasetIndex.load(dataset)
    folders = [s.name for e in index.recordings if e.compiled for s in e.segments]
    assert len(folders) == 7  # the gap walk is two folders
    for name in folders:
        assert f'href="{name}/report.html"' in html
    # grouped by verdict: the jump warns, the broken dump did not build
    assert html.index("Usable, with warnings (1)") < html.index("Passed (6)")
    warn_table = html.split("Usable, with warnings (1)")[1].split("</table>")[0]
    assert ">jump<" in warn_table and "Ground-truth jumps" in warn_table
    assert "Did not build (1)" in html and "broken" in html.split("Did not build")[1]


def test_hours_per_split_are_the_grids_hours(dataset: Path) -> None:
    index = DatasetIndex.load(dataset)
    html = (dataset / INDEX_HTML).read_text()
    for split in SPLITS:
        truth = sum(
            _grid_hours(dataset / s.name)
            for e in index.recordings
            if e.compiled and e.split == split
            for s in e.segments
        )
        row = re.search(
            rf"<td>{split} \(list_{split}\.txt\)</td><td class='num'>(\d+)</td>"
            r"<td class='num'>(\d+)</td><td class='num'>([\d.]+)</td>",
            html,
        )
        assert row, f"no {split} row"
        assert float(row.group(3)) == pytest.approx(truth, abs=HOURS_TOLERANCE)
        listed = (dataset / f"list_{split}.txt").read_text().split()
        assert int(row.group(2)) == len(listed)


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed")
def test_page_in_chromium_every_figure_and_link(dataset: Path, tmp_path: Path) -> None:
    page = browser_probe(dataset / INDEX_HTML, tmp_path / "prof")
    assert [alt for alt, *_ in page["images"]] == [
        "Verdicts and lengths",
        "Clock offsets",
        "Walks from above",
    ]
    for alt, w, h, drawn in page["images"]:
        assert w > 300 and h > 150 and drawn > 100, f"{alt} did not render"
    links = page["links"]
    assert len(links) == 7
    for href in links:
        assert (dataset / href).is_file(), href
        assert (dataset / href).name == "report.html"
    assert page["overflow_px"] <= 0
    narrow = browser_probe(dataset / INDEX_HTML, tmp_path / "prof", width=700)
    assert narrow["overflow_px"] <= 0, "the page does not reflow at 700 px"


def test_validate_dataset_writes_the_same_page(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "val"
    validate_path(dataset, out)
    built = (dataset / INDEX_HTML).read_text()
    again = (out / INDEX_HTML).read_text()

    def rows(html: str) -> list[str]:  # the recordings table, without the figures and times
        return re.findall(r"<tr class=\"\w+\">.*?</tr>", html.split("id='recordings'")[1])

    assert rows(again) == rows(built)
    for href in re.findall(r'href="([^"]+)"', again):
        assert (out / href).is_file()


class _DeadHelpers(Executor):
    """A pool whose workers have died: every figure handed to it fails."""

    def __init__(self) -> None:
        self.asked: list[str] = []

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        self.asked.append(args[0])
        fut: Future[Any] = Future()
        fut.set_exception(BrokenProcessPool("a worker died"))
        return fut


def test_figures_drawn_by_the_build_workers_are_those_drawn_in_one_process(dataset: Path) -> None:
    """The build (2 workers, validation) hands the costliest figures to its idle workers; the
    page holds the PNGs one process draws from the same rows, in the same order, and a figure
    whose worker died is drawn here."""
    built = re.findall(r'src="data:image/png;base64,([^"]+)"', (dataset / INDEX_HTML).read_text())
    rows = gather_rows(dataset, DatasetIndex.load(dataset))
    here = draw_figures(rows, 1, dataset)  # one recording did not build
    assert [f.id for f in here] == ["overview", "offsets", "top_views"]
    assert [f.png_b64 for f in here] == built
    dead = _DeadHelpers()
    again = draw_figures(rows, 1, dataset, dead, 2)
    assert dead.asked == ["top_views", "overview"]  # one figure always drawn here
    assert [f.png_b64 for f in again] == built
