"""Recorders that write one text file per stream: the family of the Android apps and the
iPhone loggers.

Each file holds ``t v1 v2 ...`` lines (space, tab or comma separated, ``#`` comments), parsed
by :func:`collector.io.textparse.parse_stream_text` and cleaned by
:mod:`collector.io.inputs.clean` like every backend's streams. A :class:`TextLayout` says which
file feeds which canonical stream, which files identify the app, which streams are its ground
truth, and how its files differ from the catalogue's conventions (the accelerometer's sign, the
values' units, the quaternion order, poses written as matrices, files on another clock). A new
app of this family is one subclass of :class:`TextBackend` with its layout, registered in
:data:`collector.io.inputs.base.BUILTIN` (or through an entry point).

A dump that shows a pose-bearing recorder's files but lacks every one of its ground-truth
streams is refused rather than compiled IMU-only: a user building training data must not get a
success without ground truth. ``--layout ronin-android`` compiles such a dump IMU-only on
purpose. A dump showing the app's files but lacking its accelerometer or gyroscope file is
refused naming the missing file.
"""

from __future__ import annotations

import stat
from collections import Counter
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from collector.core.errors import IngestError
from collector.io.fsutil import shown
from collector.io.inputs.clean import (
    QuaternionOrder,
    assemble,
    finish_stream,
    to_catalogue_units,
    usable_rows,
)
from collector.io.textparse import ParsedText, RowFilter, parse_stream_text
from collector.model.manifest import StreamManifest
from collector.model.recipe import Recipe, packaged_recipe
from collector.model.recording import Recording, Stream
from collector.model.streams import IMU_REQUIRED, STREAMS, StreamKind

#: The IMU-only layout: what ``--layout ronin-android`` compiles a pose-less dump as.
IMU_ONLY = "ronin-android"
#: Values of a row of a 3x4 row-major [R|t] pose file.
MATRIX_VALUES = 12
#: A pose matrix further than this from a rotation (``|R R^T - I|``, largest entry) is corrupt.
ROTATION_TOLERANCE = 0.05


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
    #: files of the app stamped on another clock than its sensors (GPS, battery on the epoch):
    #: not read, said once
    other_clock: tuple[str, ...] = ()
    #: -1 where the accelerometer, gravity and linear acceleration read gravity's direction
    #: (Core Motion) rather than Android's specific force
    accel_sign: float = 1.0
    #: stream -> unit of its values where it is not the catalogue's (``"g"``)
    units: Mapping[str, str] = field(default_factory=dict)
    #: stream -> order of its quaternion columns where it is not Android's x y z w
    quaternion_order: Mapping[str, QuaternionOrder] = field(default_factory=dict)
    #: pose streams written as 3x4 row-major [R|t] (ARKit's transform) instead of a quaternion
    matrix_poses: tuple[str, ...] = ()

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
    """Parse every stream file of a text recorder's dump folder."""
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
            stream: pool.submit(_read_stream, stream, path, dump, layout)
            for stream, path in files.items()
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
    elsewhere = sorted(p.name for p in others if p.name in layout.other_clock)
    if elsewhere:
        warnings.append(
            ", ".join(elsewhere) + ": stamped on another clock than the sensors (the epoch), "
            "not read"
        )
    known = {*layout.byproducts, *layout.other_clock}
    unknown = sorted(shown(p.name) for p in others if p.is_file() and p.name not in known)
    if unknown:
        warnings.append("ignored files not part of layout " + name + ": " + ", ".join(unknown))
    return assemble(dump, name, cleaned, absent=absent, ignored_files=ignored, warnings=warnings)


def _read_stream(
    name: str, path: Path, dump: Path, layout: TextLayout
) -> tuple[tuple[Stream, StreamManifest] | None, list[str]]:
    """The stream of ``path`` and its manifest entry (``None`` without usable rows), and the
    warnings about its file."""
    kind = STREAMS[name]
    matrix = name in layout.matrix_poses
    counts = (MATRIX_VALUES,) if matrix else kind.value_counts
    keep = MATRIX_VALUES if matrix else len(kind.columns)
    parsed = parse_stream_text(path, counts, keep, _row_filter(name, kind, path, layout))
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


def _row_filter(name: str, kind: StreamKind, path: Path, layout: TextLayout) -> RowFilter:
    """The rows of one block in the catalogue's terms (a matrix pose as a quaternion one, the
    layout's units and sign), then :func:`~collector.io.inputs.clean.usable_rows`."""
    matrix = name in layout.matrix_poses  # converted to w x y z here
    order = "wxyz" if matrix else layout.quaternion_order.get(name, "xyzw")
    usable = usable_rows(name, kind, order)
    unit = layout.units.get(name)

    def rows(
        t_int: np.ndarray, t_frac: np.ndarray | None, values: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, Counter[str]]:
        if matrix:
            values = matrix_to_pose(values)
        values = to_catalogue_units(name, kind, values, unit, layout.accel_sign, path)
        return usable(t_int, t_frac, values)

    return rows


def matrix_to_pose(values: np.ndarray) -> np.ndarray:
    """Rows of a 3x4 row-major [R|t] (``r11 r12 r13 tx r21 ... tz``) as ``px py pz qw qx qy qz``.

    A matrix that is not a rotation (beyond :data:`ROTATION_TOLERANCE`) gets a zero quaternion,
    which the row checks drop as off unit norm; one with a non-finite entry stays non-finite."""
    from scipy.spatial.transform import Rotation

    m = np.asarray(values, dtype=np.float64).reshape(-1, 3, 4)
    r, t = m[:, :, :3], m[:, :, 3]
    out = np.full((len(m), 7), np.nan)
    out[:, :3] = t
    finite = np.isfinite(m).all(axis=(1, 2))
    rf = r[finite]
    err = np.abs(rf @ np.transpose(rf, (0, 2, 1)) - np.eye(3)).max(axis=(1, 2))
    rotation = (err <= ROTATION_TOLERANCE) & (np.abs(np.linalg.det(rf) - 1.0) <= ROTATION_TOLERANCE)
    q = np.zeros((len(rf), 4))
    if rotation.any():
        xyzw = Rotation.from_matrix(rf[rotation]).as_quat()
        q[rotation] = xyzw[:, [3, 0, 1, 2]]
    out[finite, 3:] = q
    return out


def _binary_warning(path: Path, dump: Path, parsed: ParsedText, rows: int) -> str:
    return (
        f"{path.relative_to(dump)}: binary bytes (NUL or no text) from byte {parsed.binary_at} "
        f"on, {parsed.binary_bytes} bytes to the end of the file: reading stopped there and "
        f"the {rows} rows before were read; the recorder was cut off or the file was "
        "overwritten, check the copy from the phone"
    )


class TextBackend:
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
