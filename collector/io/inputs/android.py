"""The Android text recorders: one family of input backends over folders of text streams.

Each recorder app writes one ``<stream>.txt`` per sensor (``t v1 v2 ...`` lines, parsed by
:func:`read_text_dump`, then cleaned by :mod:`collector.io.inputs.clean` like every backend's
streams); a :class:`TextLayout` says which file feeds which
canonical stream, which files identify the app, and which streams are its ground truth. A new
app of this family is one more subclass of :class:`AndroidTextBackend` registered in
:data:`collector.io.inputs.base.BUILTIN` (or through an entry point).

A dump that shows a pose-bearing recorder's files but lacks every one of its ground-truth
streams is refused rather than compiled IMU-only: a user building training data must not get a
success without ground truth. ``--layout ronin-android`` compiles such a dump IMU-only on
purpose. A dump showing the app's files but lacking ``acce.txt`` or ``gyro.txt`` is refused
naming the missing file.
"""

from __future__ import annotations

import stat
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from collector.core.errors import IngestError
from collector.io.fsutil import shown
from collector.io.inputs.clean import assemble, finish_stream, usable_rows
from collector.io.textparse import ParsedText, parse_stream_text
from collector.model.manifest import StreamManifest
from collector.model.recipe import Recipe, packaged_recipe
from collector.model.recording import Recording, Stream
from collector.model.streams import IMU_REQUIRED, POSE_STREAMS, STREAMS


@dataclass(frozen=True)
class TextLayout:
    #: canonical stream -> candidate file names, first existing one wins
    files: dict[str, tuple[str, ...]]
    #: how specific a match is: the most specific recorder recognising a folder wins
    score: float
    #: files of which at least one must exist (besides acce and gyro) to recognise the app
    signature: tuple[str, ...] = ()
    #: streams of which at least one must hold rows: the recorder's ground truth
    ground_truth: tuple[str, ...] = ()
    #: files known to be by-products of the recorder app, ignored without a warning
    byproducts: tuple[str, ...] = ()

    @property
    def required(self) -> dict[str, str]:
        """Each stream every recording needs -> its file (the first candidate)."""
        return {stream: self.files[stream][0] for stream in IMU_REQUIRED}

    def resolve(self, folder: Path) -> dict[str, Path]:
        found = {}
        for stream, names in self.files.items():
            for name in names:
                if (folder / name).is_file():
                    found[stream] = folder / name
                    break
        return found


_IMU = {
    "acce": ("acce.txt",),
    "gyro": ("gyro.txt",),
    "linacce": ("linacce.txt",),
    "gravity": ("gravity.txt",),
    "magnet": ("magnet.txt",),
}
#: The IMU-only layout: what ``--layout ronin-android`` compiles a pose-less dump as.
IMU_ONLY = "ronin-android"


def file_names(path: Path) -> set[str]:
    """Names of the files directly in ``path`` (empty for a file or an unreadable folder)."""
    try:
        return {p.name for p in Path(path).iterdir() if p.is_file()}
    except OSError:
        return set()


def _not_a_file(path: Path) -> str | None:
    """What is wrong with ``path`` when it exists but is no regular file (after links), as the
    end of a sentence about it; ``None`` for a regular file or nothing at all."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return "is a broken symbolic link" if path.is_symlink() else None
    except OSError as exc:
        return f"cannot be opened ({exc.strerror or exc})"
    if stat.S_ISREG(mode):
        return None
    what = "a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else "a device"
    return f"is {what}, not a file"


def read_text_dump(dump: Path, name: str, layout: TextLayout) -> Recording:
    """Parse every stream file of an Android text recorder's dump folder."""
    if not dump.is_dir():
        raise IngestError(
            "not a folder",
            path=dump,
            expected=f"a {name} dump folder holding acce.txt, gyro.txt, ...",
        )
    files = layout.resolve(dump)
    warnings: list[str] = []
    cleaned: dict[str, tuple[Stream, StreamManifest] | None] = {}
    absent: list[str] = []
    # Streams are independent; pyarrow and numpy release the GIL, so two threads overlap the
    # parse of one file with the post-processing of another.
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {
            stream: pool.submit(_read_stream, stream, path, dump) for stream, path in files.items()
        }
    for stream in layout.files:
        path = files.get(stream)
        if path is None:
            absent.append(stream)
            continue
        result, stream_warnings = futures[stream].result()
        warnings += stream_warnings
        if result is None:
            absent.append(stream)
            warnings.append(f"{path.name}: no usable rows, stream {stream} treated as absent")
            continue
        cleaned[stream] = result
    for stream in IMU_REQUIRED:
        if stream not in cleaned:
            file = layout.files[stream][0]
            reason = "is missing" if stream not in files else "holds no usable rows"
            raise IngestError(
                f"required stream {stream} {reason}",
                path=dump / file,
                expected=f"{file} with rows 't x y z'",
                hint="this dump cannot be used for inertial navigation without it",
            )
    used = {p.name for p in files.values()}
    others = [p for p in dump.iterdir() if p.name not in used]
    ignored = sorted(shown(p.name) + ("/" if p.is_dir() else "") for p in others)
    unknown = sorted(
        shown(p.name) for p in others if p.is_file() and p.name not in layout.byproducts
    )
    if unknown:
        warnings.append("ignored files not part of layout " + name + ": " + ", ".join(unknown))
    return assemble(dump, name, cleaned, absent=absent, ignored_files=ignored, warnings=warnings)


def _read_stream(
    name: str, path: Path, dump: Path
) -> tuple[tuple[Stream, StreamManifest] | None, list[str]]:
    """The stream of ``path`` and its manifest entry (``None`` without usable rows), and the
    warnings about its file. The files write quaternions x y z w."""
    kind = STREAMS[name]
    usable = usable_rows(name, kind, "xyzw")
    parsed = parse_stream_text(path, kind.value_counts, len(kind.columns), usable)
    dropped = Counter(parsed.dropped)
    input_rows = parsed.rows + sum(v for k, v in dropped.items() if k != "truncated_line")
    binary_at = parsed.binary_at
    warnings = [] if binary_at is None else [_binary_warning(path, dump, parsed, input_rows)]
    t_int, t_frac, values = parsed.t_int, parsed.t_frac_e9, parsed.values
    del parsed
    result = finish_stream(
        name, kind, path, dump, t_int, t_frac, values, "detect", dropped, input_rows, binary_at
    )
    return result, warnings


def _binary_warning(path: Path, dump: Path, parsed: ParsedText, rows: int) -> str:
    return (
        f"{path.relative_to(dump)}: binary bytes (NUL or no text) from byte {parsed.binary_at} "
        f"on, {parsed.binary_bytes} bytes to the end of the file: reading stopped there and "
        f"the {rows} rows before were read; the recorder was cut off or the file was "
        "overwritten, check the copy from the phone"
    )


class AndroidTextBackend:
    """A recorder app writing one text file per stream into the dump folder."""

    name: ClassVar[str]
    description: ClassVar[str]
    pose_world_up: ClassVar[str | None] = None
    recorder: ClassVar[str]  # the app, as the refusal names it
    layout: ClassVar[TextLayout]

    def can_open(self, path: Path) -> float:
        present = file_names(path)
        signature = self.layout.signature
        if signature and not any(name in present for name in signature):
            return 0.0
        required = [name in present for name in self.layout.required.values()]
        # a dump showing this app's own files and one of its IMU files still scores without
        # the other, so that open() names the missing file instead of no layout matching
        if all(required) or (signature and any(required)):
            return self.layout.score
        return 0.0

    def inputs(self, path: Path) -> list[Path]:
        return sorted(self.layout.resolve(Path(path)).values())

    def open(self, path: Path) -> Recording:
        path = Path(path)
        self._refuse_stream_names_that_are_not_files(path)
        files = self.layout.resolve(path)
        self._refuse_without_imu(path, files)
        self._refuse_without_ground_truth(path, files, None)
        rec = read_text_dump(path, self.name, self.layout)
        self._refuse_without_ground_truth(path, files, set(rec.streams))
        return rec

    def recipe(self) -> Recipe:
        return packaged_recipe(self.name)

    def _refuse_without_imu(self, path: Path, files: dict[str, Path]) -> None:
        """Refuse a dump lacking a file of the IMU streams every recording needs, naming it."""
        required = self.layout.required
        missing = [name for stream, name in required.items() if stream not in files]
        if missing:
            names = " and ".join(required.values())
            raise IngestError(
                f"a dump of the {self.recorder}{self._recognised_by(path)} without "
                + " and ".join(missing),
                path=path,
                expected=f"{names}, the IMU streams every dataset is made of",
                hint="copy the missing file from the phone's recording folder",
            )

    def _refuse_stream_names_that_are_not_files(self, path: Path) -> None:
        """Refuse a stream's file name taken by a folder, FIFO, device or broken link: skipping
        it would compile the dump without that stream (or wait forever on a FIFO)."""
        for names in self.layout.files.values():
            for name in names:
                what = _not_a_file(path / name)
                if what is not None:
                    raise IngestError(
                        f"{name} {what}",
                        path=path / name,
                        expected=f"the recorder's text file {name}",
                        hint="replace it with the file from the phone, or remove it",
                    )

    def _recognised_by(self, path: Path) -> str:
        present = file_names(path)
        seen = [n for n in self.layout.signature if n in present]
        return f" (recognised by {', '.join(seen)})" if seen else ""

    def _refuse_without_ground_truth(
        self, path: Path, files: dict[str, Path], parsed: set[str] | None
    ) -> None:
        """Refuse a dump of a pose-bearing recorder with no ground-truth stream to train on.

        Before parsing (``parsed`` None) only missing files count; after, empty ones too.
        """
        wanted = self.layout.ground_truth
        if not wanted or any(s in files and (parsed is None or s in parsed) for s in wanted):
            return
        states = [
            f"{self.layout.files[s][0]} {'holds no usable rows' if s in files else 'missing'}"
            for s in wanted
        ]
        raise IngestError(
            f"a dump of the {self.recorder}{self._recognised_by(path)} without its ground truth: "
            + ", ".join(states),
            path=path,
            hint=f"restore the pose files, or pass --layout {IMU_ONLY} to compile it IMU-only "
            "on purpose",
        )


class ArcoreAndroid(AndroidTextBackend):
    name = "arcore-android"
    pose_world_up = "y"  # ARCore's world, by definition
    description = "ARCore Android recorder (IMUNet app and forks): sensor, camera and display poses"
    recorder = "ARCore recorder"
    layout = TextLayout(
        files={
            **_IMU,
            "game_rv": ("orientation.txt", "game_rv.txt"),
            "rv": ("rv.txt",),
            "pose": ("pose.txt",),
            "pose_sensor": ("android_sensor_pose.txt",),
            "pose_display": ("display_oriented_pose.txt",),
        },
        score=0.9,
        # ARCore's own pose files, and the by-products only this app writes: a camera-pose-only
        # dump (pose.txt + display_oriented_pose.txt) is ARCore's, not Tango's
        signature=(
            "android_sensor_pose.txt",
            "display_oriented_pose.txt",
            "estimated.txt",
            "acce_down.txt",
            "gyro_down.txt",
            "ori_down.txt",
        ),
        ground_truth=POSE_STREAMS,
        byproducts=("step.txt", "estimated.txt", "acce_down.txt", "gyro_down.txt", "ori_down.txt"),
    )


class Tango(AndroidTextBackend):
    name = "tango"
    description = "Tango recorder (RIDI, RoNIN's Tango app): Tango VIO pose at ~200 Hz"
    recorder = "Tango recorder"
    layout = TextLayout(
        files={
            **_IMU,
            "game_rv": ("game_rv.txt", "orientation.txt"),
            "rv": ("rv.txt",),
            "pose": ("pose.txt",),
        },
        score=0.6,
        signature=("pose.txt", "pose_adf.txt"),
        ground_truth=("pose",),
        byproducts=("pose_adf.txt", "step.txt", "pressure.txt", "info.json"),
    )


class RoninAndroid(AndroidTextBackend):
    name = IMU_ONLY
    description = "RoNIN 'any Android' recorder: IMU only, no ground truth"
    recorder = "RoNIN Android recorder"
    layout = TextLayout(
        files={
            **_IMU,
            "gyro_uncalib": ("gyro_uncalib.txt",),
            # the ARCore app's IMU-only dumps write the game rotation vector as orientation.txt
            "game_rv": ("game_rv.txt", "orientation.txt"),
            "rv": ("rv.txt",),
        },
        score=0.3,  # any folder with acce.txt and gyro.txt; the pose-bearing apps outrank it
        byproducts=(
            "step.txt",
            "pressure.txt",
            "reference_time.txt",
            "gyro_bias.txt",
            "acce_calib.txt",
            "info.json",
        ),
    )
