"""Where a build reads and writes: a local folder, or any fsspec URL (``s3://``, ``gs://``,
``memory://``, ``file://``); and how such a URL is shown without the secrets it may carry.

A :class:`Store` is a folder on some file system, seen through the few operations a build needs
(list its folders, read a small file, list a folder's files with their sizes, remove, write a
file whole, copy a folder in or out). :class:`LocalStore` is the local file system, where the
build keeps placing folders by atomic rename (:mod:`collector.io.fsutil`). :class:`FsspecStore`
is any other fsspec file system. Object stores have no rename, so a folder is uploaded with its
completion marker last (:meth:`Store.put_folder`): until the marker is there, readers and resume
treat it as incomplete. Credentials and endpoints are the file system's own configuration
(``FSSPEC_S3_ENDPOINT_URL``, the AWS variables, ``~/.config/fsspec``); nothing here stores them.
"""

from __future__ import annotations

import functools
import os
import re
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path, PurePosixPath
from typing import Any, ParamSpec, TypeVar

from collector.core.errors import UsageError, described

P = ParamSpec("P")
R = TypeVar("R")

#: ``scheme://user:secret@host``: the user information of a URL.
_USERINFO = re.compile(r"\b([a-zA-Z][\w+.-]*://)[^/@\s]+@")
#: A query parameter whose name says it carries a secret (a presigned URL's signature, a token).
_SECRET_QUERY = re.compile(
    r"([?&][^=&\s]*(?:secret|token|signature|credential|password|key)[^=&\s]*=)[^&\s]*",
    re.IGNORECASE,
)
#: The protocols that name the local file system.
LOCAL_PROTOCOLS = frozenset({"file", "local"})


def redact(text: str) -> str:
    """``text`` with the user information and secret query values of every URL in it replaced
    by ``***``: what dataset.json, stamps, reports, logs and error lines may show."""
    return _SECRET_QUERY.sub(r"\1***", _USERINFO.sub(r"\1***@", str(text)))


def protocol_of(location: str | Path) -> str | None:
    """The URL scheme of ``location`` (``s3``, ``memory``, ...), ``None`` for a plain path."""
    text = str(location)
    scheme, sep, _ = text.partition("://")
    return scheme.lower() if sep and re.fullmatch(r"[a-zA-Z][\w+.-]*", scheme) else None


def is_remote(location: str | Path) -> bool:
    """Whether ``location`` is a URL of a file system other than the local one."""
    protocol = protocol_of(location)
    return protocol is not None and protocol not in LOCAL_PROTOCOLS


def local_path(location: str | Path) -> Path:
    """A plain path, or a ``file://`` URL, as a :class:`~pathlib.Path`."""
    text = str(location)
    if protocol_of(text) in LOCAL_PROTOCOLS:
        return Path(text.partition("://")[2])
    return Path(text)


class Store:
    """A folder on some file system; ``rel`` arguments are ``/``-separated, relative to it."""

    #: The folder as the user gave it, secrets redacted: what messages and files show.
    shown: str

    def dirs(self) -> list[str]:
        """The names of the folders directly inside (none when the folder does not exist)."""
        raise NotImplementedError

    def read_text(self, rel: str) -> str:
        """A file's text; :class:`OSError` (``FileNotFoundError``) when it cannot be read."""
        raise NotImplementedError

    def sizes(self, rel: str) -> dict[str, int]:
        """Every file under folder ``rel`` (any depth), by path relative to it, with its size."""
        raise NotImplementedError

    def exists(self, rel: str) -> bool:
        raise NotImplementedError

    def remove(self, rel: str) -> None:
        """Remove a file or a folder tree; nothing there is not an error."""
        raise NotImplementedError

    def write_text(self, rel: str, text: str) -> None:
        """Write a whole file so that a reader sees the old content or the new, never a part."""
        raise NotImplementedError

    def put_folder(self, local: Path, rel: str, *, first: Sequence[str], last: str) -> None:
        """Copy the local folder ``local`` to ``rel``: the files named ``first`` before the
        others, ``last`` (the completion marker) after every other file is complete."""
        raise NotImplementedError

    def get(self, rel: str, local: Path) -> None:
        """Copy the file or folder tree ``rel`` to the local path ``local``."""
        raise NotImplementedError

    def url(self, rel: str = "") -> str:
        """The location of ``rel`` as the user would write it (with any secrets of the URL)."""
        raise NotImplementedError


class LocalStore(Store):
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.shown = str(self.root)

    def _at(self, rel: str) -> Path:
        return self.root / rel if rel else self.root

    def dirs(self) -> list[str]:
        try:
            return [p.name for p in self.root.iterdir() if p.is_dir()]
        except FileNotFoundError:
            return []

    def read_text(self, rel: str) -> str:
        return self._at(rel).read_text()

    def sizes(self, rel: str) -> dict[str, int]:
        folder = self._at(rel)
        return {
            p.relative_to(folder).as_posix(): p.stat().st_size
            for p in sorted(folder.rglob("*"))
            if p.is_file()
        }

    def exists(self, rel: str) -> bool:
        return os.path.lexists(self._at(rel))

    def remove(self, rel: str) -> None:
        path = self._at(rel)
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)

    def write_text(self, rel: str, text: str) -> None:
        from collector.core.files import write_text_atomic

        write_text_atomic(self._at(rel), text)

    def put_folder(self, local: Path, rel: str, *, first: Sequence[str], last: str) -> None:
        shutil.copytree(local, self._at(rel), dirs_exist_ok=True)

    def get(self, rel: str, local: Path) -> None:
        src = self._at(rel)
        if src.is_dir():
            shutil.copytree(src, local)
        else:
            shutil.copy2(src, local)

    def url(self, rel: str = "") -> str:
        return str(self._at(rel))


def _as_os_errors(method: Callable[P, R]) -> Callable[P, R]:
    """A file system's own exceptions (botocore's connection errors, a gcsfs HTTP error) as the
    :class:`OSError` every caller handles, naming the store and without secrets."""

    @functools.wraps(method)
    def translated(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return method(*args, **kwargs)
        except OSError:
            raise
        except Exception as exc:
            store = args[0]
            assert isinstance(store, FsspecStore)
            problem = redact(described(exc))
            # (no errno: an EIO would be taken for the local disk's input/output error)
            raise OSError(f"{store.shown} cannot be reached or read ({problem})") from None

    return translated


class FsspecStore(Store):
    def __init__(self, fs: Any, root: str, url: str) -> None:
        self.fs = fs
        self.root = root.rstrip("/")
        self._url = url.rstrip("/")
        self.shown = redact(self._url)

    def _at(self, rel: str) -> str:
        return f"{self.root}/{rel}" if rel else self.root

    @_as_os_errors
    def dirs(self) -> list[str]:
        self.fs.invalidate_cache(self.root)
        try:
            listed = self.fs.ls(self.root, detail=True)
        except FileNotFoundError:
            return []
        return sorted(PurePosixPath(i["name"]).name for i in listed if i.get("type") == "directory")

    @_as_os_errors
    def read_text(self, rel: str) -> str:
        try:
            return bytes(self.fs.cat_file(self._at(rel))).decode()
        except (UnicodeDecodeError, ValueError) as exc:
            raise OSError(f"{self.url(rel)}: {exc}") from None

    @_as_os_errors
    def sizes(self, rel: str) -> dict[str, int]:
        folder = self._at(rel)
        self.fs.invalidate_cache(folder)
        found = self.fs.find(folder, detail=True)
        return {
            PurePosixPath(name).relative_to(folder).as_posix(): int(info.get("size") or 0)
            for name, info in sorted(found.items())
            if info.get("type") != "directory"
        }

    @_as_os_errors
    def exists(self, rel: str) -> bool:
        path = self._at(rel)
        self.fs.invalidate_cache(path)
        return bool(self.fs.exists(path))

    @_as_os_errors
    def remove(self, rel: str) -> None:
        if self.exists(rel):
            self.fs.rm(self._at(rel), recursive=True)
            self.fs.invalidate_cache(self._at(rel))

    @_as_os_errors
    def write_text(self, rel: str, text: str) -> None:
        self.fs.pipe_file(self._at(rel), text.encode())  # one PUT: whole or absent

    @_as_os_errors
    def put_folder(self, local: Path, rel: str, *, first: Sequence[str], last: str) -> None:
        names = sorted(p.relative_to(local).as_posix() for p in local.rglob("*") if p.is_file())
        rest = [n for n in names if n not in first and n != last]
        # in three steps, each a batch that the file system may transfer in parallel
        for batch in ([n for n in first if n in names], rest, [last] if last in names else []):
            if batch:
                self.fs.put(
                    [str(local / n) for n in batch], [self._at(f"{rel}/{n}") for n in batch]
                )
        self.fs.invalidate_cache(self._at(rel))

    @_as_os_errors
    def is_folder(self, rel: str) -> bool:
        return bool(self.fs.isdir(self._at(rel)))

    @_as_os_errors
    def get(self, rel: str, local: Path) -> None:
        src = self._at(rel)
        if not self.fs.isdir(src):
            self.fs.get_file(src, str(local))
            return
        names = list(self.sizes(rel))
        for parent in {(local / n).parent for n in names} | {local}:
            parent.mkdir(parents=True, exist_ok=True)
        self.get_files([f"{rel}/{n}" for n in names], [local / n for n in names])

    @_as_os_errors
    def get_files(self, rels: Sequence[str], local: Sequence[Path]) -> None:
        """Copy the files ``rels`` to the local paths ``local`` (their folders exist), in one
        batch, which the file system may transfer in parallel."""
        if rels:
            self.fs.get([self._at(r) for r in rels], [str(p) for p in local])

    def url(self, rel: str = "") -> str:
        return f"{self._url}/{rel}" if rel else self._url


def open_store(location: str | Path, *, flag: str) -> Store:
    """The :class:`Store` of a path or URL; a URL whose file system is not installed, or that
    fsspec cannot open, is a one-line :class:`UsageError` naming ``flag``."""
    if not is_remote(location):
        return LocalStore(local_path(location))
    text = str(location)
    protocol = protocol_of(text)
    try:
        import fsspec
    except ImportError:
        raise UsageError(
            f"{flag} {redact(text)}: URLs need fsspec, which is not installed",
            hint="pip install 'collector[cloud]'",
        ) from None
    try:
        fs, path = fsspec.core.url_to_fs(text)
    except ImportError as exc:
        raise UsageError(
            f"{flag} {redact(text)}: the {protocol}:// file system is not installed ({exc})",
            hint="pip install 'collector[cloud]' for s3://; other protocols need their own "
            "fsspec package (gcsfs for gs://)",
        ) from None
    except (ValueError, OSError) as exc:
        raise UsageError(
            f"{flag} {redact(text)}: cannot open it ({redact(str(exc))})",
            hint=f"check {flag} and the file system's configuration",
        ) from None
    return FsspecStore(fs, path, text)


def contains(outer: Store, inner: Store) -> bool:
    """Whether ``inner`` is ``outer`` or inside it (same file system)."""
    if isinstance(outer, LocalStore) and isinstance(inner, LocalStore):
        a, b = outer.root.resolve(), inner.root.resolve()
        return a == b or a in b.parents
    if isinstance(outer, FsspecStore) and isinstance(inner, FsspecStore):
        if type(outer.fs) is not type(inner.fs):
            return False
        outer_root, inner_root = outer.root.rstrip("/"), inner.root.rstrip("/")
        return inner_root == outer_root or inner_root.startswith(outer_root + "/")
    return False
