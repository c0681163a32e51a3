"""The compile's floor: the least work that compiling a parsed recording cannot avoid, written
plainly with numpy and scipy and sharing no code with ``collector.sync``.

Given the same parsed streams as ``compile_recording`` (time stamps in ns, values as parsed):

1. **the clock offset**: the gyro's angular speed and the ground truth's (from consecutive
   poses) on one 200 Hz grid over the whole walk, one normalised FFT cross-correlation over the
   +-1 s search, and the peak refined to below a sample by a parabola;
2. **resampling**: a 200 Hz grid over the span every stream covers once aligned; every vector
   stream linear (``np.interp`` per column), every quaternion stream and the pose's orientation
   by slerp (the textbook formula, vectorised), the pose's position linear;
3. **the calibration fits**: the pose frame seen from the IMU and the gyro's bias against the
   ground truth's body rate on the grid (Kabsch), and the accelerometer's 3x3 matrix and bias
   (``lstsq``) against the specific force the ground truth implies (its position
   smoothed by a Gaussian and differenced twice, plus gravity, in the IMU frame).

No gaps, segments, frames, checks, diagnostics or output columns: each of them is work the floor
does not count. ``run(streams)`` returns the offset (s) so the work cannot be skipped.

The quaternion arithmetic is written out in numpy rather than through scipy's ``Rotation`` and
``Slerp``: on an hour at 200 Hz these take 1.7 s to build and 0.9 s to evaluate one stream's
slerp (scipy 1.17), several times the formula's cost, which would make a floor that is not one.
"""

from __future__ import annotations

import numpy as np
from scipy import fft
from scipy.ndimage import gaussian_filter1d

GRID_HZ = 200.0
SEARCH_S = 1.0
GRAVITY = 9.80665
#: The low-pass of the specific force fit (s, a Gaussian's sigma).
SMOOTH_S = 0.1
POSE_STREAMS = ("pose", "pose_sensor", "pose_display")


def _conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton products of rows (w x y z)."""
    pw, pv, qw, qv = p[:, :1], p[:, 1:], q[:, :1], q[:, 1:]
    w = pw * qw - np.sum(pv * qv, axis=1, keepdims=True)
    v = pw * qv + qw * pv + np.cross(pv, qv)
    return np.hstack([w, v])


def _angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle of unit quaternions."""
    return 2.0 * np.arctan2(np.linalg.norm(q[:, 1:], axis=1), np.abs(q[:, 0]))


def _rotvec(q: np.ndarray) -> np.ndarray:
    q = q * np.where(q[:, :1] < 0, -1.0, 1.0)  # the shorter way round
    norm = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(norm, q[:, 0])
    scale = np.where(norm > 1e-12, angle / np.maximum(norm, 1e-300), 2.0)
    return q[:, 1:] * scale[:, None]


def _rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``conj(q) v q``: world vectors into the body frame."""
    w, u = q[:, :1], -q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def slerp(t: np.ndarray, q: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions ``q`` at ``t`` onto ``grid``."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    i = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 2)
    u = ((grid - t[i]) / (t[i + 1] - t[i]))[:, None]
    q0, q1 = q[i], q[i + 1]
    dot = np.sum(q0 * q1, axis=1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-9
    sin = np.where(small, 1.0, sin)
    a = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / sin)
    b = np.where(small, u, np.sin(u * theta) / sin)
    return a * q0 + b * q1


def _speed_on_grid(t_s: np.ndarray, speed: np.ndarray, grid: np.ndarray) -> np.ndarray:
    out = np.interp(grid, t_s, speed)
    return out - out.mean()


def clock_offset(gyro_t: np.ndarray, gyro_w: np.ndarray, pose_t: np.ndarray, pose_q: np.ndarray
                 ) -> float:  # fmt: skip
    """``t_pose - t_imu`` (s) by one whole-walk cross-correlation of angular speeds."""
    t0 = gyro_t[0]
    tg = (gyro_t - t0) / 1e9
    tp = (pose_t - t0) / 1e9
    q = pose_q / np.linalg.norm(pose_q, axis=1, keepdims=True)
    pose_speed = _angle(_mul(_conj(q[:-1]), q[1:])) / np.diff(tp)
    pose_mid = 0.5 * (tp[1:] + tp[:-1])
    h = 1.0 / GRID_HZ
    grid = np.arange(max(tg[0], pose_mid[0]), min(tg[-1], pose_mid[-1]), h)
    x = _speed_on_grid(pose_mid, pose_speed, grid)
    y = _speed_on_grid(tg, np.linalg.norm(gyro_w, axis=1), grid)
    nlag = round(SEARCH_S * GRID_HZ)
    n = fft.next_fast_len(len(grid) + nlag, real=True)
    c = fft.irfft(fft.rfft(x, n) * np.conj(fft.rfft(y, n)), n)
    c = np.concatenate([c[-nlag:], c[: nlag + 1]]) / (np.linalg.norm(x) * np.linalg.norm(y))
    k = int(np.clip(np.argmax(c), 1, len(c) - 2))
    a, b, d = c[k - 1], c[k], c[k + 1]
    frac = 0.5 * (a - d) / (a - 2 * b + d) if a - 2 * b + d != 0 else 0.0
    return (k - nlag + frac) * h


def resample(streams: dict[str, tuple[np.ndarray, np.ndarray, str]], offset_s: float
             ) -> dict[str, np.ndarray]:  # fmt: skip
    """Every stream on one grid (IMU clock): ``streams`` maps name -> (t_ns, values, kind) with
    kind ``vector``, ``quaternion`` (w x y z) or ``pose`` (p, then q w x y z)."""
    shift = {n: (offset_s * 1e9 if kind == "pose" else 0.0) for n, (_, _, kind) in streams.items()}
    lo = max(t[0] - shift[n] for n, (t, _, _) in streams.items())
    hi = min(t[-1] - shift[n] for n, (t, _, _) in streams.items())
    grid = np.arange(lo, hi, 1e9 / GRID_HZ)
    out: dict[str, np.ndarray] = {"t": grid}
    for name, (t, v, kind) in streams.items():
        t = t - shift[name]
        if kind == "vector":
            out[name] = np.column_stack([np.interp(grid, t, v[:, j]) for j in range(v.shape[1])])
            continue
        q = v[:, 3:7] if kind == "pose" else v
        out[name + "_q"] = slerp(t, q, grid)
        if kind == "pose":
            out[name + "_p"] = np.column_stack([np.interp(grid, t, v[:, j]) for j in range(3)])
    return out


def calibration(grid: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pose frame seen from the IMU and the gyro's bias (Kabsch on the body rates), and the
    accelerometer's matrix and bias (``lstsq``) against the specific force the ground truth
    implies."""
    h = 1.0 / GRID_HZ
    q = grid["pose_q"]
    body_rate = _rotvec(_mul(_conj(q[:-1]), q[1:])) / h  # pose body frame
    gyro = 0.5 * (grid["gyro"][1:] + grid["gyro"][:-1])
    gc, wc = gyro - gyro.mean(axis=0), body_rate - body_rate.mean(axis=0)
    u, _, vt = np.linalg.svd(wc.T @ gc)
    rotation = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt  # w = R g
    gyro_bias = gyro.mean(axis=0) - rotation.T @ body_rate.mean(axis=0)
    # 30 Hz positions, interpolated: their second difference needs a low-pass, and the
    # accelerometer the same one
    sigma = SMOOTH_S * GRID_HZ
    # (gaussian_filter1d's order=2 kernel does not sum to zero once truncated: tens of metres of
    # position would leak into the acceleration, so the smoothed positions are differenced)
    smooth = gaussian_filter1d(grid["pose_p"], sigma, axis=0)
    accel_world = np.gradient(np.gradient(smooth, h, axis=0), h, axis=0)
    accel_world[:, 1] += GRAVITY  # the pose world is Y-up
    force_imu = _rotate_inverse(q, accel_world) @ rotation  # R^T f, row by row
    design = np.column_stack([force_imu, np.ones(len(force_imu))])
    acce = gaussian_filter1d(grid["acce"], sigma, axis=0)
    solution, *_ = np.linalg.lstsq(design, acce, rcond=None)
    return gyro_bias, solution[:3].T, solution[3]


def run(streams: dict[str, tuple[np.ndarray, np.ndarray, str]]) -> float:
    gyro_t, gyro_w, _ = streams["gyro"]
    pose_t, pose_v, _ = streams["pose"]
    offset = clock_offset(gyro_t, gyro_w, pose_t, pose_v[:, 3:7])
    grid = resample(streams, offset)
    calibration(grid)
    return offset
