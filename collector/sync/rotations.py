"""Rotation helpers the sync stage needs beyond :mod:`collector.core.quat` (all w x y z,
vectorised)."""

from __future__ import annotations

import numpy as np

from collector.core import quat


def fit_rotation_bias(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``R, b`` minimising ``sum |dst_i - R (src_i - b)|^2``: Wahba's problem on centred data, then
    the bias.

    For body angular velocities, ``src`` a biased gyro and ``dst`` the ground truth's rates in its
    own frame, ``R`` rotates IMU-frame vectors into the ground-truth frame and ``b`` is the bias.
    """
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    r = quat.to_matrix(quat.align_vectors(src - ms, dst - md))
    return r, ms - r.T @ md


def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (w x y z) taking direction ``a`` onto direction ``b``."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    c = float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return quat.IDENTITY.copy()
        # antiparallel: half a turn about any axis perpendicular to a
        helper = np.eye(3)[int(np.argmin(np.abs(a)))]
        perp = np.cross(a, helper)
        return quat.from_axis_angle(perp, np.pi)
    return quat.from_axis_angle(axis, float(np.arctan2(s, c)))


def product(q: np.ndarray) -> np.ndarray:
    """Ordered product ``q[0] * q[1] * ... * q[n-1]`` by pairwise reduction (log2 n numpy steps)."""
    q = np.asarray(q, dtype=np.float64)
    if len(q) == 0:
        return quat.IDENTITY.copy()
    while len(q) > 1:
        if len(q) % 2:
            q = np.vstack([q, quat.IDENTITY])
        q = quat.multiply(q[0::2], q[1::2])
        q /= quat.row_norm(q)[:, None]  # normalised in place
    return q[0]


def integrate_body_rates(t_s: np.ndarray, w_body: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """End orientation of ``q0`` propagated by body rates ``w_body`` sampled at ``t_s``.

    Each step uses the exact rotation of the interval's mean rate (trapezoid), so the result does
    not depend on a first-order update as RoNIN's per-sample loop does.
    """
    dt = np.diff(np.asarray(t_s, dtype=np.float64))
    w = np.add(w_body[1:], w_body[:-1])  # 0.5 * (w[1:] + w[:-1]) * dt, in one buffer
    w *= 0.5
    w *= dt[:, None]
    steps = quat.from_rotvec(w)
    return quat.normalize(quat.multiply(q0, product(steps)))
