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


def _rkmk4(Rs, f: Callable, dt: float):
    """One RKMK4 step of R_i' = R_i S(w_i(R)) for all agents; f(Rs) -> (N, 3) body rates."""
    def at(phis):
        return [R @ exp_so3(p) for R, p in zip(Rs, phis)]
    N = len(Rs)
    zero = [np.zeros(3)] * N
    w1 = f(Rs)
    k1 = [dt * dexp_inv_so3(z, w) for z, w in zip(zero, w1)]
    w2 = f(at([0.5 * k for k in k1]))
    k2 = [dt * dexp_inv_so3(0.5 * a, w) for a, w in zip(k1, w2)]
    w3 = f(at([0.5 * k for k in k2]))
    k3 = [dt * dexp_inv_so3(0.5 * a, w) for a, w in zip(k2, w3)]
    w4 = f(at(k3))
    k4 = [dt * dexp_inv_so3(a, w) for a, w in zip(k3, w4)]
    phi = [(a + 2 * b + 2 * c + d) / 6.0 for a, b, c, d in zip(k1, k2, k3, k4)]
    return at(phi), w1


def fly_kinematic(R0, rates: Callable, neighbors: Callable, duration: float, dt: float = 1e-3,
                  log_every: int = 10) -> GroupLog:
    """``rates(i, Rs, nbrs) -> omega_i`` for agent i with neighbour list nbrs;
    ``neighbors(i, t) -> tuple`` (a SwitchingSchedule's ``neighbors`` or a static graph's)."""
    Rs = [np.asarray(R, float) for R in R0]
    N = len(Rs)
    ts, Rlog, wlog = [], [], []
    steps = int(round(duration / dt))
    for k in range(steps + 1):
        t = k * dt
        nb = [neighbors(i, t) for i in range(N)]

        def f(Rstage):
            return [np.asarray(rates(i, Rstage, nb[i]), float) for i in range(N)]
        if k == steps:
            w = f(Rs)
        else:
            R_next, w = _rkmk4(Rs, f, dt)
        if k % log_every == 0 or k == steps:
            ts.append(t), Rlog.append(np.array(Rs)), wlog.append(np.array(w))
        if k < steps:
            Rs = R_next
    return GroupLog(np.array(ts), np.array(Rlog), np.array(wlog))


def fly_torque(R0, omega0, inertias, torque: Callable, neighbors: Callable, duration: float,
               dt: float = 2e-3, disturbance=None, log_every: int = 10) -> GroupLog:
    """Rigid bodies (3.4.11): ``torque(i, Rs, omegas, nbrs) -> T_i`` (body frame),
    ``disturbance``: None or (N, 3) constant body torques added to each agent's. RKMK4 on
    SO(3) x R^3 for every agent together."""
    Rs = [np.asarray(R, float) for R in R0]
    ws = [np.asarray(w, float) for w in omega0]
    Js = [np.asarray(J, float) for J in inertias]
    Jinv = [np.linalg.inv(J) for J in Js]
    N = len(Rs)
    dist = np.zeros((N, 3)) if disturbance is None else np.asarray(disturbance, float)
    ts, Rlog, wlog = [], [], []
    steps = int(round(duration / dt))

    def field(Rst, wst, nb):
        dw = []
        for i in range(N):
            T = np.asarray(torque(i, Rst, wst, nb[i]), float) + dist[i]
            dw.append(Jinv[i] @ (T - np.cross(wst[i], Js[i] @ wst[i])))
        return dw

    for k in range(steps + 1):
        t = k * dt
        if k % log_every == 0 or k == steps:
            ts.append(t), Rlog.append(np.array(Rs)), wlog.append(np.array(ws))
        if k == steps:
            break
        nb = [neighbors(i, t) for i in range(N)]
        zero = [np.zeros(3)] * N

        def stage(phis, wst):
            return [R @ exp_so3(p) for R, p in zip(Rs, phis)], wst
        # RKMK4: the SO(3) part in exponential coordinates phi_i, omega in R^3
        a1 = field(Rs, ws, nb)
        p1 = [dt * dexp_inv_so3(z, w) for z, w in zip(zero, ws)]
        v1 = [dt * a for a in a1]
        R2, w2 = stage([0.5 * p for p in p1], [w + 0.5 * v for w, v in zip(ws, v1)])
        a2 = field(R2, w2, nb)
        p2 = [dt * dexp_inv_so3(0.5 * p, w) for p, w in zip(p1, w2)]
        v2 = [dt * a for a in a2]
        R3, w3 = stage([0.5 * p for p in p2], [w + 0.5 * v for w, v in zip(ws, v2)])
        a3 = field(R3, w3, nb)
        p3 = [dt * dexp_inv_so3(0.5 * p, w) for p, w in zip(p2, w3)]
        v3 = [dt * a for a in a3]
        R4, w4 = stage(p3, [w + v for w, v in zip(ws, v3)])
        a4 = field(R4, w4, nb)
        p4 = [dt * dexp_inv_so3(p, w) for p, w in zip(p3, w4)]
        v4 = [dt * a for a in a4]
        phi = [(a + 2 * b + 2 * c + d) / 6.0 for a, b, c, d in zip(p1, p2, p3, p4)]
        Rs = [R @ exp_so3(p) for R, p in zip(Rs, phi)]
        ws = [w + (a + 2 * b + 2 * c + d) / 6.0 for w, a, b, c, d in zip(ws, v1, v2, v3, v4)]
    return GroupLog(np.array(ts), np.array(Rlog), np.array(wlog))
