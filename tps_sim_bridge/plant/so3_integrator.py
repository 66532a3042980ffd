"""Runge-Kutta-Munthe-Kaas (RKMK4) step for states (x in R^n, R in SO(3)).

The rotation is written R = R0 exp(S(phi)) with phi(0) = 0, so that
phi' = dexp_inv(phi) omega (right-trivialised, omega the body angular velocity), and
classical RK4 is applied to (x, phi). The new rotation R0 exp(S(phi_1)) lies on SO(3)
to rounding, whatever the step: no re-orthonormalisation, and fourth-order accuracy.

Two forms of one scheme: :func:`rkmk4_step` on numpy arrays, and :func:`rkmk4_step_floats`
on tuples of floats (the SIL plant's per-step path at 1200 Hz, where numpy's per-call
overhead on 3-vectors was most of the cost); test/test_plant_quadrotor.py checks they agree.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from tps_control import rot3
from tps_control.geometry import dexp_inv_so3, exp_so3

# f(t, x, R) -> (x_dot, omega_body)
VectorField = Callable[[float, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def rkmk4_step(f: VectorField, t: float, x: np.ndarray, R: np.ndarray, h: float):
    """One RKMK4 step of size h from (t, x, R); returns (x1, R1)."""
    def stage(ts, dx, phi):
        xd, w = f(ts, x + dx, R @ exp_so3(phi))
        return xd, dexp_inv_so3(phi, w)

    zero = np.zeros(3)
    k1x, k1p = stage(t, 0.0 * x, zero)
    k2x, k2p = stage(t + 0.5 * h, 0.5 * h * k1x, 0.5 * h * k1p)
    k3x, k3p = stage(t + 0.5 * h, 0.5 * h * k2x, 0.5 * h * k2p)
    k4x, k4p = stage(t + h, h * k3x, h * k3p)
    x1 = x + (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
    phi1 = (h / 6.0) * (k1p + 2.0 * k2p + 2.0 * k3p + k4p)
    return x1, R @ exp_so3(phi1)


def dexp_inv_floats(phi, w) -> tuple:
    """geometry.dexp_inv_so3 on 3-tuples: w + phi x w / 2 + c(theta) phi x (phi x w)."""
    a, b, c = phi
    x, y, z = w
    t2 = a * a + b * b + c * c
    if t2 < 1e-8:
        k = 1.0 / 12.0 + t2 / 720.0
    else:
        t = math.sqrt(t2)
        half = 0.5 * t
        k = (1.0 - half * math.cos(half) / math.sin(half)) / t2
    px, py, pz = b * z - c * y, c * x - a * z, a * y - b * x          # phi x w
    qx, qy, qz = b * pz - c * py, c * px - a * pz, a * py - b * px    # phi x (phi x w)
    return (x + 0.5 * px + k * qx, y + 0.5 * py + k * qy, z + 0.5 * pz + k * qz)


def rkmk4_step_floats(f, t: float, x: tuple, R: tuple, h: float):
    """:func:`rkmk4_step` on a tuple x and a rot3 R; f(t, x, R) -> (x_dot tuple, omega 3-tuple)."""
    x1, (R1,) = rkmk4_step_floats_n(lambda ts, xs, Rs: _one(f(ts, xs, Rs[0])), t, x, (R,), h)
    return x1, R1


def _one(out):
    xd, w = out
    return xd, (w,)


def rkmk4_step_floats_n(f, t: float, x: tuple, Rs: tuple, h: float):
    """RKMK4 for several rigid bodies at once (x and rotations R_1..R_k stepped together, e.g.
    two vehicles on one load): f(t, x, Rs) -> (x_dot tuple, (omega_1, ..., omega_k));
    returns (x1, Rs1). Each R_i = R_i0 exp(S(phi_i)) as in :func:`rkmk4_step`."""
    zero = (0.0, 0.0, 0.0)

    def stage(ts, c, kx, kp):
        if c == 0.0:
            xs, Rc, phis = x, Rs, (zero,) * len(Rs)
        else:
            xs = tuple(a + c * b for a, b in zip(x, kx))
            phis = tuple((c * k[0], c * k[1], c * k[2]) for k in kp)
            Rc = tuple(rot3.mul(R, rot3.exp(phi)) for R, phi in zip(Rs, phis))
        xd, ws = f(ts, xs, Rc)
        return xd, tuple(dexp_inv_floats(phi, w) for phi, w in zip(phis, ws))

    k1x, k1p = stage(t, 0.0, None, None)
    k2x, k2p = stage(t + 0.5 * h, 0.5 * h, k1x, k1p)
    k3x, k3p = stage(t + 0.5 * h, 0.5 * h, k2x, k2p)
    k4x, k4p = stage(t + h, h, k3x, k3p)
    s = h / 6.0
    x1 = tuple(a + s * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1x, k2x, k3x, k4x))
    Rs1 = []
    for R, p1, p2, p3, p4 in zip(Rs, k1p, k2p, k3p, k4p):
        phi1 = tuple(s * (b + 2.0 * c + 2.0 * d + e) for b, c, d, e in zip(p1, p2, p3, p4))
        Rs1.append(rot3.mul(R, rot3.exp(phi1)))
    return x1, tuple(Rs1)


def euler_omega_dot(J, Jinv, tau, w) -> tuple:
    """omega' = J^-1 (tau - omega x J omega) (Euler's equations, body frame) on 3-tuples;
    J, Jinv as rot3 matrices."""
    jw = rot3.apply(J, w)
    return rot3.apply(Jinv, (tau[0] - (w[1] * jw[2] - w[2] * jw[1]), tau[1] - (w[2] * jw[0] - w[0] * jw[2]),
                             tau[2] - (w[0] * jw[1] - w[1] * jw[0])))
