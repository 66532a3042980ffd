"""Model backend ("model", "slung_load"): rigid-body quadrotor + point-mass load on a cable.

The vehicle is the rigid body of (2.3.6) (p, v, R, omega; collective thrust T along body z
and body torque tau, FLU), the load a point mass m on a massless cable of length L attached
at the vehicle's centre of mass, so the cable acts on the vehicle's translation only:

    taut:   M P'' = T R e3 - M g e3 - T_c n,    m p'' = T_c n - m g e3,
            T_c = mu [n^T (T R e3)/M + |V - v|^2 / L]          (``cable.tension``)
    slack:  T_c = 0 (both ends fly freely)
    J omega' = tau - omega x J omega,    R' = R S(omega)

(thesis notation: P, V vehicle; p, v load; n = (P - p)/|P - p|). The branch is chosen at
the start of a step (taut while |P - p| >= L - tol, the ends are not approaching -- a
cable cannot push -- and T_c > 0), the step is RKMK4
(``so3_integrator``) with the inputs held, and afterwards a taut cable is projected back
onto |P - p| = L, (P - p)^T (V - v) = 0 (mass-weighted: centre of mass and momentum kept);
a slack cable that overshot its length re-tensions inelastically by the same projection.

Ground at z = ground_z, simply: the vehicle rests on it (level, at rest) while its lift
cannot carry its own weight, as in ``backends.QuadrotorModel``; the load stops on it
(z = ground_z, velocity zeroed: inelastic with friction), which leaves the cable slack or
at its length. While the vehicle rests, it is immovable for the cable (inverse mass 0).
Bodies: {vehicle_name: (P, R), load_name (default "load"): (p, I)}.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control import rot3
from tps_control.errors import finite_scalar, finite_vector, positive

from tps_sim_bridge.plant import cable
from tps_sim_bridge.plant.backends import VehicleWithPointMass
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.so3_integrator import euler_omega_dot, rkmk4_step_floats

_E3 = np.array((0.0, 0.0, 1.0))
LOAD = "load"


def default_load_position(P: np.ndarray, L: float, ground_z: float) -> np.ndarray:
    """Hanging L below the vehicle if it is that high; otherwise on the ground, 0.5 L behind
    it (world -x) when that is within the cable's reach, else right below it."""
    h = float(P[2]) - ground_z
    if h >= L:
        return P - L * _E3
    if h * h + 0.25 * L * L <= L * L:
        return np.array((P[0] - 0.5 * L, P[1], ground_z))
    return np.array((P[0], P[1], ground_z))


class QuadrotorLoadModel(VehicleWithPointMass):
    """Rigid-body quadrotor with a slung point-mass load; the PhysicsBackend interface.

    params: vehicle (mass, inertia, thrust_max, torque_max; inner_loop must be "torque");
    load_mass (kg), cable_length (m); state: the vehicle's initial state (default: resting
    at the origin on the ground); load_position/load_velocity: the load's (default:
    ``default_load_position``).
    """

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 load_mass: float = 0.144, cable_length: float = 0.5, load_position=None,
                 load_velocity=(0.0, 0.0, 0.0), vehicle_name: str = "uav1", ground_z: float = 0.0,
                 slack_tolerance: float = 1e-9, load_name: str = LOAD):
        self._init_vehicle(params, state, ground_z, "QuadrotorLoadModel")
        self.m = positive("load_mass", load_mass)
        self.L = positive("cable_length", cable_length)
        if load_position is None:
            load_position = default_load_position(self.P, self.L, self.ground_z)
        self.p = finite_vector("load_position", load_position)
        self.v = finite_vector("load_velocity", load_velocity)
        length = float(np.linalg.norm(self.P - self.p))
        if length > self.L * (1 + 1e-9):
            raise ValueError(f"load_position is {length:.6g} m from the vehicle, beyond cable_length {self.L}")
        if self.p[2] < self.ground_z or self.P[2] < self.ground_z:
            raise ValueError(f"vehicle and load must start at or above ground_z = {self.ground_z}")
        self.vehicle_name, self.load_name = vehicle_name, load_name
        self.slack_tolerance = float(slack_tolerance)
        self.t = 0.0
        self.retensions = 0
        self.last_tension = 0.0
        self._Jinv = np.linalg.inv(self.params.inertia)
        self._J, self._Jinv_t = rot3.from_array(self.params.inertia), rot3.from_array(self._Jinv)
        self.taut = length >= self.L - self.slack_tolerance
        self._ground_contact()

    # -- PhysicsBackend -------------------------------------------------------------
    def step(self, dt: float, thrust: float, torque) -> None:
        prm = self.params
        dt, T, tau = self._inputs(dt, thrust, torque)
        if self._on_ground and T * self.R[2, 2] <= prm.mass * prm.gravity:
            self._step_load_only(dt)  # the vehicle rests: the ground carries its weight
        else:
            self._on_ground = False
            self._step_coupled(dt, T, tau)
        self.t += dt
        self._ground_contact()

    def apply_impulse(self, body: str, impulse) -> None:
        self._impulse(body, impulse)
        if self.taut and self._separating():  # the taut cable transmits the radial part at once
            self._project()

    # -- diagnostics ----------------------------------------------------------------
    def cable_tension(self, thrust: float = 0.0) -> float:
        """Tension (N) the taut cable carries now under this thrust; 0 when slack."""
        if not self.taut:
            return 0.0
        return max(0.0, self._tension(self.P, self.V, self.R, self.p, self.v, thrust))

    def energy(self) -> float:
        """Kinetic + potential energy (J) of vehicle and load."""
        prm = self.params
        return float(0.5 * prm.mass * self.V @ self.V + 0.5 * self.omega @ prm.inertia @ self.omega
                     + 0.5 * self.m * self.v @ self.v + prm.gravity * (prm.mass * self.P[2] + self.m * self.p[2]))

    def momentum(self) -> np.ndarray:
        return self.params.mass * self.V + self.m * self.v

    # -- internals ------------------------------------------------------------------
    def _inv_M(self) -> float:
        return 0.0 if self._on_ground else 1.0 / self.params.mass

    def _tension(self, P, V, R, p, v, T) -> float:
        c = T / self.params.mass  # gravity is common to both ends: it cancels
        a_q = (c * R[0][2], c * R[1][2], c * R[2][2])
        return cable.tension(self._inv_M(), 1.0 / self.m, self.L, p, v, P, V, a_q, (0.0, 0.0, 0.0))

    def _step_coupled(self, dt: float, T: float, tau: np.ndarray) -> None:
        """One RKMK4 step of vehicle + load on plain floats (so3_integrator): this runs at the
        SIL plant's physics rate."""
        prm = self.params
        M, m, g = prm.mass, self.m, prm.gravity
        J, Jinv = self._J, self._Jinv_t
        tau_t = tuple(tau.tolist())
        taut = (self.taut and not self._approaching()
                and self._tension(self.P, self.V, self.R, self.p, self.v, T) > 0.0)
        tensions = []

        def f(t, x, R):
            P, V, w, p, v = x[0:3], x[3:6], x[6:9], x[9:12], x[12:15]
            c = T / M
            aq = [c * R[0][2], c * R[1][2], c * R[2][2] - g]
            al = [0.0, 0.0, -g]
            if taut:
                Tc = self._tension(P, V, R, p, v, T)
                tensions.append(Tc)
                dx, dy, dz = P[0] - p[0], P[1] - p[1], P[2] - p[2]
                k = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
                n = (k * dx, k * dy, k * dz)               # load -> vehicle
                for i in range(3):
                    aq[i] -= Tc / M * n[i]
                    al[i] += Tc / m * n[i]
            return (*V, *aq, *euler_omega_dot(J, Jinv, tau_t, w), *v, *al), w

        x0 = (*self.P.tolist(), *self.V.tolist(), *self.omega.tolist(), *self.p.tolist(), *self.v.tolist())
        x1, R1 = rkmk4_step_floats(f, self.t, x0, rot3.from_array(self.R), dt)
        self.R = np.array(R1)
        self.P, self.V, self.omega, self.p, self.v = (np.array(x1[i:i + 3]) for i in range(0, 15, 3))
        self.last_tension = tensions[0] if tensions else 0.0
        self._after_step(taut)

    def _step_load_only(self, dt: float) -> None:
        """The vehicle rests: the load flies freely (exact for a particle) and, if that
        stretches the cable, is projected back with the vehicle immovable (inverse mass 0)."""
        g = self.params.gravity
        self.p = self.p + dt * self.v - 0.5 * g * dt * dt * _E3
        self.v = self.v - g * dt * _E3
        self.last_tension = 0.0
        length = float(np.linalg.norm(self.P - self.p))
        if length > self.L:
            self._project()
            self.retensions += 0 if self.taut else 1
        self.taut = length >= self.L - self.slack_tolerance

    def _after_step(self, taut: bool) -> None:
        length = float(np.linalg.norm(self.P - self.p))
        if taut:
            self._project()
        elif length > self.L:  # a slack cable snaps taut: inelastic re-tension
            self._project()
            self.retensions += 1
        self.taut = taut or length >= self.L - self.slack_tolerance

    def _approaching(self) -> bool:
        """The ends move toward each other (e.g. after a push): the cable goes slack."""
        n, _ = cable.direction(self.p, self.P)
        return float(n @ (self.V - self.v)) < -1e-12

    def _separating(self) -> bool:
        n, _ = cable.direction(self.p, self.P)
        return float(n @ (self.V - self.v)) > 0.0

    def _ground_contact(self) -> None:
        self._vehicle_touchdown()
        if self.p[2] <= self.ground_z:  # the load stops on the ground
            self.p[2] = self.ground_z
            self.v = np.zeros(3)
            if self.taut and float(np.linalg.norm(self.P - self.p)) < self.L - self.slack_tolerance:
                self.taut = False
