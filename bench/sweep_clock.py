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
import shutil
import tempfile
import time
from dataclasses import dataclass, field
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


def walk_error(dump: Path, truth: SimulationTruth) -> tuple[clock.OffsetEstimate, np.ndarray]:
    """The clock model of the dump and its error against the truth along the walk (s, 200 points
    from the first gyro sample to the end)."""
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
    return est, model - true


@dataclass
class Walk:
    seed: int
    motion: str
    minutes: float
    offset_ms: float
    drift_ms_per_min: float
    reliable: bool
    error_s: np.ndarray  # along the walk
    note: str


@dataclass
class Sweep:
    walks: list[Walk] = field(default_factory=list)

    def exit0(self) -> list[Walk]:
        return [w for w in self.walks if w.reliable]

    def worst_exit0_s(self) -> float:
        return max((float(np.max(np.abs(w.error_s))) for w in self.exit0()), default=0.0)

    def refused(self, motion: str) -> tuple[int, int]:
        of = [w for w in self.walks if w.motion == motion]
        return sum(not w.reliable for w in of), len(of)


def sweep(
    seeds: int, first_seed: int, combos: list[tuple[str, float, float]] | None = None
) -> Sweep:
    """Simulate and estimate every combination (motion, minutes, drift) ``seeds`` times."""
    grid = combos or list(itertools.product(MOTIONS, MINUTES, DRIFTS_MS_PER_MIN))
    result = Sweep()
    with tempfile.TemporaryDirectory() as tmp:
        for n, (_k, (motion, minutes, drift)) in enumerate(itertools.product(range(seeds), grid)):
            seed = first_seed + n
            offset = OFFSETS_MS[n % len(OFFSETS_MS)]
            dump = Path(tmp) / f"w{n}"
            truth = simulate(dump, minutes=minutes, seed=seed, motion=motion,  # type: ignore[arg-type]
                             time_offset_ms=offset, clock_drift_ms_per_min=drift)  # fmt: skip
            est, err = walk_error(dump, truth)
            shutil.rmtree(dump)
            result.walks.append(Walk(seed, motion, minutes, offset, drift, est.reliable, err,
                                     est.note))  # fmt: skip
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=2, help="seeds per combination")
    parser.add_argument("--first-seed", type=int, default=1000)
    args = parser.parse_args()
    start = time.perf_counter()
    result = sweep(args.seeds, args.first_seed)
    for w in result.walks:
        off = float(np.max(np.abs(w.error_s)))
        verdict = "EXIT 0" + ("  <-- over 1 ms" if off > TOLERANCE_S else "")
        if not w.reliable:
            verdict = "FAIL: " + w.note[:200]
        print(f"seed {w.seed} {w.motion:4} {w.minutes:3.0f} min {w.offset_ms:+6.0f} ms "
              f"{w.drift_ms_per_min:g} ms/min: ends {w.error_s[0] * 1e3:+6.2f} "
              f"{w.error_s[-1] * 1e3:+6.2f} ms, worst {off * 1e3:6.2f} ms {verdict}")  # fmt: skip
    exit0 = result.exit0()
    bad = sum(float(np.max(np.abs(w.error_s))) > TOLERANCE_S for w in exit0)
    print(f"{len(result.walks)} walks in {time.perf_counter() - start:.0f} s: {len(exit0)} exit 0 "
          f"(worst {result.worst_exit0_s() * 1e3:.2f} ms, {bad} over 1 ms), "
          f"{len(result.walks) - len(exit0)} fail loudly")  # fmt: skip
    for motion in MOTIONS:
        refused, total = result.refused(motion)
        print(f"{motion}: {refused} of {total} refused ({100 * refused / total:.0f} %)")
    drifting = [w for w in exit0 if w.drift_ms_per_min]
    if drifting:
        ends = max(max(abs(w.error_s[0]), abs(w.error_s[-1])) for w in drifting)
        print(f"drifting walks that exit 0: {len(drifting)}, worst end {ends * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
