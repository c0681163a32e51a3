"""Benchmark: the compile (``compile_recording``) against its own floor (bench/compile_floor.py).

Each round runs two fresh processes, alternating: both parse the simulated dump with
``collector``'s ``read_dump`` (not timed: the same arrays for both), then one times
``compile_recording`` (clock model, resampling, calibration, frames, attitude, gravity) and the
other the floor's clock offset, resampling and calibration fits on the same streams. Imports
are done before the timer in both. The figures are the best of ``--repeat`` rounds, the noise
the spread of each side's rounds.

Goal (issue 24): the compile within 2x its floor.

Run: python bench/bench_compile.py [--minutes 60] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ensure_dump, measure, spread, timed

GOAL = 2.0

PARSE = """
from pathlib import Path
from collector.app.ingest import read_dump
rec = read_dump(Path(DUMP), "auto")
"""

COLLECTOR_SETUP = """
from collector.app.options import JobOptions
from collector.core import quat
from collector.sync.compile import compile_recording
import scipy.ndimage  # the calibration imports it on first use; the floor before its timer
quat.multiply(quat.IDENTITY, quat.IDENTITY)  # numpy-quaternion, imported on first use
recipe = JobOptions().effective_recipe(rec.manifest.layout)
"""
COLLECTOR_WORK = "compiled = compile_recording(rec, recipe, release_streams=True)"
COLLECTOR_OFFSET = "offset_ms = compiled.sync.time_offset_s * 1e3"

FLOOR_SETUP = """
import compile_floor
def kind(name, stream):
    if name in compile_floor.POSE_STREAMS:
        return "pose"
    return "quaternion" if stream.values.shape[1] == 4 else "vector"
streams = {n: (s.t_ns, s.values, kind(n, s)) for n, s in rec.streams.items()}
del rec
"""
FLOOR_WORK = "offset_s = compile_floor.run(streams)"
FLOOR_OFFSET = "offset_ms = offset_s * 1e3"

COLLECTOR = "\n".join([PARSE, COLLECTOR_SETUP, timed(COLLECTOR_WORK), COLLECTOR_OFFSET])
FLOOR = "\n".join([PARSE, FLOOR_SETUP, timed(FLOOR_WORK), FLOOR_OFFSET])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    dump = ensure_dump(args.minutes)
    truth = json.loads((dump / "truth" / "truth.json").read_text())
    floor_name = "compile floor (bench/compile_floor.py)"
    sides = {floor_name: FLOOR, "collector compile": COLLECTOR}
    seconds: dict[str, list[float]] = {name: [] for name in sides}
    offset_ms: dict[str, float] = {}
    for _ in range(args.repeat):
        for name, code in sides.items():
            # the offset found comes back beside the seconds, so the work cannot be skipped
            r = measure(f"DUMP = {str(dump)!r}\n{code}\nelapsed = (elapsed, offset_ms)\n")
            took, offset_ms[name] = r["seconds"]
            seconds[name].append(took)
    floor = min(seconds[floor_name])
    print(
        f"dump: {dump.name}; best of {args.repeat} rounds; load average "
        f"{os.getloadavg()[0]:.1f} at the end; injected offset "
        f"{truth['time_offset_ns'] / 1e6:+.3f} ms"
    )
    print(f"  {'job':<40} {'best':>7} {'vs floor':>9} {'noise':>6} {'offset found':>14}")
    for name, runs in seconds.items():
        best = min(runs)
        print(
            f"  {name:<40} {best:6.2f}s {best / floor:8.2f}x {spread(runs):6.0%} "
            f"{offset_ms[name]:+12.3f} ms"
        )
    ratio = min(seconds["collector compile"]) / floor
    verdict = "met" if ratio <= GOAL else "NOT met"
    print(f"goal: the compile <= {GOAL:g}x its floor: {verdict} ({ratio:.2f}x)")


if __name__ == "__main__":
    main()
