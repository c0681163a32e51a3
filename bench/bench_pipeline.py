"""Benchmark: ingest + resample with all three writers on a 60-minute ARCore dump.

Goal (issue 3): ``collector run`` (in-memory ingest, sync, resample, RoNIN HDF5 + Parquet +
IMUNet CSV, no plots) within 3x the bare pyarrow parse of the dump's files, peak RSS under 1.2 GB.
Also shown, for the breakdown: ``collector ingest`` to disk followed by ``collector resample``.
Each figure is the best of ``--repeat`` runs, each in a fresh interpreter (imports excluded).

Run: python bench/bench_pipeline.py [--minutes 60] [--repeat 3]
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import WORK, best_of, dump_megabytes, ensure_dump, report, text_files, timed

#: Goals from the issue.
MAX_RATIO = 3.0
MAX_PEAK_RSS_MB = 1200.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    dump = ensure_dump(args.minutes)
    files = [str(p) for p in text_files(dump)]
    dataset = WORK / "dataset"
    recording = WORK / "ingested_for_resample"
    base = best_of(
        args.repeat,
        "from pathlib import Path\nfrom common import bare_parse\n"
        + timed(f"bare_parse([Path(p) for p in {files!r}])"),
    )
    run = best_of(
        args.repeat,
        "from pathlib import Path\nfrom collector.pipeline import run_pipeline\n"
        + timed(f"run_pipeline(Path({str(dump)!r}), Path({str(dataset)!r}), force=True)"),
    )
    two_step = best_of(
        args.repeat,
        "from pathlib import Path\nfrom collector.ingest import ingest\n"
        "from collector.pipeline import resample_recording\n"
        + timed(
            f"ingest(Path({str(dump)!r}), Path({str(recording)!r}), force=True)\n"
            f"resample_recording(Path({str(recording)!r}), Path({str(dataset)!r}), force=True)"
        ),
    )
    print(f"dump: {dump} ({dump_megabytes(dump):.0f} MB of text in {len(files)} files)")
    report(
        f"pipeline benchmark (best of {args.repeat})",
        [
            ("bare pyarrow parse", base, base["seconds"]),
            ("collector run (all writers)", run, base["seconds"]),
            ("ingest to disk + resample", two_step, base["seconds"]),
        ],
    )
    ratio = run["seconds"] / base["seconds"]
    ok = ratio <= MAX_RATIO and run["peak_rss_mb"] <= MAX_PEAK_RSS_MB
    print(
        f"goal: collector run <= {MAX_RATIO:g}x bare parse and peak RSS <= "
        f"{MAX_PEAK_RSS_MB:g} MB: {'met' if ok else 'NOT met'} ({ratio:.2f}x, "
        f"{run['peak_rss_mb']:.0f} MB)"
    )
    shutil.rmtree(recording, ignore_errors=True)


if __name__ == "__main__":
    main()
