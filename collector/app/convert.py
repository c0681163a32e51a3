"""``collector convert``: an already compiled RoNIN-layout dataset in, any registered format out.

The source is one compiled folder (``data.hdf5`` + ``info.json``) or a dataset folder of them,
written by ``collector build`` / ``run`` or by RoNIN's own tools; it is read by the compiled
input backend (:mod:`collector.io.inputs.ronin_dataset`) and handed to the writers as it is, with
no sync, resampling or calibration redone: converting what ``collector build`` wrote gives the
same arrays as building those formats from the raw dumps. Each output folder also holds
``info.json`` (RoNIN's, from the neutral metadata) and, when the source had them, ``sync.json``
and ``manifest.json``; ``convert.json`` at the top records the source, the formats and, per
folder, every absent key or file with what it means for the output. The split lists of a
source dataset (``list_*.txt``) are carried over, in TLIO's names too when ``tlio`` is written.
A folder that fails a check of ``collector validate`` is refused (exit code 1) unless
validation is turned off. The output is written atomically and is never, inside, or holding the
source.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field

from collector import __version__
from collector.core.errors import CheckFailedError, RecordingError
from collector.core.files import check_path
from collector.io.fsutil import atomic_dir, check_not_input, check_output, shown
from collector.model.diagnostics import SYNC_NAME
from collector.model.manifest import MANIFEST_NAME, JsonFile

if TYPE_CHECKING:
    from collector.model.compiled import CompiledSegment

CONVERT_JSON = "convert.json"


class ConvertedFolder(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(description="Output folder (the source folder's name)")
    source: str = Field(description="Absolute path of the source compiled folder")
    written_by: Literal["collector", "other"] = Field(
        description="collector: info.json of format collector-compiled; other: RoNIN's own"
    )
    absent: dict[str, str] = Field(
        description="Key of info.json (or file) the source lacked -> what it means here"
    )
    files: list[str] = Field(description="Files written into the folder")


class ConvertIndex(JsonFile):
    """``convert.json``: what was converted from where, and what the sources did not say."""

    model_config = ConfigDict(extra="forbid")
    FILE_NAME: ClassVar[str] = CONVERT_JSON

    format: Literal["collector-convert"] = "collector-convert"
    tool_version: str
    source: str
    formats: list[str]
    folders: list[ConvertedFolder]


@dataclass(frozen=True)
class ConvertResult:
    out: Path
    index: ConvertIndex

    def summary(self) -> str:
        n = len(self.index.folders)
        lines = [
            f"converted {n} folder{'' if n == 1 else 's'} of {self.index.source} -> {self.out} "
            f"({', '.join(self.index.formats)})"
        ]
        for f in self.index.folders:
            if f.absent:
                lines.append(f"note: {f.name}: without {', '.join(f.absent)} (see {CONVERT_JSON})")
        return "\n".join(lines)


def is_converted(folder: Path) -> bool:
    """Whether ``folder`` is an earlier output of ``collector convert`` (``--force`` may go)."""
    try:
        return ConvertIndex.load(folder).format == "collector-convert"
    except (OSError, ValueError):
        return False


def compiled_folders(src: Path) -> list[Path]:
    """``src`` itself when it is a compiled folder, else its compiled subfolders, sorted."""
    from collector.io.inputs.base import compiled_inputs, recognise

    backends = list(compiled_inputs().values())

    def is_compiled_folder(path: Path) -> bool:
        return recognise(path, backends) is not None

    src = Path(src)
    if not src.exists():
        raise RecordingError("no such folder", path=src, expected="a RoNIN compiled dataset")
    if not src.is_dir():
        raise RecordingError(
            "not a folder", path=src, expected="a RoNIN compiled recording or dataset folder"
        )
    if is_compiled_folder(src):
        return [src]
    try:
        found = sorted(p for p in src.iterdir() if p.is_dir() and is_compiled_folder(p))
    except OSError as exc:
        raise RecordingError(f"cannot be read ({exc.strerror or exc})", path=src) from None
    if not found:
        raise RecordingError(
            "not a RoNIN dataset: no data.hdf5 + info.json here or in its subfolders",
            path=src,
            expected="a compiled folder (data.hdf5 + info.json) or a folder of them",
            hint="point SRC at the output of 'collector build' or a RoNIN dataset; raw dumps "
            "go through 'collector run' or 'collector build'",
        )
    return found


def convert(
    src: Path,
    out: Path,
    formats: Sequence[str],
    *,
    force: bool = False,
    validation: bool = True,
) -> ConvertResult:
    """Write ``formats`` for every compiled folder of ``src`` into ``out`` (see the module);
    with ``validation``, a folder that fails a check of ``collector validate`` is refused."""
    from collector.app.options import JobOptions
    from collector.io.formats.base import get_writer
    from collector.io.formats.ronin.info import write_info
    from collector.io.inputs.base import compiled_inputs, recognise

    names = JobOptions(formats=tuple(formats)).formats  # any registered writer; else exit 2
    writers = [get_writer(n) for n in names]
    src, out = Path(src), Path(out)
    check_path(src, "SRC")
    check_path(out, "-o")
    folders = compiled_folders(src)
    check_not_input(src, replaced=[out])
    check_output(out, force=force, ours=is_converted)
    backends = list(compiled_inputs().values())
    done: list[ConvertedFolder] = []
    with atomic_dir(out, force=force, ours=is_converted) as tmp:
        for folder in folders:
            converted = recognise(folder, backends).read(folder)
            seg = converted.segment
            if validation:
                _refuse_failing(folder, seg)
            target = tmp / folder.name
            target.mkdir()
            written: list[Path] = []
            for writer in writers:  # a writer's refusal (tlio without poses) is one line
                written += writer.write(seg, target)
            written.append(write_info(seg, target))
            for name in (SYNC_NAME, MANIFEST_NAME):
                if (folder / name).is_file() and name not in converted.absent:
                    written.append(Path(shutil.copy2(folder / name, target / name)))
            done.append(
                ConvertedFolder(
                    name=folder.name,
                    source=shown(folder.resolve()),
                    written_by="collector" if converted.ours else "other",
                    absent=converted.absent,
                    files=sorted(p.relative_to(target).as_posix() for p in written),
                )
            )
        if folders != [src]:
            _carry_lists(src, tmp, {f.name for f in done}, tlio="tlio" in names)
        index = ConvertIndex(
            tool_version=__version__,
            source=shown(src.resolve()),
            formats=list(names),
            folders=done,
        )
        index.save(tmp)
    return ConvertResult(out, index)


def _refuse_failing(folder: Path, seg: CompiledSegment) -> None:
    """Refuse ``folder`` when a check of ``collector validate`` fails it: converted as it is,
    data that fail (an accelerometer of zeros, a world frame off its gravity) would reach
    training code in the new format with nothing to say so. ``compiled_contract`` is not
    among them: it judges the folder as RoNIN's loader would read it, where convert reads a
    key that is absent as absent and says so in convert.json (the reader refuses a malformed
    one). ``seg``: the folder as read, which the checks judge instead of reading it again."""
    from collector.app.validate import evaluate

    checks = evaluate(folder, "compiled", written=seg).checks
    failed = [c for c in checks if c.status == "fail" and c.id != "compiled_contract"]
    if not failed:
        return
    others = ", ".join(c.label for c in failed[1:])
    more = f" (and {len(failed) - 1} more: {others})" if others else ""
    raise CheckFailedError(
        f"fails the check {failed[0].label}: {failed[0].message}{more}",
        path=folder,
        hint=f"'collector validate {shown(folder)}' reports every check; --no-validate converts "
        "it as it is",
    )


def _carry_lists(src: Path, out: Path, converted: set[str], *, tlio: bool) -> None:
    """The source dataset's split lists, restricted to the converted folders (RoNIN's list
    format: ``name[,type]``, ``#`` comments), also under TLIO's names when tlio is written."""
    from collector.app.build import LIST_FILES, TLIO_LIST_FILES

    for split, file in LIST_FILES.items():
        path = src / file
        if not path.is_file():
            continue
        kept = []
        for line in path.read_text(encoding="utf-8-sig").splitlines():
            name = line.strip().partition(",")[0].strip()
            if name and not name.startswith("#") and name in converted:
                kept.append(line.strip())
        text = "".join(f"{line}\n" for line in kept)
        (out / file).write_text(text)
        if tlio:
            names = [line.partition(",")[0].strip() for line in kept]
            (out / TLIO_LIST_FILES[split]).write_text("".join(f"{n}\n" for n in names))
