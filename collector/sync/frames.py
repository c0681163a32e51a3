"""Frames: the IMU's rotation to a camera-like ground truth, and the up axis of the pose world.

* Camera to IMU. With only a camera pose, its body angular velocity and the gyro's differ by a
  fixed rotation: ``w_cam = R_CS (w_imu - bias)``, fitted by Kabsch (SVD) on time-aligned windows
  (see :func:`collector.sync.clock.fit_rates`). Then ``q_world_imu = q_world_cam * q_CS``.
* Up axis. The accelerometer, rotated by the ground-truth orientation into the pose world and
  averaged, points up (walking accelerations average out). VIO worlds are gravity aligned, so a
  measured up within :data:`AXIS_SNAP_DEG` of a coordinate axis adopts that exact axis (its tilt is
  recorded); otherwise the measured direction is used. The smallest rotation taking it to +Z is
  applied to positions *and* orientations (``q_out = q_rot * q``); for ARCore's +Y-up world it is
  +90 deg about X, ``(x, y, z) -> (x, -z, y)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from collector.core import quat
from collector.core.blocks import row_blocks
from collector.core.errors import SyncError
from collector.sync import rotations
from collector.sync.clock import RateFit

#: A measured up direction this close to a pose-world axis adopts the axis exactly.
AXIS_SNAP_DEG = 10.0
#: Windows slower than this (rad/s) are left out of the angle residual (their direction is noise).
RESIDUAL_MIN_RATE = 0.2
#: A sensor-frame pose whose rates need more rotation than this to match the gyro is suspicious.
SENSOR_FRAME_WARN_DEG = 5.0
#: A camera-to-IMU fit leaving more than this RMS angle between the rates gets a notice.
CAMERA_RESIDUAL_WARN_DEG = 5.0
#: Less horizontal-average gravity than this (m/s^2) cannot define an up axis.
MIN_GRAVITY = 3.0

Z_UP = np.array([0.0, 0.0, 1.0])


@dataclass
class CameraToImu:
    q_cs_wxyz: np.ndarray  # q_world_imu = q_world_cam * q_CS
    residual_deg: float  # rate-weighted RMS angle between rotated IMU and ground-truth rates


def camera_to_imu(fit: RateFit, g_rates: np.ndarray, gt_rates: np.ndarray) -> CameraToImu:
    """``q_CS`` from the rate fit; ``g_rates`` and ``gt_rates`` are the aligned window rates."""
    q_cs = quat.make_positive_w(quat.normalize(quat.from_matrix(fit.rotation)))
    return CameraToImu(q_cs, rate_angle_residual_deg(fit, g_rates, gt_rates))


def rate_angle_residual_deg(fit: RateFit, g_rates: np.ndarray, gt_rates: np.ndarray) -> float:
    pred = (g_rates - fit.bias) @ fit.rotation.T
    fast = np.linalg.norm(gt_rates, axis=1) > RESIDUAL_MIN_RATE
    if not fast.any():
        return float("nan")
    p, t = pred[fast], gt_rates[fast]
    speed = np.linalg.norm(t, axis=1)
    cos = np.sum(p * t, axis=1) / (np.linalg.norm(p, axis=1) * speed)
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    # Weighted by the squared rate: a wrong rotation shows at every speed, while the angle that
    # noise makes shrinks with speed, so slow windows must not dominate the figure.
    weight = speed**2
    return float(np.sqrt(np.sum(weight * ang**2) / np.sum(weight)))


@dataclass
class UpAxis:
    measured: np.ndarray  # unit up, pose world
    adopted: np.ndarray  # unit up actually used (an exact axis when snapped)
    tilt_deg: float  # angle between measured and adopted
    snapped: bool
    q_out_from_pose: np.ndarray  # rotation from the pose world to the Z-up output world


def find_up(sum_world_acce: np.ndarray, count: int) -> UpAxis:
    """Up axis from the sum of IMU accelerations rotated into the pose world (``count`` samples)."""
    if count == 0:
        raise SyncError("no IMU samples overlap the ground truth; cannot find the up axis")
    mean = np.asarray(sum_world_acce, float) / count
    norm = float(np.linalg.norm(mean))
    if norm < MIN_GRAVITY:
        raise SyncError(
            f"the accelerometer averages to {norm:.2f} m/s^2 in the ground-truth world, "
            "not gravity; the ground-truth orientation does not match the IMU",
            expected="about 9.8 m/s^2",
            hint="check that the accelerometer is in m/s^2 (not g) and that the pose files "
            "belong to this IMU",
        )
    measured = mean / norm
    axis, tilt = _nearest_axis(measured)
    snapped = tilt <= AXIS_SNAP_DEG
    adopted = axis if snapped else measured
    q_rot = rotations.between(adopted, Z_UP)
    return UpAxis(measured, adopted, tilt if snapped else 0.0, snapped, q_rot)


def unsnapped_up_deg(up_pose_world: Sequence[float] | None) -> float | None:
    """The angle of an up direction measured in the pose world (sync.json's
    ``up_axis_pose_world``) from its nearest axis, when :func:`find_up` did not snap it (over
    :data:`AXIS_SNAP_DEG`): then the output world's vertical is the accelerometer's own, which
    a level pose world (ARCore's, Tango's) contradicts."""
    if up_pose_world is None:
        return None
    up = np.asarray(up_pose_world, dtype=np.float64)
    _, tilt = _nearest_axis(up / np.linalg.norm(up))
    return tilt if tilt > AXIS_SNAP_DEG else None


def _nearest_axis(unit: np.ndarray) -> tuple[np.ndarray, float]:
    """The coordinate axis (either sign) nearest the unit vector ``unit``, and its angle, deg."""
    axes = np.vstack([np.eye(3), -np.eye(3)])
    cos = axes @ unit
    k = int(np.argmax(cos))
    return axes[k], float(np.degrees(np.arccos(np.clip(cos[k], -1.0, 1.0))))


def world_acce_sum(
    q_world_imu: np.ndarray, acce: np.ndarray, total: np.ndarray | None = None
) -> np.ndarray:
    """Sum over samples of the accelerometer rotated into the world of ``q_world_imu``, continuing
    the running sum ``total`` when given (as if the arrays had been stacked after its rows).

    :data:`~collector.core.blocks.BLOCK_ROWS` rows at a time, each block's sum started from the
    running one: rows are added one after the other as a stacked array's ``sum(axis=0)`` adds
    them (the same figure) without a full-length world-frame copy.
    """
    running = np.zeros((0, 3)) if total is None else np.asarray(total, np.float64)[None]
    for rows in row_blocks(len(acce)):
        world = quat.rotate(q_world_imu[rows], acce[rows])
        running = np.concatenate([running, world]).sum(axis=0, keepdims=True)
    return running[0] if len(running) else np.zeros(3)
