"""Regenerate ``sample_data/``: a one-minute simulated ARCore walk (IMU at 500 Hz) with its truth.

Run: python sample_data/make_sample_data.py
The files are deterministic for the seed, so regenerating changes nothing unless the simulator did.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from collector.testing.simulate import simulate

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "walk_arcore"


def main() -> None:
    if SAMPLE.exists():
        shutil.rmtree(SAMPLE)
    truth = simulate(SAMPLE, minutes=1.0, layout="arcore-android", seed=1, imu_hz=500.0)
    print(f"wrote {SAMPLE} (time offset {truth.time_offset_ns / 1e6:+.1f} ms)")


if __name__ == "__main__":
    main()
