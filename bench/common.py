"""Shared helpers of the benchmarks: the simulated dumps, measuring.

Figures are ratios against the I/O floor (bench/floor.py) measured in the same run, so they carry
over between machines better than seconds do.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

WORK = Path(__file__).resolve().parent / "_work"


def ensure_dump(minutes: float = 60.0, seed: int = 7, imu_hz: float = 500.0) -> Path:
    """Simulate the benchmark dump once (IMU at 500 Hz like real phones); later runs reuse it."""
    dump = WORK / f"arcore_{minutes:g}min_{imu_hz:g}hz_seed{seed}"
    if not (dump / "truth" / "truth.json").is_file():
        WORK.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            [
                sys.executable,
                "-m",
                "collector.cli",
                "simulate",
                str(dump),
                "--minutes",
                str(minutes),
                "--seed",
                str(seed),
                "--force",
            ],
            check=True,
        )
    return dump


def text_files(dump: Path) -> list[Path]:
    return sorted(p for p in dump.glob("*.txt") if p.stat().st_size > 0)


def dump_megabytes(dump: Path) -> float:
    return sum(p.stat().st_size for p in text_files(dump)) / 1e6


def spread(runs: list[float]) -> float:
    """The noise of a set of rounds: (slowest - fastest) / fastest."""
    return (max(runs) - min(runs)) / min(runs)


def measure(code: str) -> dict[str, float]:
    """Run ``code`` (which sets ``elapsed``) in a fresh interpreter: seconds of the timed part
    (imports excluded, they are done before ``t0``) and the process's peak RSS in MB."""
    program = (
        "import json, resource, time\n"
        f"{code}\n"
        "print(json.dumps({'seconds': elapsed, 'peak_rss_mb': "
        "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))\n"
    )
    env = dict(os.environ)
    here = Path(__file__).resolve().parent
    env["PYTHONPATH"] = os.pathsep.join([str(here), str(here.parent), env.get("PYTHONPATH", "")])
    out = subprocess.run(
        [sys.executable, "-c", program], check=True, capture_output=True, text=True, env=env
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def best_of(n: int, code: str) -> dict[str, float]:
    runs = [measure(code) for _ in range(n)]
    return min(runs, key=lambda r: r["seconds"])


def timed(code: str) -> str:
    """Wrap a statement so :func:`measure` times it."""
    return f"t0 = time.perf_counter()\n{code}\nelapsed = time.perf_counter() - t0"
