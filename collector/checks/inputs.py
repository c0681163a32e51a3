"""Input checks: the files themselves (compiled recordings and dataset members).

``readable``           the recording could be read at all (dataset folders) -- fail
``compiled_contract``  data.hdf5 datasets and info.json keys RoNIN's loader reads -- fail;
                       an IMU-only recording (no ground truth by design) needs every dataset
                       but pose/: complete, it is an ``info`` note (inference only)
``grid_uniform``       synced/time is one uniform grid (to 1 us) -- fail; other rate than
                       the recipe's ``[resample] hz`` -- warn
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from collector.checks.registry import Outcome, declare, make_check, outcome
from collector.core.errors import CollectorError
from collector.model.report import Status

if TYPE_CHECKING:
    from collector.checks.subjects import CompiledSubject


def readable(exc: CollectorError) -> Outcome:
    """A dataset member that could not be read: the error, in one line."""
    return outcome(make_check("readable", "fail", exc.one_line()))


def compiled_contract(s: CompiledSubject) -> Outcome:
    """RoNIN's loader contract, where RoNIN's files are written (its format's own verdict)."""
    comp = s.comp
    n = len(comp.time_s)
    if not comp.ronin_files:
        return outcome(
            make_check(
                "compiled_contract",
                "info",
                "RoNIN's data.hdf5 is not among the formats written: its loader contract is "
                "not judged; the checks judge the compiled recording itself",
            )
        )
    status: Status = "fail" if comp.problems else "pass"
    msg = (
        "; ".join(comp.problems)
        if comp.problems
        else f"all datasets RoNIN reads present with {n} rows; info.json complete"
    )
    imu_only = comp.sync is not None and comp.sync.ground_truth_source is None
    if imu_only and all(p.startswith("pose/") for p in comp.problems):
        # an IMU-only recording by design: valid for inference, RoNIN cannot train on it
        status = "info"
        msg = (
            f"IMU-only recording (no ground truth): every synced/ dataset RoNIN reads present "
            f"with {n} rows and info.json complete, for inference; without pose/ it cannot be "
            "used to train"
        )
    return outcome(
        make_check(
            "compiled_contract",
            status,
            msg,
            value=0 if status == "info" else len(comp.problems),
            threshold=0,
            unit="problems",
            problems=comp.problems,
        )
    )


def grid_uniform(s: CompiledSubject) -> Outcome:
    """synced/time is one uniform grid at the rate sync.json names, and the recipe's rate."""
    comp = s.comp
    n = len(comp.time_s)
    dt = np.diff(comp.time_s)
    hz_expected = comp.sync.grid_hz if comp.sync is not None else 1.0 / float(np.median(dt))
    dev = float(np.max(np.abs(dt - 1.0 / hz_expected)))
    status: Status = "fail" if (dev > 1e-6 or np.any(dt <= 0)) else "pass"
    step_err = "below 1 ns" if dev < 1e-9 else f"{dev * 1e6:.3g} us"
    msg = f"{n} rows at {hz_expected:g} Hz, largest step error {step_err}"
    if status == "pass" and abs(hz_expected / s.recipe.resample.hz - 1.0) > 1e-3:
        status = "warn"
        msg += f"; the recipe asks for {s.recipe.resample.hz:g} Hz"
    return outcome(
        make_check(
            "grid_uniform",
            status,
            msg,
            value=round(dev * 1e6, 6),
            threshold=1.0,
            unit="us",
            hz=hz_expected,
        )
    )


declare("readable", "input", "Readable", dataset=readable)
declare("compiled_contract", "input", "RoNIN file contract", compiled=compiled_contract)
declare("grid_uniform", "input", "Uniform time grid", compiled=grid_uniform)
