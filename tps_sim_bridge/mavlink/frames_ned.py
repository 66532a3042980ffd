"""ENU/FLU <-> NED/FRD at the MAVLink boundary (the only place NED/FRD exist).

World: ENU (x east, y north, z up) <-> NED (x north, y east, z down).
Body:  FLU (x forward, y left, z up) <-> FRD (x forward, y right, z down).

Both coordinate changes are fixed signed permutations, each its own inverse:

    A = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]     v_ned = A v_enu
    B = diag(1, -1, -1)                        v_frd = B v_flu

A body-to-world rotation changes as R_ned_frd = A R_enu_flu B (and back the same way);
body rates are body vectors (B); world velocities/accelerations are world vectors (A).
Quaternions: (x, y, z, w) as in ROS; MAVLink sends (w, x, y, z) -- ``to_wxyz`` and
``from_wxyz`` reorder. No rclpy here.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control.geometry import quat_to_rot, rot_from_rpy, rot_to_quat

A_ENU_NED = np.array(((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)))
B_FLU_FRD = np.diag((1.0, -1.0, -1.0))


def enu_to_ned(v) -> np.ndarray:
    """World vector ENU -> NED: (e, n, u) -> (n, e, -u)."""
    x, y, z = (float(c) for c in v)
    return np.array((y, x, -z))


ned_to_enu = enu_to_ned  # the same permutation (A is its own inverse)


def flu_to_frd(v) -> np.ndarray:
    """Body vector (or body rate) FLU -> FRD: (f, l, u) -> (f, -l, -u)."""
    x, y, z = (float(c) for c in v)
    return np.array((x, -y, -z))


frd_to_flu = flu_to_frd


def rot_enu_flu_to_ned_frd(R: np.ndarray) -> np.ndarray:
    """Body(FLU)->world(ENU) rotation -> body(FRD)->world(NED) rotation."""
    return A_ENU_NED @ np.asarray(R, dtype=float) @ B_FLU_FRD


rot_ned_frd_to_enu_flu = rot_enu_flu_to_ned_frd


def quat_enu_flu_to_ned_frd(q_xyzw) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of R_enu_flu -> that of R_ned_frd, w >= 0."""
    return rot_to_quat(rot_enu_flu_to_ned_frd(quat_to_rot(q_xyzw)))


quat_ned_frd_to_enu_flu = quat_enu_flu_to_ned_frd


def to_wxyz(q_xyzw) -> list[float]:
    x, y, z, w = (float(c) for c in q_xyzw)
    return [w, x, y, z]


def from_wxyz(q_wxyz) -> np.ndarray:
    w, x, y, z = (float(c) for c in q_wxyz)
    return np.array((x, y, z, w))


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll), as MAVLink ATTITUDE reports
    them for R_ned_frd; pitch in [-pi/2, pi/2], roll/yaw in (-pi, pi]."""
    R = np.asarray(R, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


rot_from_euler_zyx = rot_from_rpy   # ArduPilot's ATTITUDE roll, pitch, yaw of R_ned_frd


def odometry_from_telemetry(attitude, local_position):
    """ArduPilot's ATTITUDE (Euler of R_ned_frd, FRD rates) and LOCAL_POSITION_NED ->
    (position ENU, quaternion (x, y, z, w) of R_enu_flu, velocity in body FLU, rates FLU),
    as nav_msgs/Odometry carries them (twist in the child frame)."""
    R = rot_ned_frd_to_enu_flu(rot_from_euler_zyx(attitude.roll, attitude.pitch, attitude.yaw))
    p = ned_to_enu((local_position.x, local_position.y, local_position.z))
    v_body = R.T @ ned_to_enu((local_position.vx, local_position.vy, local_position.vz))
    w = frd_to_flu((attitude.rollspeed, attitude.pitchspeed, attitude.yawspeed))
    return p, rot_to_quat(R), v_body, w
