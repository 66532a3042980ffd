"""The maps of thesis Section 1.3 and small SO(3) helpers, on numpy 3-vectors.

Conventions: vectors are numpy arrays of shape (3,); rotation matrices are
body-to-world (a body vector b has world coordinates R @ b); quaternions are
(x, y, z, w) as in ROS messages. No rclpy here.
"""
from __future__ import annotations

import math

import numpy as np

_EYE3 = np.eye(3)


def S(x: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix (1.3.2): S(x) y = x cross y."""
    a, b, c = float(x[0]), float(x[1]), float(x[2])
    return np.array(((0.0, -c, b), (c, 0.0, -a), (-b, a, 0.0)))


def S_inv(A: np.ndarray) -> np.ndarray:
    """Inverse of S (1.3.3): reads (x, y, z) off a skew-symmetric matrix."""
    return np.array((A[2, 1], A[0, 2], A[1, 0]))


def Pi(n: np.ndarray) -> np.ndarray:
    """Orthogonal projection onto the plane normal to n (1.3.5): I - n n^T."""
    return _EYE3 - np.outer(n, n)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for shape-(3,) arrays; ~10x faster than np.cross on 3-vectors."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def exp_so3(phi: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: exp(S(phi)), the rotation by |phi| about phi/|phi|."""
    theta2 = float(phi @ phi)
    K = S(phi)
    if theta2 < 1e-12:  # Taylor series: error O(theta^4) below 1e-24
        return _EYE3 + K + 0.5 * (K @ K)
    theta = math.sqrt(theta2)
    return _EYE3 + (math.sin(theta) / theta) * K + ((1.0 - math.cos(theta)) / theta2) * (K @ K)


def dexp_inv_so3(phi: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Inverse of the right-trivialised differential of exp on so(3), applied to w.

    If R(t) = R0 exp(S(phi(t))) and R' = R S(w) (body angular velocity w), then
    phi' = dexp_inv(phi) w = w + phi x w / 2 + c(theta) phi x (phi x w) with
    c = (1 - (theta/2) cot(theta/2)) / theta^2 (used by the RKMK integrator).
    """
    theta2 = float(phi @ phi)
    pw = cross(phi, w)
    if theta2 < 1e-8:
        c = 1.0 / 12.0 + theta2 / 720.0
    else:
        theta = math.sqrt(theta2)
        half = 0.5 * theta
        c = (1.0 - half * math.cos(half) / math.sin(half)) / theta2
    return w + 0.5 * pw + c * cross(phi, pw)


def is_rotation(R: np.ndarray, tol: float = 1e-6) -> bool:
    """True when R is 3x3, finite, orthonormal to tol (Frobenius norm of R^T R - I), det +1."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        return False
    (a0, b0, c0), (a1, b1, c1), (a2, b2, c2) = R.tolist()
    aa, bb, cc = a0 * a0 + a1 * a1 + a2 * a2, b0 * b0 + b1 * b1 + b2 * b2, c0 * c0 + c1 * c1 + c2 * c2
    ab, ac, bc = a0 * b0 + a1 * b1 + a2 * b2, a0 * c0 + a1 * c1 + a2 * c2, b0 * c0 + b1 * c1 + b2 * c2
    err2 = (aa - 1) ** 2 + (bb - 1) ** 2 + (cc - 1) ** 2 + 2 * (ab * ab + ac * ac + bc * bc)
    if not err2 <= tol * tol:  # NaN/inf fail this comparison too
        return False
    det = a0 * (b1 * c2 - c1 * b2) - b0 * (a1 * c2 - c1 * a2) + c0 * (a1 * b2 - b1 * a2)
    return det > 0.0


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w). Raises on a non-unit one."""
    x, y, z, w = (float(c) for c in q)
    norm2 = x * x + y * y + z * z + w * w
    if not math.isfinite(norm2) or abs(norm2 - 1.0) > 1e-6:
        raise ValueError(f"quaternion {tuple(q)} is not a unit quaternion (|q|^2 = {norm2})")
    return np.array((
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    ))


def rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (
            (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s
        )
    else:
        i = int(np.argmax((m[0, 0], m[1, 1], m[2, 2])))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = (v[0], v[1], v[2], (m[k, j] - m[j, k]) / s)
    q = np.array(q)
    return q if q[3] >= 0 else -q


def rot_z(psi: float) -> np.ndarray:
    """Rotation by psi about e3."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def rot_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (rad): the Z-Y-X Euler angles of ROS/tf's fixed-axis
    roll-pitch-yaw and of MAVLink's ATTITUDE (there applied to NED/FRD)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array((
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    ))


def heading(R: np.ndarray) -> float:
    """Yaw of the body x axis, atan2(R[1,0], R[0,0]) (ZYX yaw), in rad."""
    return math.atan2(R[1, 0], R[0, 0])


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
