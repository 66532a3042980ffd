"""Quadrotor + point-mass load on a cable that can go slack (thesis (2.4.6), hybrid).

Taut (|P - p| = L and tension > 0): the constrained dynamics of (2.4.6), with the tension
solved from the constraint d^2/dt^2 |P - p|^2 = 0:

    T_bar = M m/(M+m) [n^T f / M + |V - v|^2 / L]   (= (2.4.9) with u = f)

    p'' = T_bar n / m - g e3,      P'' = (f - T_bar n)/M - g e3.

Slack (tension would be negative, or |P - p| < L): free load and free vehicle. When a slack
cable reaches its length with the ends separating, an inelastic re-tension removes the
relative radial velocity, conserving momentum (an impulse along n).

Force on the vehicle: f = (U + b) r, the commanded magnitude plus the constant disturbance b
(2.4.5). With ``k_theta_bar`` set, r is a state with the attitude inner-loop model (2.5.26),
r' = k_theta_bar Pi(r) u/|u|, and the vehicle produces (u^T r + b) r; otherwise r = u/|u|
at once and f = u + b u/|u|. ``pushes`` are scheduled impulses (t, "load"|"vehicle", N s).

Integration: RK4 at a fixed step; on the taut branch positions and velocities are projected
back onto the constraint after each step (mass-weighted, so momentum is kept): the
constraint then holds to rounding, and energy to the integrator's accuracy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.errors import finite_vector, positive
from tps_control.slung_load import SlungLoadParams

from tps_sim_bridge.plant import cable

_E3 = np.array((0.0, 0.0, 1.0))


@dataclass(frozen=True)
class Push:
    """An impulse (N s, world) applied to ``body`` ("load" or "vehicle") at time t (s)."""

    t: float
    body: str
    impulse: tuple

    def __post_init__(self):
        if self.body not in ("load", "vehicle"):
            raise ValueError(f"push body must be 'load' or 'vehicle', got {self.body!r}")


@dataclass
class SlungLoadState:
    p: np.ndarray
    v: np.ndarray
    P: np.ndarray
    V: np.ndarray
    r: np.ndarray = field(default_factory=lambda: _E3.copy())

    @classmethod
    def hanging(cls, p=(0.0, 0.0, 0.0), L: float = 0.5) -> "SlungLoadState":
        """At rest, load at p, vehicle L above: z(0) = (p, 0, p + L e3, 0)."""
        p = np.asarray(p, dtype=float)
        return cls(p.copy(), np.zeros(3), p + L * _E3, np.zeros(3))

    def copy(self) -> "SlungLoadState":
        return SlungLoadState(self.p.copy(), self.v.copy(), self.P.copy(), self.V.copy(), self.r.copy())


class SlungLoadPlant:
    """The hybrid quadrotor-load system; ``step(dt, force)`` with the force command held."""

    def __init__(self, params: SlungLoadParams, state: SlungLoadState, disturbance: float = 0.0,
                 k_theta_bar: float | None = None, pushes: list[Push] | tuple = (),
                 slack_tolerance: float = 1e-9, t: float = 0.0):
        self.params = params
        self.state = state.copy()
        self.b = float(disturbance)
        self.k_theta_bar = None if k_theta_bar is None else positive("k_theta_bar", k_theta_bar)
        self.pushes = sorted(pushes, key=lambda q: q.t)
        self.slack_tolerance = slack_tolerance
        self.t = float(t)
        self.retensions = 0
        self.taut = self._length() >= params.L - slack_tolerance

    def _length(self) -> float:
        return float(np.linalg.norm(self.state.P - self.state.p))

    def _vehicle_force(self, u: np.ndarray, r: np.ndarray) -> np.ndarray:
        if self.k_theta_bar is None:
            un = math.sqrt(float(u @ u))
            return u + (self.b / un) * u if un > 0 else np.zeros(3)
        return (float(u @ r) + self.b) * r

    def tension(self, u: np.ndarray) -> float:
        """Tension (N) the constraint needs now for force command u; <= 0 means slack."""
        s = self.state
        return self._tension(s.p, s.v, s.P, s.V, self._vehicle_force(u, s.r))

    def _tension(self, p, v, P, V, f) -> float:
        M, m, L = self.params.M, self.params.m, self.params.L
        return cable.tension(1.0 / M, 1.0 / m, L, p, v, P, V, f / M, np.zeros(3))  # gravity cancels

    def _field(self, y: np.ndarray, u: np.ndarray, taut: bool) -> np.ndarray:
        """d/dt (p, v, P, V, r): (2.4.1)-(2.4.2) with the tension of the taut constraint.

        Plain float arithmetic on the 15 states (numpy's per-call overhead on 3-vectors was
        most of a closed-loop simulation's time); the same equations as :meth:`tension`.
        """
        prm = self.params
        M, m, L, g, b = prm.M, prm.m, prm.L, prm.gravity, self.b
        px, py, pz, vx, vy, vz, Px, Py, Pz, Vx, Vy, Vz, rx, ry, rz = y.tolist()
        ux, uy, uz = u.tolist()
        if self.k_theta_bar is None:                 # thrust along u at once: |u| + b along u
            un = math.sqrt(ux * ux + uy * uy + uz * uz)
            c = 1.0 + b / un if un > 0 else 0.0
            fx, fy, fz = c * ux, c * uy, c * uz
        else:                                        # thrust U = u^T r + b along r
            c = ux * rx + uy * ry + uz * rz + b
            fx, fy, fz = c * rx, c * ry, c * rz
        if taut:
            dx, dy, dz = Px - px, Py - py, Pz - pz
            k = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
            nx, ny, nz = k * dx, k * dy, k * dz
            T = cable.tension(1.0 / M, 1.0 / m, L, (px, py, pz), (vx, vy, vz), (Px, Py, Pz),
                              (Vx, Vy, Vz), (fx / M, fy / M, fz / M), (0.0, 0.0, 0.0))
            al = (T / m * nx, T / m * ny, T / m * nz - g)
            aq = ((fx - T * nx) / M, (fy - T * ny) / M, (fz - T * nz) / M - g)
        else:
            al = (0.0, 0.0, -g)
            aq = (fx / M, fy / M, fz / M - g)
        if self.k_theta_bar is None:
            rd = (0.0, 0.0, 0.0)
        else:                                        # first-order attitude loop (2.5.26)
            k = 1.0 / math.sqrt(ux * ux + uy * uy + uz * uz)
            ex, ey, ez = k * ux, k * uy, k * uz
            ru = rx * ex + ry * ey + rz * ez
            kb = self.k_theta_bar
            rd = (kb * (ex - rx * ru), kb * (ey - ry * ru), kb * (ez - rz * ru))
        return np.array((vx, vy, vz, *al, Vx, Vy, Vz, *aq, *rd))

    def step(self, dt: float, force) -> None:
        """Advance dt (s) with the force command u = U r (N, world) held."""
        u = finite_vector("force", force)
        s = self.state
        self._apply_pushes(self.t + dt)
        taut = self.taut and self.tension(u) > 0.0
        y = np.concatenate((s.p, s.v, s.P, s.V, s.r))
        k1 = self._field(y, u, taut)
        k2 = self._field(y + 0.5 * dt * k1, u, taut)
        k3 = self._field(y + 0.5 * dt * k2, u, taut)
        k4 = self._field(y + dt * k3, u, taut)
        y = y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        r = y[12:15] / np.linalg.norm(y[12:15])
        self.state = SlungLoadState(y[0:3], y[3:6], y[6:9], y[9:12], r)
        self.t += dt
        length = self._length()
        if taut:
            self._project()
        elif length > self.params.L:  # slack cable snaps taut: inelastic re-tension
            self._project()
            self.retensions += 1
        self.taut = taut or length >= self.params.L - self.slack_tolerance

    def advance(self, duration: float, force, max_step: float = 1e-3) -> None:
        n = max(1, math.ceil(duration / max_step - 1e-9))
        for _ in range(n):
            self.step(duration / n, force)

    def _project(self) -> None:
        """Mass-weighted projection onto |P - p| = L and (P - p)^T (V - v) = 0.

        Keeps the centre of mass and the total momentum; the velocity part is the
        inelastic impulse along n that removes the relative radial velocity.
        """
        s, prm = self.state, self.params
        s.p, s.v, s.P, s.V = cable.project(1.0 / prm.M, 1.0 / prm.m, prm.L, s.p, s.v, s.P, s.V)

    def _apply_pushes(self, t_end: float) -> None:
        while self.pushes and self.pushes[0].t < t_end:
            q = self.pushes.pop(0)
            J = np.asarray(q.impulse, dtype=float)
            if q.body == "load":
                self.state.v = self.state.v + J / self.params.m
            else:
                self.state.V = self.state.V + J / self.params.M
            if self.taut:  # the taut cable transmits the radial part of the impulse at once
                self._project()

    def energy(self) -> float:
        s, prm = self.state, self.params
        g = prm.gravity
        return float(0.5 * prm.m * s.v @ s.v + 0.5 * prm.M * s.V @ s.V + g * (prm.m * s.p[2] + prm.M * s.P[2]))

    def cable_angles(self) -> tuple[float, float]:
        """(phi, theta) of n = (P - p)/|P - p| by (2.5.2): theta = atan(n_x/n_z), phi = -asin(n_y)."""
        d = self.state.P - self.state.p
        n = d / np.linalg.norm(d)
        return -math.asin(max(-1.0, min(1.0, n[1]))), math.atan2(n[0], n[2])
