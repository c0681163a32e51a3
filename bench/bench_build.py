"""Benchmark: ``collector build`` of 8 five-minute walks with 1 and with 2 workers, paired.

Each round builds the same raw root into fresh dataset folders with ``--workers 1`` and with
``--workers 2`` back to back (the order alternating between rounds), each a fresh ``collector
build`` process (start-up, imports, hashing, the worker pool and the dataset page included).
Reported: the best of ``--repeat`` rounds for each, their ratio, the ratio of each round's pair
(a busy spell hurts both of a pair alike), and the noise, the spread of each one's rounds
((slowest - fastest) / fastest). Also timed: the rerun that finds everything up to date.

The timeline of each build, from the dataset folder polled every 10 ms: the head (start to the
first recording's staging folder: start-up, imports, hashing, the worker server), the recordings
(to the last build.json) and the tail (to the end: the dataset page, the exit). Head and tail
are serial, so they are the evidence on a busy machine, where the ratio is not. And the cores
kept busy (the machine's busy CPU time over the build's wall time, from /proc/stat on Linux,
other processes included): one worker already runs threads and forked children of its own, so
the ratio of 2 to 1 workers is bounded by 2 cores over what one worker keeps busy.

The floor of the same jobs: ``bench/floor.py`` (the I/O floor of ``bench_run.py``) on each
walk into a fresh folder, two processes at a time, timed as a whole each round.

Goals: 2 workers at least 1.6x faster than 1 on a 2-core machine (issue 13); ``--workers 2``
within 1.4x the floor of the same jobs run two at a time (issue 24).

With ``--against TREE`` (a source tree of another version, e.g. ``git worktree add /tmp/old
HEAD~3``, run from that tree's folder, whose package ``python -m`` takes first) every build of a
round is also run with that tree, right after this one, and both are reported: paired figures
for a change's before and after.

Run: python bench/bench_build.py [--walks 8] [--minutes 5] [--repeat 5] [--no-validate]
     [--against TREE]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import WORK, spread

from collector.core.files import TMP_PREFIX
from collector.core.forked import usable_cores
from collector.model.dataset import STAMP_NAME

GOAL = 1.6
#: ``--workers 2`` against the floor of the same jobs, two at a time.
FLOOR_GOAL = 1.4
HERE = Path(__file__).resolve().parent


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


def build_args(raw: Path, out: Path, workers: int, extra: list[str]) -> list[str]:
    return [sys.executable, "-m", "collector.cli", "build", str(raw), "-o", str(out),
            "--workers", str(workers), "--quiet", *extra]  # fmt: skip


POLL_S = 0.01


@dataclass
class Timeline:
    """Seconds from the start: the first staging folder seen, the last build.json, the end."""

    first_started: float
    last_stamped: float
    total: float
    busy_cores: float | None  # the machine's busy CPU seconds per second of the build

    @property
    def head(self) -> float:
        return self.first_started

    @property
    def recordings(self) -> float:
        return self.last_stamped - self.first_started

    @property
    def tail(self) -> float:
        return self.total - self.last_stamped


def watch(out: Path, t0: float, stop: threading.Event, seen: dict[str, float]) -> None:
    """Note when the first staging folder and each folder's build.json appear."""
    while not stop.wait(POLL_S):
        try:
            names = os.listdir(out)
        except OSError:
            continue
        t = time.perf_counter() - t0
        for name in names:
            if name.startswith(TMP_PREFIX + "build-"):
                seen.setdefault("", t)
            elif name not in seen and os.path.exists(out / name / STAMP_NAME):
                seen[name] = t


def busy_cpu_s() -> float | None:
    """CPU seconds the whole machine has spent busy since boot (``None`` without /proc/stat)."""
    try:
        with open("/proc/stat") as f:
            user, nice, system, _idle, _iowait, irq, softirq, steal = map(
                int, f.readline().split()[1:9]
            )
    except (OSError, ValueError):
        return None
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def timed_build(
    raw: Path, out: Path, workers: int, extra: list[str], *, fresh: bool, tree: Path | None = None
) -> Timeline:
    """One build, a fresh process started in ``tree`` (default: this source tree), whose
    ``collector`` package ``python -m`` imports."""
    if fresh and out.exists():
        shutil.rmtree(out)
    seen: dict[str, float] = {}
    stop = threading.Event()
    t0 = time.perf_counter()
    busy0 = busy_cpu_s()
    watcher = threading.Thread(target=watch, args=(out, t0, stop, seen), daemon=True)
    watcher.start()
    argv = build_args(raw, out, workers, extra)
    done = subprocess.run(argv, capture_output=True, text=True, cwd=tree or HERE.parent)
    elapsed = time.perf_counter() - t0
    busy1 = busy_cpu_s()
    busy = None if busy0 is None or busy1 is None else (busy1 - busy0) / elapsed
    stop.set()
    watcher.join()
    if done.returncode != 0:
        sys.exit(f"build failed (exit {done.returncode}):\n{done.stdout}\n{done.stderr}")
    stamps = [t for name, t in seen.items() if name]
    first = seen.get("", elapsed)
    return Timeline(first, max(stamps, default=first), elapsed, busy)


def floor_two_at_a_time(raw: Path, out: Path) -> float:
    """Wall seconds of ``bench/floor.py`` on every walk of ``raw``, two processes at a time."""
    from concurrent.futures import ThreadPoolExecutor

    walks = sorted(p for p in raw.iterdir() if p.is_dir())
    shutil.rmtree(out, ignore_errors=True)

    def one(dump: Path) -> None:
        argv = [sys.executable, str(HERE / "floor.py"), str(dump), str(out / dump.name)]
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(one, walks))
    elapsed = time.perf_counter() - t0
    shutil.rmtree(out, ignore_errors=True)
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--walks", type=int, default=8)
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-validate", action="store_true", help="time without validation")
    parser.add_argument("--against", type=Path, help="another source tree, paired per build")
    args = parser.parse_args()
    extra = ["--no-validate"] if args.no_validate else []
    raw = ensure_walks(args.walks, args.minutes)
    megabytes = sum(p.stat().st_size for p in raw.rglob("*.txt")) / 1e6
    out = WORK / "build_out"
    trees: list[Path | None] = [None] if args.against is None else [None, args.against]
    timelines: dict[tuple[Path | None, int], list[Timeline]] = {}
    floors: list[float] = []
    for k in range(args.repeat):
        floors.append(floor_two_at_a_time(raw, out / "floor"))
        for workers in (1, 2) if k % 2 == 0 else (2, 1):
            for tree in trees if k % 4 < 2 else trees[::-1]:
                timelines.setdefault((tree, workers), []).append(
                    timed_build(raw, out / f"w{workers}", workers, extra, fresh=True, tree=tree)
                )
    rerun = [timed_build(raw, out / "w2", 2, extra, fresh=False).total for _ in range(args.repeat)]
    shutil.rmtree(out, ignore_errors=True)
    cores = usable_cores()
    print(f"raw root: {raw} ({args.walks} walks x {args.minutes:g} min, {megabytes:.0f} MB text)")
    print(f"machine: {cores} usable core(s), load average {os.getloadavg()[0]:.1f} at the end; "
          f"validation {'off' if extra else 'on'}; best of {args.repeat} rounds")  # fmt: skip
    for tree in trees:
        if len(trees) > 1:
            print(f"source tree: {tree or 'this one'}")
        times = {w: [t.total for t in timelines[tree, w]] for w in (1, 2)}
        best = {w: min(ts) for w, ts in times.items()}
        pairs = [one / two for one, two in zip(times[1], times[2], strict=True)]
        for w in (1, 2):
            runs = ", ".join(f"{t:.2f}" for t in times[w])
            print(
                f"  --workers {w}: {best[w]:6.2f} s  noise {spread(times[w]):4.0%}  (runs: {runs})"
            )
            for name in ("head", "recordings", "tail"):
                parts = sorted(getattr(t, name) for t in timelines[tree, w])
                middle = parts[len(parts) // 2]
                print(f"      {name:<10} best {parts[0]:5.2f} s, median {middle:5.2f} s")
            fastest = min(timelines[tree, w], key=lambda t: t.total)
            if fastest.busy_cores is not None:
                print(f"      cores kept busy in the fastest round: {fastest.busy_cores:.2f}")
        ratio = best[1] / best[2]
        median = sorted(pairs)[len(pairs) // 2]
        print(f"  2 vs 1 workers, best against best: {ratio:.2f}x; per round: "
              f"{min(pairs):.2f}-{max(pairs):.2f}x (median {median:.2f}x)")  # fmt: skip
        if tree is None:
            print(f"goal: >= {GOAL:g}x: {'met' if ratio >= GOAL else 'NOT met'}")
        floor = min(floors)
        vs_floor = best[2] / floor
        print(f"  --workers 2 against the floor of the same jobs two at a time ({floor:.2f} s, "
              f"noise {spread(floors):.0%}): {vs_floor:.2f}x")  # fmt: skip
        if tree is None:
            print(f"goal: <= {FLOOR_GOAL:g}x the floor: "
                  f"{'met' if vs_floor <= FLOOR_GOAL else 'NOT met'}")  # fmt: skip
    print(f"rerun, everything up to date: {min(rerun):.2f} s (noise {spread(rerun):.0%})")


if __name__ == "__main__":
    main()
