"""Sweep of simulated walks: how many does the clock model refuse, and are the others right?

Every combination of motion (brisk walk, slow turns), length (0.4-10 minutes), pose-clock drift
(0, +-3 ms/min) and stamp clock (uptime ns, epoch ms) is simulated ``--seeds`` times, each with
an offset drawn across the search range (+-900 ms of the +-1 s search). The clock model is
estimated exactly as ``collector run`` does (:func:`collector.sync.compile.clock_diagnostics`:
same ground-truth stream, same recipe). For the walks it accepts (``clock_offset`` passes, exit 0)
the error of the applied model against the simulator's truth is measured at 200 points along the
walk and set against the model's own stated standard error there.

Judged: refused at most 2 % of brisk and 15 % of slow walks; among accepted walks the error
within 3 stated standard errors in at least 99 % of walks, and never over the tolerance.
Run: ``python bench/sweep_clock.py [--seeds 3] [--jobs 2]``.
"""

from __future__ import annotations

import argparse
import itertools
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from collector.app.ingest import read_dump
from collector.io.inputs.base import default_recipe
from collector.model.diagnostics import SyncDiagnostics
from collector.sync.compile import clock_diagnostics
from collector.testing.simulate import SimulationTruth, simulate

MOTIONS = ("walk", "slow")
MINUTES = (0.4, 0.75, 1.5, 3.0, 6.0, 10.0)
DRIFTS_MS_PER_MIN = (0.0, 3.0, -3.0)
CLOCKS = ("uptime-ns", "epoch-ms")
#: Offsets are drawn uniformly within this (ms): the search is +-1000 ms.
OFFSET_RANGE_MS = 900.0
#: The judged limits.
MAX_REFUSED = {"walk": 0.02, "slow": 0.15}
MIN_WITHIN_3_SIGMA = 0.99


def walk_error(
    dump: Path, truth: SimulationTruth
) -> tuple[SyncDiagnostics, np.ndarray, np.ndarray]:
    """The clock verdict of the dump as ``collector run`` gives it, the applied model's error
    against the truth along the walk and its stated standard error there (s, 200 points from
    the first gyro sample to the end)."""
    rec = read_dump(dump, "auto")
    sync = clock_diagnostics(rec, default_recipe(truth.layout))
    assert sync is not None
    gyro = rec.streams["gyro"]
    t_imu = np.linspace(max(truth.t0_ns, int(gyro.t_ns[0])), truth.t_end_ns, 200)
    true = (truth.time_offset_ns + truth.clock_drift * (t_imu - truth.t0_ns)) / 1e9
    ref = sync.time_offset_reference_ns or int(gyro.t_ns[0])
    model = sync.time_offset_s + sync.time_drift * ((t_imu - ref) / 1e9 + true)
    if sync.time_offset_band:
        bt = np.array([b.t_ns for b in sync.time_offset_band], float)
        sigma = np.interp(t_imu, bt, [b.stderr_s for b in sync.time_offset_band])
    else:
        sigma = np.full_like(t_imu, np.nan)
    return sync, model - true, sigma


@dataclass
class Walk:
    seed: int
    motion: str
    minutes: float
    offset_ms: float
    drift_ms_per_min: float
    clock: str
    reliable: bool
    model: str
    error_s: np.ndarray  # along the walk
    sigma_s: np.ndarray  # the stated standard error along the walk
    tolerance_s: float
    note: str

    @property
    def worst_s(self) -> float:
        return float(np.max(np.abs(self.error_s)))

    @property
    def worst_z(self) -> float:
        return float(np.max(np.abs(self.error_s) / self.sigma_s))


def one_walk(seed: int, motion: str, minutes: float, drift: float, clock_name: str) -> Walk:
    offset = float(np.random.default_rng(seed).uniform(-OFFSET_RANGE_MS, OFFSET_RANGE_MS))
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp) / "w"
        truth = simulate(dump, minutes=minutes, seed=seed, motion=motion, time_offset_ms=offset,
                         clock_drift_ms_per_min=drift, clock=clock_name)  # fmt: skip
        sync, err, sigma = walk_error(dump, truth)
        shutil.rmtree(dump)
    reliable = sync.time_offset_method == "xcorr" and sync.time_offset_reliable
    return Walk(seed, motion, minutes, offset, drift, clock_name, reliable,
                sync.time_offset_model or "none", err, sigma, sync.time_offset_tolerance_s or 0.0,
                sync.time_offset_note)  # fmt: skip


def sweep(
    seeds: int, first_seed: int, combos: list[tuple[str, float, float, str]] | None = None,
    jobs: int = 1,
) -> list[Walk]:  # fmt: skip
    """Simulate and estimate every combination (motion, minutes, drift, clock) ``seeds`` times."""
    grid = combos or list(itertools.product(MOTIONS, MINUTES, DRIFTS_MS_PER_MIN, CLOCKS))
    tasks = [(first_seed + n, *combo)
             for n, (_k, combo) in enumerate(itertools.product(range(seeds), grid))]  # fmt: skip
    if jobs <= 1:
        return [one_walk(*task) for task in tasks]
    with ProcessPoolExecutor(jobs) as pool:
        return list(pool.map(one_walk, *zip(*tasks, strict=True)))


def summary(walks: list[Walk]) -> list[str]:
    lines = []
    accepted = [w for w in walks if w.reliable]
    for motion in MOTIONS:
        of = [w for w in walks if w.motion == motion]
        refused = sum(not w.reliable for w in of)
        if of:
            share = 100 * refused / len(of)
            limit = 100 * MAX_REFUSED[motion]
            lines.append(
                f"{motion}: {refused} of {len(of)} refused ({share:.1f} %, limit {limit:g} %)"
            )
    if accepted:
        within = sum(w.worst_z <= 3.0 for w in accepted)
        over = sum(w.worst_s > w.tolerance_s for w in accepted)
        worst = max(accepted, key=lambda w: w.worst_s)
        lines.append(
            f"accepted: {len(accepted)}; error within 3 stated standard errors all along the walk "
            f"in {within} ({100 * within / len(accepted):.1f} %, limit "
            f"{100 * MIN_WITHIN_3_SIGMA:g} %); over the {worst.tolerance_s * 1e3:g} ms tolerance: "
            f"{over}; worst error {worst.worst_s * 1e3:.2f} ms"
        )
        drifting = [w for w in accepted if w.drift_ms_per_min]
        followed = sum(w.model == "drift" for w in drifting)
        lines.append(f"drifting walks accepted: {len(drifting)}, of which modelled with a drift: "
                     f"{followed}")  # fmt: skip
        constant = [w for w in accepted if not w.drift_ms_per_min]
        given = sum(w.model == "drift" for w in constant)
        lines.append(f"constant walks accepted: {len(constant)}, given a drift: {given}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=3, help="seeds per combination")
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=1, help="walks estimated at once")
    args = parser.parse_args()
    start = time.perf_counter()
    walks = sweep(args.seeds, args.first_seed, jobs=args.jobs)
    for w in walks:
        verdict = "EXIT 0" if w.reliable else "REFUSED: " + w.note[:160]
        if w.reliable and w.worst_z > 3.0:
            verdict += "  <-- over 3 sigma"
        if w.reliable and w.worst_s > w.tolerance_s:
            verdict += "  <-- over the tolerance"
        print(f"seed {w.seed} {w.motion:4} {w.minutes:4g} min {w.clock:9} {w.offset_ms:+7.1f} ms "
              f"{w.drift_ms_per_min:+g} ms/min {w.model:8}: worst {w.worst_s * 1e3:5.2f} ms "
              f"({w.worst_z:4.1f} sigma) {verdict}")  # fmt: skip
    print(f"{len(walks)} walks in {time.perf_counter() - start:.0f} s")
    for line in summary(walks):
        print(line)


if __name__ == "__main__":
    main()
