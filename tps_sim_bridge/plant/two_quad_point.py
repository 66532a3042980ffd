"""The model of thesis 2.7 with force inputs, (2.7.6)-(2.7.12): two vehicles as point masses
M_i driven by the forces U_i (the thrust of a fully actuated vehicle; gravity apart), the load
m on two taut cables. What Fig 2.26 integrates; the SIL plant's ``two_quad_load`` kind is the
rigid-body form under the autopilot's loops.

    a = sum_i T_i n_i / m - g e3,   A_i = (U_i - T_i n_i)/M_i - g e3,   T of (2.7.11)

Integration: RK4 at a fixed step, then both cable constraints restored by mass-weighted
projections (``cable.project``, alternating until both hold to 1e-12 m: momentum kept).
The cables stay taut here (the law keeps T_i > 0; a negative tension is counted in
``slack_demands``, not modelled: this is the thesis's model, not the hybrid plant).

``k_theta_bar`` (1/s): each vehicle's attitude loop as the first-order model (2.5.26) of the
slung-load plant: its thrust axis r_i turns towards the commanded force, r_i' = k_theta_bar
Pi(r_i) U_i/|U_i|, and it applies (U_i^T r_i) r_i -- what the SITL vehicles' inner loops add
to the law's instant force (the in-process reference of the SITL flight); None = instant.
"""
from __future__ import annotations

import numpy as np

from tps_control.two_quad_load import TwoQuadLoadParams, cable_state, tensions

from tps_sim_bridge.plant import cable

_E3 = np.array((0.0, 0.0, 1.0))


def field_of(prm: TwoQuadLoadParams, y: np.ndarray, U1, U2) -> tuple[np.ndarray, np.ndarray]:
    """(f_z of (2.7.7) on y = (p, v, P1, V1, P2, V2), the tensions (T1, T2))."""
    p, v, P1, V1, P2, V2 = (y[3 * k:3 * k + 3] for k in range(6))
    n1, w1, n2, w2 = cable_state(P1, V1, P2, V2, p, v, prm.L1, prm.L2)
    T = tensions(prm, n1, n2, w1, w2, U1, U2)
    g = prm.gravity * _E3
    a = (T[0] * n1 + T[1] * n2) / prm.m - g
    A1 = (U1 - T[0] * n1) / prm.M1 - g
    A2 = (U2 - T[1] * n2) / prm.M2 - g
    return np.concatenate((v, a, V1, A1, V2, A2)), T


class TwoQuadPointModel:
    """``step(dt, U1, U2)`` with the forces held; state ``y`` = (p, v, P1, V1, P2, V2)."""

    def __init__(self, params: TwoQuadLoadParams, y0, t: float = 0.0, k_theta_bar: float | None = None):
        self.params = params
        self.y = np.asarray(y0, dtype=float).copy()
        self.t = float(t)
        self.slack_demands = 0
        self.k_theta_bar = k_theta_bar
        self.r = [_E3.copy(), _E3.copy()]     # thrust axes (used with k_theta_bar)
        self.project()

    def _field(self, y, r, U1, U2):
        """(f_z, T, (r1', r2')) with the attitude model, or the instant force without one."""
        if self.k_theta_bar is None:
            f, T = field_of(self.params, y, U1, U2)
            return f, T, None
        forces, dr = [], []
        for U, ri in zip((U1, U2), r):
            forces.append(float(U @ ri) * ri)
            u = U / np.linalg.norm(U)
            dr.append(self.k_theta_bar * (u - float(u @ ri) * ri))
        f, T = field_of(self.params, y, *forces)
        return f, T, dr

    def state(self) -> tuple:
        return tuple(self.y[3 * k:3 * k + 3].copy() for k in range(6))

    def step(self, dt: float, U1, U2) -> None:
        y, r = self.y, self.r
        k1, T, q1 = self._field(y, r, U1, U2)
        if min(T) <= 0.0:
            self.slack_demands += 1
        if q1 is None:
            k2 = self._field(y + 0.5 * dt * k1, r, U1, U2)[0]
            k3 = self._field(y + 0.5 * dt * k2, r, U1, U2)[0]
            k4 = self._field(y + dt * k3, r, U1, U2)[0]
        else:
            def at(c, q):
                return [ri + c * qi for ri, qi in zip(r, q)]
            k2, _, q2 = self._field(y + 0.5 * dt * k1, at(0.5 * dt, q1), U1, U2)
            k3, _, q3 = self._field(y + 0.5 * dt * k2, at(0.5 * dt, q2), U1, U2)
            k4, _, q4 = self._field(y + dt * k3, at(dt, q3), U1, U2)
            self.r = [ri + dt / 6.0 * (a + 2 * b + 2 * c + d) for ri, a, b, c, d in zip(r, q1, q2, q3, q4)]
            self.r = [ri / np.linalg.norm(ri) for ri in self.r]
        self.y = y + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t += dt
        self.project()

    def project(self) -> None:
        prm = self.params
        p, v, P1, V1, P2, V2 = self.state()
        for _ in range(50):
            p, v, P1, V1 = cable.project(1.0 / prm.M1, 1.0 / prm.m, prm.L1, p, v, P1, V1)
            p, v, P2, V2 = cable.project(1.0 / prm.M2, 1.0 / prm.m, prm.L2, p, v, P2, V2)
            if (abs(np.linalg.norm(P1 - p) - prm.L1) < 1e-12 and abs((P1 - p) @ (V1 - v)) < 1e-12
                    and abs((P2 - p) @ (V2 - v)) < 1e-12):
                break
        self.y = np.concatenate((p, v, P1, V1, P2, V2))
