"""RoNIN's compiled-recording format: ``data.hdf5`` (:mod:`.hdf5`), ``info.json`` (:mod:`.info`)
and what RoNIN's loader computes from them (:mod:`.loader_view`)."""

from collector.streams import short_name

#: RoNIN ``synced/`` dataset name of each canonical stream (the catalogue's short name), in the
#: order they are written.
SYNCED_NAME: dict[str, str] = {
    name: short_name(name)
    for name in ("gyro_uncalib", "gyro", "acce", "game_rv", "rv", "linacce", "magnet", "gravity")
}
