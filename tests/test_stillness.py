"""The one stillness detector (collector.sync.stillness), on signals whose still stretches are
known."""

from __future__ import annotations

import numpy as np
import pytest

from collector.model.streams import STANDARD_GRAVITY
from collector.sync.stillness import Stillness, find_stillness, runs, window_stats

pytestmark = pytest.mark.unit

HZ = 200.0
#: The detector's resolution is its window: a still stretch is found to the window it ends in.
WINDOW_S = 0.5
#: Gyro noise (rad/s per axis) of the simulated phone at rest, and the bias it carries.
GYRO_NOISE = 0.004
BIAS = np.array([0.01, -0.02, 0.005])
#: The mean gyro of the still windows is the bias to a few noise standard errors.
BIAS_TOLERANCE = 1e-3


def phone(moving: list[tuple[float, float]], end_s: float, seed: int = 3) -> tuple[np.ndarray, ...]:
    """Gyro and accelerometer at HZ from 0 to ``end_s``, at rest except in ``moving`` spans."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, end_s, 1.0 / HZ)
    motion = np.zeros(len(t))
    for a, b in moving:
        motion[(t >= a) & (t < b)] = 1.0
    wave = motion * np.sin(2 * np.pi * 1.7 * t)
    gyro = BIAS + wave[:, None] * [0.8, 0.5, 1.1] + rng.normal(0, GYRO_NOISE, (len(t), 3))
    acce = [0.0, 0.0, STANDARD_GRAVITY] + wave[:, None] * [1.5, 2.0, 3.0]
    return t, gyro, acce + rng.normal(0, 0.03, (len(t), 3))


def detect(t: np.ndarray, gyro: np.ndarray, acce: np.ndarray, min_s: float = 1.0) -> Stillness:
    return find_stillness(
        t, acce, t, gyro, window_s=WINDOW_S, gyro_std=0.05, acce_std=0.25, min_s=min_s
    )


def test_still_windows_are_the_still_stretches_to_the_window() -> None:
    # still 0-6 s, moving 6-9 s, a 0.6 s pause (too short to be rest), moving to 12 s, still after
    t, gyro, acce = phone([(6.0, 9.0), (9.6, 12.0)], 15.0)
    still = detect(t, gyro, acce)
    assert still.static_start_s == 6.0  # motion starts on a window edge: exact
    starts, lengths = runs(still.still)
    found = [
        (still.starts[a], still.starts[a] + n * WINDOW_S)
        for a, n in zip(starts, lengths, strict=True)
    ]
    assert found == [(0.0, 6.0), (12.0, 15.0)]
    weights = still.gyro_weight[still.still][:, None]
    bias = (still.gyro_mean[still.still] * weights).sum(axis=0) / weights.sum()
    np.testing.assert_allclose(bias, BIAS, atol=BIAS_TOLERANCE)
    np.testing.assert_allclose(still.acce_mean[still.still].mean(axis=0)[2], STANDARD_GRAVITY,
                               atol=0.01)  # fmt: skip
    assert not still.still[np.searchsorted(still.starts, 9.0)]
    # the pause counts once the minimum stretch is shorter than it
    assert detect(t, gyro, acce, min_s=0.5).still[np.searchsorted(still.starts, 9.0)]


def test_a_moving_phone_is_never_still_and_a_nan_does_not_spread() -> None:
    t, gyro, acce = phone([(0.0, 10.0)], 10.0)
    assert not detect(t, gyro, acce).still.any()
    t, gyro, acce = phone([], 4.0)
    gyro[100] = np.nan  # one corrupt sample: its window judges the others
    still = detect(t, gyro, acce)
    assert still.still.all() and still.static_start_s == 4.0


def test_window_stats_count_mean_and_std_exactly() -> None:
    t = np.arange(10.0)
    v = np.column_stack([t, np.where(t < 5, 1.0, 3.0)])
    counts, mean, std = window_stats(t, v, np.array([0.0, 5.0, 10.0, 20.0]))
    assert counts.tolist() == [5, 5, 0]
    np.testing.assert_allclose(mean[:2], [[2.0, 1.0], [7.0, 3.0]], atol=1e-12)
    np.testing.assert_allclose(std[:2], [[np.sqrt(2.0), 0.0], [np.sqrt(2.0), 0.0]], atol=1e-12)
    assert np.isnan(mean[2]).all()
