"""Calibration figures of a compiled recording: gyro bias and RoNIN's orientation errors.

RoNIN's ``grv_ori_error`` and ``gyro_integration_error`` are the end-of-sequence angle, in
degrees, between the ground truth and each orientation source after aligning that source to the
ground truth at the first sample, the way its loader aligns it:
``ori = tango_ori[0] * start_calibration * conj(src[0]) * src``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector.core import quat
from collector.core.blocks import row_blocks
from collector.core.timing import NS_PER_S
from collector.model.streams import STANDARD_GRAVITY
from collector.sync import rotations
from collector.sync.frames import Z_UP, world_acce_sum
from collector.sync.stillness import find_stillness, runs

#: The gyro bias is the mean of a still start, so it asks for steadier windows than the
#: validation's "phone at rest" (the recipe's static_gyro_std / static_acce_std): a hand-held
#: pause that passes those still turns enough to move a mean by more than a bias tolerance.
#: Norm of the gyro's per-axis standard deviations (rad/s) in a still window (0.02 per axis).
STATIC_GYRO_STD = 0.035
#: Standard deviation (m/s^2) of |acce| in a still window.
STATIC_ACCE_STD = 0.15
#: The static stretch is looked for in this first part of the recording (the bias at the start).
STATIC_SEARCH_S = 120.0
#: Fewer gyro or accelerometer samples than this in the search span give no still stretch.
MIN_STATIC_SAMPLES = 10
#: Duration (s) at the start of a segment over which gyro_uncalib - gyro is averaged.
UNCALIB_BIAS_WINDOW_S = 1.0


@dataclass
class StaticStretch:
    start_ns: int
    end_ns: int
    gyro_mean: np.ndarray

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S


def find_static_stretch(
    t_ns: np.ndarray,
    gyro: np.ndarray,
    acce_t_ns: np.ndarray,
    acce: np.ndarray,
    min_s: float,
) -> StaticStretch | None:
    """The first still stretch (:func:`collector.sync.stillness.find_stillness`, windows of half
    ``min_s``: a still start spans two at least) within the first :data:`STATIC_SEARCH_S` seconds.

    The bias is averaged over the stretch less half a window at each edge: the edge windows may
    hold the slow onset of motion, which a standard deviation threshold does not see but a mean
    does.
    """
    if not len(t_ns) or min_s <= 0:
        return None
    window_s = min_s / 2
    t0 = int(t_ns[0])
    end = t0 + round(STATIC_SEARCH_S * NS_PER_S)
    k, ka = np.searchsorted(t_ns, end), np.searchsorted(acce_t_ns, end)
    if min(k, ka) < MIN_STATIC_SAMPLES:  # too little of either stream in the search span
        return None
    t_s = (t_ns[:k] - t0) / NS_PER_S
    still = find_stillness(
        (acce_t_ns[:ka] - t0) / NS_PER_S, acce[:ka], t_s, gyro[:k],
        window_s=window_s, gyro_std=STATIC_GYRO_STD, acce_std=STATIC_ACCE_STD, min_s=min_s,
    )  # fmt: skip
    starts, lengths = runs(still.still)
    if not len(starts):
        return None
    first = still.starts[starts[0]]
    i0, i1 = np.searchsorted(t_s, [first + window_s / 2, first + (lengths[0] - 0.5) * window_s])
    if i1 - i0 < 2:
        return None
    return StaticStretch(int(t_ns[i0]), int(t_ns[i1 - 1]), gyro[i0:i1].mean(axis=0))


def uncalib_bias(t_ns: np.ndarray, gyro_uncalib: np.ndarray, gyro: np.ndarray) -> np.ndarray:
    """RoNIN's ``gyro_uncalib[0] - gyro[0]``, as a median over the first second (noise-free)."""
    n = int(np.searchsorted(t_ns, t_ns[0] + UNCALIB_BIAS_WINDOW_S * NS_PER_S)) + 1
    return np.median(gyro_uncalib[:n] - gyro[:n], axis=0)


def aligned_end_error_deg(
    gt: np.ndarray, src_first: np.ndarray, src_last: np.ndarray, start_calibration: np.ndarray
) -> float:
    """Angle at the end between the ground truth and a source aligned at the start (RoNIN)."""
    rotor = quat.multiply(quat.multiply(gt[0], start_calibration), quat.conjugate(src_first))
    aligned = quat.multiply(rotor, src_last)
    return float(quat.angle_deg(aligned, quat.multiply(gt[-1], start_calibration)))


def grv_ori_error(gt: np.ndarray, game_rv: np.ndarray, start_calibration: np.ndarray) -> float:
    return aligned_end_error_deg(gt, game_rv[0], game_rv[-1], start_calibration)


def gyro_integration_error(
    t_ns: np.ndarray, gyro_calibrated: np.ndarray, gt: np.ndarray, start_calibration: np.ndarray
) -> float:
    """End error of the calibrated gyro integrated from the ground truth's first orientation."""
    t_s = (t_ns - t_ns[0]).astype(np.float64) / NS_PER_S
    q0 = quat.multiply(gt[0], start_calibration)
    end = rotations.integrate_body_rates(t_s, gyro_calibrated, q0)
    return aligned_end_error_deg(gt, q0, end, start_calibration)


# --- accelerometer bias and scale from the ground truth -----------------------------------------

#: Both sides are low-passed by a Gaussian of this standard deviation (s): it removes the gait
#: (2 Hz is attenuated 150-fold) and the noise that double differentiation of positions brings.
ACCE_LOWPASS_S = 0.25
#: The least squares uses one filtered sample every this many seconds, the mean of the block
#: (the filtered signals are smooth, and it bounds the work on hour-long recordings).
ACCE_FIT_STEP_S = 0.05
#: Blocks of ACCE_FIT_STEP_S whose rotation matrices are built at a time (a few MB).
ROTATION_CHUNK_BLOCKS = 4096
#: Samples within this of a ground-truth jump (faster than the recipe's max_speed_mps) are left
#: out, like everything within the filter's reach of a segment end.
ACCE_JUMP_MARGIN_S = 2.0
#: Less valid ground truth than this (s) gives no calibration.
ACCE_MIN_DATA_S = 10.0
#: The bias is kept only with a standard error below this on every axis (m/s^2).
ACCE_BIAS_MAX_STDERR = 0.02
#: The scale is fitted too only when its standard error stays below this on every axis; the
#: orientations seen must sweep gravity across each axis for that (rarely so on a walk).
ACCE_SCALE_MAX_STDERR = 0.002
#: ... and when it differs from 1 by this many standard errors on some axis (else 1 is kept).
ACCE_SCALE_SIGMAS = 3.0
#: Per-sample residuals beyond this many robust standard deviations are outliers (refit once).
ACCE_OUTLIER_SIGMAS = 5.0


@dataclass
class AcceSpan:
    """One continuous span on the grid: accelerometer, IMU orientation and position (Z-up)."""

    hz: float
    acce: np.ndarray  # (N, 3), device frame
    q_world_imu: np.ndarray  # (N, 4)
    pos: np.ndarray  # (N, 3)


@dataclass
class AcceCalibration:
    """``acce_calibrated = scale * (acce - bias)`` (RoNIN's ``imu_acce_scale`` / ``_bias``)."""

    bias: np.ndarray
    scale: np.ndarray
    bias_stderr: np.ndarray | None
    scale_stderr: np.ndarray | None
    scale_fitted: bool
    samples: int  # filtered samples used
    data_s: float
    rms: float  # m/s^2, RMS residual of the low-passed world-frame fit
    gravity_before_deg: float
    gravity_after_deg: float
    note: str

    @property
    def fitted(self) -> bool:
        return self.bias_stderr is not None

    def apply(self, acce: np.ndarray) -> np.ndarray:
        return self.scale * (acce - self.bias)


def _gravity_angle_deg(
    spans: list[AcceSpan], bias: np.ndarray | None = None, scale: np.ndarray | None = None
) -> float:
    """Angle off +Z of the spans' mean world-frame accelerometer (``scale * (acce - bias)`` when
    given); NaN without samples. One running sum over the spans (the mean of the stacked
    world-frame samples, to the bit), a block of rows at a time."""
    total, count = None, 0
    for span in spans:
        for rows in row_blocks(len(span.acce)):
            raw = span.acce[rows]
            acce = raw if bias is None or scale is None else scale * (raw - bias)
            total = world_acce_sum(span.q_world_imu[rows], acce, total)
            count += len(raw)
    if total is None or not count:
        return float("nan")
    m = total / count
    return float(np.degrees(np.arccos(np.clip(m @ Z_UP / np.linalg.norm(m), -1.0, 1.0))))


def _span_rows(
    span: AcceSpan, max_speed_mps: float, jump_window_s: float
) -> tuple[np.ndarray, ...] | None:
    """Filtered ``(R diag(acce), R, F[a] + g)`` rows of one span, valid samples only.

    ``F`` is a mean over blocks of :data:`ACCE_FIT_STEP_S` followed by the Gaussian on the block
    series: both linear, applied alike to every term, and ten times cheaper than filtering at
    the grid rate.
    """
    from scipy.ndimage import convolve1d, gaussian_filter1d

    n = len(span.acce)
    stride = max(1, round(ACCE_FIT_STEP_S * span.hz))
    hz = span.hz / stride
    m = n // stride
    sigma = ACCE_LOWPASS_S * hz
    reach = int(np.ceil(4.0 * sigma))  # gaussian_filter1d's default truncation
    if m <= 2 * reach + 1:
        return None
    ok = np.ones(n, dtype=bool)
    w = max(1, round(jump_window_s * span.hz))
    speed = quat.row_norm(span.pos[w:] - span.pos[:-w]) * span.hz / w
    jumps = np.flatnonzero(speed > max_speed_mps)
    if len(jumps):
        margin = round(ACCE_JUMP_MARGIN_S * span.hz) + reach * stride
        hit = np.zeros(n + 1, dtype=np.int64)
        np.add.at(hit, np.clip(jumps - margin, 0, n), 1)
        np.add.at(hit, np.clip(jumps + margin + w + 1, 0, n), -1)
        ok &= np.cumsum(hit[:n]) == 0
    valid = np.asarray(ok[: m * stride].reshape(m, stride).all(axis=1))
    valid[:reach] = valid[m - reach :] = False
    keep = np.flatnonzero(valid)
    if not len(keep):
        return None

    def blocks(x: np.ndarray) -> np.ndarray:
        return x[: m * stride].reshape(-1, stride, x.shape[-1]).mean(axis=1)

    def lowpass(b: np.ndarray) -> np.ndarray:
        return gaussian_filter1d(b, sigma, axis=0, mode="nearest")[keep].reshape(-1, 3, 3)

    # Block means of R diag(acce) and R (R: device vectors into the world), a few thousand
    # blocks at a time: the (N, 3, 3) matrices of a long walk never exist at once.
    r_acce, r_blocks = np.empty((m, 9)), np.empty((m, 9))
    chunk = ROTATION_CHUNK_BLOCKS
    for b0 in range(0, m, chunk):
        rows = slice(b0 * stride, min(m, b0 + chunk) * stride)
        r = quat.to_matrix(span.q_world_imu[rows])
        r_acce[b0 : b0 + chunk] = blocks((r * span.acce[rows, None, :]).reshape(-1, 9))
        r_blocks[b0 : b0 + chunk] = blocks(r.reshape(-1, 9))
    r_m, r_f = lowpass(r_acce), lowpass(r_blocks)
    pos = blocks(span.pos - span.pos.mean(axis=0))
    acc = convolve1d(pos, _second_derivative_kernel(sigma, reach), axis=0, mode="nearest")
    return r_m, r_f, acc[keep] * hz**2 + STANDARD_GRAVITY * Z_UP


def _second_derivative_kernel(sigma: float, reach: int) -> np.ndarray:
    """Second derivative of a truncated Gaussian, exact on polynomials up to degree 3.

    scipy's ``gaussian_filter1d(order=2)`` does not sum to zero once truncated, which turns the
    position itself (tens of metres) into a false acceleration; this kernel is corrected for that.
    """
    i = np.arange(-reach, reach + 1, dtype=np.float64)
    k = np.exp(-0.5 * (i / sigma) ** 2)
    k2 = k * (i**2 / sigma**4 - 1.0 / sigma**2)
    k2 -= k * (k2.sum() / k.sum())  # zero sum: constants give 0
    return k2 / (0.5 * np.sum(k2 * i**2))  # x^2 / 2 gives 1


def fit_acce_calibration(
    spans: list[AcceSpan], max_speed_mps: float, jump_window_s: float
) -> AcceCalibration:
    """Least squares of the low-passed accelerometer against the ground truth's ``a + g``.

    In the world frame the model is linear: ``R (scale * acce - scale * bias) = a + g``, and a
    linear low-pass ``F`` keeps it so: ``F[R diag(acce)] scale - F[R] c = F[a] + g`` with
    ``c = scale * bias``; ``F[a]`` is the second derivative of the Gaussian-filtered position.
    The bias alone (scale 1) is fitted first; the scale joins only when well conditioned. The
    standard errors account for the correlation that the low-pass puts between samples.
    """
    before = _gravity_angle_deg(spans)
    rows = [r for s in spans if (r := _span_rows(s, max_speed_mps, jump_window_s)) is not None]
    ones = np.ones(3)

    def unfitted(note: str, samples: int = 0, data_s: float = 0.0) -> AcceCalibration:
        return AcceCalibration(np.zeros(3), ones, None, None, False, samples, data_s,
                               float("nan"), before, before, note)  # fmt: skip

    if not rows:
        return unfitted("no ground truth clear of segment ends and jumps")
    r_m = np.concatenate([r[0] for r in rows])
    r_f = np.concatenate([r[1] for r in rows])
    target = np.concatenate([r[2] for r in rows])
    n = len(target)
    data_s = n * ACCE_FIT_STEP_S
    if data_s < ACCE_MIN_DATA_S:
        return unfitted(
            f"only {data_s:.0f} s of valid ground truth (need {ACCE_MIN_DATA_S:g} s)", n, data_s
        )
    # one independent sample per correlation length of Gaussian-filtered noise (2 sqrt(pi) sigma)
    inflation = max(1.0, 2.0 * np.sqrt(np.pi) * ACCE_LOWPASS_S / ACCE_FIT_STEP_S)

    def solve(with_scale: bool, use: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # unknowns: [c (3)] or [scale (3), c (3)]; rows: 3 world axes per sample
        if with_scale:
            design = np.concatenate([r_m, -r_f], axis=2)[use].reshape(-1, 6)
            rhs = target[use].reshape(-1)
        else:
            design = -r_f[use].reshape(-1, 3)
            rhs = (target - r_m.sum(axis=2))[use].reshape(-1)
        x, *_ = np.linalg.lstsq(design, rhs, rcond=None)
        resid = (rhs - design @ x).reshape(-1, 3)
        dof = max(1, design.shape[0] - design.shape[1])
        normal = design.T @ design
        sv = np.linalg.svd(normal, compute_uv=False)
        if sv[-1] <= 1e-9 * sv[0]:  # rank deficient: some unknown is not seen at all
            return x, np.full(len(x), np.inf), resid
        cov = np.linalg.inv(normal) * float(np.sum(resid**2)) / dof * inflation
        return x, np.sqrt(np.diag(cov)), resid

    def robust(with_scale: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        use = np.ones(n, dtype=bool)
        x, se, resid = solve(with_scale, use)
        norm = quat.row_norm(resid)
        mad = 1.4826 * float(np.median(np.abs(norm - np.median(norm))))
        use = norm <= np.median(norm) + ACCE_OUTLIER_SIGMAS * max(mad, 1e-9)
        x, se, resid = solve(with_scale, use)
        return x, se, resid, use

    c, c_se, resid, use = robust(False)
    bias, bias_se, scale, scale_se = c, c_se, ones, None
    note = ""
    if np.all(c_se < ACCE_BIAS_MAX_STDERR):
        x, se, resid6, use6 = robust(True)
        significant = np.any(np.abs(x[:3] - 1.0) > ACCE_SCALE_SIGMAS * se[:3])
        if np.all(se[:3] < ACCE_SCALE_MAX_STDERR) and significant:
            scale, scale_se = x[:3], se[:3]
            bias = x[3:] / scale
            bias_se = se[3:] / scale
            resid, use = resid6, use6
        elif not np.all(se[:3] < ACCE_SCALE_MAX_STDERR):
            note = (
                "scale kept at 1: the orientations seen do not sweep gravity across every axis "
                f"(scale stderr {', '.join(f'{v:.4f}' for v in se[:3])} > "
                f"{ACCE_SCALE_MAX_STDERR:g})"
            )
        else:
            note = (
                "scale kept at 1: the fitted scale "
                f"({', '.join(f'{v:.4f} +- {e:.4f}' for v, e in zip(x[:3], se[:3], strict=True))})"
                f" is not {ACCE_SCALE_SIGMAS:g} standard errors from 1 on any axis"
            )
    else:
        return unfitted(
            f"bias not determined: the fit gives ({', '.join(f'{v:+.3f}' for v in c)}) m/s^2 "
            f"with standard errors ({', '.join(f'{v:.3f}' for v in c_se)}) over "
            f"{ACCE_BIAS_MAX_STDERR:g} (too little valid ground truth, or noisy pose stamps); "
            "imu_acce_bias kept at 0",
            n,
            data_s,
        )
    return AcceCalibration(
        bias, scale, bias_se, scale_se, scale_se is not None, int(np.count_nonzero(use)), data_s,
        float(np.sqrt(np.mean(np.sum(resid**2, axis=1)))), before,
        _gravity_angle_deg(spans, bias, scale), note,
    )  # fmt: skip
