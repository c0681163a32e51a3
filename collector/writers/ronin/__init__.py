"""RoNIN's compiled-recording format: ``data.hdf5`` (:mod:`.hdf5`), ``info.json`` (:mod:`.info`)
and what RoNIN's loader computes from them (:mod:`.loader_view`)."""

#: RoNIN ``synced/`` dataset name of each canonical stream, in the order they are written.
SYNCED_NAME: dict[str, str] = {
    "gyro_uncalib": "gyro_uncalib",
    "gyro": "gyro",
    "acce": "acce",
    "game_rv": "game_rv",
    "rv": "rv",
    "linacce": "linacce",
    "magnet": "magnet",
    "gravity": "grav",
}
