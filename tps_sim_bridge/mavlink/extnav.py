"""Mocap odometry (ENU/FLU) -> ArduPilot external navigation messages (no rclpy).

Verified in ArduPilot (libraries/GCS_MAVLink/GCS_Common.cpp ``handle_odometry``,
``handle_vision_position_estimate``; libraries/AP_VisualOdom): ODOMETRY is dropped silently
unless frame_id = MAV_FRAME_LOCAL_FRD (20) and child_frame_id = MAV_FRAME_BODY_FRD (12);
its position is NED (local FRD with north-aligned x), quaternion (w, x, y, z) of body FRD
in it, velocity in the *body* FRD frame. The pose error the EKF uses is
sqrt(cov[0] + cov[6] + cov[11]) (position) and sqrt(cov[15] + cov[18] + cov[20]) (angle)
of the 21-element upper triangle (row-major) of the 6x6 covariance; NaN in cov[0] means
"unknown". ``reset_counter`` must change when the pose jumps (here: every mocap
re-acquisition) so the EKF resets rather than rejects. VISION_POSITION_ESTIMATE carries
position NED and roll/pitch/yaw (Z-Y-X Euler of R_ned_frd). ``usec`` is the mocap capture
stamp: ArduPilot jitter-corrects offboard timestamps against its own clock.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from tps_control.geometry import quat_to_rot, rot_to_quat

from tps_sim_bridge.mavlink import frames_ned
from tps_sim_bridge.mavlink.dialect import mavlink

MAV_FRAME_LOCAL_FRD, MAV_FRAME_BODY_FRD = mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD
MAV_ESTIMATOR_TYPE_VISION = mavlink.MAV_ESTIMATOR_TYPE_VISION
_DIAG = (0, 6, 11, 15, 18, 20)   # diagonal indices in the 21-element upper triangle


class ExtNavError(ValueError):
    """Odometry that cannot be forwarded; the message names the field."""


def upper_triangle(cov6: np.ndarray) -> list[float]:
    """Row-major upper triangle (21 values) of a 6x6 covariance."""
    return [float(cov6[i, j]) for i in range(6) for j in range(i, 6)]


def _cov6_ned(cov_ros: Sequence[float], A: np.ndarray, floor: float) -> np.ndarray:
    """ROS 6x6 row-major covariance (x, y, z, rx, ry, rz) -> the same in NED/FRD axes."""
    c = np.asarray(cov_ros, dtype=float).reshape(6, 6)
    if not np.all(np.isfinite(c)):
        raise ExtNavError("covariance: not finite")
    T = np.zeros((6, 6))
    T[:3, :3] = A
    T[3:, 3:] = A
    out = T @ c @ T.T
    d = np.arange(6)
    out[d, d] = np.maximum(out[d, d], floor)
    return out


@dataclass(frozen=True)
class VisionPosition:
    usec: int
    xyz_ned: tuple
    rpy: tuple
    covariance: list
    reset_counter: int


@dataclass(frozen=True)
class OdometryNed:
    time_usec: int
    xyz_ned: tuple
    q_wxyz: tuple
    vel_frd: tuple
    rates_frd: tuple
    pose_covariance: list
    velocity_covariance: list
    reset_counter: int
    frame_id: int = MAV_FRAME_LOCAL_FRD
    child_frame_id: int = MAV_FRAME_BODY_FRD
    estimator_type: int = MAV_ESTIMATOR_TYPE_VISION
    quality: int = 100


def _check(stamp_ns, p, q):
    if stamp_ns <= 0:
        raise ExtNavError(f"stamp {stamp_ns} ns: not a capture time")
    a = np.asarray((*p, *q), dtype=float)
    if not np.all(np.isfinite(a)):
        raise ExtNavError("pose: not finite")
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > 1e-3:
        raise ExtNavError(f"orientation: quaternion norm {n:.6f}, not unit")


def vision_position(stamp_ns: int, p_enu, q_xyzw, pose_cov_ros, reset_counter: int,
                    cov_floor: float = 1e-6) -> VisionPosition:
    _check(stamp_ns, p_enu, q_xyzw)
    R = frames_ned.rot_enu_flu_to_ned_frd(quat_to_rot(np.asarray(q_xyzw, dtype=float)))
    cov = _cov6_ned(pose_cov_ros, frames_ned.A_ENU_NED, cov_floor)
    # world-axes rotation covariance used as roll/pitch/yaw covariance (small-angle)
    return VisionPosition(stamp_ns // 1000, tuple(frames_ned.enu_to_ned(p_enu).tolist()),
                          frames_ned.euler_zyx(R), upper_triangle(cov), reset_counter % 256)


def odometry(stamp_ns: int, p_enu, q_xyzw, v_flu, w_flu, pose_cov_ros, twist_cov_ros,
             reset_counter: int, cov_floor: float = 1e-6) -> OdometryNed:
    _check(stamp_ns, p_enu, q_xyzw)
    if not np.all(np.isfinite(np.asarray((*v_flu, *w_flu), dtype=float))):
        raise ExtNavError("twist: not finite")
    q_ned = rot_to_quat(frames_ned.rot_enu_flu_to_ned_frd(quat_to_rot(np.asarray(q_xyzw, dtype=float))))
    pc = _cov6_ned(pose_cov_ros, frames_ned.A_ENU_NED, cov_floor)
    tc = _cov6_ned(twist_cov_ros, frames_ned.B_FLU_FRD, cov_floor)
    return OdometryNed(stamp_ns // 1000, tuple(frames_ned.enu_to_ned(p_enu).tolist()),
                       tuple(frames_ned.to_wxyz(q_ned)), tuple(frames_ned.flu_to_frd(v_flu).tolist()),
                       tuple(frames_ned.flu_to_frd(w_flu).tolist()), upper_triangle(pc),
                       upper_triangle(tc), reset_counter % 256)


class Forwarder:
    """Decimates the odometry stream to ``rate_hz`` by capture stamp and keeps the reset
    counter: it increments when tracking comes back after being lost."""

    def __init__(self, rate_hz: float):
        if not rate_hz > 0:
            raise ExtNavError(f"rate_hz = {rate_hz}: must be > 0")
        self.period_ns = int(round(1e9 / rate_hz))
        self.reset_counter = 0
        self._next_ns: Optional[int] = None
        self._lost = False

    def tracking(self, lost: bool) -> None:
        if self._lost and not lost:
            self.reset_counter = (self.reset_counter + 1) % 256
            self._next_ns = None
        self._lost = lost

    def due(self, stamp_ns: int) -> bool:
        """True if this odometry should be sent (and then counts as sent): a fixed schedule
        every period, with a tenth of a period of slack for stamp jitter."""
        if self._lost:
            return False
        if self._next_ns is not None and stamp_ns < self._next_ns - self.period_ns // 10:
            return False
        if self._next_ns is None or stamp_ns - self._next_ns > self.period_ns:
            self._next_ns = stamp_ns + self.period_ns      # first sample, or after a gap
        else:
            self._next_ns += self.period_ns
        return True
