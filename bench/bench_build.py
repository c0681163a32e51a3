"""Benchmark: ``collector build`` of 8 five-minute walks with 1 and with 2 workers.

Goal: 2 workers at least 1.6x faster than 1 on a 2-core machine. Each run is a fresh
``collector build`` process into a fresh dataset folder (start-up, imports and the worker pool
included); the best of ``--repeat`` runs counts, since other processes may share the CPU.
Also timed: the rerun that finds everything up to date (hashing the inputs is most of it).
Run: python bench/bench_build.py [--walks 8] [--minutes 5] [--repeat 3] [--no-validate]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import WORK


def ensure_walks(n: int, minutes: float) -> Path:
    """Simulate the raw root once (seeds 100, 101, ...); later runs reuse it."""
    root = WORK / f"build_raw_{n}x{minutes:g}min"
    for k in range(n):
        dump = root / f"walk_{k:02d}"
        if not (dump / "truth" / "truth.json").is_file():
            root.mkdir(parents=True, exist_ok=True)
            subprocess.run(
                [sys.executable, "-m", "collector.cli", "simulate", str(dump), "--minutes",
                 str(minutes), "--seed", str(100 + k), "--force"],
                check=True, stdout=subprocess.DEVNULL,
            )  # fmt: skip
    return root


def timed_build(raw: Path, out: Path, workers: int, extra: list[str]) -> float:
    if out.exists():
        shutil.rmtree(out)
    args = [sys.executable, "-m", "collector.cli", "build", str(raw), "-o", str(out),
            "--workers", str(workers), "--quiet", *extra]  # fmt: skip
    t0 = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"build failed (exit {done.returncode}):\n{done.stdout}\n{done.stderr}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--walks", type=int, default=8)
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-validate", action="store_true", help="time without validation")
    args = parser.parse_args()
    extra = ["--no-validate"] if args.no_validate else []
    raw = ensure_walks(args.walks, args.minutes)
    megabytes = sum(p.stat().st_size for p in raw.rglob("*.txt")) / 1e6
    out = WORK / "build_out"
    times: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(args.repeat):  # interleaved, so a busy spell hurts both alike
        for workers in (1, 2):
            times[workers].append(timed_build(raw, out / f"w{workers}", workers, extra))
    rerun = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "collector.cli", "build", str(raw), "-o",
                        str(out / "w2"), "--workers", "2", "--quiet", *extra],
                       check=True, capture_output=True)  # fmt: skip
        rerun.append(time.perf_counter() - t0)
    best = {w: min(ts) for w, ts in times.items()}
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"raw root: {raw} ({args.walks} walks x {args.minutes:g} min, {megabytes:.0f} MB text)")
    print(f"machine: {cores} usable core(s); validation {'off' if extra else 'on'}; "
          f"best of {args.repeat}")  # fmt: skip
    for w in (1, 2):
        runs = ", ".join(f"{t:.1f}" for t in times[w])
        print(f"  --workers {w}: {best[w]:6.2f} s   (runs: {runs})")
    print(f"  speedup 2 vs 1 workers: {best[1] / best[2]:.2f}x (goal >= 1.6x on 2 cores)")
    print(f"  rerun, everything up to date: {min(rerun):.2f} s")


if __name__ == "__main__":
    main()
