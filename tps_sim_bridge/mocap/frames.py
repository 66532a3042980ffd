"""Frame conversions for motion capture: mocap world -> world ENU, rigid body -> base_link.

Conventions (REP 103/105): world is ENU, base_link is FLU. Rotation matrices are
child-to-parent (``R_W_B`` maps base_link coordinates to world coordinates). Quaternions
are (x, y, z, w). Roll-pitch-yaw triples are the ROS/tf convention
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (rotations about the fixed x, y, z axes, in that order).

Mocap world M to world W::

    R_W_M = R_rpy(world_rotation_rpy) @ R_up
    p_W   = R_W_M @ p_M + world_offset         R_W_rb = R_W_M @ R_M_rb

``R_up`` is the identity for Z-up systems (Qualisys, Vicon default) and the +90 deg rotation
about x for Y-up systems (OptiTrack Motive default): mocap (x, y, z) -> (x, -z, y), so mocap
+y becomes up. Note that ``R_up`` turns the *world* only: a rigid body defined in a Y-up
system with its axes aligned to the mocap axes then has its y axis up; give it the body
offset rpy (-pi/2, 0, 0) to make base_link FLU (see ``config/mocap_ingest.yaml``).

Rigid body rb to base_link B (``body_offset`` = base_link pose in the rigid-body frame)::

    p_W_B = p_W_rb + R_W_rb @ t_rb_B           R_W_B = R_W_rb @ R_rb_B
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional, Sequence, Tuple

import numpy as np

from tps_control import rot3
from tps_control.geometry import rot_from_rpy, rot_to_quat

UP_AXES = ('z', 'y')
_EYE3 = np.eye(3)
_Y_UP_TO_Z_UP = np.array(((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)))


rpy_to_rot = rot_from_rpy   # the ROS/tf fixed-axis roll-pitch-yaw (rad)


def up_axis_rotation(up_axis: str) -> np.ndarray:
    """``R_up`` taking a Z-up ('z') or Y-up ('y') right-handed mocap world to Z-up."""
    if up_axis == 'z':
        return _EYE3.copy()
    if up_axis == 'y':
        return _Y_UP_TO_Z_UP.copy()
    raise ValueError(f"up_axis must be one of {UP_AXES}, got {up_axis!r}")


def _vec3(name: str, v: Sequence[float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f'{name} must be 3 finite numbers, got {list(v)!r}')
    return a


@dataclass(frozen=True)
class WorldTransform:
    """Mocap world -> world ENU: ``p_W = R @ p_M + t``, ``R_W_rb = R @ R_M_rb``."""

    R: np.ndarray = field(default_factory=lambda: _EYE3.copy())
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_params(cls, up_axis: str = 'z', rotation_rpy=(0.0, 0.0, 0.0),
                    offset=(0.0, 0.0, 0.0)) -> 'WorldTransform':
        rpy = _vec3('world_rotation_rpy', rotation_rpy)
        return cls(R=rpy_to_rot(*rpy) @ up_axis_rotation(up_axis),
                   t=_vec3('world_offset', offset))

    def apply(self, p_M: np.ndarray, R_M: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        return self.R @ p_M + self.t, self.R @ R_M

    @cached_property
    def _floats(self):
        """(rot3 R, t tuple), or None for the identity (Z-up world at the mocap origin)."""
        R, t = rot3.from_array(self.R), tuple(float(c) for c in self.t)
        return None if R == rot3.IDENTITY and t == (0.0, 0.0, 0.0) else (R, t)

    def apply_floats(self, p_M: tuple, R_M: tuple) -> tuple:
        """:meth:`apply` on a 3-tuple and a rot3 matrix (the per-frame path)."""
        if self._floats is None:
            return p_M, R_M
        R, t = self._floats
        x, y, z = rot3.apply(R, p_M)
        return (x + t[0], y + t[1], z + t[2]), rot3.mul(R, R_M)


@dataclass(frozen=True)
class BodyOffset:
    """Pose of base_link in the rigid-body frame: translation t_rb_B (m), rotation R_rb_B."""

    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: _EYE3.copy())

    @classmethod
    def from_xyz_rpy(cls, xyz_rpy: Sequence[float]) -> 'BodyOffset':
        a = np.asarray(xyz_rpy, dtype=float)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise ValueError(f'body offset must be 6 finite numbers [x, y, z, roll, pitch, '
                             f'yaw], got {list(xyz_rpy)!r}')
        return cls(t=a[:3].copy(), R=rpy_to_rot(*a[3:]))

    def apply(self, p_W_rb: np.ndarray, R_W_rb: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        return p_W_rb + R_W_rb @ self.t, R_W_rb @ self.R

    @cached_property
    def _floats(self):
        """(rot3 R, t tuple), or None when base_link is the rigid body's frame."""
        R, t = rot3.from_array(self.R), tuple(float(c) for c in self.t)
        return None if R == rot3.IDENTITY and t == (0.0, 0.0, 0.0) else (R, t)

    def apply_floats(self, p_W_rb: tuple, R_W_rb: tuple) -> tuple:
        """:meth:`apply` on a 3-tuple and a rot3 matrix (the per-frame path)."""
        if self._floats is None:
            return p_W_rb, R_W_rb
        R, t = self._floats
        x, y, z = rot3.apply(R_W_rb, t)
        return (p_W_rb[0] + x, p_W_rb[1] + y, p_W_rb[2] + z), rot3.mul(R_W_rb, R)


def project_to_so3(M: np.ndarray) -> np.ndarray:
    """The rotation nearest to M in the Frobenius norm (SVD, det forced to +1)."""
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=float))
    D = np.diag((1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)) or 1.0)))
    return U @ D @ Vt


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector phi with exp(S(phi)) = R, |phi| <= pi (via the quaternion: robust
    near 0 and near pi; at exactly pi either of the two axes is returned)."""
    x, y, z, w = rot_to_quat(R)          # w >= 0
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.array((2.0 * x, 2.0 * y, 2.0 * z))   # first order: phi = 2 v
    angle = 2.0 * math.atan2(s, w)
    return np.array((x, y, z)) * (angle / s)


def continuous_quat(q: np.ndarray, q_prev: Optional[np.ndarray]) -> np.ndarray:
    """q or -q (the same rotation), whichever is nearer to q_prev (dot product >= 0)."""
    if q_prev is not None and float(np.dot(q, q_prev)) < 0.0:
        return -q
    return q
