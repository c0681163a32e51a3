"""Sweep of simulated walks: does any walk the clock model calls reliable sit >1 ms off the truth?

For every walk (seeds x motion walk/slow x durations x offsets x drift 0 / 3 ms/min) the clock
model is estimated exactly as ``collector run`` does (same ground-truth stream, same settings);
for those it calls reliable (``clock_offset`` passes, exit 0) the worst error of the model along
the walk is measured against the simulator's truth.
Run: ``python bench/sweep_clock.py [--seeds N]``.
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
import time
from pathlib import Path

import numpy as np

from collector import quat
from collector.ingest import read_dump
from collector.recipe import default_recipe
from collector.simulate import SimulationTruth, simulate
from collector.sync import clock
from collector.sync.compile import ground_truth_source

MOTIONS = ("walk", "slow")
MINUTES = (1.0, 2.0, 3.0, 4.0, 6.0)
OFFSETS_MS = (-180.0, -40.0, 25.0, 150.0)
DRIFTS_MS_PER_MIN = (0.0, 3.0)
#: Error allowed anywhere along a walk that exits 0 (the clock model's accuracy goal).
TOLERANCE_S = 1e-3


def walk_error(dump: Path, truth: SimulationTruth) -> tuple[clock.OffsetEstimate, float]:
    """The clock model of the dump and its worst error against the truth along the walk (s)."""
    rec = read_dump(dump, "auto")
    source = ground_truth_source(rec)
    assert source is not None
    rs = default_recipe(truth.layout).resample
    gyro, pose = rec.streams["gyro"], rec.streams[source]
    q = quat.unflip(quat.normalize(pose.values[:, 3:7]))
    est = clock.estimate_offset(
        gyro.t_ns, gyro.values, pose.t_ns, q, search_s=rs.time_offset_search_s,
        imu_gap_s=rs.imu_gap_s,
    )  # fmt: skip
    t_imu = np.linspace(max(truth.t0_ns, int(gyro.t_ns[0])), truth.t_end_ns, 200)
    true = (truth.time_offset_ns + truth.clock_drift * (t_imu - truth.t0_ns)) / 1e9
    t_pose = t_imu + true * 1e9
    model = est.offset_s + est.applied_drift * (t_pose - est.reference_ns) / 1e9
    return est, float(np.max(np.abs(model - true)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=2, help="seeds per combination")
    parser.add_argument("--first-seed", type=int, default=1000)
    args = parser.parse_args()
    combos = list(itertools.product(range(args.seeds), MOTIONS, MINUTES, DRIFTS_MS_PER_MIN))
    passed = failed = bad = 0
    worst = 0.0
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for n, (_k, motion, minutes, drift) in enumerate(combos):
            seed = args.first_seed + n
            offset = OFFSETS_MS[n % len(OFFSETS_MS)]
            dump = Path(tmp) / f"w{n}"
            truth = simulate(dump, minutes=minutes, seed=seed, motion=motion,
                             time_offset_ms=offset, clock_drift_ms_per_min=drift)  # fmt: skip
            est, err = walk_error(dump, truth)
            if est.reliable:
                passed += 1
                worst = max(worst, err)
                bad += err > TOLERANCE_S
                verdict = "EXIT 0" + ("  <-- over 1 ms" if err > TOLERANCE_S else "")
            else:
                failed += 1
                verdict = "FAIL: " + est.note[:200]
            print(f"seed {seed} {motion:4} {minutes:3.0f} min {offset:+6.0f} ms {drift:g} ms/min: "
                  f"err {err * 1e3:5.2f} ms se {est.stderr_s * 1e3:5.2f} ms {verdict}",
                  flush=True)  # fmt: skip
    print(f"{len(combos)} walks in {time.perf_counter() - start:.0f} s: {passed} exit 0 "
          f"(worst {worst * 1e3:.2f} ms, {bad} over 1 ms), {failed} fail loudly")  # fmt: skip


if __name__ == "__main__":
    main()
