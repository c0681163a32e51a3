"""Vectorised quaternion helpers on plain ``(..., 4)`` float arrays in **w x y z** order.

Every quaternion inside the project is w x y z. A quaternion ``q`` describing an orientation maps
vectors from the body frame to the world frame: ``v_world = q * v_body * conj(q)``.

All quaternion arithmetic (products, rotations, slerp, distances, conversions) is
numpy-quaternion's, Wahba's alignment aside (:func:`align_vectors`); this module fixes the array
convention, finds the slerp brackets, refuses extrapolation and keeps the signs (unflip,
positive w). Chosen by measurement at 60-minute sizes
(``bench/bench_quat.py``, 720 000 samples): its C ufuncs multiply 10x and rotate 2.7x faster than
numpy closed forms and slerp as fast, scipy's ``Rotation`` / ``Slerp`` are 3-100x slower than
either (they normalise and convert on every call); its distance ``2 |log(a conj(b))|`` is exact
at small angles, where ``2 arccos |a . b|`` loses 3e-8 rad. Only its ``unflip_rotors`` (a norm of
differences) is 2.3x slower than a sign scan, so the scan stays. It is imported on first use,
without the scipy.interpolate it would pull (:func:`~collector.core.imports.without`).
"""

from __future__ import annotations

import functools
from types import ModuleType
from typing import Literal

import numpy as np

from collector.core import imports
from collector.core.errors import CollectorError

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


@functools.cache
def _npq() -> ModuleType:
    # numpy-quaternion's spline calculus (which collector never calls) tries scipy.interpolate
    # at import and does without it when it is missing: 0.3-0.7 s of every compile's start-up
    with imports.without("scipy.interpolate"):
        import quaternion

    return quaternion


def _as_q(q: np.ndarray) -> np.ndarray:
    return _npq().as_quat_array(np.ascontiguousarray(q, dtype=np.float64))


def _as_f(q: np.ndarray) -> np.ndarray:
    return _npq().as_float_array(q)


def xyzw_to_wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    """Reorder Android/ARCore x y z w quaternions to w x y z (used by the readers only)."""
    q_xyzw = np.asarray(q_xyzw, dtype=np.float64)
    return np.concatenate([q_xyzw[..., 3:4], q_xyzw[..., 0:3]], axis=-1)


def wxyz_to_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """Reorder w x y z quaternions to x y z w (used by the simulator when writing raw dumps)."""
    q_wxyz = np.asarray(q_wxyz, dtype=np.float64)
    return np.concatenate([q_wxyz[..., 1:4], q_wxyz[..., 0:1]], axis=-1)


def row_norm(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)``, to the bit, 3-5x faster on (N, C) rows: the squares are
    summed column by column, in the order numpy's reduction sums a row's few values (a reduce
    over 3 or 4 values a row pays numpy's per-row overhead)."""
    v = np.asarray(v, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] == 0:
        return np.linalg.norm(v, axis=-1)
    total = v[:, 0] * v[:, 0]
    for k in range(1, v.shape[1]):
        total += v[:, k] * v[:, k]
    return np.sqrt(total, out=total)


def normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / row_norm(q)[..., None]


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` with broadcasting."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    return _as_f(_as_q(a) * _as_q(b))


def conjugate(q: np.ndarray) -> np.ndarray:
    q = np.array(q, dtype=np.float64, copy=True)
    q[..., 1:] *= -1.0
    return q


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4): ``q * v * conj(q)``."""
    npq = _npq()
    r = _as_q(q)
    return npq.as_vector_part(r * npq.from_vector_part(np.asarray(v, np.float64)) * np.conj(r))


def from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Quaternions from rotation vectors (axis * angle in radians)."""
    return _as_f(_npq().from_rotation_vector(np.asarray(rotvec, dtype=np.float64)))


def to_rotvec(q: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):  # a NaN (or zero) quaternion has a NaN vector, silently
        return _npq().as_rotation_vector(_as_q(make_positive_w(q)))


def from_axis_angle(axis: np.ndarray | list[float], angle_rad: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    return from_rotvec(axis / np.linalg.norm(axis) * angle_rad)


def from_matrix(m: np.ndarray) -> np.ndarray:
    return _as_f(_npq().from_rotation_matrix(np.asarray(m, dtype=np.float64)))


def to_matrix(q: np.ndarray) -> np.ndarray:
    return _npq().as_rotation_matrix(_as_q(normalize(q)))


def make_positive_w(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return np.where(q[..., :1] < 0, -q, q)


def unflip(q: np.ndarray) -> np.ndarray:
    """Sign continuity along axis 0: flip each quaternion into the hemisphere of its predecessor."""
    q = np.asarray(q, dtype=np.float64)
    if len(q) < 2:
        return q.copy()
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[False], dots < 0])
    sign = np.where(np.logical_xor.accumulate(flips), -1.0, 1.0)
    return q * sign[:, None]


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle in degrees between orientations ``a`` and ``b`` (sign-insensitive)."""
    with np.errstate(invalid="ignore"):  # a NaN orientation has a NaN distance, silently
        distance = _npq().rotation_intrinsic_distance(_as_q(normalize(a)), _as_q(normalize(b)))
    return np.degrees(distance)


def align_vectors(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The rotation ``q`` minimising ``sum |dst_i - q src_i conj(q)|^2`` (Wahba's problem, the
    quaternion form of Kabsch), by Davenport's q-method: the dominant eigenvector of the 4x4
    matrix of ``S = sum dst_i src_i^T`` (Markley and Crassidis, eq. 5.17).

    numpy-quaternion's ``optimal_alignment_in_Euclidean_metric``, computed the same way to the
    bit (its sums, its matrix, scipy's ``eigh``), without the import of scipy.interpolate it
    makes on every call for its time-weighted form (the same cost as in :func:`_npq`).
    """
    from scipy.linalg import eigh

    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    s = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            s[i, j] = np.sum(dst[..., i] * src[..., j])
    m = [
        [s[0, 0] + s[1, 1] + s[2, 2], s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]],
        [s[2, 1] - s[1, 2], s[0, 0] - s[1, 1] - s[2, 2], s[0, 1] + s[1, 0], s[0, 2] + s[2, 0]],
        [s[0, 2] - s[2, 0], s[0, 1] + s[1, 0], -s[0, 0] + s[1, 1] - s[2, 2], s[1, 2] + s[2, 1]],
        [s[1, 0] - s[0, 1], s[0, 2] + s[2, 0], s[1, 2] + s[2, 1], -s[0, 0] - s[1, 1] + s[2, 2]],
    ]
    return eigh(m, subset_by_index=(3, 3))[1][:, 0]


def slerp(t_src: np.ndarray, q_src: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of ``q_src`` sampled at sorted ``t_src`` onto ``t_dst``.

    Vectorised: one ``searchsorted``, then numpy-quaternion's slerp ufunc per output sample along
    the shorter arc. ``t_dst`` must lie within ``[t_src[0], t_src[-1]]``: there is no extrapolation.
    Times may be int64 nanoseconds or floats; they are differenced in float64 relative to
    ``t_src[0]`` so nanosecond stamps keep their precision.
    """
    t_src = np.asarray(t_src)
    t_dst = np.asarray(t_dst)
    q_src = np.asarray(q_src, dtype=np.float64)
    if len(t_src) == 0:
        raise CollectorError("slerp needs at least one source sample")
    if len(t_dst) and (t_dst[0] < t_src[0] or t_dst[-1] > t_src[-1]):
        raise CollectorError("slerp target times leave the source span; refusing to extrapolate")
    if len(t_src) == 1:
        return np.repeat(normalize(q_src), len(t_dst), axis=0)
    ref = t_src[0]
    ts = (t_src - ref).astype(np.float64)
    td = (t_dst - ref).astype(np.float64)
    i = np.clip(np.searchsorted(ts, td, side="right") - 1, 0, len(ts) - 2)
    j = i + 1
    span = ts[j] - ts[i]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(span > 0, (td - ts[i]) / span, 0.0)
    if 2 * len(t_dst) < len(t_src):  # normalised row by row: the same figures either way
        qa, qb = normalize(q_src.take(i, axis=0)), normalize(q_src.take(j, axis=0))
    else:
        q_src = normalize(q_src)
        qa, qb = q_src.take(i, axis=0), q_src.take(j, axis=0)
    np.negative(qb, out=qb, where=np.einsum("ij,ij->i", qa, qb)[:, None] < 0)  # shorter arc
    _npq()  # registers np.slerp_vectorized
    with np.errstate(invalid="ignore"):  # a NaN orientation slerps to NaN, silently
        out = _as_f(np.slerp_vectorized(_as_q(qa), _as_q(qb), u))  # type: ignore[attr-defined]
    out /= row_norm(out)[:, None]  # normalize, in place
    return out


def mean_angular_velocity(
    q_a: np.ndarray, q_b: np.ndarray, dt_s: np.ndarray, frame: Literal["body", "world"]
) -> np.ndarray:
    """The constant angular velocity (rad/s) that turns ``q_a`` into ``q_b`` in ``dt_s`` seconds:
    from ``conj(q_a) * q_b`` in the body frame, ``q_b * conj(q_a)`` in the world frame."""
    rel = multiply(conjugate(q_a), q_b) if frame == "body" else multiply(q_b, conjugate(q_a))
    return to_rotvec(rel) / np.asarray(dt_s, dtype=np.float64)[:, None]


def angular_velocity_body(t_s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Body-frame angular velocity (rad/s) at the midpoints of consecutive orientations.

    Uses the exact relative rotation between neighbours, ``conj(q_i) * q_{i+1}``, divided by the
    time step: returns ``(len(q) - 1, 3)`` values valid at ``(t_s[:-1] + t_s[1:]) / 2``.
    """
    q = unflip(normalize(q))
    return mean_angular_velocity(q[:-1], q[1:], np.diff(np.asarray(t_s, np.float64)), "body")


def angular_velocity_world(t_s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """World-frame angular velocity (rad/s) at midpoints; see :func:`angular_velocity_body`."""
    q = unflip(normalize(q))
    return mean_angular_velocity(q[:-1], q[1:], np.diff(np.asarray(t_s, np.float64)), "world")
