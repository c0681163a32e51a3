"""Simulated raw phone dumps with exact ground truth, for testing the pipeline end to end.

A person stands still for :data:`STATIC_S` seconds holding the phone in front of them in portrait
(screen towards the face, top tilted away), then walks a smooth random 2-D path. Every quantity is
an analytic function of time (B-splines with exact derivatives, sums of sinusoids, Euler-angle
chains with the exact Euler-rate-to-body-rate map), so velocity, acceleration, orientation and
body angular velocity are exact at any instant; only the position needs a quadrature (8-point
Gauss-Legendre per 0.1 s, accurate far below 1e-6 m).

Frames and clocks (all recorded in ``truth/truth.json``):

- W, the truth world: Z up, gravity ``(0, 0, -g)``; ``q_WS`` maps the Android sensor frame S
  (X right, Y up along the screen, Z out of the screen) to W.
- A, the pose world: Y up (ARCore). ``p_A = R_AW p_W + o_A``, ``q_AS = q_AW * q_WS`` with
  ``q_AW = q_x(-90 deg) * q_z(random yaw)``; converting back with ``q_x(+90 deg)``, i.e.
  ``(x, y, z) -> (x, -z, y)``, gives a Z-up world again (rotated about Z).
- Camera pose ``q_AC = q_AS * q_SC``; display-oriented pose ``q_AS * q_SD``.
- IMU clock: boot-clock nanoseconds; the truth table is on it. Pose stamps are on a camera
  clock: ``t_pose = t_imu + time_offset_ns``.
- Motion: ``walk`` (brisk hand and turns), ``slow`` (slow turns, a steady hand: little rotation
  above 0.5 Hz, the hard case for clock alignment) or ``still`` (the phone never moves).
- Clock drift: ``t_pose = t_imu + time_offset_ns + clock_drift * (t_imu - t0_ns)``.
- Game rotation vector: ``q_z(yaw0 + drift * tau) * q_WS`` with ``tau = (t - t0_ns) / 1e9``.

Everything is vectorised; the only loops run over streams and fixed-size blocks of samples.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import BinaryIO, Literal, cast

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field
from scipy.interpolate import BSpline

from collector.core import quat
from collector.core.errors import UsageError
from collector.core.files import check_path
from collector.core.timing import NS_PER_MS, NS_PER_S
from collector.model.streams import STANDARD_GRAVITY
from collector.sync.resample import grid

Layout = Literal["arcore-android", "tango", "ios-coremotion", "ios-logger"]
#: The registered layouts (collector.io.inputs) the simulator imitates; FILES are their files.
#: The iPhone layouts: the same walk, written as Core Motion and ARKit give it (see
#: :func:`_as_iphone`).
IPHONE_LAYOUTS: tuple[str, ...] = ("ios-coremotion", "ios-logger")
LAYOUTS: tuple[str, ...] = ("arcore-android", "tango", *IPHONE_LAYOUTS)
Motion = Literal["walk", "slow", "still"]
MOTIONS: tuple[str, ...] = ("walk", "slow", "still")
#: The clock every stream file is stamped with: the phone's uptime in ns (Android's
#: SensorEvent.timestamp), or the wall clock in whole milliseconds (apps that stamp with
#: System.currentTimeMillis): 1 ms resolution, values about 1.7e12.
Clock = Literal["uptime-ns", "epoch-ms", "epoch-us"]
CLOCKS: tuple[str, ...] = ("uptime-ns", "epoch-ms", "epoch-us")
FILES: dict[str, tuple[str, ...]] = {
    "arcore-android": (
        "acce.txt", "gyro.txt", "gravity.txt", "linacce.txt", "magnet.txt", "orientation.txt",
        "pose.txt", "android_sensor_pose.txt", "display_oriented_pose.txt",
    ),
    "tango": (
        "acce.txt", "gyro.txt", "gravity.txt", "linacce.txt", "magnet.txt", "game_rv.txt",
        "rv.txt", "pose.txt",
    ),
    "ios-coremotion": (
        "acce.txt", "gyro.txt", "gravity.txt", "linacce.txt", "magnet.txt", "game_rv.txt",
        "ARKit_pose.txt",
    ),
    "ios-logger": ("Accel.txt", "Gyro.txt", "Magnet.txt", "Motion.txt", "ARposes.txt"),
}  # fmt: skip
#: The attitude file of each iPhone layout (``attitude=False``: not written).
ATTITUDE_FILE = {"ios-coremotion": "game_rv.txt", "ios-logger": "Motion.txt"}
TRUTH_DIR = "truth"

DEFAULT_TIME_OFFSET_MS = 23.0
STATIC_S = 5.0
TRUTH_HZ = 200.0
TANGO_POSE_HZ = 200.0
FUSED_HZ = 200.0  # gravity, linacce and the rotation vectors share one timestamp series
MAGNET_HZ = 100.0
MIN_MINUTES = 0.25
MAX_MINUTES = 180.0

GYRO_NOISE = 0.008  # rad/s, white, per axis
ACCE_NOISE = 0.05  # m/s^2
GRAVITY_NOISE = 0.002  # m/s^2
LINACCE_NOISE = 0.02  # m/s^2
MAGNET_NOISE = 0.3  # uT
GAME_RV_NOISE_DEG = 0.02
POSE_POS_NOISE = 0.003  # m
POSE_ORI_NOISE_DEG = 0.1
GYRO_BIAS_RANGE = (0.005, 0.02)  # rad/s, magnitude per axis, random sign
ACCE_BIAS_RANGE = (0.05, 0.1)  # m/s^2
MAGNET_WORLD_UT = (0.0, 22.0, -40.0)  # north along +Y of W, pointing down

SENSOR_JITTER_NS = 30_000  # std of per-sample timing jitter, clipped at 3 std
POSE_JITTER_NS = 200_000
DROP_FRACTION = 0.002  # acce and gyro only
DUPLICATE_FRACTION = 0.001
SWAPPED_PAIRS = 3
POSE_WRITE_LATENCY_NS = 100_000_000  # poses reach the file ~0.1 s after the IMU rows around them
# arcore-android pose files: source stream of their junk rows and junk rows per pose row
JUNK_SOURCES = {
    "pose.txt": ("gyro.txt", 1.3),
    "android_sensor_pose.txt": ("magnet.txt", 0.26),
    "display_oriented_pose.txt": ("linacce.txt", 0.52),
}
GAP_AT = 0.55  # the tracking gap starts at this fraction of the walk

Q_SC = quat.from_axis_angle([0.0, 0.0, 1.0], -math.pi / 2)
# Measured between display_oriented_pose and android_sensor_pose of the shared real recording
# (portrait): the display-oriented pose is nearly the sensor pose.
Q_SD = quat.from_rotvec(np.array([0.00294, -0.01273, -0.00100]))

# Walk and hand-motion model
RAMP_S = 2.0  # standing-to-walking transition
HEADING_KNOT_S = 0.5
HEADING_WANDER_DEG = 2.5  # random-walk step of the heading control points
TURN_EVERY_S = 25.0  # mean interval between turns
TURN_DEG = (60.0, 120.0)
SLOW_HEADING_KNOT_S = 3.0  # slow motion: turns spread over ~10 s
STEADY_HAND = 0.1  # slow motion: stride-locked hand rotation scaled by this
SPEED_KNOT_S = 3.0
SPEED_RANGE = (1.0, 1.5)  # m/s
STEP_KNOT_S = 5.0
STEP_HZ_RANGE = (1.8, 2.0)
SPLINE_DEGREE = 5
PHONE_HEIGHT_M = 1.3
PHONE_FORWARD_M = 0.3  # phone held in front of the body
BOB_M = 0.0125  # vertical amplitude, once per step
SWAY_M = 0.01  # lateral amplitude, once per stride (two steps)
TILT_DEG = (38.0, 48.0)  # screen pitched away from vertical
WIGGLE_COMPONENTS = 3
WIGGLE_HZ = (0.04, 0.35)
# Per Euler angle: slow sinusoid total amplitude (deg), stride-phase multiple, its amplitude (deg)
WIGGLE = {
    "yaw": (12.0, 1, 3.0),
    "pitch": (10.0, 2, 1.5),
    "twist": (12.0, 2, 1.0),
    "roll": (8.0, 1, 2.0),
}
POSITION_ANCHOR_S = 0.1
GAUSS_NODES = 8
BLOCK = 1 << 18  # samples per evaluation / formatting block (bounds memory)
CREATED_AT_MS = 1_700_000_000_000  # header epoch base; a seeded offset is added

# Upright phone facing the user who looks along +X of W: columns are S's axes in W.
_Q_HOLD = quat.from_matrix(np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
_AXES = np.eye(3)


class FileRows(BaseModel):
    """Line counts of one written file (the header line excluded)."""

    model_config = ConfigDict(extra="forbid")

    rows: int = Field(description="lines with the stream's own value count, duplicates included")
    junk: int = Field(
        default=0, description="lines with another value count (copies of other streams)"
    )
    duplicates: int = Field(default=0, description="lines that exactly repeat the line before")
    dropped: int = Field(
        default=0, description="samples left out (sensor drops; poses in tracking gaps)"
    )
    swapped: int = Field(default=0, description="adjacent pairs of lines written in swapped order")


class SimulationTruth(BaseModel):
    """Parameters and hidden truth of one simulated dump (``<dump>/truth/truth.json``).

    Quaternions are w x y z; times are int64 nanoseconds on the IMU clock unless named otherwise.
    """

    model_config = ConfigDict(extra="forbid")

    layout: Layout
    seed: int
    minutes: float
    imu_hz: float
    pose_hz: float = Field(description="pose rate actually written (tango: TANGO_POSE_HZ)")
    truth_hz: float
    t0_ns: int = Field(description="first truth sample; tau = (t - t0_ns) / 1e9 in the formulas")
    t_end_ns: int = Field(description="last truth sample; every written sample lies in the span")
    static_s: float = Field(description="the walk starts at t0_ns + static_s (phone still before)")
    time_offset_ns: int = Field(description="t_pose_clock - t_imu_clock at t0_ns")
    clock_drift: float = Field(
        0.0, description="s per s: t_pose = t_imu + time_offset_ns + clock_drift * (t_imu - t0_ns)"
    )
    motion: Motion = "walk"
    clock: Clock = Field("uptime-ns", description="the stamps' clock; t0_ns etc. are on it, in ns")
    created_at_ms: int = Field(description="epoch ms written in every '# Created at' header")
    gravity: float
    gyro_bias: list[float]
    acce_bias: list[float]
    gyro_noise: float
    acce_noise: float
    gravity_noise: float
    linacce_noise: float
    magnet_noise: float
    game_rv_noise_deg: float
    pose_pos_noise: float
    pose_ori_noise_deg: float
    q_sc_wxyz: list[float] = Field(description="sensor to camera: q_AC = q_AS * q_SC")
    q_sd_wxyz: list[float] | None = Field(description="q_A(display) = q_AS * q_SD; arcore only")
    q_aw_wxyz: list[float] = Field(description="truth world W (Z up) to pose world A (Y up)")
    o_a: list[float] = Field(description="p_A = R_AW p_W + o_A, metres")
    game_rv_yaw0_deg: float
    game_rv_drift_deg_per_min: float
    rv_yaw_deg: float | None = Field(description="yaw of rv.txt's world about W's Z; tango only")
    magnet_world: list[float] = Field(description="magnetic field in W, uT")
    pose_gaps_ns: list[tuple[int, int]] = Field(description="[start, end) without pose rows")
    file_rows: dict[str, FileRows]

    @classmethod
    def load(cls, dump_dir: Path) -> SimulationTruth:
        return cls.model_validate_json((Path(dump_dir) / TRUTH_DIR / "truth.json").read_text())


def load_truth_table(dump_dir: Path) -> pd.DataFrame:
    """The dense truth on the IMU clock: t_ns, pos_*, vel_*, acc_* (W, gravity excluded),
    q_w..q_z (q_WS) and gyro_body_* (true body rate, no bias)."""
    return pq.read_table(Path(dump_dir) / TRUTH_DIR / "truth.parquet").to_pandas()


def simulate(
    out_dir: Path,
    *,
    minutes: float = 3.0,
    layout: str = "arcore-android",
    seed: int = 0,
    pose_hz: float = 30.0,
    time_offset_ms: float = DEFAULT_TIME_OFFSET_MS,
    gap_s: float = 0.0,
    imu_hz: float = 400.0,
    junk_rows: bool = True,
    motion: str = "walk",
    clock_drift_ms_per_min: float = 0.0,
    acce_bias: float | None = None,
    clock: str = "uptime-ns",
    attitude: bool = True,
) -> SimulationTruth:
    """Write a simulated raw dump into ``out_dir`` (which must not exist or be empty).

    The iPhone layouts write the same walk as Core Motion and ARKit give it: the accelerometer
    and gravity reading gravity's direction, ``ios-logger``'s in g and stamped in epoch seconds
    with microseconds, ARKit's camera pose as a 3x4 matrix (``ios-coremotion``) or a w-first
    quaternion (``ios-logger``); ``attitude=False`` leaves out their attitude file.

    ``pose_hz`` is the ARCore pose rate; tango always writes ~TANGO_POSE_HZ poses, like its VIO.
    ``junk_rows`` interleaves copies of other streams into the ARCore pose files. ``gap_s`` removes
    all pose rows for that long from ~55 % into the walk. ``motion`` is walk, slow or still;
    ``clock_drift_ms_per_min`` drifts the pose clock; ``acce_bias`` (m/s^2) sets the magnitude
    of the accelerometer bias on every axis (random signs; default random in
    ACCE_BIAS_RANGE). ``clock`` is uptime-ns or epoch-ms (see :data:`CLOCKS`). Deterministic
    for a given ``seed``.
    """
    out_dir = Path(out_dir)
    check_path(out_dir, "OUT")
    _check_args(out_dir, minutes, layout, seed, pose_hz, time_offset_ms, gap_s, imu_hz)
    if motion not in MOTIONS:
        raise UsageError(
            f"unknown motion {motion!r}", expected="one of " + ", ".join(MOTIONS), hint="--motion"
        )
    if clock not in CLOCKS:
        raise UsageError(
            f"unknown clock {clock!r}", expected="one of " + ", ".join(CLOCKS), hint="--clock"
        )
    for name, value, lo, hi in (
        ("clock_drift_ms_per_min", clock_drift_ms_per_min, -100.0, 100.0),
        ("acce_bias", 0.0 if acce_bias is None else acce_bias, 0.0, 5.0),
    ):
        if not (math.isfinite(value) and lo <= value <= hi):
            raise UsageError(
                f"{name}={value} out of range",
                expected=f"{lo} to {hi}",
                hint="--" + name.replace("_", "-"),
            )
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".partial", dir=out_dir.parent))
    try:
        os.chmod(tmp, 0o755)
        iphone = layout in IPHONE_LAYOUTS
        truth = _simulate_into(
            tmp, minutes, "arcore-android" if iphone else layout, seed, pose_hz, time_offset_ms,
            gap_s, imu_hz, junk_rows and not iphone, cast(Motion, motion),
            clock_drift_ms_per_min * 1e-3 / 60.0, acce_bias,
            cast(Clock, "epoch-us" if layout == "ios-logger" else clock),
            imu_hz if iphone else FUSED_HZ,  # Core Motion: every stream at the IMU's rate
        )  # fmt: skip
        if iphone:
            truth = _as_iphone(tmp, truth, layout, attitude)
            (tmp / TRUTH_DIR / "truth.json").write_text(truth.model_dump_json(indent=2) + "\n")
        if out_dir.exists():
            out_dir.rmdir()
        tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return truth


def _check_args(
    out_dir: Path,
    minutes: float,
    layout: str,
    seed: int,
    pose_hz: float,
    time_offset_ms: float,
    gap_s: float,
    imu_hz: float,
) -> None:
    if layout not in LAYOUTS:
        from collector.io.inputs.base import names

        problem = (
            f"layout {layout!r} cannot be simulated"
            if layout in names()
            else (f"unknown layout {layout!r}")
        )
        raise UsageError(problem, expected="one of " + ", ".join(LAYOUTS), hint="--layout")
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise UsageError(
            "output exists and is not an empty folder",
            path=out_dir,
            hint="choose a new folder or pass --force",
        )
    ranges = {
        "minutes": (minutes, MIN_MINUTES, MAX_MINUTES, "--minutes"),
        "imu_hz": (imu_hz, 50.0, 2000.0, "--imu-hz"),
        "pose_hz": (pose_hz, 1.0, 240.0, "--pose-hz"),
        "time_offset_ms": (time_offset_ms, -10_000.0, 10_000.0, "--time-offset-ms"),
        "gap_s": (gap_s, 0.0, math.inf, "--gap-s"),
    }
    for name, (value, lo, hi, flag) in ranges.items():
        if not (math.isfinite(value) and lo <= value <= hi):
            raise UsageError(f"{name}={value} out of range", expected=f"{lo} to {hi}", hint=flag)
    if not (isinstance(seed, int) and seed >= 0):
        raise UsageError(
            f"seed={seed!r} is invalid", expected="a non-negative integer", hint="--seed"
        )
    walk_s = minutes * 60.0 - STATIC_S
    if gap_s > 0 and GAP_AT * walk_s + gap_s > walk_s - 1.0:
        raise UsageError(
            f"a {gap_s} s tracking gap does not fit in a {minutes}-minute simulation",
            expected=f"gap_s < {(1 - GAP_AT) * walk_s - 1.0:.1f}",
            hint="--gap-s or --minutes",
        )


def _simulate_into(
    out: Path,
    minutes: float,
    layout: str,
    seed: int,
    pose_hz: float,
    time_offset_ms: float,
    gap_s: float,
    imu_hz: float,
    junk_rows: bool,
    motion: Motion,
    clock_drift: float,
    acce_bias_m_s2: float | None,
    clock: Clock,
    fused_hz: float = FUSED_HZ,
) -> SimulationTruth:
    rng = np.random.default_rng(seed)
    r_walk, r_setup, r_imu, r_fused, r_mag, r_pose = rng.spawn(6)
    duration_s = minutes * 60.0
    walk = _Walk.random(r_walk, duration_s, motion)

    t0 = int(r_setup.integers(500_000_000_000_000, 2_000_000_000_000_000))
    t_end = t0 + round(duration_s * NS_PER_S)
    created_at_ms = CREATED_AT_MS + int(r_setup.integers(0, 365 * 86_400_000))
    unit_ns = 1
    if clock in ("epoch-ms", "epoch-us"):  # the walk starts at the header's instant
        unit_ns = round(NS_PER_MS) if clock == "epoch-ms" else 1000
        t0 = created_at_ms * round(NS_PER_MS) + t0 % unit_ns
        t_end = t0 + round(duration_s * NS_PER_S)
    gyro_bias = _random_signed(r_setup, GYRO_BIAS_RANGE)
    acce_bias = _random_signed(r_setup, ACCE_BIAS_RANGE)
    if acce_bias_m_s2 is not None:
        acce_bias = np.sign(acce_bias) * acce_bias_m_s2
    q_aw = quat.multiply(
        quat.from_axis_angle([1.0, 0.0, 0.0], -math.pi / 2),
        quat.from_axis_angle([0.0, 0.0, 1.0], r_setup.uniform(0.0, 2 * math.pi)),
    )
    o_a = r_setup.uniform(-5.0, 5.0, 3)
    grv_yaw0 = r_setup.uniform(-180.0, 180.0)
    grv_drift = r_setup.uniform(0.5, 2.0) * r_setup.choice([-1.0, 1.0])
    rv_yaw = r_setup.uniform(-180.0, 180.0) if layout == "tango" else None
    offset_ns = round(time_offset_ms * NS_PER_MS)
    gaps: list[tuple[int, int]] = []
    if gap_s > 0:
        start = t0 + round((STATIC_S + GAP_AT * (duration_s - STATIC_S)) * NS_PER_S)
        gaps.append((start, start + round(gap_s * NS_PER_S)))

    header = f"# Created at {created_at_ms}\n".encode()
    rows: dict[str, FileRows] = {}
    written: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # junk sources, as written

    def tau_of(t: np.ndarray) -> np.ndarray:
        return (t - t0).astype(np.float64) / NS_PER_S

    (out / TRUTH_DIR).mkdir()
    _write_truth_table(out / TRUTH_DIR / "truth.parquet", walk, t0, t_end)

    # acce and gyro: one IMU chip, shared timestamps, independent defects
    t_imu = _sample_times(r_imu, t0, t_end, imu_hz, SENSOR_JITTER_NS)
    k = walk.evaluate(tau_of(t_imu), position=False)
    n = len(t_imu)
    streams = {
        "gyro.txt": k["omega"] + gyro_bias + r_imu.normal(0.0, GYRO_NOISE, (n, 3)),
        "acce.txt": quat.rotate(quat.conjugate(k["q"]), k["acc"] + [0.0, 0.0, STANDARD_GRAVITY])
        + acce_bias
        + r_imu.normal(0.0, ACCE_NOISE, (n, 3)),
    }
    del k
    for name in ("acce.txt", "gyro.txt"):
        order, rows[name] = _defects(r_imu, n)
        t_w, v_w = t_imu[order], streams.pop(name)[order]
        _write_stream(out / name, header, t_w, v_w, unit_ns)
        written[name] = (t_w, v_w)
    del t_imu

    # fused virtual sensors: gravity, linacce, rotation vectors on one 200 Hz series
    t_fused = _sample_times(r_fused, t0, t_end, fused_hz, SENSOR_JITTER_NS)
    k = walk.evaluate(tau_of(t_fused), position=False)
    n = len(t_fused)
    q_sw = quat.conjugate(k["q"])
    gravity_s = quat.rotate(q_sw, np.array([0.0, 0.0, STANDARD_GRAVITY]))
    fused = {
        "gravity.txt": gravity_s + r_fused.normal(0.0, GRAVITY_NOISE, (n, 3)),
        "linacce.txt": quat.rotate(q_sw, k["acc"]) + r_fused.normal(0.0, LINACCE_NOISE, (n, 3)),
    }
    tau = tau_of(t_fused)
    grv_name = "orientation.txt" if layout == "arcore-android" else "game_rv.txt"
    fused[grv_name] = _rotation_vector(r_fused, k["q"], np.radians(grv_yaw0 + grv_drift * tau / 60))
    if rv_yaw is not None:
        fused["rv.txt"] = _rotation_vector(r_fused, k["q"], np.full(n, np.radians(rv_yaw)))
    del k, q_sw
    for name, values in fused.items():
        _write_stream(out / name, header, t_fused, values, unit_ns)
        rows[name] = FileRows(rows=n)
    written["linacce.txt"] = (t_fused, fused["linacce.txt"])
    del fused

    # magnetometer: a constant world field seen from the sensor frame
    t_mag = _sample_times(r_mag, t0, t_end, MAGNET_HZ, SENSOR_JITTER_NS)
    q_mag = walk.evaluate(tau_of(t_mag), position=False)["q"]
    mag = quat.rotate(quat.conjugate(q_mag), np.array(MAGNET_WORLD_UT))
    mag += r_mag.normal(0.0, MAGNET_NOISE, mag.shape)
    _write_stream(out / "magnet.txt", header, t_mag, mag, unit_ns)
    rows["magnet.txt"] = FileRows(rows=len(t_mag))
    written["magnet.txt"] = (t_mag, mag)

    # poses: one noisy sensor pose per camera frame; the files differ by a fixed frame rotation
    rate = pose_hz if layout == "arcore-android" else TANGO_POSE_HZ
    t_pose = _sample_times(
        r_pose, t0 + int(r_pose.uniform(0.3e9, 0.8e9)), t_end, rate, POSE_JITTER_NS
    )
    in_gap = np.zeros(len(t_pose), dtype=bool)
    for start, end in gaps:
        in_gap |= (t_pose >= start) & (t_pose < end)
    t_pose = t_pose[~in_gap]
    k = walk.evaluate(tau_of(t_pose), position=True)
    p_a = quat.rotate(q_aw, k["pos"]) + o_a + r_pose.normal(0.0, POSE_POS_NOISE, k["pos"].shape)
    ori_noise = r_pose.normal(0.0, math.radians(POSE_ORI_NOISE_DEG), (len(t_pose), 3))
    q_as = quat.multiply(quat.multiply(q_aw, k["q"]), quat.from_rotvec(ori_noise))
    del k
    stamps = t_pose + offset_ns + np.round(clock_drift * (t_pose - t0)).astype(np.int64)
    pose_frames = (
        {
            "pose.txt": Q_SC,
            "android_sensor_pose.txt": quat.IDENTITY,
            "display_oriented_pose.txt": Q_SD,
        }
        if layout == "arcore-android"
        else {"pose.txt": Q_SC}
    )
    for name, q_frame in pose_frames.items():
        q = quat.make_positive_w(quat.multiply(q_as, q_frame))
        lines = _lines(stamps, np.hstack([p_a, quat.wxyz_to_xyzw(q)]), unit_ns)
        junk = pa.array([], pa.string())
        if layout == "arcore-android" and junk_rows:
            source, per_pose = JUNK_SOURCES[name]
            t_src, v_src = written[source]
            src_hz = len(t_src) / duration_s
            stride = max(1, round(src_hz / (per_pose * rate)))
            pick = slice(int(r_pose.integers(0, stride)), None, stride)
            junk = _lines(t_src[pick], v_src[pick], unit_ns)
            order = np.argsort(
                np.concatenate([stamps + POSE_WRITE_LATENCY_NS, t_src[pick]]), kind="stable"
            )
            lines = pa.concat_arrays([lines, junk]).take(pa.array(order))
        _write_lines(out / name, header, lines)
        rows[name] = FileRows(rows=len(t_pose), junk=len(junk), dropped=int(in_gap.sum()))

    truth = SimulationTruth(
        layout=cast(Layout, layout),
        seed=seed,
        minutes=minutes,
        imu_hz=imu_hz,
        pose_hz=rate,
        truth_hz=TRUTH_HZ,
        t0_ns=t0,
        t_end_ns=t_end,
        static_s=STATIC_S,
        time_offset_ns=offset_ns,
        clock_drift=clock_drift,
        motion=motion,
        clock=clock,
        created_at_ms=created_at_ms,
        gravity=STANDARD_GRAVITY,
        gyro_bias=gyro_bias.tolist(),
        acce_bias=acce_bias.tolist(),
        gyro_noise=GYRO_NOISE,
        acce_noise=ACCE_NOISE,
        gravity_noise=GRAVITY_NOISE,
        linacce_noise=LINACCE_NOISE,
        magnet_noise=MAGNET_NOISE,
        game_rv_noise_deg=GAME_RV_NOISE_DEG,
        pose_pos_noise=POSE_POS_NOISE,
        pose_ori_noise_deg=POSE_ORI_NOISE_DEG,
        q_sc_wxyz=Q_SC.tolist(),
        q_sd_wxyz=Q_SD.tolist() if layout == "arcore-android" else None,
        q_aw_wxyz=q_aw.tolist(),
        o_a=o_a.tolist(),
        game_rv_yaw0_deg=grv_yaw0,
        game_rv_drift_deg_per_min=grv_drift,
        rv_yaw_deg=rv_yaw,
        magnet_world=list(MAGNET_WORLD_UT),
        pose_gaps_ns=gaps,
        file_rows={name: rows[name] for name in FILES[layout]},
    )
    (out / TRUTH_DIR / "truth.json").write_text(truth.model_dump_json(indent=2) + "\n")
    return truth


def _random_signed(rng: np.random.Generator, magnitude: tuple[float, float]) -> np.ndarray:
    return rng.uniform(*magnitude, 3) * rng.choice([-1.0, 1.0], 3)


def _sample_times(
    rng: np.random.Generator, t_from: int, t_to: int, rate_hz: float, jitter_ns: float
) -> np.ndarray:
    """Nominal-rate stamps with clipped Gaussian jitter, all inside ``[t_from, t_to]``, sorted.

    The first sample falls at a random phase of the period, like a sensor started independently.
    """
    period = NS_PER_S / rate_hz
    clip = min(3.0 * jitter_ns, 0.4 * period)
    first = clip + rng.uniform(0.0, period)  # relative to t_from, so float64 keeps the ns
    n = int((t_to - t_from - clip - first) // period) + 1
    jitter = np.clip(rng.normal(0.0, jitter_ns, n), -clip, clip)
    return t_from + np.rint(first + np.arange(n) * period + jitter).astype(np.int64)


def _defects(rng: np.random.Generator, n: int) -> tuple[np.ndarray, FileRows]:
    """Written order of ``n`` samples: a few dropped, a few written twice, a few pairs swapped."""
    kept = np.flatnonzero(rng.random(n) >= DROP_FRACTION)
    twice = rng.random(len(kept)) < DUPLICATE_FRACTION
    order = np.repeat(kept, np.where(twice, 2, 1))
    # swap i, i+1 only inside a strictly increasing run i-1 .. i+2, so no duplicate pair is
    # broken, and only at i % 4 == 0, so swaps never touch each other
    rising = np.diff(order) > 0
    candidates = 1 + np.flatnonzero(rising[:-2] & rising[1:-1] & rising[2:])
    candidates = candidates[candidates % 4 == 0]
    swaps = rng.choice(candidates, min(SWAPPED_PAIRS, len(candidates)), replace=False)
    order[swaps], order[swaps + 1] = order[swaps + 1], order[swaps].copy()
    counts = FileRows(
        rows=len(order), duplicates=int(twice.sum()), dropped=n - len(kept), swapped=len(swaps)
    )
    return order, counts


def _rotation_vector(rng: np.random.Generator, q_ws: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """x y z w rows (w >= 0, as Android writes them) of ``q_z(yaw) * q_WS`` with tiny noise."""
    noise = quat.from_rotvec(rng.normal(0.0, math.radians(GAME_RV_NOISE_DEG), (len(yaw), 3)))
    q = quat.multiply(quat.multiply(_axis_quat(2, yaw), q_ws), noise)
    return quat.wxyz_to_xyzw(quat.make_positive_w(q))


def _axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros((*np.shape(angle), 4))
    q[..., 0] = np.cos(angle / 2)
    q[..., axis + 1] = np.sin(angle / 2)
    return q


def _ramp(tau: np.ndarray, start: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C3 smooth step from 0 to 1 over ``[start, start + RAMP_S]`` and its two derivatives."""
    x = np.clip((tau - start) / RAMP_S, 0.0, 1.0)
    e = x**4 * (35.0 - 84.0 * x + 70.0 * x**2 - 20.0 * x**3)
    de = 140.0 * x**3 * (1.0 - x) ** 3 / RAMP_S
    dde = 420.0 * x**2 * (1.0 - x) ** 2 * (1.0 - 2.0 * x) / RAMP_S**2
    return e, de, dde


def _uniform_spline(values: np.ndarray, knot_s: float, degree: int) -> BSpline:
    """B-spline with control ``values`` on uniform knots; its domain starts at 0."""
    knots = knot_s * np.arange(-degree, len(values) + 1, dtype=np.float64)
    return BSpline(knots, values, degree, extrapolate=False)


def _n_controls(duration_s: float, knot_s: float, degree: int) -> int:
    return math.ceil(duration_s / knot_s) + degree + 2


@dataclass(frozen=True)
class _Wiggle:
    """Smooth extra rotation angle: ``ramp * (sum of slow sinusoids + stride-locked term)``."""

    hz: np.ndarray
    amp: np.ndarray
    phase: np.ndarray
    stride_mult: int
    stride_amp: float
    stride_phase: float

    @classmethod
    def random(
        cls, rng: np.random.Generator, total_deg: float, mult: int, amp_deg: float
    ) -> _Wiggle:
        w = rng.uniform(0.5, 1.0, WIGGLE_COMPONENTS)
        return cls(
            hz=rng.uniform(*WIGGLE_HZ, WIGGLE_COMPONENTS),
            amp=np.radians(total_deg) * w / w.sum(),
            phase=rng.uniform(0.0, 2 * math.pi, WIGGLE_COMPONENTS),
            stride_mult=mult,
            stride_amp=math.radians(amp_deg),
            stride_phase=rng.uniform(0.0, 2 * math.pi),
        )

    def __call__(
        self, tau: np.ndarray, ramp: tuple[np.ndarray, ...], phi: tuple[np.ndarray, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        arg = 2 * math.pi * self.hz * tau[:, None] + self.phase
        slow = np.sin(arg) @ self.amp
        dslow = np.cos(arg) @ (2 * math.pi * self.hz * self.amp)
        sarg = self.stride_mult * phi[0] + self.stride_phase
        step = self.stride_amp * np.sin(sarg)
        dstep = self.stride_amp * self.stride_mult * phi[1] * np.cos(sarg)
        e, de = ramp[0], ramp[1]
        return e * (slow + step), de * (slow + step) + e * (dslow + dstep)


def _modulated(
    ramp: tuple[np.ndarray, ...], phi: tuple[np.ndarray, ...], mult: int, offset: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``ramp * sin(mult * phi + offset)`` and its first two time derivatives."""
    e, de, dde = ramp
    p, dp, ddp = phi
    s, c = np.sin(mult * p + offset), np.cos(mult * p + offset)
    g1 = mult * dp
    return (
        e * s,
        de * s + e * g1 * c,
        dde * s + 2 * de * g1 * c + e * (mult * ddp * c - g1**2 * s),
    )


@dataclass(frozen=True)
class _Walk:
    """The analytic motion; ``tau`` is seconds since the first truth sample."""

    heading: BSpline  # walking direction about W's Z, rad
    speed: BSpline  # walking speed before the ramp, m/s
    phase: BSpline  # stride phase / pi (antiderivative of the step frequency)
    phase0: float
    tilt: float
    wiggles: dict[str, _Wiggle]
    anchors: np.ndarray  # base-path position at tau = k * POSITION_ANCHOR_S
    start_s: float = STATIC_S  # the walk starts here (never, for a still phone)

    @classmethod
    def random(cls, rng: np.random.Generator, duration_s: float, motion: Motion = "walk") -> _Walk:
        k = SPLINE_DEGREE
        knot = SLOW_HEADING_KNOT_S if motion == "slow" else HEADING_KNOT_S
        n = _n_controls(duration_s, knot, k)
        steps = rng.normal(0.0, math.radians(HEADING_WANDER_DEG), n)
        turns = rng.random(n) < knot / TURN_EVERY_S
        steps += turns * np.radians(rng.uniform(*TURN_DEG, n)) * rng.choice([-1.0, 1.0], n)
        steps[: int((STATIC_S + RAMP_S) / knot) + k + 1] = 0.0  # still while standing
        if motion == "still":
            steps[:] = 0.0
        heading = _uniform_spline(rng.uniform(-math.pi, math.pi) + np.cumsum(steps), knot, k)
        speed = _uniform_spline(
            rng.uniform(*SPEED_RANGE, _n_controls(duration_s, SPEED_KNOT_S, k)), SPEED_KNOT_S, k
        )
        step_hz = _uniform_spline(
            rng.uniform(*STEP_HZ_RANGE, _n_controls(duration_s, STEP_KNOT_S, 3)), STEP_KNOT_S, 3
        )
        walk = cls(
            heading=heading,
            speed=speed,
            phase=step_hz.antiderivative(),
            phase0=rng.uniform(0.0, 2 * math.pi),
            tilt=math.radians(rng.uniform(*TILT_DEG)),
            wiggles={name: _Wiggle.random(rng, *spec) for name, spec in WIGGLE.items()},
            anchors=np.zeros((0, 2)),
            start_s=duration_s + 1.0 if motion == "still" else STATIC_S,
        )
        if motion == "slow":
            walk = replace(
                walk,
                wiggles={
                    name: replace(w, stride_amp=w.stride_amp * STEADY_HAND)
                    for name, w in walk.wiggles.items()
                },
            )
        edges = np.arange(0.0, duration_s + 2 * POSITION_ANCHOR_S, POSITION_ANCHOR_S)
        pieces = walk._integrate(edges[:-1], edges[1:])
        anchors = np.vstack([np.zeros((1, 2)), np.cumsum(pieces, axis=0)])
        return replace(walk, anchors=anchors)

    def _base_velocity(self, tau: np.ndarray) -> np.ndarray:
        s = _ramp(tau, self.start_s)[0] * self.speed(tau)
        psi = self.heading(tau)
        return np.stack([s * np.cos(psi), s * np.sin(psi)], axis=-1)

    def _integrate(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Gauss-Legendre integral of the base-path velocity over each ``[a, b]``."""
        x, w = np.polynomial.legendre.leggauss(GAUSS_NODES)
        half = (b - a) / 2
        nodes = (a + half)[:, None] + half[:, None] * x
        v = self._base_velocity(nodes.ravel()).reshape(len(a), GAUSS_NODES, 2)
        return np.einsum("nkd,k->nd", v, w) * half[:, None]

    def evaluate(self, tau: np.ndarray, *, position: bool) -> dict[str, np.ndarray]:
        """Kinematics at ``tau`` (blocked to bound memory): acc, q, omega, and vel/pos if asked."""
        out: dict[str, np.ndarray] = {}
        for lo in range(0, max(len(tau), 1), BLOCK):
            part = self._evaluate_block(tau[lo : lo + BLOCK], position)
            for key, value in part.items():
                if key not in out:
                    out[key] = np.empty((len(tau), *value.shape[1:]))
                out[key][lo : lo + BLOCK] = value
        return out

    def _evaluate_block(self, tau: np.ndarray, position: bool) -> dict[str, np.ndarray]:
        ramp = _ramp(tau, self.start_s)
        psi, dpsi, ddpsi = (self.heading(tau, nu) for nu in range(3))
        phi = (
            math.pi * self.phase(tau) + self.phase0,
            math.pi * self.phase(tau, 1),
            math.pi * self.phase(tau, 2),
        )
        s = ramp[0] * self.speed(tau)
        ds = ramp[1] * self.speed(tau) + ramp[0] * self.speed(tau, 1)
        u = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
        n = np.stack([-u[:, 1], u[:, 0]], axis=-1)

        # phone offset h = (forward, lateral sway) in the heading frame, o = R(psi) h
        lat, dlat, ddlat = (SWAY_M * g for g in _modulated(ramp, phi, 1, 0.0))
        fwd = PHONE_FORWARD_M
        do = (-dpsi * lat, dlat + dpsi * fwd)
        ddo = (-2 * dpsi * dlat - ddpsi * lat - dpsi**2 * fwd, ddlat + ddpsi * fwd - dpsi**2 * lat)
        bob = tuple(BOB_M * g for g in _modulated(ramp, phi, 2, math.pi / 2))

        out: dict[str, np.ndarray] = {}
        acc_xy = (ds + ddo[0])[:, None] * u + (s * dpsi + ddo[1])[:, None] * n
        out["acc"] = np.column_stack([acc_xy, bob[2]])
        if position:
            vel_xy = (s + do[0])[:, None] * u + do[1][:, None] * n
            out["vel"] = np.column_stack([vel_xy, bob[1]])
            k = np.clip((tau // POSITION_ANCHOR_S).astype(np.int64), 0, len(self.anchors) - 1)
            base = self.anchors[k] + self._integrate(k * POSITION_ANCHOR_S, tau)
            pos_xy = base + fwd * u + lat[:, None] * n
            out["pos"] = np.column_stack([pos_xy, PHONE_HEIGHT_M + bob[0]])

        # q_WS = q_z(yaw) * hold * q_x(-pitch) * q_y(twist) * q_z(roll), factors right to left
        angles = {name: wiggle(tau, ramp, phi) for name, wiggle in self.wiggles.items()}
        roll, twist, pitch, yaw = (angles[a] for a in ("roll", "twist", "pitch", "yaw"))
        factors = [  # (factor, its rotation axis in its own frame, angle rate)
            (_axis_quat(2, roll[0]), 2, roll[1]),
            (_axis_quat(1, twist[0]), 1, twist[1]),
            (_axis_quat(0, -(self.tilt + pitch[0])), 0, -pitch[1]),
            (_Q_HOLD, 0, np.zeros(len(tau))),
            (_axis_quat(2, psi + yaw[0]), 2, dpsi + yaw[1]),
        ]
        q = np.broadcast_to(quat.IDENTITY, (len(tau), 4))
        omega = np.zeros((len(tau), 3))
        for factor, axis, rate in factors:
            # body rate of a chain: each factor's rate, seen from the frame to its right
            omega += quat.rotate(quat.conjugate(q), _AXES[axis] * rate[:, None])
            q = quat.multiply(factor, q)
        out["q"] = q
        out["omega"] = omega
        return out


def _write_truth_table(path: Path, walk: _Walk, t0: int, t_end: int) -> None:
    step = round(NS_PER_S / TRUTH_HZ)
    t_ns = t0 + grid(0, t_end - t0, step)  # the truth's own grid, from its first sample
    schema = pa.schema(
        [("t_ns", pa.int64())]
        + [(f"{g}_{a}", pa.float64()) for g in ("pos", "vel", "acc") for a in "xyz"]
        + [(f"q_{a}", pa.float64()) for a in "wxyz"]
        + [(f"gyro_body_{a}", pa.float64()) for a in "xyz"]
    )
    with pq.ParquetWriter(path, schema, compression="zstd") as writer:
        for lo in range(0, len(t_ns), BLOCK):
            t = t_ns[lo : lo + BLOCK]
            k = walk.evaluate((t - t0).astype(np.float64) / NS_PER_S, position=True)
            values = np.hstack([k["pos"], k["vel"], k["acc"], k["q"], k["omega"]])
            cols = [pa.array(t)] + [pa.array(values[:, i]) for i in range(values.shape[1])]
            writer.write_table(pa.table(cols, schema=schema))


def _format_fixed6(x: np.ndarray) -> pa.Array:
    """Strings identical to ``'%.6f' % x``, built column-wise in Arrow (much faster than printf)."""
    micro = np.rint(np.abs(x) * 1e6).astype(np.int64)
    whole = pc.cast(pa.array(micro // 1_000_000), pa.string())
    frac = pc.utf8_lpad(pc.cast(pa.array(micro % 1_000_000), pa.string()), 6, "0")
    text = pc.binary_join_element_wise(whole, frac, ".")
    return pc.if_else(pa.array(x < 0), pc.binary_join_element_wise("-", text, ""), text)


def _lines(t_ns: np.ndarray, values: np.ndarray, unit_ns: int = 1) -> pa.Array:
    """``t v1 v2 ...`` lines (without newline): integer stamps (``t_ns`` in units of
    ``unit_ns``, rounded down as a clock of that resolution reads), values with 6 decimals."""
    stamps = t_ns // unit_ns if unit_ns != 1 else t_ns
    columns: list[pa.Array] = [pc.cast(pa.array(stamps), pa.string())]
    columns += [_format_fixed6(values[:, i]) for i in range(values.shape[1])]
    return pc.binary_join_element_wise(*columns, " ")


def _write_lines(path: Path, header: bytes, lines: pa.Array) -> None:
    with open(path, "wb") as fh:
        fh.write(header)
        _append(fh, lines)


def _append(fh: BinaryIO, lines: pa.Array) -> None:
    if len(lines):  # one column: a tab delimits nothing, and commas inside a line are text
        options = pacsv.WriteOptions(include_header=False, quoting_style="none", delimiter="\t")
        pacsv.write_csv(pa.table({"line": lines}), fh, options)


def _write_stream(
    path: Path, header: bytes, t_ns: np.ndarray, values: np.ndarray, unit_ns: int = 1
) -> None:
    with open(path, "wb") as fh:
        fh.write(header)
        for lo in range(0, len(t_ns), BLOCK):
            _append(fh, _lines(t_ns[lo : lo + BLOCK], values[lo : lo + BLOCK], unit_ns))


#: Android's file -> the iPhone layout's (``None``: not written), and each file's sign: -1 where
#: Core Motion reads gravity's direction.
_IPHONE_FILES = {
    "ios-coremotion": {
        "acce.txt": ("acce.txt", -1.0), "gyro.txt": ("gyro.txt", 1.0),
        "gravity.txt": ("gravity.txt", -1.0), "linacce.txt": ("linacce.txt", -1.0),
        "magnet.txt": ("magnet.txt", 1.0), "orientation.txt": ("game_rv.txt", 1.0),
        "pose.txt": ("ARKit_pose.txt", 1.0),
    },
    "ios-logger": {
        "acce.txt": ("Accel.txt", -1.0 / STANDARD_GRAVITY), "gyro.txt": ("Gyro.txt", 1.0),
        "magnet.txt": ("Magnet.txt", 1.0), "orientation.txt": ("Motion.txt", 1.0),
        "pose.txt": ("ARposes.txt", 1.0),
    },
}  # fmt: skip
#: A few rows of the files an iPhone logger stamps on the epoch beside uptime sensors.
_OTHER_CLOCK_ROWS = 20


def _as_iphone(out: Path, truth: SimulationTruth, layout: str, attitude: bool) -> SimulationTruth:
    """Rewrite the simulated ARCore dump in ``out`` as the iPhone ``layout`` writes it.

    The samples (and their defects: drops, repeats, swaps) stay the very ones written; only the
    files' conventions change, so the truth holds unchanged but for the layout and file names."""
    import pyarrow.csv as pacsv

    files = _IPHONE_FILES[layout]
    rows: dict[str, FileRows] = {}
    for name in FILES["arcore-android"]:
        path = out / name
        target = files.get(name)
        if target is None or (not attitude and target[0] == ATTITUDE_FILE[layout]):
            path.unlink()
            continue
        table = pacsv.read_csv(
            path,
            read_options=pacsv.ReadOptions(skip_rows=1, autogenerate_column_names=True),
            parse_options=pacsv.ParseOptions(delimiter=" "),
            convert_options=pacsv.ConvertOptions(column_types={"f0": pa.int64()}),
        )
        t = table.column(0).to_numpy()
        v = np.column_stack([table.column(i).to_numpy() for i in range(1, table.num_columns)])
        path.unlink()
        new_name, sign = target
        if name in ("orientation.txt", "pose.txt"):
            q = v[:, -4:][:, [3, 0, 1, 2]]  # x y z w -> w x y z
            if name == "pose.txt" and layout == "ios-coremotion":
                r = quat.to_matrix(q)
                v = np.concatenate([r, v[:, :3, None]], axis=2).reshape(len(v), 12)
            elif layout == "ios-logger":
                v = np.hstack([v[:, :-4], q])
        else:
            v = v * sign
        if layout == "ios-logger":  # no header, commas, epoch seconds with their microseconds
            _write_lines(out / new_name, b"", _seconds_csv_lines(t, v))
        else:
            _write_stream(out / new_name, f"# Created at {truth.created_at_ms}\n".encode(), t, v)
        rows[new_name] = truth.file_rows[name]
    if layout == "ios-coremotion":  # the app's other files: the magnetometer uncalibrated too
        shutil.copyfile(out / "magnet.txt", out / "magnet_uncalib.txt")
        # GPS and battery on the epoch, beside the uptime sensors
        epoch = (truth.created_at_ms + np.arange(_OTHER_CLOCK_ROWS) * 1000) * 1_000_000
        header = f"# Created at {truth.created_at_ms}\n".encode()
        _write_stream(out / "gps.txt", header, epoch, np.tile([37.5, 127.0, 40.0], (len(epoch), 1)))
        _write_stream(out / "battery.txt", header, epoch, np.full((len(epoch), 1), 0.8))
    return truth.model_copy(update={"layout": layout, "file_rows": rows})


def _seconds_csv_lines(t_us: np.ndarray, values: np.ndarray) -> pa.Array:
    """``seconds.micros,v1,v2,...`` lines from whole-microsecond stamps, the stamp exact."""
    whole = pc.cast(pa.array(t_us // 1_000_000), pa.string())
    micros = pc.utf8_lpad(pc.cast(pa.array(t_us % 1_000_000), pa.string()), 6, "0")
    columns = [pc.binary_join_element_wise(whole, micros, ".")]
    columns += [_format_fixed6(values[:, i]) for i in range(values.shape[1])]
    return pc.binary_join_element_wise(*columns, ",")
