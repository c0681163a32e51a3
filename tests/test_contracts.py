"""Every built-in input backend and output format keeps the contract a plug-in's author checks
with :mod:`collector.testing.contract`; and the contract suite fails a backend or format that
breaks it."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from collector.app.ingest import read_dump
from collector.io.formats.base import get_writer, registered
from collector.io.inputs.base import BUILTIN, default_recipe, get_backend
from collector.model.compiled import CompiledSegment
from collector.sync.compile import compile_recording
from collector.testing.contract import check_format, check_input_backend
from collector.testing.simulate import IPHONE_LAYOUTS, LAYOUTS, simulate

#: Files an ARCore dump holds that only a pose-bearing recorder writes.
ARCORE_POSE_FILES = ("pose.txt", "android_sensor_pose.txt", "display_oriented_pose.txt")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A simulated recording of each built-in layout."""
    root = tmp_path_factory.mktemp("layouts")
    out = {}
    for layout in LAYOUTS:
        rates = {"imu_hz": 100.0, "pose_hz": 60.0} if layout in IPHONE_LAYOUTS else {}
        simulate(root / layout, minutes=0.25, layout=layout, seed=3, **rates)
        out[layout] = root / layout
    imu_only = root / "ronin-android"
    shutil.copytree(out["arcore-android"], imu_only)
    for name in ARCORE_POSE_FILES:
        (imu_only / name).unlink()
    out["ronin-android"] = imu_only
    return out


@pytest.fixture(scope="module")
def segment(recordings: dict[str, Path]) -> CompiledSegment:
    rec = read_dump(recordings["arcore-android"])
    return compile_recording(rec, default_recipe("arcore-android")).segments[0]


@pytest.mark.parametrize("layout", sorted(BUILTIN))
def test_every_built_in_backend_keeps_the_contract(
    layout: str, recordings: dict[str, Path]
) -> None:
    rec = check_input_backend(get_backend(layout), recordings[layout])
    assert rec.manifest.layout == layout


@pytest.mark.parametrize("name", sorted(registered()))
def test_every_format_keeps_the_contract(
    name: str, segment: CompiledSegment, tmp_path: Path
) -> None:
    written = check_format(get_writer(name), segment, tmp_path / name)
    assert written


class _Unsorted:
    """A backend that hands over what it read without the cleaning stage's promises."""

    name = "unsorted"
    description = "rows as the file holds them"

    def __init__(self, inner: object) -> None:
        self.inner = inner

    def can_open(self, path: Path) -> float:
        return self.inner.can_open(path)

    def inputs(self, path: Path) -> list[Path]:
        return self.inner.inputs(path)

    def open(self, path: Path):
        rec = self.inner.open(path)
        rec.manifest.layout = self.name
        gyro = rec.streams["gyro"]
        gyro.t_ns[[10, 11]] = gyro.t_ns[[11, 10]]  # two rows swapped: not increasing
        return rec

    def recipe(self):
        return self.inner.recipe().model_copy(update={"layout": self.name})


def test_the_backend_contract_fails_a_backend_that_breaks_it(
    recordings: dict[str, Path],
) -> None:
    broken = _Unsorted(get_backend("arcore-android"))
    with pytest.raises(AssertionError, match="gyro: stamps strictly increasing"):
        check_input_backend(broken, recordings["arcore-android"], detected=False)
    with pytest.raises(AssertionError, match="--layout auto chooses 'arcore-android'"):
        check_input_backend(get_backend("tango"), recordings["arcore-android"])


class _Restless:
    """A format whose bytes change from one write to the next."""

    name = "restless"
    description = "a stamp of the moment"
    files = ("stamp.txt",)

    def write(self, segment: CompiledSegment, folder: Path) -> list[Path]:
        path = folder / "stamp.txt"
        path.write_text(f"{np.random.default_rng().random()}\n")
        return [path]


def test_the_format_contract_fails_a_format_that_breaks_it(
    segment: CompiledSegment, tmp_path: Path
) -> None:
    with pytest.raises(AssertionError, match="written twice gives other bytes"):
        check_format(_Restless(), segment, tmp_path / "restless")
