"""Benchmark: ``collector run`` against its I/O floor (bench/floor.py), whole processes.

Each round runs, one after the other in fresh processes: the floor, ``collector run``
(validation and report included), ``collector run --no-validate`` and ``collector ingest``. The
figures are the best of ``--repeat`` rounds as ratios to the best floor of the same run; the
noise is the spread of each job's rounds ((slowest - fastest) / fastest). Wall time includes
start-up and imports; CPU time (user + system, all threads) is shown too, as it suffers less
from other jobs sharing the machine; peak RSS is the process's own (``os.wait4``).

With ``--dump FOLDER`` the jobs run on that dump instead of a simulated one (the bundled
one-minute sample: ``--dump sample_data/walk_arcore``). With ``--against TREE`` (a source tree
of another version, e.g. ``git worktree add /tmp/old HEAD~3``) each round also runs collector's
jobs from that tree's folder (``python -m`` takes the working folder's package first), right
after this tree's, so the two versions are paired in one run.

Goals (issue 24): on 60 minutes, run within 1.4x the floor and run --no-validate within 1.2x;
on the one-minute sample, run within 1.6x.

Run: python bench/bench_run.py [--minutes 60 | --dump FOLDER] [--repeat 3] [--against TREE]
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
from common import WORK, dump_megabytes, ensure_dump, spread, text_files

HERE = Path(__file__).resolve().parent
#: Job -> most its best time may be, as a multiple of the floor's.
GOALS = {"collector run": 1.4, "collector run --no-validate": 1.2}
#: The same on a small dump (under 10 MB of text), where start-up shows.
SMALL_GOALS = {"collector run": 1.6}
SMALL_MB = 10.0


FLOOR = "I/O floor (bench/floor.py)"
#: How each job but the floor starts: ``collector`` in a fresh interpreter.
CLI = [sys.executable, "-m", "collector.cli"]


def jobs(dump: Path, out: Path) -> dict[str, list[str]]:
    return {
        FLOOR: [sys.executable, str(HERE / "floor.py"), str(dump), str(out / "floor")],
        "collector run": [*CLI, "run", str(dump), "-o", str(out / "run"), "--force"],
        "collector run --no-validate": [*CLI, "run", str(dump), "-o", str(out / "run_nv"),
                                        "--no-validate", "--force"],
        "collector ingest": [*CLI, "ingest", str(dump), "-o", str(out / "recording"), "--force"],
    }  # fmt: skip


def parse_args(description: str | None) -> argparse.Namespace:
    """``--minutes`` (the simulated dump's length) or ``--dump``, ``--repeat`` (rounds, the best
    shown) and ``--against`` (another tree, paired)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--dump", type=Path, help="a dump folder instead of the simulated one")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--against", type=Path, help="another source tree, paired per round")
    return parser.parse_args()


def timed_process(argv: list[str], cwd: Path = HERE.parent) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds (user + system) and peak RSS (MB) of one process started in
    ``cwd`` (whose ``collector`` package ``python -m`` imports)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, cwd=cwd)
    _, status, usage = os.wait4(proc.pid, 0)
    elapsed = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode not in (0, 1):  # 1: a check failed, the job still ran to the end
        raise SystemExit(f"{' '.join(argv)} exited {proc.returncode}")
    return elapsed, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def main() -> None:
    args = parse_args(__doc__)
    dump = args.dump.resolve() if args.dump else ensure_dump(args.minutes)
    out = WORK / "bench_run"
    todo: dict[str, tuple[list[str], Path]] = {}
    for name, argv in jobs(dump, out).items():  # each job of this tree, then the other's
        todo[name] = (argv, HERE.parent)
        if args.against is not None and name != FLOOR:
            todo[f"{name} ({args.against.name})"] = (argv, args.against.resolve())
    seconds: dict[str, list[float]] = {name: [] for name in todo}
    cpu: dict[str, list[float]] = {name: [] for name in todo}
    rss: dict[str, float] = dict.fromkeys(todo, 0.0)
    for _ in range(args.repeat):
        for name, (argv, cwd) in todo.items():
            s, c, m = timed_process(argv, cwd)
            seconds[name].append(s)
            cpu[name].append(c)
            rss[name] = max(rss[name], m)
    shutil.rmtree(out, ignore_errors=True)
    floor = min(seconds[FLOOR])
    floor_cpu = min(cpu[FLOOR])
    load = os.getloadavg()[0]
    print(
        f"dump: {dump.name} ({dump_megabytes(dump):.0f} MB of text in {len(text_files(dump))} "
        f"files); best of {args.repeat} rounds, load average {load:.1f} at the end"
    )
    print(
        f"  {'job':<40} {'best':>7} {'vs floor':>9} {'noise':>6} {'CPU':>7} {'vs floor':>9} "
        f"{'peak RSS':>9}"
    )
    for name, runs in seconds.items():
        best, best_cpu = min(runs), min(cpu[name])
        noise = spread(runs)
        print(
            f"  {name:<40} {best:6.2f}s {best / floor:8.2f}x {noise:6.0%} {best_cpu:6.2f}s "
            f"{best_cpu / floor_cpu:8.2f}x {rss[name]:6.0f} MB"
        )
    goals = SMALL_GOALS if dump_megabytes(dump) < SMALL_MB else GOALS
    for name, goal in goals.items():
        ratio = min(seconds[name]) / floor
        print(f"goal: {name} <= {goal:g}x the floor: {'met' if ratio <= goal else 'NOT met'} "
              f"({ratio:.2f}x)")  # fmt: skip


if __name__ == "__main__":
    main()
