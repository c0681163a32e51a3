"""The iPhone recorders: Core Motion for the IMU, ARKit for the ground truth.

Two apps by one author write two layouts of text files, each a :class:`TextLayout` of the text
family (:mod:`collector.io.inputs.text`) that declares its conventions, which the one cleaning
stage applies (``../shared/docs/FORMATS.md`` section 2b):

* Core Motion's accelerometer, gravity and user acceleration read the direction of gravity
  (-1 g up at rest), the opposite of Android's: ``accel_sign = -1``;
* ARKit's world is Y-up (``pose_world_up``) and its transform is the **camera's** pose, so it is
  the stream ``pose`` and the sync stage estimates the camera-to-IMU rotation from the angular
  velocities, as for ARCore's camera pose;
* files on another clock (GPS and battery on the epoch beside uptime-stamped sensors) are not
  read, and said so once.

Each scores above the Android layouts whose file names it shares (RoNIN's IMU-only app reads
``acce.txt`` and ``gyro.txt`` too), so ``--layout auto`` takes it by its own files.
"""

from __future__ import annotations

from collector.io.inputs.text import TextBackend, TextLayout


class IosCoreMotion(TextBackend):
    name = "ios-coremotion"
    description = "iPhone CoreLocationMotion Data Logger: Core Motion IMU, ARKit camera pose"
    pose_world_up = "y"  # ARKit's world
    recorder = "iPhone Core Motion logger"
    layout = TextLayout(
        files={
            "acce": ("acce.txt",),
            "gyro": ("gyro.txt",),
            "gyro_uncalib": ("gyro_uncalib.txt",),
            "game_rv": ("game_rv.txt",),
            "linacce": ("linacce.txt",),
            "gravity": ("gravity.txt",),
            "magnet": ("magnet.txt",),
            "pose": ("ARKit_pose.txt",),
        },
        score=0.95,
        signature=("ARKit_pose.txt", "heading.txt", "height.txt", "magnet_uncalib.txt"),
        ground_truth=("pose",),
        byproducts=("magnet_uncalib.txt", "heading.txt", "height.txt", "pressure.txt", "step.txt"),
        other_clock=("gps.txt", "battery.txt"),
        accel_sign=-1.0,
        quaternion_order={"game_rv": "xyzw"},
        matrix_poses=("pose",),
    )


class IosLogger(TextBackend):
    name = "ios-logger"
    description = "iPhone ios_logger: CSV in epoch seconds, accelerometer in g, ARKit camera pose"
    pose_world_up = "y"  # ARKit's world
    recorder = "ios_logger app"
    layout = TextLayout(
        files={
            "acce": ("Accel.txt",),
            "gyro": ("Gyro.txt",),
            "magnet": ("Magnet.txt",),
            "game_rv": ("Motion.txt",),
            "pose": ("ARposes.txt",),
        },
        score=0.95,
        signature=("ARposes.txt", "MotARH.txt", "Motion.txt", "Frames.txt", "Head.txt"),
        ground_truth=("pose",),
        byproducts=("MotARH.txt", "Head.txt", "GPS.txt", "Frames.txt", "Frames.m4v"),
        accel_sign=-1.0,
        units={"acce": "g"},
        quaternion_order={"game_rv": "wxyz", "pose": "wxyz"},
    )
