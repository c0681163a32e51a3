"""Benchmark: ingest, and ingest + resample with all three writers, on a 60-minute ARCore dump.

Goals:
- ``collector ingest`` within 1.5x the bare pyarrow parse of the dump's files, peak RSS < 1 GB;
- ``collector run`` (in-memory ingest, sync, resample, RoNIN HDF5 + Parquet + IMUNet CSV, no
  plots) within 3x the bare parse, peak RSS < 1.2 GB.
Also shown: the bare parse of the junk-free files alone (the pose files interleave junk rows,
which pyarrow can only skip through a Python callback per row), and ``ingest`` to disk followed
by ``resample``. Each figure is the best of ``--repeat`` runs, each in a fresh interpreter
(imports excluded).

Run: python bench/bench_pipeline.py [--minutes 60] [--repeat 3]
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import WORK, best_of, dump_megabytes, ensure_dump, report, text_files, timed

#: Goals from the issues: (max ratio to the bare parse, max peak RSS in MB).
GOALS = {"collector ingest": (1.5, 1000.0), "collector run (all writers)": (3.0, 1200.0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    dump = ensure_dump(args.minutes)
    files = [str(p) for p in text_files(dump)]
    junk_free = [p for p in files if "pose" not in Path(p).name]
    dataset = WORK / "dataset"
    recording = WORK / "ingested"

    def bare(paths: list[str]) -> dict[str, float]:
        return best_of(
            args.repeat,
            "from pathlib import Path\nfrom common import bare_parse\n"
            + timed(f"bare_parse([Path(p) for p in {paths!r}])"),
        )

    base = bare(files)
    base_clean = bare(junk_free)
    ingest = best_of(
        args.repeat,
        "from pathlib import Path\nfrom collector.ingest import ingest\n"
        + timed(f"ingest(Path({str(dump)!r}), Path({str(recording)!r}), force=True)"),
    )
    run = best_of(
        args.repeat,
        "from pathlib import Path\nfrom collector.options import JobOptions\n"
        "from collector.pipeline import run_pipeline\n"
        + timed(
            f"run_pipeline(Path({str(dump)!r}), Path({str(dataset)!r}), JobOptions(force=True))"
        ),
    )
    two_step = best_of(
        args.repeat,
        "from pathlib import Path\nfrom collector.ingest import ingest\n"
        "from collector.options import JobOptions\n"
        "from collector.pipeline import resample_recording\n"
        + timed(
            f"ingest(Path({str(dump)!r}), Path({str(recording)!r}), force=True)\n"
            f"resample_recording(Path({str(recording)!r}), Path({str(dataset)!r}), "
            "JobOptions(force=True))"
        ),
    )
    print(f"dump: {dump} ({dump_megabytes(dump):.0f} MB of text in {len(files)} files)")
    measured = {"collector ingest": ingest, "collector run (all writers)": run}
    report(
        f"against the bare pyarrow parse of every file (best of {args.repeat})",
        [
            ("bare pyarrow parse", base, base["seconds"]),
            ("bare parse of the junk-free files", base_clean, base["seconds"]),
            *((name, r, base["seconds"]) for name, r in measured.items()),
            ("ingest to disk + resample", two_step, base["seconds"]),
        ],
    )
    report(
        "against the bare parse of the junk-free files only (a lower bound for this dump)",
        [(name, r, base_clean["seconds"]) for name, r in measured.items()],
    )
    for name, (max_ratio, max_rss) in GOALS.items():
        r = measured[name]
        ratio = r["seconds"] / base["seconds"]
        ok = ratio <= max_ratio and r["peak_rss_mb"] <= max_rss
        print(
            f"goal: {name} <= {max_ratio:g}x bare parse, peak RSS <= {max_rss:g} MB: "
            f"{'met' if ok else 'NOT met'} ({ratio:.2f}x, {r['peak_rss_mb']:.0f} MB)"
        )
    shutil.rmtree(recording, ignore_errors=True)


if __name__ == "__main__":
    main()
