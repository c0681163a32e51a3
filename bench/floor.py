"""The I/O floor of ``collector run``: parse the dump's text files and write outputs of the same
shapes, with nothing of the product's code (only numpy, pyarrow and h5py).

It reads every ``*.txt`` of the dump with pyarrow's CSV reader after a cheap byte-level filter
(lines whose field count is not the file's widest are dropped, as are ``#`` lines), lays a 200 Hz
grid over the IMU span, fills each output column with ``np.interp`` of a parsed column (values of
the real magnitude, so the encoders see realistic numbers), and writes the same files as a
compiled recording: ``data.hdf5`` with the same datasets (contiguous float64), ``data.parquet``
with the same 40 columns (zstd level 1, no dictionary) and ``processed/data.csv`` with the same
28 columns (rounded to 9 decimals, pyarrow's CSV writer). Files are parsed two at a time and the
three formats written side by side, as the product does. No clock model, calibration, frames,
checks or report: what remains is the cost any tool pays to read these bytes and write those.

Run: python bench/floor.py DUMP OUT_FOLDER
"""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

GRID_HZ = 200
#: Output group -> (source file, first value column, width).
SOURCES = {
    "gyro_uncalib": ("gyro", 0, 3),
    "gyro": ("gyro", 0, 3),
    "acce": ("acce", 0, 3),
    "game_rv": ("orientation", 0, 4),
    "linacce": ("linacce", 0, 3),
    "magnet": ("magnet", 0, 3),
    "grav": ("gravity", 0, 3),
    "pos": ("android_sensor_pose", 0, 3),
    "ori": ("android_sensor_pose", 3, 4),
    "world_ori": ("orientation", 0, 4),
    "world_gyro": ("gyro", 0, 3),
    "world_acce": ("acce", 0, 3),
}
HDF5 = {
    "synced/gyro_uncalib": "gyro_uncalib",
    "synced/gyro": "gyro",
    "synced/acce": "acce",
    "synced/game_rv": "game_rv",
    "synced/linacce": "linacce",
    "synced/magnet": "magnet",
    "synced/grav": "grav",
    "pose/tango_pos": "pos",
    "pose/tango_ori": "ori",
    "pose/ekf_ori": "game_rv",
}
PARQUET = [g for g in SOURCES]  # after t_ns: 39 float columns
CSV = ["gyro", "acce", "linacce", "grav", "magnet", "pos", "ori", "game_rv"]  # 26 + index, time
AXES = {3: "xyz", 4: "wxyz"}


def parse(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps (int64) and values (float64 columns) of the rows of the file's widest width."""
    data = path.read_bytes()
    head = [ln for ln in data[:20000].split(b"\n")[1:-1] if ln and not ln.startswith(b"#")]
    widths = {ln.count(b" ") for ln in head}
    width = max(widths)
    if len(widths) > 1:  # junk rows interleaved: keep the lines of the widest width
        raw = np.frombuffer(data, np.uint8)
        ends = np.flatnonzero(raw == 10)
        starts = np.r_[0, ends[:-1] + 1]
        spaces = np.diff(np.r_[0, np.searchsorted(np.flatnonzero(raw == 32), ends)])
        keep = (spaces == width) & (raw[starts] != ord("#"))
        data = raw[np.repeat(keep, ends - starts + 1)].tobytes()
    names = ["t", *(f"v{i}" for i in range(width))]
    table = pacsv.read_csv(
        pa.py_buffer(data),
        read_options=pacsv.ReadOptions(column_names=names, skip_rows=int(data[:1] == b"#")),
        parse_options=pacsv.ParseOptions(delimiter=" "),
        convert_options=pacsv.ConvertOptions(
            column_types={"t": pa.int64(), **{n: pa.float64() for n in names[1:]}}
        ),
    )
    t = table.column("t").to_numpy()
    return t, np.column_stack([table.column(n).to_numpy() for n in names[1:]])


def columns(parsed: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, dict]:
    """The grid and every output group's columns, interpolated from the parsed files."""
    t0 = max(parsed["acce"][0][0], parsed["gyro"][0][0])
    t1 = min(parsed["acce"][0][-1], parsed["gyro"][0][-1])
    step = 1_000_000_000 // GRID_HZ
    grid = np.arange(-(-t0 // step) * step, t1, step, dtype=np.int64)
    groups = {}
    for group, (name, first, width) in SOURCES.items():
        t, v = parsed[name]
        x, tx = (grid - grid[0]).astype(np.float64), (t - grid[0]).astype(np.float64)
        groups[group] = [np.interp(x, tx, v[:, first + i]) for i in range(width)]
    return grid, groups


def write_hdf5(path: Path, grid: np.ndarray, groups: dict) -> None:
    with h5py.File(path, "w") as f:
        f["synced/time"] = (grid - grid[0]).astype(np.float64) / 1e9
        for key, group in HDF5.items():
            f[key] = np.column_stack(groups[group])
        f["synced/gravity"] = f["synced/grav"]


def write_parquet(path: Path, grid: np.ndarray, groups: dict) -> None:
    names, arrays = ["t_ns"], [pa.array(grid)]
    for group in PARQUET:
        for axis, col in zip(AXES[len(groups[group])], groups[group], strict=True):
            names.append(f"{group}_{axis}")
            arrays.append(pa.array(col))
    pq.write_table(
        pa.table(arrays, names=names), path, compression="zstd", compression_level=1,
        use_dictionary=False,
    )  # fmt: skip


def write_csv(path: Path, grid: np.ndarray, groups: dict) -> None:
    names, arrays = ["index", "time"], [pa.array(np.arange(len(grid))), pa.array(grid)]
    for group in CSV:
        for axis, col in zip(AXES[len(groups[group])], groups[group], strict=True):
            names.append(f"{group}_{axis}")
            arrays.append(pa.array(np.round(col, 9)))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        fh.write((",".join(["", *names[1:]]) + "\n").encode())
        pacsv.write_csv(
            pa.table(arrays, names=names), fh,
            pacsv.WriteOptions(include_header=False, quoting_style="none"),
        )  # fmt: skip


def floor(dump: Path, out: Path) -> int:
    """Parse ``dump`` and write the three formats into ``out``; the number of grid rows."""
    files = sorted(p for p in dump.glob("*.txt") if p.stat().st_size)
    with ThreadPoolExecutor(max_workers=2) as pool:
        parsed = dict(zip((p.stem for p in files), pool.map(parse, files), strict=True))
    grid, groups = columns(parsed)
    del parsed
    out.mkdir(parents=True, exist_ok=True)
    writers = [
        (write_hdf5, out / "data.hdf5"),
        (write_parquet, out / "data.parquet"),
        (write_csv, out / "processed" / "data.csv"),
    ]
    with ThreadPoolExecutor(max_workers=3) as pool:
        jobs = [pool.submit(write, path, grid, groups) for write, path in writers]
    for job in jobs:
        job.result()
    return len(grid)


if __name__ == "__main__":
    print(floor(Path(sys.argv[1]), Path(sys.argv[2])), "rows")
