"""The row-wise arithmetic the checks and the sync stage share, computed column by column for
speed: each must give numpy's own result to the bit (numpy is the truth here), whatever the
memory layout of its input, and the ground-truth speed must never span a tracking gap."""

from __future__ import annotations

import numpy as np
import pytest

from collector.checks.derived import speed_series
from collector.checks.figures import interval_histogram
from collector.checks.measure import column_ranges
from collector.core import blocks
from collector.core.quat import normalize, row_norm
from collector.model.streams import PLAUSIBLE_BLOCK_ROWS, PLAUSIBLE_LIMIT, plausible
from collector.sync.stillness import window_stats

pytestmark = pytest.mark.unit


def _layouts(v: np.ndarray) -> list[np.ndarray]:
    """``v`` row-major, column-major, every third row, and as columns of a wider array."""
    return [v, np.asfortranarray(v), v[::3], np.hstack([v, v])[:, v.shape[1] :]]


def test_row_blocks_cover_the_rows_in_order_each_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """Blocks of the size read at the call (a patch takes effect), or of the size asked; the
    last one shorter, none empty."""
    monkeypatch.setattr(blocks, "BLOCK_ROWS", 7)
    assert [(s.start, s.stop) for s in blocks.row_blocks(20)] == [(0, 7), (7, 14), (14, 20)]
    assert [(s.start, s.stop) for s in blocks.row_blocks(14)] == [(0, 7), (7, 14)]
    assert [(s.start, s.stop) for s in blocks.row_blocks(5, 2)] == [(0, 2), (2, 4), (4, 5)]
    assert list(blocks.row_blocks(0)) == []
    assert [(s.start, s.stop) for s in blocks.row_blocks(1)] == [(0, 1)]


@pytest.mark.parametrize("cols", [1, 2, 3, 4, 7])
@pytest.mark.parametrize("scale", [1.0, 1e-3, 1e150])
def test_row_norm_is_numpys_norm_to_the_bit(cols: int, scale: float) -> None:
    rng = np.random.default_rng(cols)
    v = rng.normal(size=(20_011, cols)) * scale * rng.uniform(0.1, 10.0, cols)
    v[5] = np.nan
    v[7, 0] = np.inf
    for arr in _layouts(v):
        np.testing.assert_array_equal(row_norm(arr), np.linalg.norm(arr, axis=-1))
    for q in (v[0], v[:0]):  # one row, no rows
        np.testing.assert_array_equal(row_norm(q), np.linalg.norm(q, axis=-1))


def test_normalize_is_the_division_by_numpys_norm() -> None:
    q = np.random.default_rng(1).normal(size=(10_007, 4))
    for arr in _layouts(q):
        np.testing.assert_array_equal(
            normalize(arr), arr / np.linalg.norm(arr, axis=-1, keepdims=True)
        )
    np.testing.assert_array_equal(normalize(q[3]), q[3] / np.linalg.norm(q[3]))


@pytest.mark.parametrize("cols", [1, 2, 3])
def test_column_ranges_are_numpys_nan_reductions_down_the_rows(cols: int) -> None:
    v = np.random.default_rng(cols).normal(size=(10_007, cols)) * 100
    v[3] = np.nan
    v[11, 0] = -np.inf
    for arr in _layouts(v):
        expected = np.nanmax(arr, axis=0) - np.nanmin(arr, axis=0)
        np.testing.assert_array_equal(column_ranges(arr), expected)
    np.testing.assert_array_equal(column_ranges(v[:1]), np.zeros(cols))  # one row


@pytest.mark.parametrize("kind", ["acce", "position", "finite"])
@pytest.mark.parametrize("n", [1, PLAUSIBLE_BLOCK_ROWS, 2 * PLAUSIBLE_BLOCK_ROWS + 7])
def test_plausible_in_blocks_is_the_whole_arrays_test(kind: str, n: int) -> None:
    rng = np.random.default_rng(n)
    v = rng.normal(size=(n, 3)) * 1500.0  # some beyond the acce limit
    v[rng.integers(0, n, 5), rng.integers(0, 3, 5)] = np.nan
    v[rng.integers(0, n, 3), 1] = -np.inf
    v[PLAUSIBLE_BLOCK_ROWS - 1 : n : PLAUSIBLE_BLOCK_ROWS, 0] = np.nan  # each block's last row
    v[PLAUSIBLE_BLOCK_ROWS:n:PLAUSIBLE_BLOCK_ROWS, 2] = np.inf  # and the next one's first
    for arr in _layouts(v):
        limit = PLAUSIBLE_LIMIT.get(kind, np.inf)
        finite = np.isfinite(arr).all(axis=1)
        expected = finite & (np.abs(arr) <= limit).all(axis=1) if np.isfinite(limit) else finite
        np.testing.assert_array_equal(plausible(arr, kind), expected)


def test_window_stats_leave_out_every_row_with_a_non_finite_value() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(2000) / 100.0
    v = rng.normal(size=(2000, 3))
    v[[10, 500, 1999], [0, 1, 2]] = [np.nan, np.inf, -np.inf]
    edges = np.arange(0.0, 20.5, 1.0)
    counts, mean, std = window_stats(t, v, edges)
    ok = np.all(np.isfinite(v), axis=1)
    for i in range(len(edges) - 1):
        inside = (t >= edges[i]) & (t < edges[i + 1]) & ok
        assert counts[i] == inside.sum()
        np.testing.assert_allclose(mean[i], v[inside].mean(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(std[i], v[inside].std(axis=0), rtol=0, atol=1e-12)


#: The speed of a straight walk at constant speed is that speed to rounding.
SPEED_TOLERANCE_MPS = 1e-9


def test_speed_never_spans_a_gap_and_reads_a_constant_walk() -> None:
    """Three stretches at 1, 2 and 3 m/s, 100 Hz, split by gaps of 2 and 5 s: each sample's
    speed is its own stretch's (measured inside it only), NaN where less than half the baseline
    fits in the stretch."""
    t_parts, x_parts, speeds = [], [], (1.0, 2.0, 3.0)
    start, x0 = 0.0, 0.0
    for v, gap in zip(speeds, (2.0, 5.0, 0.0), strict=True):
        t = start + np.arange(1000) / 100.0
        t_parts.append(t)
        x_parts.append(x0 + v * (t - start))
        start, x0 = t[-1] + gap, x_parts[-1][-1] + 50.0  # a jump across the gap
    t = np.concatenate(t_parts)
    pos = np.column_stack([np.concatenate(x_parts), np.zeros(len(t))])
    speed = speed_series(t, pos, gap_s=0.5, baseline_s=1.0)
    for k, v in enumerate(speeds):
        part = speed[1000 * k : 1000 * (k + 1)]
        np.testing.assert_allclose(part, v, rtol=0, atol=SPEED_TOLERANCE_MPS)
    short = speed_series(t[:30], pos[:30], gap_s=0.5, baseline_s=1.0)  # 0.29 s: too short
    assert np.isnan(short).all()


@pytest.mark.parametrize("n", [3, 4, 10_001, 10_002])
def test_interval_histogram_reordering_in_place_is_the_plain_formula(n: int) -> None:
    """Median, 99.5th percentile, counts and gaps as numpy gives them on a copy of the intervals
    (jitter, a gap, a backward and a repeated stamp), and the stamps left as they were."""
    rng = np.random.default_rng(n)
    t_ns = np.cumsum(rng.normal(5e6, 2e5, n).astype(np.int64))
    t_ns[n // 2 :] += 400_000_000
    t_ns[1] = t_ns[0]
    t_ns[-1] = t_ns[-2] - 1000
    before = t_ns.copy()
    hist = interval_histogram(t_ns, 200.0, 0.1)
    assert hist is not None
    np.testing.assert_array_equal(t_ns, before)
    d = np.diff(t_ns).astype(np.float64) / 1e6
    med = float(np.median(d))
    hi = max(2.5 * max(med, 5.0), float(np.percentile(d, 99.5)), 1e-3)
    counts, edges = np.histogram(np.clip(d, 0, hi), bins=80, range=(0, hi))
    assert (hist.median_ms, hist.nominal_ms, hist.over_gap) == (med, 5.0, np.sum(d > 100.0))
    np.testing.assert_array_equal(hist.counts, counts)
    np.testing.assert_array_equal(hist.edges_ms, edges)


def _window_stats_whole(t: np.ndarray, v: np.ndarray, edges: np.ndarray):
    """The window statistics from running sums over the whole array at once (the formula)."""
    v = v.reshape(len(v), -1)
    ok = np.all(np.isfinite(v), axis=1)
    idx = np.searchsorted(t, edges)
    c_ok = np.concatenate([[0], np.cumsum(ok)])
    counts = c_ok[idx[1:]] - c_ok[idx[:-1]]
    ref = v[ok].mean(axis=0)
    d = np.where(ok[:, None], v - ref, 0.0)
    cs, cs2 = np.zeros((len(v) + 1, v.shape[1])), np.zeros((len(v) + 1, v.shape[1]))
    np.cumsum(d, axis=0, out=cs[1:])
    np.cumsum(d * d, axis=0, out=cs2[1:])
    n = np.maximum(counts, 1)[:, None]
    mean = (cs[idx[1:]] - cs[idx[:-1]]) / n
    var = np.maximum((cs2[idx[1:]] - cs2[idx[:-1]]) / n - mean**2, 0.0)
    mean[counts == 0] = np.nan
    var[counts == 0] = np.nan
    return counts, mean + ref, np.sqrt(var)


@pytest.mark.parametrize("block_rows", [7, 64, 65_536])
def test_window_stats_in_blocks_are_the_whole_arrays_sums_to_the_bit(
    block_rows: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(blocks, "BLOCK_ROWS", block_rows)
    rng = np.random.default_rng(block_rows)
    t = np.sort(rng.uniform(0.0, 60.0, 5003))
    v = rng.normal(size=(5003, 3)) * [1e3, 1.0, 1e-3] + [9.8, 0.0, -3.0]
    v[[3, 400, 4999]] = np.nan
    edges = np.concatenate([[-1.0], np.arange(0.0, 61.0, 0.7)])  # a first window before t[0]
    clean = rng.normal(size=v.shape)  # every row finite
    for arr in (v, np.asfortranarray(v), v[:, :1], clean, np.asfortranarray(clean)):
        got, want = window_stats(t, arr, edges), _window_stats_whole(t, arr, edges)
        for mine, whole in zip(got, want, strict=True):
            np.testing.assert_array_equal(mine, whole)


def _speed_whole(t_s: np.ndarray, pos: np.ndarray, gap_s: float, baseline_s: float) -> np.ndarray:
    """The speed of every sample at once, each sample's stretch from a cumulative count."""
    n = len(t_s)
    breaks = np.flatnonzero(np.diff(t_s) > gap_s) + 1
    seg = np.zeros(n, np.int64)
    seg[breaks] = 1
    np.cumsum(seg, out=seg)
    first = np.concatenate([[0], breaks])[seg]
    last = np.concatenate([breaks - 1, [n - 1]])[seg]
    lo = np.maximum(t_s - baseline_s / 2, t_s[first])
    hi = np.minimum(t_s + baseline_s / 2, t_s[last])
    p_lo = np.column_stack([np.interp(lo, t_s, pos[:, k]) for k in range(pos.shape[1])])
    p_hi = np.column_stack([np.interp(hi, t_s, pos[:, k]) for k in range(pos.shape[1])])
    span = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = np.linalg.norm(p_hi - p_lo, axis=1) / span
    speed[span < 0.5 * baseline_s] = np.nan
    return speed


@pytest.fixture(params=[7, 1000, 65_536])
def block_rows(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> int:
    """The block size (:data:`blocks.BLOCK_ROWS`) patched to a few rows, to a size that does not
    divide the arrays and to the default: block edges fall everywhere."""
    monkeypatch.setattr(blocks, "BLOCK_ROWS", request.param)
    return int(request.param)


def test_speed_in_blocks_is_the_whole_arrays_to_the_bit(block_rows: int) -> None:

    rng = np.random.default_rng(block_rows)
    dt = rng.uniform(0.004, 0.006, 20_000)
    dt[[3, 2500, 2501, 9000, 19_990]] = [1.0, 2.0, 0.7, 3.0, 1.5]  # two in a row, one near the end
    t = np.cumsum(dt)
    pos = np.cumsum(rng.normal(size=(len(t), 3)) * 0.01, axis=0)
    pos[[100, 7000]] = np.nan
    for arr in (pos, np.asfortranarray(pos), pos[:, :2], np.hstack([pos, pos])[:, 3:5]):
        np.testing.assert_array_equal(
            speed_series(t, arr, 0.5, 1.0), _speed_whole(t, arr, 0.5, 1.0)
        )
        np.testing.assert_array_equal(
            speed_series(t, arr, 0.5, 0.1), _speed_whole(t, arr, 0.5, 0.1)
        )


def test_unflip_signs_in_blocks_are_unflips_to_the_bit(block_rows: int) -> None:
    from collector.checks.sync import unflip_signs
    from collector.core.quat import unflip

    rng = np.random.default_rng(block_rows)
    q = rng.normal(size=(5003, 4)) * rng.uniform(0.5, 2.0, (5003, 1))
    q[rng.uniform(size=5003) < 0.3] *= -1.0  # many sign flips, across block edges too
    q[[17, 4000]] = np.nan
    every = np.arange(len(q))
    for at in (every, every[::13], np.array([0, len(q) - 1])):
        want = unflip(normalize(q))[at]
        got = normalize(q[at]) * unflip_signs(q, at)[:, None]
        np.testing.assert_array_equal(got, want)


def test_sums_before_in_blocks_are_the_whole_cumulative_sum_to_the_bit(block_rows: int) -> None:
    from collector.checks.sync import sums_before

    rng = np.random.default_rng(block_rows)
    v = rng.normal(size=(5003, 3)) * [1e3, 1.0, 1e-3] + [9.8, 0.0, -3.0]
    v[[3, 400, 4999], [0, 2, 1]] = np.nan
    keep = rng.uniform(size=len(v)) > 0.1
    at = np.concatenate([[0, 1], rng.integers(0, len(v), 50), [len(v) - 1, len(v)]])
    for arr in (v, np.asfortranarray(v), np.hstack([v, v])[:, 2:5]):
        whole = np.vstack([np.zeros((1, 3)), np.cumsum(np.nan_to_num(arr), axis=0)])
        np.testing.assert_array_equal(sums_before(arr, at), whole[at])
        keep_finite = keep & np.isfinite(arr).all(axis=1)
        kept = np.cumsum(np.where(keep_finite[:, None], arr, 0.0), axis=0)
        np.testing.assert_array_equal(
            sums_before(arr, at[at > 0], keep_finite), kept[at[at > 0] - 1]
        )


def test_ronin_frames_in_blocks_are_the_whole_arrays_to_the_bit(block_rows: int) -> None:
    """The world-frame acce and gyro and the ground-truth orientation, built a block at a time,
    are RoNIN's loader's whole-array products."""
    from collector.checks.subjects import RoninFrames
    from collector.core.quat import multiply, rotate
    from collector.io.formats.ronin.loader_view import init_rotor

    rng = np.random.default_rng(block_rows)
    n = 5003
    ori, grv = rng.normal(size=(n, 4)), rng.normal(size=(n, 4))
    acce, gyro = rng.normal(size=(n, 3)) * 9.8, rng.normal(size=(n, 3))
    acce[9] = np.nan
    start_cal = normalize(rng.normal(size=4))
    bias, acce_bias, acce_scale = rng.normal(size=3), rng.normal(size=3), rng.uniform(0.9, 1.1, 3)
    rotor = init_rotor(normalize(ori[:1]), start_cal, normalize(grv[:1]))
    frames = RoninFrames(
        np.arange(n) / 200.0, ori, grv, acce, gyro, start_cal, rotor, bias, acce_bias, acce_scale
    )
    q_gt = multiply(normalize(ori), start_cal)
    q_est = multiply(init_rotor(normalize(ori), start_cal, normalize(grv)), normalize(grv))
    np.testing.assert_array_equal(
        frames.world_acce(), rotate(q_est, acce_scale * (acce - acce_bias))
    )
    world_gyro, q = frames.world_gyro()
    np.testing.assert_array_equal(q, q_gt)
    np.testing.assert_array_equal(world_gyro, rotate(q_gt, gyro - bias))
    rows = np.arange(0, n, 97)
    np.testing.assert_array_equal(frames.q_est(rows), q_est[rows])
    np.testing.assert_array_equal(frames.q_gt(rows), q_gt[rows])


@pytest.mark.parametrize("block_rows", [7, 65_536], indirect=True)
def test_world_gravity_reads_the_same_from_any_layout(block_rows: int) -> None:
    """The mean, the running tilt and the window means are those of the rows as numpy sums them
    in a row-major copy, whether the world-frame acce is row-major or a view of a wider array
    (what a quaternion rotation returns), with or without implausible rows."""
    from collector.checks.sync import world_gravity_check
    from collector.model.recipe import CheckSettings

    rng = np.random.default_rng(3)
    t = np.arange(20_000) / 200.0
    acce = rng.normal(size=(len(t), 3)) * 0.5 + [0.1, -0.2, 9.8]
    wild = acce.copy()
    wild[[5, 7000]] = [1e6, 0.0, 0.0]
    for arr in (acce, wild):
        found = [
            world_gravity_check(t, layout, CheckSettings())
            for layout in (arr, np.hstack([np.zeros((len(t), 1)), arr])[:, 1:])
        ]
        assert found[0].checks == found[1].checks
        for key, value in found[0].figures["world"].items():
            np.testing.assert_array_equal(value, found[1].figures["world"][key])
