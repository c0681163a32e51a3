"""An orientation where the recorder logged none, from the gyroscope and the accelerometer.

RoNIN's loader reads the game rotation vector (``synced/game_rv``): the phone's orientation in
a gravity-aligned frame with a free yaw. Some recorders log none (ios_logger without
``Motion.txt``, Android apps that skip it). Then it is computed here with Madgwick's
gradient-descent filter from the ``ahrs`` package, in its IMU form: without the magnetometer,
like Android's game rotation vector, so a magnetic disturbance indoors never turns it. It is
recorded as derived (``info.json`` ``derived_streams``, a notice), and its error against the
ground truth is measured like a logged one's (``grv_ori_error``, the ``grv_drift`` check).

Madgwick's filter was chosen by measurement against the simulator's truth
(``bench/attitude.py``, figures in ``bench/RESULTS.md``): over 5-minute walks it held closer
than Mahony's filter and the EKF of the same package. ``ahrs`` steps its filters in Python,
one sample at a time; at about 20 us a sample this costs about 4 s an hour of 200 Hz grid,
which no vectorised form of a recursive filter would save without writing one of our own.
"""

from __future__ import annotations

import numpy as np

from collector.core import quat

#: The filter's gain (``ahrs``' default for the IMU form: the rate at which the accelerometer's
#: gravity pulls the gyro-integrated tilt back).
MADGWICK_GAIN = 0.033
#: The rate the filter steps at (Hz): the phones' IMUs give 100-500 Hz; a 200 Hz grid is
#: filtered every other row, halving the filter's time.
FILTER_HZ = 100.0
#: Seconds of accelerometer averaged for the starting tilt.
START_S = 1.0
#: What ``info.json`` and the notices say of a computed orientation.
SOURCE = "Madgwick's filter (ahrs, IMU form: gyro and accelerometer, no magnetometer)"


def estimate_attitude(gyro: np.ndarray, acce: np.ndarray, hz: float) -> np.ndarray:
    """The orientation (w x y z, device -> a Z-up world with a free yaw) of each row of the
    calibrated ``gyro`` (rad/s) and ``acce`` (m/s^2, specific force) on a grid of ``hz``.

    The filter steps at about :data:`FILTER_HZ` (every k-th row); the rows between are slerped."""
    from ahrs.common.orientation import acc2q
    from ahrs.filters import Madgwick
    from scipy.spatial.transform import Rotation, Slerp

    n = len(gyro)
    step = max(1, round(hz / FILTER_HZ))
    rows = np.unique(np.append(np.arange(0, n, step), n - 1))
    start = acce[: max(1, int(START_S * hz))]
    q0 = acc2q(np.nanmean(start, axis=0))
    q = Madgwick(gyr=np.ascontiguousarray(gyro[rows], dtype=np.float64),
                 acc=np.ascontiguousarray(acce[rows], dtype=np.float64),
                 frequency=hz / step, gain=MADGWICK_GAIN, q0=q0).Q  # fmt: skip
    if len(rows) < n:
        key = Rotation.from_quat(quat.normalize(q)[:, [1, 2, 3, 0]])
        q = Slerp(rows.astype(np.float64), key)(np.arange(n, dtype=np.float64)).as_quat()
        q = q[:, [3, 0, 1, 2]]
    return quat.unflip(quat.normalize(q))
