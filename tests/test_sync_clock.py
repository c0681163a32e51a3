"""Clock offset, frames and calibration figures on synthetic signals with known answers."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import asdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collector.core import blocks, forked, quat
from collector.sync import calibration, clock, frames, rotations

NS = 1_000_000_000
#: The aligner must recover an injected offset to this (the issue's accuracy target is 1 ms).
OFFSET_TOLERANCE_S = 0.5e-3
#: A known fixed camera-to-IMU rotation is recovered to this (deg).
ROTATION_TOLERANCE_DEG = 0.5
#: A known gyro bias is recovered to this (rad/s).
BIAS_TOLERANCE = 1e-3
#: Orientation-error figures match their analytic values to this (deg).
ORI_ERROR_TOLERANCE_DEG = 0.05
GYRO_NOISE = 0.008
POSE_NOISE_DEG = 0.1


class Motion:
    """A smooth random rotation: rotation vector = sum of sinusoids, known exactly in time."""

    def __init__(self, seed: int, duration_s: float = 60.0, scale: float = 1.0) -> None:
        rng = np.random.default_rng(seed)
        self.f = rng.uniform(0.1, 2.5, (6, 3))
        self.a = rng.uniform(0.05, 0.25, (6, 3)) * scale / (1 + self.f)
        self.p = rng.uniform(0, 2 * math.pi, (6, 3))
        self.t0 = 10**15
        self.duration_s = duration_s
        # dense truth at 2 kHz: orientation and body rates at midpoints
        self.td = self.t0 + np.arange(0, round(duration_s * NS) + 1, 500_000, dtype=np.int64)
        self.qd = self.q_at(self.td)
        self.wd = quat.angular_velocity_body((self.td - self.t0) / NS, self.qd)
        self.tm = (self.td[1:] + self.td[:-1]) // 2

    def q_at(self, t_ns: np.ndarray) -> np.ndarray:
        tau = (t_ns - self.t0)[:, None, None] / NS
        r = np.sum(self.a * np.sin(2 * math.pi * self.f * tau + self.p), axis=1)
        return quat.from_rotvec(r)

    def gyro(self, rng: np.random.Generator, hz: float = 400.0, bias=(0.0, 0.0, 0.0)):
        t = self.tm[0] + np.arange(0, self.tm[-1] - self.tm[0], round(NS / hz), dtype=np.int64)
        w = np.column_stack([np.interp(t, self.tm, self.wd[:, i]) for i in range(3)])
        return t, w + np.asarray(bias) + rng.normal(0, GYRO_NOISE, w.shape)

    def poses(self, rng: np.random.Generator, hz: float, offset_s: float, start_s: float = 1.0):
        t = self.t0 + np.arange(
            round(start_s * NS), round((self.duration_s - 1) * NS), round(NS / hz), dtype=np.int64
        )
        noise = quat.from_rotvec(rng.normal(0, math.radians(POSE_NOISE_DEG), (len(t), 3)))
        q = quat.multiply(self.q_at(t), noise)
        return t + round(offset_s * NS), q


@pytest.fixture(scope="module")
def motion() -> Motion:
    return Motion(seed=11)


#: The clock tolerance of the recipes (resample.clock_tolerance_ms).
TOLERANCE_S = 2.5e-3


def estimate(gyro_t, gyro_w, pose_t, pose_q, search_s: float = 0.5) -> clock.OffsetEstimate:
    return clock.estimate_offset(
        gyro_t, gyro_w, pose_t, pose_q, search_s=search_s, imu_gap_s=0.1, tolerance_s=TOLERANCE_S
    )


# --- clock offset ------------------------------------------------------------------------------


@settings(max_examples=12, deadline=None)
@given(offset_ms=st.floats(-400.0, 400.0), hz=st.sampled_from([30.0, 60.0]))
def test_aligner_recovers_an_injected_offset(motion: Motion, offset_ms: float, hz: float) -> None:
    rng = np.random.default_rng(int(abs(offset_ms) * 1000) % 2**32)
    gt, gw = motion.gyro(rng)
    pt, pq = motion.poses(rng, hz, offset_ms / 1e3)
    est = estimate(gt, gw, pt, pq)
    assert est.method == "xcorr" and est.reliable
    assert abs(est.offset_s - offset_ms / 1e3) < OFFSET_TOLERANCE_S
    assert est.confidence > 0.5


def test_aligner_works_through_a_camera_rotation_and_recovers_it(motion: Motion) -> None:
    rng = np.random.default_rng(1)
    gt, gw = motion.gyro(rng, bias=(0.01, -0.02, 0.015))
    pt, pq = motion.poses(rng, 30.0, -0.035)
    q_sc = quat.from_axis_angle([0, 0, 1], -math.pi / 2)  # camera = sensor * q_SC
    est = estimate(gt, gw, pt, quat.multiply(pq, q_sc))
    assert abs(est.offset_s + 0.035) < OFFSET_TOLERANCE_S
    assert est.fit is not None
    q_cs = quat.from_matrix(est.fit.rotation)  # IMU vectors into the camera frame
    assert quat.angle_deg(q_cs, quat.conjugate(q_sc)) < ROTATION_TOLERANCE_DEG
    np.testing.assert_allclose(est.fit.bias, [0.01, -0.02, 0.015], atol=BIAS_TOLERANCE)


def test_aligner_reports_the_correlation_curve(motion: Motion) -> None:
    rng = np.random.default_rng(2)
    gt, gw = motion.gyro(rng)
    pt, pq = motion.poses(rng, 30.0, 0.020)
    est = estimate(gt, gw, pt, pq)
    lags = np.array(est.lags_s)
    assert lags[0] == pytest.approx(-0.5) and lags[-1] == pytest.approx(0.5)
    assert len(est.values) == len(lags)
    assert abs(lags[int(np.argmax(est.values))] - 0.020) <= 0.005  # coarse peak on its grid


def test_no_rotation_gives_no_estimate() -> None:
    rng = np.random.default_rng(3)
    t = 10**15 + np.arange(0, 30 * NS, 2_500_000, dtype=np.int64)
    gw = rng.normal(0, GYRO_NOISE, (len(t), 3))
    pt = 10**15 + np.arange(NS, 29 * NS, 33_333_333, dtype=np.int64)
    pq = quat.from_rotvec(rng.normal(0, 1e-4, (len(pt), 3)))
    est = estimate(t, gw, pt + 40_000_000, pq)
    assert est.method == "none" and not est.reliable and est.estimate_ns is None
    assert est.confidence == 0.0
    assert "too little rotation" in est.note and "too still" in est.note
    assert "--time-offset" in est.note  # the fix


def test_unrelated_ground_truth_is_not_trusted(motion: Motion) -> None:
    rng = np.random.default_rng(4)
    gt, gw = motion.gyro(rng)
    other = Motion(seed=99)
    pt, pq = other.poses(rng, 30.0, 0.0)
    est = estimate(gt, gw, pt, pq)
    assert est.method == "none" and not est.reliable and est.estimate_ns is None


def test_offset_beyond_the_search_range_is_not_trusted(motion: Motion) -> None:
    rng = np.random.default_rng(5)
    gt, gw = motion.gyro(rng)
    pt, pq = motion.poses(rng, 30.0, 0.35)
    est = estimate(gt, gw, pt, pq, search_s=0.2)
    assert est.method == "none" and not est.reliable and est.estimate_ns is None
    assert "beyond the" in est.note and "--time-offset" in est.note


def test_offset_beyond_the_evaluated_lags_gives_no_estimate() -> None:
    # 1.5 s is beyond even the outer lags (2 x 0.5 s): the whole walk correlates best at some lag
    # inside the search, where the chunks settle on noise tens of ms wide (once a NaN model and
    # a traceback); that number must not be written
    motion = Motion(seed=1)
    rng = np.random.default_rng(8)
    gt, gw = motion.gyro(rng)
    pt, pq = motion.poses(rng, 30.0, 1.5)
    est = estimate(gt, gw, pt, pq, search_s=0.5)
    assert est.method == "none" and not est.reliable and est.estimate_ns is None
    assert "no clock offset within several tolerances" in est.note, est.note
    assert "beyond the +-0.5 s search" in est.note and "--time-offset" in est.note
    assert est.chunks  # the chunk estimates stay for the report


def test_too_little_overlap_gives_no_estimate(motion: Motion) -> None:
    rng = np.random.default_rng(6)
    gt, gw = motion.gyro(rng)
    pt, pq = motion.poses(rng, 30.0, 0.0)
    keep = pt > gt[-1] - 2 * NS
    est = estimate(gt, gw, pt[keep], pq[keep])
    assert est.method == "none" and est.estimate_ns is None and "overlap" in est.note


def exact(value: object) -> object:
    """``value`` with each float and array as its bytes: equal only when equal to the bit."""
    if isinstance(value, dict):
        return {key: exact(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [exact(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.dtype.str, value.shape, value.tobytes()
    if isinstance(value, float):
        return np.float64(value).tobytes()
    return value


def two_core_case(motion: Motion, case: str) -> tuple[tuple[np.ndarray, ...], float]:
    """Estimate inputs and search range: a walk that estimates, one whose correlation peaks
    beyond the search, one whose chunks do not back the whole walk's estimate."""
    if case == "chunks disagree":  # test_offset_beyond_the_evaluated_lags_gives_no_estimate's
        motion, rng, offset_s, search_s = Motion(seed=1), np.random.default_rng(8), 1.5, 0.5
        gt, gw = motion.gyro(rng)
    else:
        rng = np.random.default_rng(21)
        gt, gw = motion.gyro(rng, bias=(0.01, -0.02, 0.015))
        offset_s, search_s = {"estimates": (-0.035, 0.5), "beyond the search": (0.35, 0.2)}[case]
    pt, pq = motion.poses(rng, 30.0, offset_s)
    return (gt, gw, pt, pq), search_s


#: The cases and the children each starts: the chunks' estimates, once the whole recording's
#: curve gives a peak inside the search.
TWO_CORE_CASES = {"estimates": 1, "beyond the search": 0, "chunks disagree": 1}


def started_jobs(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """For each job the estimate starts from here on, whether it started in a child."""
    jobs: list[bool] = []
    start = forked.start

    def spy(*args, **kwargs):
        job = start(*args, **kwargs)
        jobs.append(job.in_child)
        return job

    monkeypatch.setattr(forked, "start", spy)
    return jobs


@pytest.mark.skipif(not forked.ENABLED, reason="child processes are only used on Linux")
@pytest.mark.parametrize("case", list(TWO_CORE_CASES))
def test_the_estimate_on_two_cores_is_the_serial_one_to_the_bit(
    motion: Motion, case: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    inputs, search_s = two_core_case(motion, case)
    monkeypatch.setattr(clock, "PARALLEL_MIN_S", math.inf)
    serial = estimate(*inputs, search_s=search_s)
    monkeypatch.setattr(clock, "PARALLEL_MIN_S", 0.0)
    jobs = started_jobs(monkeypatch)
    parallel = estimate(*inputs, search_s=search_s)
    assert len(jobs) == TWO_CORE_CASES[case] and all(jobs)
    assert serial.method == ("xcorr" if case == "estimates" else "none")
    assert bool(serial.chunks) == (case != "beyond the search")
    assert exact(asdict(parallel)) == exact(asdict(serial))


@pytest.mark.parametrize("failure", ["no fork", "the children die"])
def test_the_estimate_on_two_cores_falls_back_to_one(
    motion: Motion, failure: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    inputs, search_s = two_core_case(motion, "estimates")
    monkeypatch.setattr(clock, "PARALLEL_MIN_S", math.inf)
    serial = estimate(*inputs, search_s=search_s)
    monkeypatch.setattr(clock, "PARALLEL_MIN_S", 0.0)
    if failure == "no fork":
        monkeypatch.setattr(forked, "ENABLED", False)
    else:
        parent = os.getpid()
        chunk = clock._Chunking.estimate

        def only_here(fn):
            def run(*args, **kwargs):
                if os.getpid() != parent:
                    os._exit(3)
                return fn(*args, **kwargs)

            return run

        monkeypatch.setattr(clock._Chunking, "estimate", only_here(chunk))
    jobs = started_jobs(monkeypatch)
    fallback = estimate(*inputs, search_s=search_s)
    assert len(jobs) == 1
    assert all(jobs) == (failure != "no fork" and forked.ENABLED)
    assert exact(asdict(fallback)) == exact(asdict(serial))


# --- frames ------------------------------------------------------------------------------------


def test_rotation_fit_recovers_a_rotation_and_bias() -> None:
    rng = np.random.default_rng(7)
    r = quat.to_matrix(quat.normalize(rng.normal(size=4)))
    src = rng.normal(size=(500, 3))
    bias = np.array([0.1, -0.2, 0.05])
    dst = (src - bias) @ r.T + rng.normal(0, 1e-3, (500, 3))
    r_fit, b_fit = rotations.fit_rotation_bias(src, dst)
    np.testing.assert_allclose(r_fit, r, atol=1e-3)
    np.testing.assert_allclose(b_fit, bias, atol=1e-3)
    assert np.linalg.det(r_fit) == pytest.approx(1.0)


def test_arcore_y_up_world_becomes_z_up_by_x90() -> None:
    q_yup = quat.from_axis_angle([1, 0, 0], -math.pi / 2)  # some device attitude in a Y-up world
    acce = quat.rotate(quat.conjugate(q_yup), np.array([0.0, 9.81, 0.0]))[None].repeat(100, 0)
    up = frames.find_up(frames.world_acce_sum(np.repeat(q_yup[None], 100, 0), acce), 100)
    assert up.snapped and up.tilt_deg < 1e-6
    np.testing.assert_allclose(up.adopted, [0, 1, 0], atol=1e-12)
    expect = quat.from_axis_angle([1, 0, 0], math.pi / 2)
    assert quat.angle_deg(up.q_out_from_pose, expect) < 1e-9
    np.testing.assert_allclose(quat.rotate(up.q_out_from_pose, [1.0, 2.0, 3.0]), [1, -3, 2])


def test_up_axis_snaps_within_threshold_and_records_the_tilt() -> None:
    tilted = quat.rotate(quat.from_axis_angle([1, 0, 0], math.radians(3)), np.array([0, 0, 9.81]))
    up = frames.find_up(tilted * 10, 10)
    assert up.snapped and up.tilt_deg == pytest.approx(3.0, abs=1e-6)
    assert quat.angle_deg(up.q_out_from_pose, quat.IDENTITY) < 1e-9
    far = quat.rotate(quat.from_axis_angle([1, 0, 0], math.radians(30)), np.array([0, 0, 9.81]))
    up = frames.find_up(far * 10, 10)
    assert not up.snapped
    np.testing.assert_allclose(quat.rotate(up.q_out_from_pose, up.measured), [0, 0, 1], atol=1e-9)


# --- calibration -------------------------------------------------------------------------------


def test_static_stretch_gives_the_bias_and_ignores_motion_onset() -> None:
    rng = np.random.default_rng(8)
    t = 10**15 + np.arange(0, 20 * NS, 2_500_000, dtype=np.int64)
    tau = (t - t[0]) / NS
    bias = np.array([0.012, -0.008, 0.02])
    ramp = np.clip((tau - 4.0) / 2.0, 0, 1) ** 3  # slow onset of motion after 4 s still
    motion = ramp[:, None] * np.sin(2 * math.pi * 1.5 * tau)[:, None] * [0.3, 0.5, 0.2]
    gyro = bias + motion + rng.normal(0, GYRO_NOISE, (len(t), 3))
    acce = np.array([0, 0, 9.81]) + 3 * motion + rng.normal(0, 0.05, (len(t), 3))
    st_ = calibration.find_static_stretch(t, gyro, t, acce, 1.0)
    assert st_ is not None
    assert st_.start_ns - t[0] < 1 * NS and st_.end_ns - t[0] < 5 * NS
    np.testing.assert_allclose(st_.gyro_mean, bias, atol=BIAS_TOLERANCE)


def test_no_static_stretch_while_moving(motion: Motion) -> None:
    rng = np.random.default_rng(9)
    t, w = motion.gyro(rng)
    acce = np.array([0, 0, 9.81]) + rng.normal(0, 0.5, w.shape)
    assert calibration.find_static_stretch(t, w, t, acce, 1.0) is None


def test_grv_error_is_the_end_drift_after_start_alignment() -> None:
    n = 1000
    gt = quat.multiply(quat.from_axis_angle([0, 0, 1], 0.7), np.repeat(quat.IDENTITY[None], n, 0))
    drift = quat.from_rotvec(np.outer(np.linspace(0, math.radians(5), n), [0, 0, 1]))
    grv = quat.multiply(quat.from_axis_angle([0, 1, 0], 1.1), drift)  # other world, drifting yaw
    err = calibration.grv_ori_error(gt, grv, quat.IDENTITY)
    assert err == pytest.approx(5.0, abs=ORI_ERROR_TOLERANCE_DEG)


def test_gyro_integration_error_is_zero_for_a_true_gyro_and_grows_with_bias(
    motion: Motion,
) -> None:
    t = motion.t0 + np.arange(NS, 50 * NS, 5_000_000, dtype=np.int64)
    gt = motion.q_at(t)
    w = np.column_stack([np.interp(t, motion.tm, motion.wd[:, i]) for i in range(3)])
    assert calibration.gyro_integration_error(t, w, gt, quat.IDENTITY) < 0.1
    biased = w + np.array([0.0, 0.0, 0.01])
    err = calibration.gyro_integration_error(t, biased, gt, quat.IDENTITY)
    assert err == pytest.approx(math.degrees(0.01 * 49), rel=0.15)


def test_pairwise_product_equals_the_sequential_product() -> None:
    rng = np.random.default_rng(10)
    q = quat.normalize(rng.normal(size=(37, 4)))
    seq = quat.IDENTITY
    for x in q:  # test oracle only
        seq = quat.multiply(seq, x)
    assert quat.angle_deg(rotations.product(q), seq) < 1e-6


def test_integration_of_a_constant_rate() -> None:
    t = np.linspace(0, 2.0, 401)
    w = np.tile([0.0, 0.0, math.pi / 2], (401, 1))
    end = rotations.integrate_body_rates(t, w, quat.IDENTITY)
    assert quat.angle_deg(end, quat.from_axis_angle([0, 0, 1], math.pi)) < 1e-6


def test_gyro_integral_part_gives_the_whole_integrals_means_bit_for_bit():
    """A part of the gyro integral (the chunks' fast path) returns exactly the whole one's means
    inside its range, and hands times outside it (or at the whole's ends) to the whole."""
    rng = np.random.default_rng(3)
    t_ns = 10**15 + np.cumsum(rng.integers(1_900_000, 2_100_000, 20_000))
    t_ns[5_000:] += 300_000_000  # a gap the part must still see in covered()
    gyro = clock.GyroIntegral(t_ns, rng.normal(0, 1, (len(t_ns), 3)), 0.1)
    part = gyro.part(5.0, 15.0)
    assert len(part.t) < len(gyro.t) / 3
    a = np.sort(rng.uniform(5.0, 14.6, 500))
    b = a + 0.4
    for x in (0.0, 0.0137, -0.21):
        assert np.array_equal(part.mean(a - x + 0.3, b - x), gyro.mean(a - x + 0.3, b - x))
    outside = np.array([0.5, 14.0, 39.9])
    assert np.array_equal(part.mean(outside, outside + 0.05), gyro.mean(outside, outside + 0.05))
    ends = np.array([0.0, gyro.end - 0.05])
    assert np.array_equal(part.mean(ends, ends + 0.05), gyro.mean(ends, ends + 0.05))
    wide = np.array([9.9, 10.0, 10.5])
    assert np.array_equal(part.covered(wide, wide + 0.5), gyro.covered(wide, wide + 0.5))
    assert not gyro.covered(np.array([-0.1]), np.array([0.3]))[0]


def test_shifted_means_are_the_gyro_integrals_means_bit_for_bit():
    """Window means read through a bracket of offsets (the refinement's fast path) are the
    whole integral's, for offsets across the bracket and at its ends, on the whole gyro (ends
    at its first and last samples, where the sample is clipped), on a part (ends inside it or
    past it) and on repeated stamps; an offset outside the bracket is still right."""
    rng = np.random.default_rng(4)
    t_ns = 10**15 + np.cumsum(rng.integers(1_900_000, 2_100_000, 20_000))
    t_ns[7_000:7_003] = t_ns[7_000]  # repeated stamps
    t_ns[5_000:] += 300_000_000
    gyro = clock.GyroIntegral(t_ns, rng.normal(0, 1, (len(t_ns), 3)), 0.1)
    part = gyro.part(5.0, 15.0)
    a = np.sort(rng.uniform(0.0, gyro.end - 0.4, 3_000))
    a[:2] = 0.03, 0.0301  # ends read before the first sample at the bracket's high end
    a[-1] = gyro.end - 0.4 + 0.02  # ... and after the last at its low end
    b = a + 0.4
    inner = slice(np.searchsorted(a, 6.0), np.searchsorted(a, 14.0))
    repeated = np.array([gyro.t[7_000] + 0.01, gyro.t[7_001] - 0.01, gyro.t[7_004]]) + 0.015
    lo, hi = -0.025, 0.035
    offsets = [lo, hi, 0.0, 0.0137, -0.0211, np.nextafter(hi, 0.0), 0.05, -0.3]
    for integral, (wa, wb) in [
        (gyro, (a, b)),
        (part, (a[inner], b[inner])),
        (part, (a, b)),
        (gyro, (repeated, repeated + 0.4)),
    ]:
        means = integral.shifted(wa, wb, lo, hi)
        for x in offsets:
            assert means.mean(x).tobytes() == gyro.mean(wa - x, wb - x).tobytes()


def test_clock_model_fits_are_weighted_least_squares_with_scipys_chi_square():
    """The candidate models are numpy's weighted least squares (weights 1 / sigma), their
    standard errors the inverse normal matrix's, and the consistency p-value scipy.stats'."""
    from scipy import stats

    rng = np.random.default_rng(5)
    for trial in range(50):
        n = int(rng.integers(3, 40))
        t = np.sort(rng.uniform(0, 600, n))
        sigma = rng.uniform(0.1e-3, 3e-3, n)
        d = 0.02 + rng.normal(0, 1 + trial % 2, n) * sigma + (trial % 3) * 5e-5 * t
        constant = clock._weighted_fit(t, d, sigma, "constant")
        line = clock._weighted_fit(t, d, sigma, "drift")
        w = sigma**-2
        assert constant.offset_s == pytest.approx(np.sum(w * d) / np.sum(w), rel=1e-12)
        # standard errors widened by the excess scatter: sqrt(chi2 / dof) when over 1
        widen = max(1.0, math.sqrt(constant.chi2 / constant.dof))
        assert constant.offset_stderr_s == pytest.approx(widen * np.sum(w) ** -0.5, rel=1e-12)
        (slope, intercept), cov = np.polyfit(t, d, 1, w=1 / sigma, cov="unscaled")
        assert (line.drift, line.offset_s) == pytest.approx((slope, intercept), rel=1e-9)
        widen = max(1.0, math.sqrt(line.chi2 / line.dof))
        assert line.drift_stderr == pytest.approx(widen * math.sqrt(cov[0, 0]), rel=1e-9)
        assert line.chi2 == pytest.approx(np.sum(w * (d - intercept - slope * t) ** 2), rel=1e-9)
        assert (constant.dof, line.dof) == (n - 1, n - 2)
        for fit in (constant, line):
            assert clock._chi2_sf(fit.chi2, fit.dof) == pytest.approx(
                stats.chi2.sf(fit.chi2, fit.dof), rel=1e-9, abs=1e-300
            )


@pytest.mark.parametrize("block_rows", [7, 1000, blocks.BLOCK_ROWS])
def test_world_acce_sum_in_blocks_is_the_stacked_sum(
    block_rows: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Blocks of rows with a running sum add the rows as one stacked array's sum does (bit for
    bit), also when continued over a second array."""
    monkeypatch.setattr(blocks, "BLOCK_ROWS", block_rows)
    rng = np.random.default_rng(5)
    n = block_rows * 2 + 5003
    q = quat.normalize(rng.normal(size=(n, 4)))
    acce = rng.normal(size=(n, 3)) + np.array([0.0, 9.8, 0.0])
    world = quat.rotate(q, acce)
    assert np.array_equal(frames.world_acce_sum(q, acce), world.sum(axis=0))
    first = frames.world_acce_sum(q[:1000], acce[:1000])
    assert np.array_equal(frames.world_acce_sum(q[1000:], acce[1000:], first), world.sum(axis=0))


@pytest.mark.parametrize("block_rows", [7, 1000, blocks.BLOCK_ROWS])
def test_gravity_angle_over_spans_in_blocks_is_the_stacked_means(
    block_rows: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The world-frame gravity's angle off +Z over several spans, raw and calibrated, summed a
    block at a time: the angle of the stacked world-frame samples' mean, to the bit."""
    monkeypatch.setattr(blocks, "BLOCK_ROWS", block_rows)
    rng = np.random.default_rng(block_rows)
    spans = []
    for n in (3001, 1, 2 * block_rows + 17):
        q = quat.normalize(rng.normal(size=(n, 4)) * [10.0, 1.0, 1.0, 1.0])
        acce = quat.rotate(quat.conjugate(q), np.array([0.3, 0.2, 9.8])) + rng.normal(size=(n, 3))
        spans.append(calibration.AcceSpan(200.0, acce, q, np.zeros((n, 3))))
    bias, scale = np.array([0.05, -0.02, 0.1]), np.array([1.01, 0.99, 1.002])

    def stacked_angle(fix: Callable[[np.ndarray], np.ndarray]) -> float:
        world = np.concatenate([quat.rotate(s.q_world_imu, fix(s.acce)) for s in spans])
        m = world.sum(axis=0) / len(world)
        return float(np.degrees(np.arccos(np.clip(m @ frames.Z_UP / np.linalg.norm(m), -1, 1))))

    assert calibration._gravity_angle_deg(spans) == stacked_angle(lambda a: a)
    assert calibration._gravity_angle_deg(spans, bias, scale) == stacked_angle(
        lambda a: scale * (a - bias)
    )


def test_gyro_means_on_a_long_grid_read_through_parts_are_the_whole_means() -> None:
    rng = np.random.default_rng(6)
    t_ns = np.cumsum(rng.integers(1_900_000, 2_100_000, size=200_000)).astype(np.int64)
    gyro = clock.GyroIntegral(t_ns, rng.normal(size=(len(t_ns), 3)), max_gap_s=0.1)
    u = np.arange(gyro.start + 0.1, gyro.end - 0.1, 1 / clock.GRID_HZ)
    assert len(u) > clock.GRID_BLOCK
    assert np.array_equal(gyro.mean_sorted(u - 0.05, u + 0.05), gyro.mean(u - 0.05, u + 0.05))


def _moving_mean_highpass(v: np.ndarray, mask: np.ndarray, n: int) -> np.ndarray:
    """The high-pass written out with index arrays: the definition the fast form must match."""
    c = np.concatenate([[0.0], np.cumsum(np.where(mask, v, 0.0))])
    k = np.concatenate([[0], np.cumsum(mask)])
    i = np.arange(len(v))
    lo, hi = np.clip(i - n // 2, 0, len(v)), np.clip(i + n // 2 + 1, 0, len(v))
    mean = (c[hi] - c[lo]) / np.maximum(k[hi] - k[lo], 1)
    return np.where(mask, v - mean, 0.0)


@pytest.mark.parametrize("length", [0, 1, 2, 5, 40, 3001])
@pytest.mark.parametrize("window", [1, 2, 3, 41, 2001, 9000])
def test_highpass_from_shifted_slices_is_the_indexed_definition(length, window) -> None:
    """Windows clipped at both ends, windows longer than the signal, masked points: the same
    bits as the index-array form."""
    rng = np.random.default_rng(length * 7 + window)
    v = rng.normal(0, 3, length)
    mask = rng.random(length) > 0.25
    expected = _moving_mean_highpass(v, mask, window)
    assert clock._highpass(v, mask, window).tobytes() == expected.tobytes()


def test_gyro_integral_is_the_cumulative_trapezoid_to_the_bit() -> None:
    rng = np.random.default_rng(8)
    t_ns = np.cumsum(rng.integers(1_900_000, 2_100_000, size=50_000)).astype(np.int64)
    w = rng.normal(size=(len(t_ns), 3))
    gyro = clock.GyroIntegral(t_ns, w, max_gap_s=0.1)
    steps = 0.5 * (w[1:] + w[:-1]) * np.diff(gyro.t)[:, None]
    assert gyro.g.tobytes() == np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)]).tobytes()
