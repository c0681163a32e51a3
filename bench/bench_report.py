"""Benchmark: the full validation report (every check and figure) of a compiled 60-minute recording.

Goal (issue: collector validate): report.json + report.html with all plots in under 10 s.
The compiled recording is made once by the pipeline (``collector run``) from the shared 60-minute
benchmark dump and reused. Each timed run starts a fresh interpreter with the imports done, and
covers loading data.hdf5, every check, rendering the figures and writing both files.
Run: python bench/bench_report.py [--minutes 60] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import WORK, best_of, ensure_dump, measure, timed

BUDGET_S = 10.0


def ensure_compiled(dump: Path) -> Path:
    """Compile the benchmark dump with the pipeline once; later runs reuse it."""
    dataset = WORK / "dataset_report"
    folders = sorted(p for p in dataset.glob(f"{dump.name}*") if (p / "data.hdf5").is_file())
    if not folders:
        from collector.app.options import JobOptions
        from collector.app.pipeline import run_pipeline

        result = run_pipeline(dump, dataset, JobOptions(force=True))
        folders = [Path(p) for p in result.outputs]
    return max(folders, key=lambda p: (p / "data.hdf5").stat().st_size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    compiled = ensure_compiled(ensure_dump(args.minutes))
    out = WORK / "report"
    code = (
        "from pathlib import Path\nfrom collector.app.validate import validate_path\n"
        "import collector.report.plots, collector.report.page, h5py\n"
        + timed(f"r = validate_path(Path({str(compiled)!r}), Path({str(out)!r}))")
    )
    measure(code)  # warm the file cache
    best = best_of(args.repeat, code)
    from collector.model.report import Report

    report = Report.load(out / "report.json")
    mb = (compiled / "data.hdf5").stat().st_size / 1e6
    print(f"compiled recording: {compiled} ({report.duration_s / 60:.1f} min, {mb:.0f} MB HDF5)")
    print(
        f"report: {out / 'report.html'} ({(out / 'report.html').stat().st_size / 1e6:.1f} MB, "
        f"{len(report.figures)} figures, {len(report.checks)} checks, status {report.status})"
    )
    verdict = "within" if best["seconds"] < BUDGET_S else "OVER"
    print(
        f"full report (best of {args.repeat}): {best['seconds']:.2f} s, peak RSS "
        f"{best['peak_rss_mb']:.0f} MB; {verdict} the {BUDGET_S:g} s budget"
    )


if __name__ == "__main__":
    main()
