"""The contract every input backend and every output format keeps, as assertions a plug-in's
author runs in their own tests (collector runs them on every built-in)::

    from collector.testing.contract import check_input_backend
    check_input_backend(MyBackend(), a_recording_folder)

Each check raises ``AssertionError`` naming the broken promise; nothing is mocked: the backend
reads real files, the format writes real files, and collector's own stages consume them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from collector.io.inputs.base import recognise
from collector.model.compiled import CompiledSegment
from collector.model.recipe import Recipe
from collector.model.recording import Recording
from collector.model.streams import IMU_REQUIRED, STREAMS, Kind
from collector.model.streams import POSE_STREAMS as POSES


def check_input_backend(backend: Any, path: Path, *, detected: bool = True) -> Recording:
    """Assert that ``backend`` keeps the input-backend contract on the recording at ``path``,
    and return what it read. ``detected``: ``--layout auto`` must choose it for ``path``."""
    path = Path(path)
    for attr in ("name", "description"):
        assert isinstance(getattr(backend, attr, None), str), f"backend.{attr} is not a str"
    up = getattr(backend, "pose_world_up", None)
    assert up in (None, "y", "z"), f"pose_world_up {up!r}: None, 'y' or 'z'"
    score = backend.can_open(path)
    assert 0 < score <= 1, f"can_open({path}) = {score}: a recording of it scores in (0, 1]"
    empty = path.parent / f"{path.name}-not-a-recording"
    assert not empty.exists()
    assert backend.can_open(empty) == 0, "can_open of a path that does not exist is 0"
    files = backend.inputs(path)
    assert files, "inputs() names the files open() reads"
    for f in files:
        assert Path(f).is_file(), f"inputs() names {f}, which is not a file"
        base = path if path.is_dir() else path.parent
        assert base in Path(f).parents or Path(f) == path, f"{f} lies outside the recording"
    before = {Path(f): hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files}
    rec = backend.open(path)
    after = {f: hashlib.sha256(f.read_bytes()).hexdigest() for f in before}
    assert after == before, "open() changed its input files"
    assert isinstance(rec, Recording), "open() returns a collector Recording"
    assert rec.manifest.layout == backend.name, "the manifest names the backend's layout"
    for name in IMU_REQUIRED:
        assert name in rec.streams, f"the required stream {name} is missing"
    for name, stream in rec.streams.items():
        _check_stream(name, stream, rec)
    recipe = backend.recipe()
    assert isinstance(recipe, Recipe) and recipe.layout == backend.name, (
        "recipe() returns a Recipe of the backend's layout"
    )
    for name in rec.streams:
        assert recipe.rates.of(name) is not None, f"the recipe states no rate for {name}"
    if detected:
        chosen = recognise(path)
        assert chosen is not None and chosen.name == backend.name, (
            f"--layout auto chooses {getattr(chosen, 'name', None)!r} for {path}, "
            f"not {backend.name!r} (is the backend installed, and its score high enough?)"
        )
    return rec


def _check_stream(name: str, stream: Any, rec: Recording) -> None:
    kind = STREAMS.get(name)
    assert kind is not None, f"stream {name!r} is not in the catalogue (collector.model.streams)"
    t, v = stream.t_ns, stream.values
    assert t.dtype == np.int64 and len(t) >= 2, f"{name}: int64 t_ns, two rows or more"
    assert np.all(np.diff(t) > 0), f"{name}: stamps strictly increasing"
    assert v.shape == (len(t), len(kind.columns)), f"{name}: values of shape (rows, columns)"
    assert np.all(np.isfinite(v)), f"{name}: finite values"
    if kind.kind is not Kind.VECTOR:
        q = v[:, 3:7] if name in POSES else v[:, :4]
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6), f"{name}: unit quaternions"
    info = rec.manifest.streams.get(name)
    assert info is not None, f"the manifest has no entry for {name}"
    assert info.rows == len(t), f"{name}: the manifest's rows are the stream's"
    dropped = sum(info.dropped.values())
    assert info.input_rows >= info.rows and info.input_rows >= dropped, (
        f"{name}: input_rows counts the file's rows (kept {info.rows}, dropped {dropped})"
    )
    assert info.start_ns == int(t[0]) and info.end_ns == int(t[-1]), f"{name}: manifest span"


def check_format(writer: Any, segment: CompiledSegment, folder: Path) -> list[Path]:
    """Assert that ``writer`` keeps the output-format contract for ``segment``, writing into the
    new folder ``folder`` beside the files every compiled folder holds (twice: the same bytes),
    and return the files it wrote."""
    folder = Path(folder)
    for attr in ("name", "description"):
        assert isinstance(getattr(writer, attr, None), str), f"writer.{attr} is not a str"
    declared = tuple(getattr(writer, "files", ()))
    assert declared, "writer.files names the files it writes"
    folder.mkdir(parents=True, exist_ok=False)
    common = _common_files(segment, folder)
    written = [Path(p) for p in writer.write(segment, folder)]
    assert written, "write() returns the files it wrote"
    on_disk = sorted(p for p in folder.rglob("*") if p.is_file() and p not in common)
    assert sorted(written) == on_disk, "write() returns exactly the files it put in the folder"
    names = {p.relative_to(folder).as_posix() for p in written}
    assert names <= set(declared), f"wrote {sorted(names - set(declared))}, not in writer.files"
    digest = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in written}
    again = folder.parent / f"{folder.name}-again"
    again.mkdir()
    _common_files(segment, again)
    for p in writer.write(segment, again):
        same = folder / Path(p).relative_to(again)
        assert hashlib.sha256(Path(p).read_bytes()).hexdigest() == digest[same], (
            f"{same.name}: the same segment written twice gives other bytes"
        )
    if callable(getattr(writer, "read", None)):  # a ReadableWriter reads its files back
        arrays = writer.read(folder)
        assert np.array_equal(np.asarray(arrays["t_ns"]), segment.t_ns), "read() gives the grid"
    return written


def _common_files(segment: CompiledSegment, folder: Path) -> set[Path]:
    """The files every compiled folder holds beside its formats' (written first, as the
    pipeline does): info.json, sync.json and manifest.json."""
    from collector.io.formats.ronin.info import write_info

    return {write_info(segment, folder), segment.sync.save(folder), segment.manifest.save(folder)}
