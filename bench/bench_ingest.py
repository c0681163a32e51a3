"""Benchmark: ``collector ingest`` of a 60-minute ARCore dump against a bare pyarrow parse.

Goal (issue 2): ingest within 1.5x the bare parse time, peak RSS under 1 GB.
Run: python bench/bench_ingest.py [--minutes 60] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import WORK, best_of, dump_megabytes, ensure_dump, report, text_files, timed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    dump = ensure_dump(args.minutes)
    files = [str(p) for p in text_files(dump)]
    out = WORK / "ingested"
    clean = [p for p in files if "pose" not in Path(p).name]
    base = best_of(
        args.repeat,
        "from pathlib import Path\nfrom common import bare_parse\n"
        + timed(f"bare_parse([Path(p) for p in {files!r}])"),
    )
    base_clean = best_of(
        args.repeat,
        "from pathlib import Path\nfrom common import bare_parse\n"
        + timed(f"bare_parse([Path(p) for p in {clean!r}])"),
    )
    ingest = best_of(
        args.repeat,
        "from pathlib import Path\nfrom collector.ingest import ingest\n"
        + timed(f"ingest(Path({str(dump)!r}), Path({str(out)!r}), force=True)"),
    )
    print(f"dump: {dump} ({dump_megabytes(dump):.0f} MB of text in {len(files)} files)")
    report(
        f"ingest benchmark (best of {args.repeat})",
        [
            ("bare pyarrow parse", base, base["seconds"]),
            ("bare parse, files without junk rows", base_clean, base["seconds"]),
            ("collector ingest", ingest, base["seconds"]),
        ],
    )
    report(
        "the same against the junk-free files only (a lower bound of any parse of this dump)",
        [("collector ingest", ingest, base_clean["seconds"])],
    )


if __name__ == "__main__":
    main()
