"""Input layouts: which file of a dump feeds which canonical stream, and how to recognise one.

Layouts are a registry keyed by name; :func:`detect_layout` picks the one whose marker files are
present, ``--layout`` overrides it. A new recorder app is one more :class:`Layout` entry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from collector.errors import IngestError


@dataclass(frozen=True)
class Layout:
    name: str
    description: str
    #: canonical stream -> candidate file names, first existing one wins
    files: dict[str, tuple[str, ...]]
    #: all of these must exist for the layout to be detected
    markers: tuple[str, ...]
    #: none of these may exist for the layout to be detected
    excludes: tuple[str, ...] = ()
    #: files known to be by-products of the recorder app, ignored without a warning
    byproducts: tuple[str, ...] = ()

    def resolve(self, folder: Path) -> dict[str, Path]:
        found = {}
        for stream, names in self.files.items():
            for name in names:
                if (folder / name).is_file():
                    found[stream] = folder / name
                    break
        return found

    def matches(self, names: set[str]) -> bool:
        return all(m in names for m in self.markers) and not any(e in names for e in self.excludes)


_IMU = {
    "acce": ("acce.txt",),
    "gyro": ("gyro.txt",),
    "linacce": ("linacce.txt",),
    "gravity": ("gravity.txt",),
    "magnet": ("magnet.txt",),
}

LAYOUTS: dict[str, Layout] = {
    layout.name: layout
    for layout in (
        Layout(
            name="arcore-android",
            description="ARCore Android recorder (IMUNet app and forks): sensor, camera and "
            "display poses from ARCore",
            files={
                **_IMU,
                "game_rv": ("orientation.txt", "game_rv.txt"),
                "rv": ("rv.txt",),
                "pose": ("pose.txt",),
                "pose_sensor": ("android_sensor_pose.txt",),
                "pose_display": ("display_oriented_pose.txt",),
            },
            markers=("acce.txt", "gyro.txt", "android_sensor_pose.txt"),
            byproducts=(
                "step.txt",
                "estimated.txt",
                "acce_down.txt",
                "gyro_down.txt",
                "ori_down.txt",
            ),
        ),
        Layout(
            name="tango",
            description="Tango recorder (RIDI, RoNIN's Tango app): Tango VIO pose at ~200 Hz",
            files={
                **_IMU,
                "game_rv": ("game_rv.txt", "orientation.txt"),
                "rv": ("rv.txt",),
                "pose": ("pose.txt",),
            },
            markers=("acce.txt", "gyro.txt", "pose.txt"),
            excludes=("android_sensor_pose.txt", "display_oriented_pose.txt"),
            byproducts=("pose_adf.txt", "step.txt", "pressure.txt", "info.json"),
        ),
        Layout(
            name="ronin-android",
            description="RoNIN 'any Android' recorder: IMU only, no ground truth",
            files={
                **_IMU,
                "gyro_uncalib": ("gyro_uncalib.txt",),
                # the ARCore app's IMU-only dumps write the game rotation vector as orientation.txt
                "game_rv": ("game_rv.txt", "orientation.txt"),
                "rv": ("rv.txt",),
            },
            markers=("acce.txt", "gyro.txt"),
            excludes=("pose.txt", "android_sensor_pose.txt"),
            byproducts=(
                "step.txt",
                "pressure.txt",
                "reference_time.txt",
                "gyro_bias.txt",
                "acce_calib.txt",
                "info.json",
            ),
        ),
    )
}


def get_layout(name: str, folder: Path) -> Layout:
    try:
        return LAYOUTS[name]
    except KeyError:
        raise IngestError(
            f"unknown layout {name!r}",
            path=folder,
            expected="one of " + ", ".join(["auto", *LAYOUTS]),
            hint="pass a registered name to --layout",
        ) from None


def detect_layout(folder: Path) -> Layout:
    """The layout whose markers the folder's files satisfy (the first one, in registry order)."""
    names = {p.name for p in folder.iterdir() if p.is_file()}
    for layout in LAYOUTS.values():
        if layout.matches(names):
            return layout
    shown = ", ".join(sorted(names)[:8]) or "no files"
    raise IngestError(
        f"no known recorder layout matches the files here ({shown})",
        path=folder,
        expected="acce.txt and gyro.txt, plus android_sensor_pose.txt (arcore-android), pose.txt "
        "(tango) or neither (ronin-android)",
        hint="check the folder, or force one with --layout " + "|".join(LAYOUTS),
    )


def looks_like_dump(folder: Path) -> bool:
    """Whether ``folder`` holds a raw dump of any registered layout (used to find recordings)."""
    try:
        names = {p.name for p in folder.iterdir() if p.is_file()}
    except OSError:
        return False
    return any(layout.matches(names) for layout in LAYOUTS.values())
