"""RoNIN's compiled-recording format: ``data.hdf5`` (:mod:`.hdf5`), ``info.json`` (:mod:`.info`)
and what RoNIN's loader computes from them (:mod:`.loader_view`)."""

from collections.abc import Iterable

from collector.model.streams import short_name

#: RoNIN ``synced/`` dataset name of each canonical stream (the catalogue's short name), in the
#: file order: the order ``data.hdf5``'s datasets, ``info.json``'s ``synced_streams`` and
#: ``data.parquet``'s column groups are written in (part of their bytes), whatever the order of
#: the compiled segment's streams (the catalogue's).
SYNCED_NAME: dict[str, str] = {
    name: short_name(name)
    for name in ("gyro_uncalib", "gyro", "acce", "game_rv", "rv", "linacce", "magnet", "gravity")
}


def in_file_order(streams: Iterable[str]) -> list[str]:
    """The streams of ``streams`` that RoNIN's files hold, in :data:`SYNCED_NAME`'s order."""
    present = set(streams)
    return [name for name in SYNCED_NAME if name in present]
