"""Quadrotor + rigid manipulator on a ball joint, the model (2.6.6)-(2.6.11) of thesis 2.6.

State (p, v, P, V, r): the end mass and the quadrotor, world ENU, and the thrust direction.
Inputs held over a step: thrust U (N; the vehicle gets U + b, b the constant disturbance),
the quadrotor's angular velocity varpi (world; r' = S(varpi) r) and the joint torque tau on
the manipulator (N m, world). The bar keeps |P - p| = L through the internal force T n of
(2.6.11); a torque only turns the two masses about each other:

    p'' = T n / m + S(n) tau / (m L) - g e3,   P'' = (U + b) r / M - T n / M - S(n) tau / (M L) - g e3.

Integration: RK4 at a fixed step, then the bar constraint restored (mass-weighted, so the
momentum is kept) and r renormalised. ``set_end_mass`` is a grasp or a release (2.6.7): a
grasped object at rest joins the end mass (momentum kept), a released one leaves with the
end's velocity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.errors import positive
from tps_control.manipulator import ManipulatorParams, joint_tension

_E3 = np.array((0.0, 0.0, 1.0))


@dataclass
class ManipulatorState:
    p: np.ndarray
    v: np.ndarray
    P: np.ndarray
    V: np.ndarray
    r: np.ndarray = field(default_factory=lambda: _E3.copy())

    def copy(self) -> "ManipulatorState":
        return ManipulatorState(self.p.copy(), self.v.copy(), self.P.copy(), self.V.copy(), self.r.copy())

    def vector(self) -> np.ndarray:
        return np.concatenate((self.p, self.v, self.P, self.V, self.r))

    @classmethod
    def of(cls, y) -> "ManipulatorState":
        y = np.asarray(y, dtype=float)
        return cls(y[0:3].copy(), y[3:6].copy(), y[6:9].copy(), y[9:12].copy(), y[12:15].copy())


def field_of(params: ManipulatorParams, y: np.ndarray, U: float, varpi, tau, b: float = 0.0) -> np.ndarray:
    """f_z of (2.6.7)-(2.6.9) on the stacked state (p, v, P, V, r)."""
    M, m, L, g = params.M, params.m, params.L, params.gravity
    p, v, P, V, r = y[0:3], y[3:6], y[6:9], y[9:12], y[12:15]
    d = P - p
    n = d / math.sqrt(float(d @ d))
    T = joint_tension(params, U + b, r, n, V, v)
    side = np.cross(n, tau) / L
    a = (T / m) * n + side / m - g * _E3
    A = ((U + b) / M) * r - (T / M) * n - side / M - g * _E3
    return np.concatenate((v, a, V, A, np.cross(varpi, r)))


class ManipulatorPlant:
    """``step(dt, U, varpi, tau)`` with the inputs held; ``disturbance`` b (N) on the thrust."""

    def __init__(self, params: ManipulatorParams, state: ManipulatorState, disturbance: float = 0.0,
                 t: float = 0.0):
        self.params = params
        self.state = state.copy()
        self.b = float(disturbance)
        self.t = float(t)

    def set_end_mass(self, m: float) -> None:
        """A grasp (m grows: the object at rest joins the end, momentum kept; the bar then
        passes an impulse along itself, mass-weighted, so that V - v stays across it) or a
        release (the end's velocity unchanged)."""
        m = positive("m", m)
        if m > self.params.m:
            self.state.v = self.state.v * (self.params.m / m)
        self.params = self.params.with_end_mass(m)
        self._project(self.state)

    def advance(self, duration: float, U: float, varpi, tau, max_step: float = 1e-3) -> None:
        """Hold the inputs for ``duration`` s, in steps of at most ``max_step``."""
        steps = max(1, int(math.ceil(duration / max_step - 1e-9)))
        for _ in range(steps):
            self.step(duration / steps, U, varpi, tau)

    def step(self, dt: float, U: float, varpi, tau) -> None:
        prm, y = self.params, self.state.vector()
        varpi, tau = np.asarray(varpi, float), np.asarray(tau, float)

        def f(x):
            return field_of(prm, x, U, varpi, tau, self.b)
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        s = ManipulatorState.of(y + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4))
        self._project(s)
        self.state, self.t = s, self.t + dt

    def _project(self, s: ManipulatorState) -> None:
        """Back onto (2.6.3): |P - p| = L and (V - v)^T (P - p) = 0, about the centre of mass."""
        M, m, L = self.params.M, self.params.m, self.params.L
        d = s.P - s.p
        n = d / np.linalg.norm(d)
        pcm, vcm = (M * s.P + m * s.p) / (M + m), (M * s.V + m * s.v) / (M + m)
        w = s.V - s.v
        w = w - float(w @ n) * n
        s.P, s.p = pcm + (L * m / (M + m)) * n, pcm - (L * M / (M + m)) * n
        s.V, s.v = vcm + (m / (M + m)) * w, vcm - (M / (M + m)) * w
        s.r = s.r / np.linalg.norm(s.r)
