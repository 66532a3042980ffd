"""In-process group simulations of Chapter 3 (the figures' experiments). No rclpy.

Every agent's law is evaluated from the measurements it would make (``measure_*``: its
neighbours' attitudes in its own frame) and the group is integrated with RKMK4 on SO(3)^N
(Munthe-Kaas; tps_control.geometry.dexp_inv_so3), each stage re-measuring, with the
neighbour sets held over a step (sampled at its start: a switch lands on the next step).

* ``fly_kinematic``: R_i' = R_i S(omega_i), omega_i from a kinematic law (3.3);
* ``fly_torque``: rigid bodies (3.4.11) under torque laws (3.4), plus an optional constant
  body-torque disturbance per agent (the noise of Figs 3.20d, 3.21d).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from tps_control.geometry import dexp_inv_so3, exp_so3


def measure_rotations(Rs, i: int, neighbors) -> list:
    """h_ij = R_i^T R_j (3.3.15) for j in neighbors."""
    return [Rs[i].T @ Rs[j] for j in neighbors]


def measure_directions(Rs, n_bars, i: int, neighbors) -> list:
    """h_ij = R_i^T R_j n_bar_j (3.3.29), (3.4.32) for j in neighbors."""
    return [Rs[i].T @ (Rs[j] @ n_bars[j]) for j in neighbors]


@dataclass
class GroupLog:
    t: np.ndarray            # (K,)
    R: np.ndarray            # (K, N, 3, 3)
    omega: np.ndarray        # (K, N, 3) body rates (commanded for kinematic laws)

    def directions(self, n_bars) -> np.ndarray:
        """(K, N, 3): n_i = R_i n_bar_i."""
        return np.einsum("knab,nb->kna", self.R, np.asarray(n_bars, float))


def _rkmk4(Rs, xs, f: Callable, dt: float):
    """One RKMK4 step for all agents of R_i' = R_i S(w_i), x_i' = a_i (x_i in R^k, k may be 0),
    with (w, a) = f(Rs, xs) (lists of body rates and of x-derivatives). Returns the new
    (Rs, xs) and the first stage's body rates."""
    def stage(phis, dxs, c):
        return ([R @ exp_so3(c * p) for R, p in zip(Rs, phis)],
                [x + c * d for x, d in zip(xs, dxs)])
    w1, a1 = f(Rs, xs)
    p1 = [dt * dexp_inv_so3(np.zeros(3), w) for w in w1]
    v1 = [dt * a for a in a1]
    w2, a2 = f(*stage(p1, v1, 0.5))
    p2 = [dt * dexp_inv_so3(0.5 * p, w) for p, w in zip(p1, w2)]
    v2 = [dt * a for a in a2]
    w3, a3 = f(*stage(p2, v2, 0.5))
    p3 = [dt * dexp_inv_so3(0.5 * p, w) for p, w in zip(p2, w3)]
    v3 = [dt * a for a in a3]
    w4, a4 = f(*stage(p3, v3, 1.0))
    p4 = [dt * dexp_inv_so3(p, w) for p, w in zip(p3, w4)]
    v4 = [dt * a for a in a4]
    phi = [(a + 2 * b + 2 * c + d) / 6.0 for a, b, c, d in zip(p1, p2, p3, p4)]
    dx = [(a + 2 * b + 2 * c + d) / 6.0 for a, b, c, d in zip(v1, v2, v3, v4)]
    R_next, x_next = stage(phi, dx, 1.0)
    return R_next, x_next, w1


def fly_kinematic(R0, rates: Callable, neighbors: Callable, duration: float, dt: float = 1e-3,
                  log_every: int = 10) -> GroupLog:
    """``rates(i, Rs, nbrs) -> omega_i`` for agent i with neighbour list nbrs;
    ``neighbors(i, t) -> tuple`` (a SwitchingSchedule's ``neighbors`` or a static graph's)."""
    Rs = [np.asarray(R, float) for R in R0]
    N = len(Rs)
    none = [np.zeros(0)] * N      # no state besides the attitudes
    ts, Rlog, wlog = [], [], []
    steps = int(round(duration / dt))
    for k in range(steps + 1):
        t = k * dt
        nb = [neighbors(i, t) for i in range(N)]

        def f(Rstage, _xs):
            return [np.asarray(rates(i, Rstage, nb[i]), float) for i in range(N)], none
        if k == steps:
            w = f(Rs, none)[0]
        else:
            R_next, _, w = _rkmk4(Rs, none, f, dt)
        if k % log_every == 0 or k == steps:
            ts.append(t), Rlog.append(np.array(Rs)), wlog.append(np.array(w))
        if k < steps:
            Rs = R_next
    return GroupLog(np.array(ts), np.array(Rlog), np.array(wlog))


def fly_torque(R0, omega0, inertias, torque: Callable, neighbors: Callable, duration: float,
               dt: float = 2e-3, disturbance=None, log_every: int = 10) -> GroupLog:
    """Rigid bodies (3.4.11): ``torque(i, Rs, omegas, nbrs) -> T_i`` (body frame),
    ``disturbance``: None or (N, 3) constant body torques added to each agent's. RKMK4 on
    SO(3) x R^3 for every agent together (omega is the R^3 part)."""
    Rs = [np.asarray(R, float) for R in R0]
    ws = [np.asarray(w, float) for w in omega0]
    Js = [np.asarray(J, float) for J in inertias]
    Jinv = [np.linalg.inv(J) for J in Js]
    N = len(Rs)
    dist = np.zeros((N, 3)) if disturbance is None else np.asarray(disturbance, float)
    ts, Rlog, wlog = [], [], []
    steps = int(round(duration / dt))

    def field(Rst, wst, nb):
        """(body rates, omega'): the attitudes turn at the state's own omega."""
        dw = []
        for i in range(N):
            T = np.asarray(torque(i, Rst, wst, nb[i]), float) + dist[i]
            dw.append(Jinv[i] @ (T - np.cross(wst[i], Js[i] @ wst[i])))
        return wst, dw

    for k in range(steps + 1):
        t = k * dt
        if k % log_every == 0 or k == steps:
            ts.append(t), Rlog.append(np.array(Rs)), wlog.append(np.array(ws))
        if k == steps:
            break
        nb = [neighbors(i, t) for i in range(N)]
        Rs, ws, _ = _rkmk4(Rs, ws, lambda Rst, wst: field(Rst, wst, nb), dt)
    return GroupLog(np.array(ts), np.array(Rlog), np.array(wlog))
