"""Benchmark: where the wall time of ``collector run`` goes, phase by phase, against the floor.

Each round runs, in fresh processes: the I/O floor (bench/floor.py), then ``collector run
--no-validate`` and ``collector run`` with timers around their phases (the functions are wrapped
in the process itself, nothing else changes): start-up (interpreter, imports, option and path
checks), the parse (``read_dump``), the compile (clock model, resampling, calibration, frames:
``compile_recording``), the writers (``write_compiled``, which validation overlaps) and what is
left after them (the rest of the validation and the report, the exit). The round with the
fastest whole process is shown for each job.

The floor does the start-up, parse and writers' work of the job with none of the compile: the
sum of those three phases of ``collector run --no-validate`` against the floor says how much of
its wall-time goal is left for the compile, which needs the parse and which the writers need.
(With validation, the checks and the report run beside the writers, inside their span.)

Run: python bench/bench_phases.py [--minutes 60] [--repeat 3]
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_run import CLI, FLOOR, GOALS, jobs, parse_args, timed_process
from common import WORK, ensure_dump

#: Phases, each the span of one function of the job (the first call's start to the last end).
PHASES = {
    "parse": ("collector.app.ingest", "read_dump"),
    "compile": ("collector.sync.compile", "compile_recording"),
    "writers": ("collector.app.pipeline", "write_compiled"),
}

#: Runs ``collector`` with its phases timed; argv[1] is where the spans go (JSON), the rest is
#: the command line.
TIMED = """
import atexit, functools, importlib, json, sys, time
T0 = time.perf_counter()
spans = {}
def timed(name, module, attr):
    mod = importlib.import_module(module)
    fn = getattr(mod, attr)
    @functools.wraps(fn)
    def wrapper(*a, **k):
        start = time.perf_counter() - T0
        try:
            return fn(*a, **k)
        finally:
            first = spans.get(name, (start,))[0]
            spans[name] = (first, time.perf_counter() - T0)
    setattr(mod, attr, wrapper)
for name, (module, attr) in json.loads(sys.argv[2]).items():
    timed(name, module, attr)
import collector.cli
out = sys.argv[1]
def save():
    open(out, "w").write(json.dumps({**spans, "end": time.perf_counter() - T0}))
atexit.register(save)
sys.argv = ["collector", *sys.argv[3:]]
collector.cli.main()
"""


def timed_run(args: list[str], spans_file: Path) -> tuple[float, dict[str, tuple[float, float]]]:
    """Wall seconds of the whole process and its phases' (start, end) seconds."""
    wall, _, _ = timed_process(
        [sys.executable, "-c", TIMED, str(spans_file), json.dumps(PHASES), *args]
    )
    spans = json.loads(spans_file.read_text())
    return wall, spans


def phase_table(wall: float, spans: dict) -> list[tuple[str, float]]:
    """(phase, seconds): start-up to the parse, each phase, and what follows the writers; the
    start-up includes the interpreter's own (the process's wall time less the timed span)."""
    before = wall - spans["end"]  # the interpreter's start, before the timers exist
    rows = [("start-up", before + spans["parse"][0])]
    prev = spans["parse"][0]
    for name in PHASES:
        start, end = spans[name]
        if start > prev + 0.005:
            rows.append((f"between ({name} waits)", start - prev))
        rows.append((name, end - start))
        prev = end
    rows.append(("after the writers", spans["end"] - prev))
    return rows


def main() -> None:
    args = parse_args(__doc__)
    dump = ensure_dump(args.minutes)
    out = WORK / "bench_phases"
    todo = jobs(dump, out)  # bench_run's command lines, collector's run through TIMED
    floor_argv = todo[FLOOR]
    timed = {name: todo[name][len(CLI) :] for name in GOALS}
    floors: list[float] = []
    best: dict[str, tuple[float, dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        spans_file = Path(tmp) / "spans.json"
        for _ in range(args.repeat):
            floors.append(timed_process(floor_argv)[0])
            for name, argv in timed.items():
                wall, spans = timed_run(argv, spans_file)
                if name not in best or wall < best[name][0]:
                    best[name] = (wall, spans)
    shutil.rmtree(out, ignore_errors=True)
    floor = min(floors)
    print(
        f"dump: {dump.name}; best of {args.repeat} rounds; floor {floor:.2f} s "
        f"(noise {(max(floors) - floor) / floor:.0%}); load average {os.getloadavg()[0]:.1f}"
    )
    for name, (wall, spans) in best.items():
        rows = phase_table(wall, spans)
        print(f"\n{name}: {wall:.2f} s, {wall / floor:.2f}x the floor")
        for phase, seconds in rows:
            print(f"  {phase:<24} {seconds:6.2f} s {seconds / floor:6.2f}x")
        own = dict(rows)
        if "--no-validate" not in name:
            print("  (the writers' span includes the checks and the report, which run beside them)")
            continue
        floor_work = own["start-up"] + own["parse"] + own["writers"]
        goal = GOALS[name] * floor
        print(
            f"  start-up + parse + writers (the floor's work): {floor_work:.2f} s = "
            f"{floor_work / floor:.2f}x the floor; the goal ({GOALS[name]:g}x, {goal:.2f} s) "
            f"leaves {goal - floor_work:+.2f} s for the compile ({own['compile']:.2f} s) and "
            f"what follows the writers ({own['after the writers']:.2f} s)"
        )


if __name__ == "__main__":
    main()
