"""Input checks for mocap frames: orientation validity, stamps, and physical jump limits.

Every check returns ``None`` when the frame passes, else a :class:`Reject` reason; the
tracker counts each reason per body and reports the counts in the diagnostics. Nothing here
raises on bad data (bad data is a normal event on a mocap link), only on bad configuration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Optional, Union

import numpy as np

from tps_control import rot3

from tps_sim_bridge.mocap.frames import project_to_so3


class Reject(str, Enum):
    """Why a frame was dropped (the value is the diagnostics key, ``rejected_<value>``)."""

    NOT_VISIBLE = 'not_visible'            # the source says the body is not tracked now
    NON_FINITE = 'non_finite'              # NaN/inf in position or orientation
    NON_UNIT_QUATERNION = 'non_unit_quaternion'
    BAD_ROTATION = 'bad_rotation'          # rotation matrix not orthonormal / det != +1
    FUTURE_STAMP = 'future_stamp'          # stamp later than now + future_tolerance_s
    TOO_OLD = 'too_old'                    # stamp earlier than now - max_age_s
    DUPLICATE = 'duplicate'                # same stamp as the last accepted frame
    OUT_OF_ORDER = 'out_of_order'          # earlier stamp than the last accepted frame
    POSITION_JUMP = 'position_jump'        # implied speed above max_speed
    ATTITUDE_JUMP = 'attitude_jump'        # implied rate above max_angular_rate


def orientation_from_quat(q_xyzw, norm_tolerance: float) -> Union[tuple, Reject]:
    """Rotation of q (x, y, z, w) as a rot3 matrix, renormalised when | |q| - 1 | <=
    norm_tolerance.

    Float32 sources (libmotioncapture, QTM) deliver |q| - 1 of order 1e-5..1e-4, hence a
    tolerance rather than exact equality; a quaternion further off is corrupt, not rounded.
    """
    if len(q_xyzw) != 4:
        return Reject.NON_FINITE
    x, y, z, w = (float(c) for c in q_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n):
        return Reject.NON_FINITE
    if not abs(n - 1.0) <= norm_tolerance:
        return Reject.NON_UNIT_QUATERNION
    return rot3.quat_to_rot(x / n, y / n, z / n, w / n)


def orientation_from_matrix(M, tolerance: float) -> Union[np.ndarray, Reject]:
    """Nearest rotation to M when ``max |M^T M - I| <= tolerance`` and det M > 0."""
    M = np.asarray(M, dtype=float)
    if M.shape != (3, 3) or not np.all(np.isfinite(M)):
        return Reject.NON_FINITE
    if float(np.max(np.abs(M.T @ M - np.eye(3)))) > tolerance or np.linalg.det(M) <= 0.0:
        return Reject.BAD_ROTATION
    return project_to_so3(M)


def finite_position(p) -> Union[tuple, Reject]:
    if len(p) != 3:
        return Reject.NON_FINITE
    x, y, z = (float(c) for c in p)
    if not math.isfinite(x + y + z):
        return Reject.NON_FINITE
    return (x, y, z)


@dataclass(frozen=True)
class StampLimits:
    """future_tolerance_s: how far a stamp may lie ahead of the node clock (clock offsets
    between machines); max_age_s: how old a frame may be on arrival. Both > 0."""

    future_tolerance_s: float
    max_age_s: float


def check_stamp(stamp: float, now: float, last_stamp: Optional[float],
                limits: StampLimits) -> Optional[Reject]:
    """Stamp checks against the node clock ``now`` and the last accepted stamp (s)."""
    if not math.isfinite(stamp):
        return Reject.NON_FINITE
    if stamp > now + limits.future_tolerance_s:
        return Reject.FUTURE_STAMP
    if stamp < now - limits.max_age_s:
        return Reject.TOO_OLD
    if last_stamp is not None:
        if stamp == last_stamp:
            return Reject.DUPLICATE
        if stamp < last_stamp:
            return Reject.OUT_OF_ORDER
    return None


@dataclass(frozen=True)
class JumpLimits:
    """A frame is physically impossible relative to the last accepted one (dt earlier) when
    ``|dp| > max_speed dt + position_tolerance`` or ``angle > max_angular_rate dt +
    attitude_tolerance``. The tolerances absorb measurement noise at high frame rates; the
    limit grows with dt, so a body that really moved is accepted again once it could have
    got there."""

    max_speed: float                 # m/s
    max_angular_rate: float          # rad/s
    position_tolerance: float        # m
    attitude_tolerance: float        # rad


def check_jump(p, R, stamp: float, ref: Optional[tuple], limits: JumpLimits) -> Optional[Reject]:
    """Jump check of (p, R) at ``stamp`` against ``ref`` = (p, R, stamp) last accepted
    (positions as 3-sequences, rotations as rot3 matrices or 3x3 arrays)."""
    if ref is None:
        return None
    p0, R0, t0 = ref
    dt = stamp - t0
    d = math.sqrt(sum((a - b) ** 2 for a, b in zip(p, p0)))
    if d > limits.max_speed * dt + limits.position_tolerance:
        return Reject.POSITION_JUMP
    x, y, z = rot3.log(rot3.mul_t(R0, R))
    if math.sqrt(x * x + y * y + z * z) > limits.max_angular_rate * dt + limits.attitude_tolerance:
        return Reject.ATTITUDE_JUMP
    return None
