"""Benchmark: the quaternion operations of the pipeline at 60-minute sizes, per backend.

What the pipeline does with quaternions on a 60-minute recording: slerp of a 60 Hz pose stream
(216 000 samples) onto the 200 Hz grid (720 000 times), and products, vector rotations, sign
continuity (unflip) and rotation distances on 720 000 samples. Each operation is run through
three backends on the same w x y z arrays, best of ``--repeat`` in one process:

- ``numpy``: closed forms on float arrays (no quaternion library);
- ``numpy-quaternion``: its C ufuncs (``*``, ``slerp_evaluate``, ``rotation_intrinsic_distance``)
  and ``unflip_rotors``;
- ``scipy``: ``scipy.spatial.transform.Rotation`` / ``Slerp`` (no unflip: it keeps no signs);

and through the façade :mod:`collector.core.quat`, which must match the fastest. The import time of
each backend (fresh interpreter, numpy already imported) is printed too, because every command
that touches quaternions pays it. Run: python bench/bench_quat.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

GRID_N = 720_000  # 60 min at 200 Hz
POSE_N = 216_000  # 60 min at 60 Hz
STEP_NS = 5_000_000


def walk_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    """Unit w x y z quaternions of a smooth random rotation with random signs (like real input)."""
    rotvec = np.cumsum(rng.normal(0.0, 0.02, (n, 3)), axis=0)
    angle = np.linalg.norm(rotvec, axis=1, keepdims=True)
    q = np.hstack([np.cos(angle / 2), np.sin(angle / 2) * rotvec / np.maximum(angle, 1e-300)])
    return q * rng.choice([-1.0, 1.0], size=(n, 1))


# --- the three backends, each on w x y z float arrays ------------------------------------------


def numpy_ops() -> dict[str, Callable[..., np.ndarray]]:
    def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        aw, ax, ay, az = a.T
        bw, bx, by, bz = b.T
        return np.column_stack(
            [
                aw * bw - ax * bx - ay * by - az * bz,
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
            ]
        )

    def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        w, u = q[:, :1], q[:, 1:]
        uv = np.cross(u, v)
        return v + 2.0 * (w * uv + np.cross(u, uv))

    def slerp(t_src: np.ndarray, q: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
        i, u = _brackets(t_src, t_dst)
        qa, qb = q[i], q[i + 1]
        dot = np.einsum("ij,ij->i", qa, qb)
        qb = np.where(dot[:, None] < 0, -qb, qb)
        theta = np.arccos(np.clip(np.abs(dot), -1.0, 1.0))
        s = np.sin(theta)
        small = s < 1e-9
        with np.errstate(invalid="ignore", divide="ignore"):
            wa = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / s)
            wb = np.where(small, u, np.sin(u * theta) / s)
        out = wa[:, None] * qa + wb[:, None] * qb
        return out / np.linalg.norm(out, axis=1, keepdims=True)

    def unflip(q: np.ndarray) -> np.ndarray:
        flips = np.concatenate([[False], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0])
        return q * np.where(np.logical_xor.accumulate(flips), -1.0, 1.0)[:, None]

    def distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return 2.0 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", a, b)), 0.0, 1.0))

    return {"slerp": slerp, "multiply": multiply, "rotate": rotate, "unflip": unflip,
            "distance": distance}  # fmt: skip


def npq_ops() -> dict[str, Callable[..., np.ndarray]]:
    import quaternion as npq

    def qa(x: np.ndarray) -> np.ndarray:
        return npq.as_quat_array(np.ascontiguousarray(x))

    def slerp(t_src: np.ndarray, q: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
        i, u = _brackets(t_src, t_dst)
        a, b = q[i], q[i + 1]
        b = np.where(np.einsum("ij,ij->i", a, b)[:, None] < 0, -b, b)
        return npq.as_float_array(np.slerp_vectorized(qa(a), qa(b), u))  # type: ignore[attr-defined]

    def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r = qa(q)
        return npq.as_vector_part(r * npq.from_vector_part(v) * np.conjugate(r))

    return {
        "slerp": slerp,
        "multiply": lambda a, b: npq.as_float_array(qa(a) * qa(b)),
        "rotate": rotate,
        "unflip": lambda q: npq.as_float_array(npq.unflip_rotors(qa(q), axis=-1)),
        "distance": lambda a, b: npq.rotation_intrinsic_distance(qa(a), qa(b)),
    }


def scipy_ops() -> dict[str, Callable[..., np.ndarray]]:
    from scipy.spatial.transform import Rotation, Slerp

    def r(q: np.ndarray) -> Rotation:
        return Rotation.from_quat(q, scalar_first=True)

    def slerp(t_src: np.ndarray, q: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
        ts = (t_src - t_src[0]).astype(np.float64)
        td = (t_dst - t_src[0]).astype(np.float64)
        return Slerp(ts, r(q))(td).as_quat(scalar_first=True)

    return {
        "slerp": slerp,
        "multiply": lambda a, b: (r(a) * r(b)).as_quat(scalar_first=True),
        "rotate": lambda q, v: r(q).apply(v),
        "distance": lambda a, b: (r(a).inv() * r(b)).magnitude(),
    }


def facade_ops() -> dict[str, Callable[..., np.ndarray]]:
    from collector.core import quat

    return {"slerp": quat.slerp, "multiply": quat.multiply, "rotate": quat.rotate,
            "unflip": quat.unflip, "distance": quat.angle_deg}  # fmt: skip


def _brackets(t_src: np.ndarray, t_dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ts = (t_src - t_src[0]).astype(np.float64)
    td = (t_dst - t_src[0]).astype(np.float64)
    i = np.clip(np.searchsorted(ts, td, side="right") - 1, 0, len(ts) - 2)
    return i, (td - ts[i]) / (ts[i + 1] - ts[i])


def import_seconds(module: str, repeat: int) -> float:
    """Best wall time of importing ``module`` in a fresh interpreter, minus importing numpy."""

    def run(code: str) -> float:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        return time.perf_counter() - t0

    base = min(run("import numpy") for _ in range(repeat))
    return min(run(f"import numpy, {module}") for _ in range(repeat)) - base


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    t_pose = np.cumsum(rng.integers(16_000_000, 17_300_000, POSE_N)).astype(np.int64)
    q_pose = walk_quaternions(POSE_N, rng)
    t_grid = t_pose[0] + STEP_NS * np.arange(GRID_N, dtype=np.int64)
    t_grid = t_grid[t_grid <= t_pose[-1]]
    a, b = walk_quaternions(GRID_N, rng), walk_quaternions(GRID_N, rng)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    v = rng.normal(size=(GRID_N, 3))
    inputs = {"slerp": (t_pose, q_pose, t_grid), "multiply": (a, b), "rotate": (a, v),
              "unflip": (a,), "distance": (a, b)}  # fmt: skip
    backends = {"numpy": numpy_ops(), "numpy-quaternion": npq_ops(), "scipy": scipy_ops(),
                "collector.core.quat": facade_ops()}  # fmt: skip
    print(f"milliseconds, best of {args.repeat} (slerp {POSE_N} -> {len(t_grid)}, others {GRID_N})")
    print(f"  {'operation':<10}" + "".join(f"{name:>18}" for name in backends))
    totals = dict.fromkeys(backends, 0.0)
    for op, arg in inputs.items():
        row = f"  {op:<10}"
        for name, ops in backends.items():
            if op not in ops:
                row += f"{'-':>18}"
                continue
            best = float("inf")
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                ops[op](*arg)
                best = min(best, time.perf_counter() - t0)
            totals[name] += best
            row += f"{best * 1e3:18.1f}"
        print(row)
    print(f"  {'sum':<10}" + "".join(f"{totals[n] * 1e3:18.1f}" for n in backends))
    print("import seconds beyond numpy (fresh interpreter, best of 3):")
    for module in ("quaternion", "scipy.spatial.transform", "collector.core.quat"):
        print(f"  {module:<26} {import_seconds(module, 3):6.3f} s")


if __name__ == "__main__":
    main()
