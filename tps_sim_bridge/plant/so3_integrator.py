"""Runge-Kutta-Munthe-Kaas (RKMK4) step for states (x in R^n, R in SO(3)).

The rotation is written R = R0 exp(S(phi)) with phi(0) = 0, so that
phi' = dexp_inv(phi) omega (right-trivialised, omega the body angular velocity), and
classical RK4 is applied to (x, phi). The new rotation R0 exp(S(phi_1)) lies on SO(3)
to rounding, whatever the step: no re-orthonormalisation, and fourth-order accuracy.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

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
