"""Resampling onto the exact grid, and gap/segment planning: unit and property tests."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collector.core import quat
from collector.core.errors import SyncError
from collector.core.timing import find_gaps
from collector.sync.resample import grid, interp_linear, interp_slerp, period_ns, snap_inward
from collector.sync.segments import plan_segments

#: Interpolation at the source's own sample times reproduces it to rounding.
REPRODUCE_TOLERANCE = 1e-9
#: Quaternion outputs have unit norm to rounding.
UNIT_NORM_TOLERANCE = 1e-12
#: Rotating then interpolating equals interpolating then rotating, to rounding (deg).
COMMUTE_TOLERANCE_DEG = 1e-9
#: A rotation distance is exact to rounding at every angle (2 arccos |a . b| was off by 3e-8 rad
#: near zero).
DISTANCE_TOLERANCE_RAD = 1e-14
NS = 1_000_000_000

times_st = st.lists(
    st.integers(min_value=1_000_000, max_value=50_000_000), min_size=2, max_size=40
).map(lambda steps: np.cumsum(np.array([10**15, *steps], dtype=np.int64)))


def random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    return quat.normalize(rng.normal(size=(n, 4)))


def smooth_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random walk of small rotations: neighbours well under 180 deg apart."""
    steps = quat.from_rotvec(rng.normal(scale=0.3, size=(n, 3)))
    q = np.empty((n, 4))
    q[0] = random_quats(rng, 1)[0]
    for i in range(1, n):  # test data only
        q[i] = quat.multiply(q[i - 1], steps[i])
    return q


# --- grid --------------------------------------------------------------------------------------


def test_period_is_exact_integer_nanoseconds() -> None:
    assert period_ns(200.0) == 5_000_000
    assert period_ns(100.0) == 10_000_000
    with pytest.raises(SyncError):
        period_ns(0.0)


@given(
    start=st.integers(min_value=0, max_value=2**60),
    length=st.integers(min_value=0, max_value=10**10),
    step=st.sampled_from([5_000_000, 2_500_000, 10_000_000, 3_333_333]),
)
def test_grid_is_an_exact_integer_range_inside_the_span(start: int, length: int, step: int) -> None:
    t = grid(start, start + length, step)
    assert t.dtype == np.int64
    if len(t):
        assert t[0] >= start and t[-1] <= start + length
        assert np.all(np.diff(t) == step)
        assert np.all(t % step == 0)  # multiples of the period: segments of a recording align
        assert t[0] - start < step and start + length - t[-1] < step


# --- linear ------------------------------------------------------------------------------------


@given(times_st, st.integers(0, 2**32 - 1))
def test_linear_reproduces_input_at_source_times(t: np.ndarray, seed: int) -> None:
    v = np.random.default_rng(seed).normal(size=(len(t), 3))
    out = interp_linear(t, v, t)
    np.testing.assert_allclose(out, v, atol=REPRODUCE_TOLERANCE, rtol=0)


@given(times_st, st.floats(-5, 5), st.floats(-5, 5))
def test_linear_is_exact_for_linear_signals(t: np.ndarray, a: float, b: float) -> None:
    rel = (t - t[0]).astype(np.float64) / NS
    v = (a + b * rel)[:, None]
    dst = np.linspace(t[0], t[-1], 57).astype(np.int64)
    out = interp_linear(t, v, dst)
    expect = a + b * (dst - t[0]).astype(np.float64) / NS
    np.testing.assert_allclose(out[:, 0], expect, atol=1e-9)


def test_linear_refuses_to_extrapolate() -> None:
    t = np.array([0, 10, 20], dtype=np.int64) + 10**15
    v = np.zeros((3, 3))
    with pytest.raises(SyncError, match="extrapolate"):
        interp_linear(t, v, np.array([t[0] - 1]))
    with pytest.raises(SyncError, match="extrapolate"):
        interp_linear(t, v, np.array([t[-1] + 1]))


def test_linear_keeps_nanosecond_precision_on_large_stamps() -> None:
    # epoch-ns stamps (1.7e18) are beyond float64's integer precision; weights must still be exact
    t0 = 1_724_943_314_323_000_064
    t = np.array([t0, t0 + 1000], dtype=np.int64)
    v = np.array([[0.0], [1000.0]])
    out = interp_linear(t, v, np.array([t0 + 1, t0 + 999], dtype=np.int64))
    np.testing.assert_allclose(out[:, 0], [1.0, 999.0], atol=1e-9)


# --- slerp -------------------------------------------------------------------------------------


@given(times_st, st.integers(0, 2**32 - 1))
def test_slerp_reproduces_input_at_source_times(t: np.ndarray, seed: int) -> None:
    q = random_quats(np.random.default_rng(seed), len(t))
    out = interp_slerp(t, q, t)
    assert np.all(quat.angle_deg(out, q) < 1e-5)


@settings(max_examples=50)
@given(times_st, st.integers(0, 2**32 - 1))
def test_slerp_commutes_with_a_global_rotation(t: np.ndarray, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = smooth_quats(rng, len(t))
    r = random_quats(rng, 1)[0]
    dst = np.sort(rng.integers(t[0], t[-1] + 1, 31)).astype(np.int64)
    left = interp_slerp(t, quat.multiply(r, q), dst)
    right = quat.multiply(r, interp_slerp(t, q, dst))
    assert np.all(quat.angle_deg(left, right) < COMMUTE_TOLERANCE_DEG)
    # and on the right (a fixed body-frame rotation, like camera-to-IMU)
    left = interp_slerp(t, quat.multiply(q, r), dst)
    right = quat.multiply(interp_slerp(t, q, dst), r)
    assert np.all(quat.angle_deg(left, right) < COMMUTE_TOLERANCE_DEG)


@given(times_st, st.integers(0, 2**32 - 1))
def test_slerp_output_is_unit_and_sign_continuous(t: np.ndarray, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = smooth_quats(rng, len(t))
    q *= rng.choice([-1.0, 1.0], (len(t), 1))  # random signs, as recorders write them
    dst = np.linspace(t[0], t[-1], 200).astype(np.int64)
    out = interp_slerp(t, q, dst)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=UNIT_NORM_TOLERANCE)
    assert np.all(np.einsum("ij,ij->i", out[1:], out[:-1]) > 0)


def test_slerp_midpoint_takes_the_shorter_arc() -> None:
    t = np.array([0, 2], dtype=np.int64)
    a = quat.IDENTITY
    b = -quat.from_axis_angle([0, 0, 1], np.radians(40))  # same rotation as +40 deg, other sign
    mid = interp_slerp(t, np.vstack([a, b]), np.array([1], dtype=np.int64))
    expect = quat.from_axis_angle([0, 0, 1], np.radians(20))
    assert quat.angle_deg(mid[0], expect) < 1e-9


@pytest.mark.parametrize("angle_rad", [1e-9, 1e-6, 1e-3, 1.0, 3.0])
def test_rotation_distance_is_exact_at_small_angles(angle_rad: float) -> None:
    rng = np.random.default_rng(3)
    a = random_quats(rng, 50)
    axis = quat.normalize(np.hstack([np.zeros((50, 1)), rng.normal(size=(50, 3))]))[:, 1:]
    b = -quat.multiply(a, quat.from_rotvec(axis * angle_rad))  # other sign, same rotation
    got = np.radians(quat.angle_deg(a, b))
    np.testing.assert_allclose(got, angle_rad, rtol=0, atol=DISTANCE_TOLERANCE_RAD)


def test_slerp_refuses_to_extrapolate() -> None:
    t = np.array([0, 10], dtype=np.int64)
    with pytest.raises(SyncError, match="extrapolate"):
        interp_slerp(t, np.vstack([quat.IDENTITY, quat.IDENTITY]), np.array([11]))


@pytest.mark.unit
@pytest.mark.parametrize("block", [1, 2, 7, 64])
def test_slerp_in_blocks_gives_the_whole_slerps_figures(
    monkeypatch: pytest.MonkeyPatch, block: int
) -> None:
    """Blocks of the grid slerped from their own source samples: the same bits as one slerp of
    the whole grid, with grid points on source stamps, between them and at both ends."""
    from collector.core import blocks

    rng = np.random.default_rng(3)
    t_src = 10**15 + np.cumsum(rng.integers(1, 40_000_000, 300)).astype(np.int64)
    q = quat.unflip(quat.normalize(rng.normal(size=(300, 4))))
    t_dst = np.unique(
        np.concatenate([
            rng.integers(t_src[0], t_src[-1], 400), t_src[::5], [t_src[0], t_src[-1]]
        ])
    ).astype(np.int64)  # fmt: skip
    whole = quat.unflip(quat.slerp(t_src, q, t_dst))
    monkeypatch.setattr(blocks, "BLOCK_ROWS", block)
    blocked = interp_slerp(t_src, q, t_dst)
    assert np.array_equal(blocked, whole)
    tail = t_dst[t_dst >= t_src[-2]]  # a grid within the last source interval
    assert np.array_equal(interp_slerp(t_src, q, tail), quat.unflip(quat.slerp(t_src, q, tail)))


# --- gaps and segments -------------------------------------------------------------------------

STEP = 5_000_000


def regular(start_s: float, end_s: float, hz: float) -> np.ndarray:
    return np.arange(round(start_s * NS), round(end_s * NS) + 1, round(NS / hz), dtype=np.int64)


def plan(streams: dict[str, np.ndarray], gaps: dict[str, float], **kw: float) -> object:
    args = {"margin_s": 0.05, "skip_front_s": 0.0, "skip_end_s": 0.0, "min_s": 10.0} | kw
    return plan_segments(
        streams,
        {k: round(v * NS) for k, v in gaps.items()},
        step_ns=STEP,
        margin_ns=round(args["margin_s"] * NS),
        skip_front_ns=round(args["skip_front_s"] * NS),
        skip_end_ns=round(args["skip_end_s"] * NS),
        min_length_ns=round(args["min_s"] * NS),
    )


def test_find_gaps_reports_last_before_and_first_after() -> None:
    t = np.concatenate([regular(0, 1, 100), regular(1.5, 2, 100), regular(2.2, 3, 100)])
    gaps = find_gaps(t, round(0.1 * NS))
    assert gaps.dtype == np.int64  # exact nanoseconds on int64 stamps
    assert gaps.tolist() == [[1 * NS, NS // 2], [2 * NS, round(0.2 * NS)]]
    plan = plan_segments({"imu": t}, {"imu": round(0.1 * NS)}, step_ns=5_000_000, margin_ns=0,
                         skip_front_ns=0, skip_end_ns=0, min_length_ns=0)  # fmt: skip
    assert [(g.start_ns, g.end_ns) for g in plan.splits] == [
        (NS, 3 * NS // 2),
        (2 * NS, 11 * NS // 5),
    ]
    # the same definition on float seconds (the checks): a step equal to the threshold is no gap
    t_s = np.array([0.0, 0.25, 0.5, 1.5, 1.75, 2.0])
    assert find_gaps(t_s, 0.25).tolist() == [[0.5, 1.0]]
    assert find_gaps(t_s[:1], 0.1).shape == (0, 2) and find_gaps(t_s, 2.0).shape == (0, 2)


def test_snap_inward_gives_the_grid_ends_on_arrays_too() -> None:
    step = 5_000_000
    lo = np.array([0, 1, 4_999_999, 5_000_000, 12_345_678_901], dtype=np.int64)
    hi = lo + np.array([0, 10_000_000, 1, 4_999_999, 3 * step], dtype=np.int64)
    first, last = snap_inward(lo, hi, step)
    assert first.tolist() == [0, 5_000_000, 5_000_000, 5_000_000, 12_350_000_000]
    assert last.tolist() == [0, 10_000_000, 5_000_000, 5_000_000, 12_360_000_000]
    for a, b, f, la in zip(lo, hi, first, last, strict=True):
        t = grid(int(a), int(b), step)
        assert (t[0], t[-1]) == (f, la) if len(t) else f > la


def test_common_span_with_margin_and_grid_alignment() -> None:
    p = plan({"a": regular(0.0011, 60, 400), "b": regular(2.0, 58.0, 30)}, {"a": 0.1, "b": 0.5})
    assert len(p.kept) == 1 and not p.splits
    seg = p.kept[0]
    assert seg.start_ns >= 2.05 * NS and seg.end_ns <= 57.95 * NS
    assert seg.start_ns % STEP == 0 and seg.end_ns % STEP == 0


def test_pose_gap_longer_than_threshold_splits_and_shorter_bridges() -> None:
    pose = np.concatenate([regular(0, 30, 30), regular(30.4, 50, 30), regular(51, 80, 30)])
    p = plan({"imu": regular(0, 80, 400), "pose": pose}, {"imu": 0.1, "pose": 0.5})
    assert len(p.splits) == 1 and p.splits[0].stream == "pose"  # 0.4 s bridged, 1 s split
    assert len(p.kept) == 2
    assert p.kept[0].end_ns < 50 * NS < 51 * NS < p.kept[1].start_ns


def test_short_segments_are_dropped_with_a_reason() -> None:
    imu = np.concatenate([regular(0, 30, 400), regular(30.2, 35, 400), regular(35.5, 70, 400)])
    p = plan({"imu": imu}, {"imu": 0.1})
    assert len(p.kept) == 2 and len(p.dropped) == 1
    span, reason = p.dropped[0]
    assert "min_segment_s" in reason
    assert span.start_ns == round(30.2 * NS)


def test_trims_apply_to_each_segment() -> None:
    imu = np.concatenate([regular(0, 30, 400), regular(31, 60, 400)])
    p = plan({"imu": imu}, {"imu": 0.1}, skip_front_s=2.0, skip_end_s=3.0)
    assert [round(s.start_ns / NS, 2) for s in p.kept] == [2.05, 33.05]
    assert [round(s.end_ns / NS, 2) for s in p.kept] == [26.95, 56.95]


def test_overlapping_gaps_of_several_streams_merge() -> None:
    a = np.concatenate([regular(0, 20, 400), regular(21, 60, 400)])
    b = np.concatenate([regular(0, 20.5, 30), regular(22, 60, 30)])
    p = plan({"a": a, "b": b}, {"a": 0.1, "b": 0.5})
    assert len(p.kept) == 2
    assert p.kept[1].start_ns >= 22 * NS


@pytest.mark.parametrize("edge", ["start", "end"])
def test_a_gap_across_an_end_of_the_common_span_is_no_negative_piece(edge: str) -> None:
    """The IMU's gap runs past where the ground truth begins (or ends): the piece between the
    common start and the gap's start was planned backwards, and 'dropped -570.02 s at [a, b]'
    printed with a > b."""
    imu = np.concatenate([regular(0, 60, 400), regular(630, 700, 400)])
    pose = regular(629.5, 700, 30) if edge == "start" else regular(0, 60.5, 30)
    p = plan({"imu": imu, "pose": pose}, {"imu": 0.1, "pose": 0.5})
    assert not p.dropped and len(p.kept) == 1
    seg = p.kept[0]
    assert (seg.start_ns > 630 * NS) if edge == "start" else (seg.end_ns < 60 * NS)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.lists(st.tuples(st.integers(0, 4_000), st.integers(1, 400)), min_size=1, max_size=5),
        min_size=1,
        max_size=4,
    ),
    st.integers(0, 3),
)
def test_every_planned_span_runs_forward_inside_the_common_span(pieces, min_s: int) -> None:
    """Streams of random pieces (start and length in 0.1 s): every kept and dropped span has a
    length of at least zero and lies inside the span all streams share."""
    streams = {
        f"s{k}": np.unique(np.concatenate([regular(a / 10, (a + n) / 10, 20) for a, n in runs]))
        for k, runs in enumerate(pieces)
    }
    p = plan(streams, dict.fromkeys(streams, 0.2), min_s=float(min_s), margin_s=0.0)
    spans = p.kept + [span for span, _ in p.dropped]
    for span in spans:
        assert span.duration_s >= 0
        assert p.common is not None
        assert p.common.start_ns <= span.start_ns <= span.end_ns <= p.common.end_ns


def test_no_common_span_gives_no_plan() -> None:
    p = plan({"a": regular(0, 10, 100), "b": regular(20, 30, 100)}, {"a": 0.1, "b": 0.1})
    assert p.common is None and not p.kept


def test_column_major_interpolation_gives_the_same_bits() -> None:
    """Column-major output (the writers' layout) has the row-major figures, bit for bit."""
    rng = np.random.default_rng(3)
    t_src = np.cumsum(rng.integers(1_800_000, 2_200_000, size=5000)).astype(np.int64)
    values = rng.normal(size=(5000, 3)) * 9.8
    t_dst = np.arange(t_src[0], t_src[-1], 5_000_000, dtype=np.int64)
    c = interp_linear(t_src, values, t_dst)
    f = interp_linear(t_src, values, t_dst, order="F")
    assert f.flags.f_contiguous and c.flags.c_contiguous
    assert np.array_equal(c, f)


@pytest.mark.parametrize("targets", [50, 4000])  # fewer than half the sources, and more
def test_slerp_normalises_the_same_whether_it_gathers_first(targets: int) -> None:
    """Slerp normalises only the rows it reads when they are fewer: the figures of normalising
    the whole source first (the straightforward order, written out here)."""
    rng = np.random.default_rng(4)
    t_src = np.cumsum(rng.integers(4_000_000, 6_000_000, size=1000)).astype(np.int64)
    q_src = rng.normal(size=(1000, 4)) * 0.3 + [1.0, 0.0, 0.0, 0.0]  # not unit norm
    t_dst = np.linspace(t_src[0], t_src[-1], targets).astype(np.int64)
    q = quat.normalize(q_src)
    i = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 2)
    u = (t_dst - t_src[i]).astype(np.float64) / (t_src[i + 1] - t_src[i]).astype(np.float64)
    qa, qb = q[i], q[i + 1]
    qb = np.where(np.einsum("ij,ij->i", qa, qb)[:, None] < 0, -qb, qb)
    quat._npq()
    ref = quat.normalize(quat._as_f(np.slerp_vectorized(quat._as_q(qa), quat._as_q(qb), u)))
    assert np.array_equal(quat.slerp(t_src, q_src, t_dst), ref)
