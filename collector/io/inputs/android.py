"""The Android recorder apps: three layouts of the text family (:mod:`collector.io.inputs.text`).

The ARCore recorder (IMUNet's app and its forks: the camera, sensor-frame and display poses),
the Tango recorder (RIDI, RoNIN's Tango app) and RoNIN's IMU-only app. Their files follow the
catalogue's conventions (Android's accelerometer sign, SI units) but for the quaternions,
written x y z w.
"""

from __future__ import annotations

from collector.io.inputs.text import IMU_ONLY, TextBackend, TextLayout
from collector.model.streams import POSE_STREAMS

_IMU = {
    "acce": ("acce.txt",),
    "gyro": ("gyro.txt",),
    "linacce": ("linacce.txt",),
    "gravity": ("gravity.txt",),
    "magnet": ("magnet.txt",),
}


class ArcoreAndroid(TextBackend):
    name = "arcore-android"
    pose_world_up = "y"  # ARCore's world, by definition
    description = "ARCore Android recorder (IMUNet app and forks): sensor, camera and display poses"
    recorder = "ARCore recorder"
    layout = TextLayout(
        files={
            **_IMU,
            "game_rv": ("orientation.txt", "game_rv.txt"),
            "rv": ("rv.txt",),
            "pose": ("pose.txt",),
            "pose_sensor": ("android_sensor_pose.txt",),
            "pose_display": ("display_oriented_pose.txt",),
        },
        score=0.9,
        # ARCore's own pose files, and the by-products only this app writes: a camera-pose-only
        # dump (pose.txt + display_oriented_pose.txt) is ARCore's, not Tango's
        signature=(
            "android_sensor_pose.txt",
            "display_oriented_pose.txt",
            "estimated.txt",
            "acce_down.txt",
            "gyro_down.txt",
            "ori_down.txt",
        ),
        ground_truth=POSE_STREAMS,
        byproducts=("step.txt", "estimated.txt", "acce_down.txt", "gyro_down.txt", "ori_down.txt"),
    )


class Tango(TextBackend):
    name = "tango"
    description = "Tango recorder (RIDI, RoNIN's Tango app): Tango VIO pose at ~200 Hz"
    recorder = "Tango recorder"
    layout = TextLayout(
        files={
            **_IMU,
            "game_rv": ("game_rv.txt", "orientation.txt"),
            "rv": ("rv.txt",),
            "pose": ("pose.txt",),
        },
        score=0.6,
        signature=("pose.txt", "pose_adf.txt"),
        ground_truth=("pose",),
        byproducts=("pose_adf.txt", "step.txt", "pressure.txt", "info.json"),
    )


class RoninAndroid(TextBackend):
    name = IMU_ONLY
    description = "RoNIN 'any Android' recorder: IMU only, no ground truth"
    recorder = "RoNIN Android recorder"
    layout = TextLayout(
        files={
            **_IMU,
            "gyro_uncalib": ("gyro_uncalib.txt",),
            # the ARCore app's IMU-only dumps write the game rotation vector as orientation.txt
            "game_rv": ("game_rv.txt", "orientation.txt"),
            "rv": ("rv.txt",),
        },
        score=0.3,  # any folder with acce.txt and gyro.txt; the pose-bearing apps outrank it
        byproducts=(
            "step.txt",
            "pressure.txt",
            "reference_time.txt",
            "gyro_bias.txt",
            "acce_calib.txt",
            "info.json",
        ),
    )
