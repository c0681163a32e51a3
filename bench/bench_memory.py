"""Benchmark: peak RSS of ``collector run`` against the length of the recording.

Runs ``collector run`` (validation and report included), ``collector run --no-validate`` and the
parse alone (``collector.app.ingest.read_dump`` in a process of its own, with ``run``'s allocator
settings) on simulated walks of each length (500 Hz IMU, generated once under bench/_work) and
prints the peak RSS of each process (``os.wait4``) with the growth per minute of recording
between consecutive lengths. Goal (issue 13): at most 6 MB per minute between 60 and 120
minutes, and no super-linear growth up to 3 hours. Dumps longer than 60 minutes are deleted
afterwards unless ``--keep`` (the 180-minute one is about 1 GB of text).

Run: python bench/bench_memory.py [--minutes 5,60,120,180] [--keep]
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_run import timed_process
from common import WORK, ensure_dump

GOAL_MB_PER_MIN = 6.0
PARSE_ALONE = (
    "import sys\n"
    "from collector.app.ingest import read_dump\n"
    "from collector.app.pipeline import _map_large_allocations\n"
    "_map_large_allocations()\n"
    "read_dump(sys.argv[1])\n"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", default="5,60,120,180")
    parser.add_argument("--keep", action="store_true", help="keep the long dumps")
    args = parser.parse_args()
    lengths = sorted(float(m) for m in args.minutes.split(","))
    out = WORK / "bench_memory"
    cli = [sys.executable, "-m", "collector.cli", "run"]
    rows = []
    for minutes in lengths:
        dump = ensure_dump(minutes)
        peaks = []
        for extra in ([], ["--no-validate"]):
            seconds, _, peak = timed_process([*cli, str(dump), "-o", str(out), "--force", *extra])
            peaks.append((seconds, peak))
        seconds, _, peak = timed_process([sys.executable, "-c", PARSE_ALONE, str(dump)])
        peaks.append((seconds, peak))
        shutil.rmtree(out, ignore_errors=True)
        if minutes > 60 and not args.keep:
            shutil.rmtree(dump)
        rows.append((minutes, peaks))
    print(
        f"  {'minutes':>7} {'run':>16} {'MB/min':>7} {'run --no-validate':>18} {'MB/min':>7} "
        f"{'parse alone':>16} {'MB/min':>7}"
    )
    previous = None
    for minutes, peaks in rows:
        cells = []
        for k, (seconds, peak) in enumerate(peaks):
            slope = ""
            if previous is not None:
                slope = f"{(peak - previous[1][k][1]) / (minutes - previous[0]):.1f}"
            cells.append(f"{peak:7.0f} MB {seconds:5.1f} s {slope:>7}")
        print(f"  {minutes:7g} " + " ".join(cells))
        previous = (minutes, peaks)


if __name__ == "__main__":
    main()
