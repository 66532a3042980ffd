"""Rotations as 3-tuples of row 3-tuples of floats, for per-frame loops (no numpy).

The counterpart of tps_control.vec3 for 3x3 matrices: the mocap filters and the SIL plant
run these at 200-1200 Hz, where numpy's per-call overhead (~1 us) on 3x3 operands is most
of the cost. Same conventions and formulas as tps_control.geometry (quaternions (x, y, z,
w); exp by Rodrigues, log through the quaternion), checked against it in
test/test_core_geometry.py. ``R`` is ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)).
"""
from __future__ import annotations

import math

Mat = tuple
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def from_array(R) -> Mat:
    """A 3x3 numpy array (or nested sequence) as a rot3 matrix of floats."""
    if hasattr(R, "tolist"):
        return tuple(map(tuple, R.tolist()))
    return tuple(tuple(float(x) for x in row) for row in R)


def mul(A: Mat, B: Mat) -> Mat:
    (a, b, c), (d, e, f), (g, h, i) = A
    (p, q, r), (s, t, u), (v, w, x) = B
    return ((a * p + b * s + c * v, a * q + b * t + c * w, a * r + b * u + c * x),
            (d * p + e * s + f * v, d * q + e * t + f * w, d * r + e * u + f * x),
            (g * p + h * s + i * v, g * q + h * t + i * w, g * r + h * u + i * x))


def transpose(A: Mat) -> Mat:
    return ((A[0][0], A[1][0], A[2][0]), (A[0][1], A[1][1], A[2][1]), (A[0][2], A[1][2], A[2][2]))


def mul_t(A: Mat, B: Mat) -> Mat:
    """A^T B."""
    (a, d, g), (b, e, h), (c, f, i) = A      # unpacked so that (a, b, c) is A's first column
    (p, q, r), (s, t, u), (v, w, x) = B
    return ((a * p + b * s + c * v, a * q + b * t + c * w, a * r + b * u + c * x),
            (d * p + e * s + f * v, d * q + e * t + f * w, d * r + e * u + f * x),
            (g * p + h * s + i * v, g * q + h * t + i * w, g * r + h * u + i * x))


def apply(R: Mat, v) -> tuple:
    """R v."""
    x, y, z = v
    (a, b, c), (d, e, f), (g, h, i) = R
    return (a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z)


def apply_t(R: Mat, v) -> tuple:
    """R^T v."""
    x, y, z = v
    (a, b, c), (d, e, f), (g, h, i) = R
    return (a * x + d * y + g * z, b * x + e * y + h * z, c * x + f * y + i * z)


def quat_to_rot(x: float, y: float, z: float, w: float) -> Mat:
    """Rotation of the unit quaternion (x, y, z, w)."""
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def rot_to_quat(m: Mat) -> tuple:
    """Unit quaternion (x, y, z, w), w >= 0 (Shepperd's method, as geometry.rot_to_quat)."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = ((m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s)
    else:
        d = (m[0][0], m[1][1], m[2][2])
        i = d.index(max(d))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j][i] + m[i][j]) / s
        v[k] = (m[k][i] + m[i][k]) / s
        q = (v[0], v[1], v[2], (m[k][j] - m[j][k]) / s)
    return q if q[3] >= 0 else (-q[0], -q[1], -q[2], -q[3])


def exp(phi) -> Mat:
    """exp(S(phi)) by Rodrigues' formula (Taylor series below |phi| = 1e-6)."""
    x, y, z = phi
    t2 = x * x + y * y + z * z
    if t2 < 1e-12:
        a, b = 1.0, 0.5
    else:
        t = math.sqrt(t2)
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    # I + a K + b K^2, K = S(phi); K^2 = phi phi^T - t2 I
    return ((1.0 + b * (x * x - t2), -a * z + b * x * y, a * y + b * x * z),
            (a * z + b * x * y, 1.0 + b * (y * y - t2), -a * x + b * y * z),
            (-a * y + b * x * z, a * x + b * y * z, 1.0 + b * (z * z - t2)))


def log(R: Mat) -> tuple:
    """Rotation vector phi, |phi| <= pi, with exp(phi) = R (via the quaternion)."""
    x, y, z, w = rot_to_quat(R)
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)       # first order: phi = 2 v
    k = 2.0 * math.atan2(s, w) / s
    return (k * x, k * y, k * z)
