"""The input-backend protocol and the registry of input layouts (``--layout``, detection).

An input backend recognises one kind of recording on disk and reads it into a
:class:`~collector.model.recording.Recording` (streams plus manifest). A recording may be a
folder of files, a tree (EuRoC's ``mav0/``) or a single file (a PX4 ULog): a backend is handed
the path and decides. The registry holds the built-in backends and every entry point of the group
:data:`ENTRY_POINT_GROUP` of the installed distributions, so a third-party package adds a
recorder with one line of its ``pyproject.toml``::

    [project.entry-points."collector.inputs"]
    arkit = "my_package.arkit:ArkitBackend"

Compiled inputs (``collector convert``: a folder already on its grid, RoNIN's ``data.hdf5`` +
``info.json``) are a second registry of the same shape, :data:`COMPILED_BUILTIN` plus the group
:data:`COMPILED_ENTRY_POINT_GROUP`, whose backends :meth:`CompiledInput.read` a
:class:`~collector.io.inputs.ronin_dataset.ReadBack` instead of opening a raw recording.

Detection (``--layout auto``) asks every backend how well it recognises the path
(:meth:`InputBackend.can_open`, 0 = not at all) and takes the highest score; equal scores go to
the earlier one (built-ins first).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from collector.core.errors import IngestError
from collector.io.registry import Registry

if TYPE_CHECKING:
    from collector.io.inputs.ronin_dataset import ReadBack
    from collector.model.recipe import Recipe
    from collector.model.recording import Recording

ENTRY_POINT_GROUP = "collector.inputs"
#: The built-in backends, as ``module:class`` like an entry point's value.
BUILTIN: dict[str, str] = {
    "ios-coremotion": "collector.io.inputs.ios:IosCoreMotion",
    "ios-logger": "collector.io.inputs.ios:IosLogger",
    "arcore-android": "collector.io.inputs.android:ArcoreAndroid",
    "tango": "collector.io.inputs.android:Tango",
    "ronin-android": "collector.io.inputs.android:RoninAndroid",
}
COMPILED_ENTRY_POINT_GROUP = "collector.compiled_inputs"
COMPILED_BUILTIN: dict[str, str] = {
    "ronin-dataset": "collector.io.inputs.ronin_dataset:RoninDataset",
}


class InputBackend(Protocol):
    """Reads one kind of raw recording (a folder, a tree or a single file)."""

    name: ClassVar[str]  # what --layout takes, recorded as the manifest's layout
    description: ClassVar[str]  # one line, shown by --help
    #: Optional: the up axis of the pose world, "y" or "z" (ARCore, ARKit: "y"); without it
    #: the checks take the axis along which a walk's positions vary least. Which frame a pose
    #: is of is its stream's name: ``pose_sensor`` the IMU's own, ``pose`` a camera's (whose
    #: rotation to the IMU is estimated).
    pose_world_up: ClassVar[str | None]

    def can_open(self, path: Path) -> float:
        """0 when ``path`` is not this kind of recording, else how specifically it is (0-1].

        Never raises: an unreadable path is 0. A recording that is recognisably this
        recorder's but cannot be used (its ground truth deleted) still scores, so that
        :meth:`open` refuses it with the reason instead of another backend taking it.
        """
        ...

    def inputs(self, path: Path) -> list[Path]:
        """Every file :meth:`open` reads, subfolders included (the build fingerprint)."""
        ...

    def open(self, path: Path) -> Recording:
        """Parse the recording; bad input raises :class:`~collector.core.errors.IngestError`."""
        ...

    def recipe(self) -> Recipe:
        """The pipeline recipe of this layout (nominal rates, grid, gap and check thresholds)."""
        ...


class CompiledInput(Protocol):
    """Reads one compiled folder (already on its grid) for ``collector convert``."""

    name: ClassVar[str]
    description: ClassVar[str]

    def can_open(self, path: Path) -> float: ...

    def inputs(self, path: Path) -> list[Path]: ...

    def read(self, path: Path) -> ReadBack:
        """The compiled segment, and every key or file the folder lacked with its meaning."""
        ...


#: The raw input backends (``--layout``) and the compiled inputs (``collector convert``).
RAW = Registry[InputBackend](
    ENTRY_POINT_GROUP, BUILTIN, "input backend",
    ("name", "description", "can_open", "inputs", "open", "recipe"), lambda cls: cls(),
)  # fmt: skip
COMPILED = Registry[CompiledInput](
    COMPILED_ENTRY_POINT_GROUP, COMPILED_BUILTIN, "compiled input",
    ("name", "description", "can_open", "inputs", "read"), lambda cls: cls(),
)  # fmt: skip


def compiled_inputs() -> dict[str, CompiledInput]:
    """Name -> compiled-input backend (``collector convert``), built-ins first."""
    return COMPILED.all()


def names() -> list[str]:
    """The registered layout names, built-ins first (nothing is imported)."""
    return RAW.names()


def registered() -> dict[str, InputBackend]:
    """Name -> backend: the built-ins first, in their order, then the plugins."""
    return RAW.all()


def find_backend(name: str) -> InputBackend | None:
    """The backend registered as ``name``, or ``None`` (only that one is imported)."""
    return RAW.find(name)


def get_backend(name: str, path: Path | None = None) -> InputBackend:
    backend = find_backend(name)
    if backend is None:
        raise IngestError(
            f"unknown layout {name!r}",
            path=path,
            expected="one of " + ", ".join(["auto", *names()]),
            hint="pass a registered name to --layout",
        )
    return backend


def recording_name(path: Path) -> str:
    """The name of the recording at ``path``: a folder's name, a single file's stem."""
    resolved = Path(path).resolve()
    return resolved.stem if resolved.is_file() else resolved.name


def recognise(path: Path, backends: Iterable[Any] | None = None) -> Any:
    """The backend (of ``backends``, default the raw ones) that recognises ``path`` best, or
    ``None``."""
    best: tuple[float, Any] = (0.0, None)
    for backend in registered().values() if backends is None else backends:
        try:
            score = float(backend.can_open(path))
        except OSError:
            score = 0.0
        if score > best[0]:
            best = (score, backend)
    return best[1]


def detect(path: Path) -> InputBackend:
    """The backend of ``path`` (``--layout auto``); none recognising it is a one-line error."""
    backend = recognise(path)
    if backend is not None:
        return backend
    known = registered()
    if Path(path).is_file():
        raise IngestError(
            "not a folder, and no registered input layout reads a single file like it",
            path=path,
            expected="a raw dump folder, or a file of a layout in " + ", ".join(known),
            hint="pass the dump's folder",
        )
    try:
        listed = sorted(p.name for p in Path(path).iterdir()) if Path(path).is_dir() else []
    except OSError:
        listed = []
    shown = ", ".join(listed[:8]) or "no files"
    raise IngestError(
        f"no known recorder layout recognises this ({shown})",
        path=path,
        expected="a raw dump of one of the registered layouts " + ", ".join(known),
        hint="check the path, or force one with --layout " + "|".join(known),
    )


def looks_like_dump(path: Path, backends: Iterable[InputBackend] | None = None) -> bool:
    """Whether ``path`` is a raw recording of any registered layout (never written to)."""
    return recognise(path, backends) is not None


def default_recipe(layout: str) -> Recipe:
    """The recipe of ``layout``: shipped with collector, or given by a plug-in input backend;
    a layout without one is an error, never a default."""
    from importlib import resources

    from collector.model.recipe import RECIPES_PACKAGE, packaged_recipe

    if (resources.files(RECIPES_PACKAGE) / f"{layout}.toml").is_file():
        return packaged_recipe(layout)
    backend = find_backend(layout)
    if backend is not None:
        return backend.recipe()
    return packaged_recipe(layout)
