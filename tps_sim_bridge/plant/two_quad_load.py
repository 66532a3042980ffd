"""Model backend ("model", "two_quad_load"): two rigid-body quadrotors carrying one point load
on two cables (thesis 2.7), each cable able to go slack.

Vehicles i = 1, 2 are the rigid bodies of (2.3.6) (P_i, V_i, R_i, omega_i; thrust T_i along
body z, body torque tau_i); the load a point mass m at p; cable i (massless, length L_i)
joins vehicle i's centre of mass to the load, so the cables act on translation only:

    M_i P_i'' = T_i R_i e3 - M_i g e3 - Tc_i n_i,    m p'' = sum_i Tc_i n_i - m g e3,
    n_i = (P_i - p) / |P_i - p|     (thesis 2.7 notation; load -> vehicle i)

Tensions: for the set A of taut cables, d^2/dt^2 |P_i - p|^2 = 0 gives the linear system

    sum_j (delta_ij / M_i + n_i^T n_j / m) Tc_j = n_i^T (a_i - a_l) + |V_i - v|^2 / L_i

(a_i, a_l the cable-free accelerations; 1/M_i = 0 for a vehicle resting on the ground),
the two-cable form of ``cable.tension``. A negative solution drops that cable from A and
the system is solved again (active set: a cable pulls, never pushes). After each RKMK4
step (``so3_integrator.rkmk4_step_floats_n``, both rotations at once) the taut cables are
projected back on their lengths by ``cable.project`` in turns (mass-weighted: momentum and
centre of mass kept) until both hold to 1e-12 m; a slack cable that overshot re-tensions
inelastically by the same projection. Ground as in ``quadrotor_load``: a vehicle rests
while its lift is below its weight; the load stops on the ground.

Bodies: {name_1: (P_1, R_1), name_2: (P_2, R_2), load_name: (p, I)}.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control import rot3
from tps_control.errors import finite_scalar, finite_vector, positive
from tps_control.geometry import heading, is_rotation, rot_z

from tps_sim_bridge.plant import cable
from tps_sim_bridge.plant.backends import RigidBodyState
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.so3_integrator import euler_omega_dot, rkmk4_step_floats_n

_E3 = np.array((0.0, 0.0, 1.0))


def hanging_load_position(P1, P2, L1: float, L2: float) -> np.ndarray:
    """The lowest point at distance L1 from P1 and L2 from P2 (both cables taut)."""
    P1, P2 = np.asarray(P1, float), np.asarray(P2, float)
    d = float(np.linalg.norm(P2 - P1))
    if not abs(L1 - L2) < d < L1 + L2:
        raise ValueError(f"cables of {L1} m and {L2} m cannot both be taut between vehicles {d:.6g} m apart")
    e = (P2 - P1) / d
    a = (d * d + L1 * L1 - L2 * L2) / (2.0 * d)
    down = -_E3 - float(-_E3 @ e) * e
    if np.linalg.norm(down) < 1e-12:
        raise ValueError("the vehicles are one above the other: the hanging point is not unique")
    return P1 + a * e + math.sqrt(L1 * L1 - a * a) * down / np.linalg.norm(down)


def default_two_load_position(P1, P2, L1: float, L2: float, ground_z: float) -> np.ndarray:
    """Hanging (:func:`hanging_load_position`) if that is above the ground, else on the ground
    midway between the vehicles (they start on the ground beside it)."""
    try:
        p = hanging_load_position(P1, P2, L1, L2)
        if p[2] >= ground_z:
            return p
    except ValueError:
        pass
    mid = 0.5 * (np.asarray(P1, float) + np.asarray(P2, float))
    mid[2] = ground_z
    return mid


def equilibrium(P1, P2, p, M: tuple[float, float], m: float, g: float = 9.81):
    """Statics of the hanging system: (tensions (Tc_1, Tc_2) N, thrust vectors T_i R_i e3 N):
    sum_i Tc_i n_i = m g e3 on the load, T_i R_i e3 = M_i g e3 + Tc_i n_i on vehicle i."""
    n = [cable.direction(np.asarray(p, float), np.asarray(P, float))[0] for P in (P1, P2)]
    A = np.column_stack(n)
    Tc, *_ = np.linalg.lstsq(A, m * g * _E3, rcond=None)
    if np.linalg.norm(A @ Tc - m * g * _E3) > 1e-9 * m * g or np.any(Tc <= 0.0):
        raise ValueError("the load cannot hang at rest there (its weight is not in the cables' cone)")
    return tuple(Tc.tolist()), [Mi * g * _E3 + Ti * ni for Mi, Ti, ni in zip(M, Tc, n)]


def swing_frequencies(P1, P2, p, M: tuple[float, float], m: float, g: float = 9.81) -> np.ndarray:
    """Angular frequencies (rad/s) of the linearized hanging system with the thrust vectors
    of :func:`equilibrium` held fixed in the world (zero torque keeps R_i: the cables act at
    the centres of mass). A taut cable under tension Tc and of length L is, to first order,
    the transverse stiffness (Tc / L) [[I, -I], [-I, I]] on (P_i, p); on the tangent space of
    the two length constraints, omega^2 are the eigenvalues of (Z^T K Z, Z^T Mass Z). The
    free system's rigid translations give three zeros, which are dropped."""
    p = np.asarray(p, float)
    Ps = [np.asarray(P1, float), np.asarray(P2, float)]
    Tc, _ = equilibrium(P1, P2, p, M, m, g)
    K, C = np.zeros((9, 9)), np.zeros((2, 9))
    I3 = np.eye(3)
    for i, (P, T) in enumerate(zip(Ps, Tc)):
        n, L = cable.direction(p, P)
        blk = slice(3 * i, 3 * i + 3)
        K[blk, blk] += T / L * I3
        K[6:, 6:] += T / L * I3
        K[blk, 6:] -= T / L * I3
        K[6:, blk] -= T / L * I3
        C[i, blk], C[i, 6:] = n, -n
    Mass = np.diag([M[0]] * 3 + [M[1]] * 3 + [m] * 3)
    _, s, Vt = np.linalg.svd(C)
    Z = Vt[2:].T                      # 7-dim tangent space
    Mz = Z.T @ Mass @ Z
    L_ = np.linalg.cholesky(Mz)
    Li = np.linalg.inv(L_)
    w2 = np.linalg.eigvalsh(Li @ Z.T @ K @ Z @ Li.T)
    w2 = np.sort(w2)[3:]
    return np.sqrt(np.maximum(w2, 0.0))


def _unit(P, p) -> tuple:
    d = (P[0] - p[0], P[1] - p[1], P[2] - p[2])
    k = 1.0 / math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return (k * d[0], k * d[1], k * d[2])


class TwoQuadLoadModel:
    """Two quadrotors and one load on two cables; ``step(dt, thrusts, torques)``.

    params: one QuadrotorPlantParams per vehicle (inner_loop "torque"); states: their initial
    states (default: at rest at (-0.5, 0, 1) and (0.5, 0, 1)); load_mass (kg), cable_lengths
    (m); load_position (default: hanging, :func:`hanging_load_position`), load_velocity.
    """

    def __init__(self, params=None, states=None, load_mass: float = 0.3, cable_lengths=(1.0, 1.0),
                 load_position=None, load_velocity=(0.0, 0.0, 0.0), vehicle_names=("uav1", "uav2"),
                 load_name: str = "load", ground_z: float = 0.0, slack_tolerance: float = 1e-9):
        self.params = tuple(params) if params is not None else (QuadrotorPlantParams(),) * 2
        if len(self.params) != 2 or any(p.inner_loop != "torque" for p in self.params):
            raise ValueError("two_quad_load takes two QuadrotorPlantParams with inner_loop 'torque'")
        if states is None:
            states = [QuadrotorState(p=np.array((-0.5, 0.0, 1.0))), QuadrotorState(p=np.array((0.5, 0.0, 1.0)))]
        if len(states) != 2 or len(vehicle_names) != 2 or len(cable_lengths) != 2:
            raise ValueError("two_quad_load needs two states, two vehicle names and two cable lengths")
        self.vehicle_names = tuple(vehicle_names)
        self.load_name = load_name
        if len(set(self.vehicle_names) | {load_name}) != 3:
            raise ValueError(f"body names must differ, got {self.vehicle_names} and {load_name!r}")
        self.m = positive("load_mass", load_mass)
        self.L = tuple(positive(f"cable_lengths[{i}]", x) for i, x in enumerate(cable_lengths))
        self.ground_z = finite_scalar("ground_z", ground_z)
        for s in states:
            if not is_rotation(s.R):
                raise ValueError("initial R is not a rotation matrix")
        self.P = [finite_vector("state.p", s.p).copy() for s in states]
        self.V = [finite_vector("state.v", s.v).copy() for s in states]
        self.R = [s.R.copy() for s in states]
        self.omega = [finite_vector("state.omega", s.omega).copy() for s in states]
        if load_position is None:
            load_position = default_two_load_position(self.P[0], self.P[1], *self.L, self.ground_z)
        self.p = finite_vector("load_position", load_position).copy()
        self.v = finite_vector("load_velocity", load_velocity).copy()
        for i in range(2):
            d = float(np.linalg.norm(self.P[i] - self.p))
            if d > self.L[i] * (1 + 1e-9):
                raise ValueError(f"load_position is {d:.6g} m from vehicle {i + 1}, beyond its cable ({self.L[i]} m)")
        self.slack_tolerance = float(slack_tolerance)
        self.t = 0.0
        self.retensions = 0
        self.last_tensions = (0.0, 0.0)
        self._J = [rot3.from_array(p.inertia) for p in self.params]
        self._Jinv = [rot3.from_array(np.linalg.inv(p.inertia)) for p in self.params]
        self._rest = [False, False]
        self.taut = [float(np.linalg.norm(self.P[i] - self.p)) >= self.L[i] - self.slack_tolerance for i in range(2)]
        self._ground_contact()

    # -- the multi-vehicle backend interface (plant.world) -------------------------
    def step_vehicles(self, dt: float, thrusts, torques) -> None:
        dt = positive("dt", dt)
        T, tau = [], []
        for i, prm in enumerate(self.params):
            T.append(min(max(finite_scalar(f"thrust[{i}]", thrusts[i]), 0.0), prm.thrust_max))
            tau.append(np.clip(finite_vector(f"torque[{i}]", torques[i]), -prm.torque_max, prm.torque_max))
            lift = T[i] * self.R[i][2, 2]
            self._rest[i] = self._rest[i] and lift <= prm.mass * prm.gravity
        self._step(dt, T, tau)
        self.t += dt
        self._ground_contact()

    def vehicle_state(self, i: int) -> RigidBodyState:
        return RigidBodyState(self.P[i].copy(), self.V[i].copy(), self.R[i].copy(), self.omega[i].copy())

    def vehicle_on_ground(self, i: int) -> bool:
        return self._rest[i]

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        poses = {n: (self.P[i].copy(), self.R[i].copy()) for i, n in enumerate(self.vehicle_names)}
        poses[self.load_name] = (self.p.copy(), np.eye(3))
        return poses

    def body_velocities(self) -> dict[str, np.ndarray]:
        vel = {n: self.V[i].copy() for i, n in enumerate(self.vehicle_names)}
        vel[self.load_name] = self.v.copy()
        return vel

    def apply_impulse(self, body: str, impulse) -> None:
        J = finite_vector("impulse", impulse)
        if body == self.load_name:
            self.v = self.v + J / self.m
        elif body in self.vehicle_names:
            i = self.vehicle_names.index(body)
            self.V[i] = self.V[i] + J / self.params[i].mass
            self._rest[i] = False
        else:
            raise ValueError(f"unknown body {body!r}; this backend has {sorted(self.body_poses())}")
        self._project(only_separating=True)

    # -- diagnostics ----------------------------------------------------------------
    def cable_tensions(self, thrusts=(0.0, 0.0)) -> tuple[float, float]:
        """Tensions (N) the cables carry now under these thrusts (0 when slack)."""
        Rt = [rot3.from_array(R) for R in self.R]
        return tuple(self._tensions(self.P, self.V, Rt, self.p, self.v, thrusts, self.taut))

    def energy(self) -> float:
        e = 0.5 * self.m * self.v @ self.v + self.m * self.params[0].gravity * self.p[2]
        for i, prm in enumerate(self.params):
            e += (0.5 * prm.mass * self.V[i] @ self.V[i] + 0.5 * self.omega[i] @ prm.inertia @ self.omega[i]
                  + prm.mass * prm.gravity * self.P[i][2])
        return float(e)

    def momentum(self) -> np.ndarray:
        return self.m * self.v + sum(prm.mass * V for prm, V in zip(self.params, self.V))

    # -- internals ------------------------------------------------------------------
    def _inv_M(self, i: int) -> float:
        return 0.0 if self._rest[i] else 1.0 / self.params[i].mass

    def _tensions(self, P, V, R, p, v, T, active) -> list[float]:
        """Active-set solve of the tension system (module docstring) on plain floats (it runs
        four times per physics step); gravity is common to all ends and cancels."""
        n, rhs, inv = [None, None], [0.0, 0.0], [self._inv_M(0), self._inv_M(1)]
        for i in range(2):
            if active[i]:
                n[i] = _unit(P[i], p)
                c = T[i] / self.params[i].mass
                u = (V[i][0] - v[0], V[i][1] - v[1], V[i][2] - v[2])
                rhs[i] = (c * (n[i][0] * R[i][0][2] + n[i][1] * R[i][1][2] + n[i][2] * R[i][2][2])
                          + (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) / self.L[i])
        im = 1.0 / self.m
        if active[0] and active[1]:
            c12 = im * (n[0][0] * n[1][0] + n[0][1] * n[1][1] + n[0][2] * n[1][2])
            a11, a22 = inv[0] + im, inv[1] + im
            det = a11 * a22 - c12 * c12
            t1, t2 = (a22 * rhs[0] - c12 * rhs[1]) / det, (a11 * rhs[1] - c12 * rhs[0]) / det
            if t1 > 0.0 and t2 > 0.0:
                return [t1, t2]
            active = (t1 > 0.0, t2 > 0.0)    # the one that would push goes slack; solve again
        out = [0.0, 0.0]
        for i in range(2):
            if active[i]:
                out[i] = max(0.0, rhs[i] / (inv[i] + im))
        return out

    def _step(self, dt: float, T, tau) -> None:
        g, m = self.params[0].gravity, self.m
        M = [prm.mass for prm in self.params]
        Rt0 = [rot3.from_array(R) for R in self.R]
        first = self._tensions(self.P, self.V, Rt0, self.p, self.v, T, self.taut)
        active = [self.taut[i] and first[i] > 0.0 and not self._approaching(i) for i in range(2)]
        taus = [tuple(t.tolist()) for t in tau]
        rest = list(self._rest)

        def f(t, x, Rs):
            P, V, w = (x[0:3], x[9:12]), (x[3:6], x[12:15]), (x[6:9], x[15:18])
            p, v = x[18:21], x[21:24]
            Tc = self._tensions(P, V, Rs, p, v, T, active) if any(active) else (0.0, 0.0)
            al = [0.0, 0.0, -g]
            parts, ws = [], []
            for i in range(2):
                n = _unit(P[i], p) if Tc[i] > 0.0 else None
                if n is not None:
                    al = [al[k] + Tc[i] / m * n[k] for k in range(3)]
                if rest[i]:                       # resting: the ground holds it still
                    parts += [0.0] * 9
                    ws.append((0.0, 0.0, 0.0))
                    continue
                c = T[i] / M[i]
                aq = [c * Rs[i][0][2], c * Rs[i][1][2], c * Rs[i][2][2] - g]
                if n is not None:
                    aq = [aq[k] - Tc[i] / M[i] * n[k] for k in range(3)]
                parts += [*V[i], *aq, *euler_omega_dot(self._J[i], self._Jinv[i], taus[i], w[i])]
                ws.append(w[i])
            return (*parts, *v, *al), tuple(ws)

        x0 = [c for i in range(2) for c in (*self.P[i].tolist(), *self.V[i].tolist(), *self.omega[i].tolist())]
        x1, Rs1 = rkmk4_step_floats_n(f, self.t, (*x0, *self.p.tolist(), *self.v.tolist()), tuple(Rt0), dt)
        for i in range(2):
            b = 9 * i
            self.P[i], self.V[i], self.omega[i] = (np.array(x1[b:b + 3]), np.array(x1[b + 3:b + 6]),
                                                   np.array(x1[b + 6:b + 9]))
            self.R[i] = np.array(Rs1[i])
        self.p, self.v = np.array(x1[18:21]), np.array(x1[21:24])
        self.last_tensions = tuple(first[i] if active[i] else 0.0 for i in range(2))
        for i in range(2):
            if not active[i] and float(np.linalg.norm(self.P[i] - self.p)) > self.L[i]:
                self.retensions += 1
        self._project(only_separating=False, active=active)

    def _approaching(self, i: int) -> bool:
        """The ends of cable i move toward each other: it goes slack, whatever the tension the
        taut constraint would need (a cable cannot push)."""
        n, _ = cable.direction(self.p, self.P[i])
        return float(n @ (self.V[i] - self.v)) < -1e-12

    def _project(self, only_separating: bool, active=None) -> None:
        """Cables back on their lengths, in turns (each projection keeps momentum)."""
        for _ in range(50):
            worst = 0.0
            for i in range(2):
                n, d = cable.direction(self.p, self.P[i])
                over = d > self.L[i]
                held = (active[i] if active is not None else self.taut[i]) or over
                if only_separating:
                    held = held and float(n @ (self.V[i] - self.v)) > 0.0
                if not held:
                    continue
                self.p, self.v, self.P[i], self.V[i] = cable.project(
                    self._inv_M(i), 1.0 / self.m, self.L[i], self.p, self.v, self.P[i], self.V[i])
                worst = max(worst, abs(d - self.L[i]))
            if worst < 1e-12 or only_separating:
                break
        for i in range(2):
            self.taut[i] = float(np.linalg.norm(self.P[i] - self.p)) >= self.L[i] - self.slack_tolerance

    def _ground_contact(self) -> None:
        for i, prm in enumerate(self.params):
            if self.P[i][2] <= self.ground_z:      # touch-down: inelastic, settles level
                self._rest[i] = True
                self.P[i][2] = self.ground_z
                self.V[i] = np.zeros(3)
                self.omega[i] = np.zeros(3)
                self.R[i] = rot_z(heading(self.R[i]))
        if self.p[2] <= self.ground_z:
            self.p[2] = self.ground_z
            self.v = np.zeros(3)
            for i in range(2):
                if float(np.linalg.norm(self.P[i] - self.p)) < self.L[i] - self.slack_tolerance:
                    self.taut[i] = False
