"""Quadrotor rigid body (thesis (2.3.6)) with actuator limits and an optional rate loop.

    p' = v,  v' = (T/m) R e3 - g e3 + a_drag + F_ext/m,  R' = R S(omega),
    omega' = J^-1 (tau - S(omega) J omega)            (inner_loop = "torque")
    omega' = (sat(omega_cmd) - omega) / tau_rate        (inner_loop = "rate": an autopilot
                                                          rate loop as a first-order lag)

a_drag is the rotor drag of tps_sim_bridge.plant.aero (``rotor_drag``, 1/s at hover
thrust; zero by default), in still air. World ENU, body FLU, SI units. Integrated with RKMK4 on SO(3) (``so3_integrator``, on
plain floats: this steps at 1200 Hz in the SIL plant); inputs are held constant over a step
(zero-order hold).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control import rot3
from tps_control.errors import finite_scalar, finite_vector, non_negative_vector, positive
from tps_control.geometry import is_rotation
from tps_control.quadrotor import IRIS_INERTIA, IRIS_MASS

from tps_sim_bridge.plant.aero import rotor_drag_accel
from tps_sim_bridge.plant.so3_integrator import euler_omega_dot, rkmk4_step_floats

INNER_LOOPS = ("torque", "rate")


@dataclass(frozen=True)
class QuadrotorPlantParams:
    """Vehicle parameters and limits. thrust_max (N); torque_max (N m, per axis);
    rate_max (rad/s, per axis, rate loop only); rate_time_constant (s); F_ext (N, world);
    rotor_drag (d_x, d_y, d_z) (1/s, plant.aero)."""

    mass: float = IRIS_MASS
    inertia: np.ndarray = field(default_factory=lambda: IRIS_INERTIA.copy())
    gravity: float = 9.81
    thrust_max: float = 2.0 * IRIS_MASS * 9.81
    torque_max: np.ndarray = field(default_factory=lambda: np.array((2.0, 2.0, 0.5)))
    inner_loop: str = "torque"
    rate_time_constant: float = 0.05
    rate_max: np.ndarray = field(default_factory=lambda: np.array((6.0, 6.0, 3.0)))
    F_ext: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotor_drag: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("mass", "gravity", "thrust_max", "rate_time_constant"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        J = np.asarray(self.inertia, dtype=float)
        J = np.diag(J) if J.shape == (3,) else J
        if J.shape != (3, 3) or not np.allclose(J, J.T) or np.min(np.linalg.eigvalsh(J)) <= 0:
            raise ValueError(f"inertia must be symmetric positive definite, got {self.inertia!r}")
        object.__setattr__(self, "inertia", J)
        for name in ("torque_max", "rate_max"):
            lim = finite_vector(name, np.broadcast_to(np.asarray(getattr(self, name), float), (3,)))
            if np.any(lim <= 0):
                raise ValueError(f"{name} must be positive, got {lim}")
            object.__setattr__(self, name, lim)
        object.__setattr__(self, "F_ext", finite_vector("F_ext", self.F_ext))
        object.__setattr__(self, "rotor_drag", non_negative_vector("rotor_drag (1/s)", self.rotor_drag))
        if self.inner_loop not in INNER_LOOPS:
            raise ValueError(f"inner_loop must be one of {INNER_LOOPS}, got {self.inner_loop!r}")


@dataclass
class QuadrotorState:
    """p, v (world, m, m/s), R (body-to-world), omega (body, rad/s)."""

    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def copy(self) -> "QuadrotorState":
        return QuadrotorState(self.p.copy(), self.v.copy(), self.R.copy(), self.omega.copy())


class QuadrotorPlant:
    """The quadrotor of (2.3.6); ``step`` advances by dt with inputs held."""

    def __init__(self, params: QuadrotorPlantParams | None = None,
                 state: QuadrotorState | None = None, t: float = 0.0):
        self.params = params if params is not None else QuadrotorPlantParams()
        self.state = state.copy() if state is not None else QuadrotorState()
        if not is_rotation(self.state.R):
            raise ValueError("initial R is not a rotation matrix")
        self.t = float(t)
        self._Jinv = np.linalg.inv(self.params.inertia)
        self._J, self._Jinv_t = rot3.from_array(self.params.inertia), rot3.from_array(self._Jinv)
        prm = self.params
        self._lim = tuple((prm.torque_max if prm.inner_loop == "torque" else prm.rate_max).tolist())

    def saturate(self, thrust: float, command: np.ndarray) -> tuple[float, np.ndarray]:
        """Clip thrust to [0, thrust_max] and torque (or rate demand) to its box."""
        prm = self.params
        lim = prm.torque_max if prm.inner_loop == "torque" else prm.rate_max
        return min(max(float(thrust), 0.0), prm.thrust_max), np.clip(command, -lim, lim)

    def step(self, dt: float, thrust: float, command) -> None:
        """Advance by dt (s). ``command`` is the body torque (N m) for inner_loop="torque",
        the body-rate demand (rad/s) for inner_loop="rate". Both are saturated first."""
        prm = self.params
        T = min(max(finite_scalar("thrust", thrust), 0.0), prm.thrust_max)
        lim = self._lim
        u = command.tolist() if hasattr(command, "tolist") else [float(x) for x in command]
        if len(u) != 3 or not math.isfinite(sum(u)):
            finite_vector("command", command)          # raises, naming the bad value
        ux, uy, uz = (min(max(x, -m), m) for x, m in zip(u, lim))
        c, g = T / prm.mass, prm.gravity
        ax, ay, az = (prm.F_ext / prm.mass).tolist()
        J, Jinv = self._J, self._Jinv_t
        if prm.inner_loop == "torque":
            tau = (ux, uy, uz)

            def omega_dot(w):
                return euler_omega_dot(J, Jinv, tau, w)
        else:
            k = 1.0 / prm.rate_time_constant

            def omega_dot(w):
                return (k * (ux - w[0]), k * (uy - w[1]), k * (uz - w[2]))

        drag, s_T = prm.rotor_drag, T / (prm.mass * g)

        def f(t, x, R):   # plain floats: x = (p, v, omega), R a rot3 matrix (body z = column 2)
            w = x[6:9]
            dx, dy, dz = rotor_drag_accel(R, x[3:6], s_T, drag) if any(drag) else (0.0, 0.0, 0.0)
            return (*x[3:6], c * R[0][2] + ax + dx, c * R[1][2] + ay + dy, c * R[2][2] - g + az + dz,
                    *omega_dot(w)), w

        s = self.state
        x1, R1 = rkmk4_step_floats(f, self.t, (*s.p.tolist(), *s.v.tolist(), *s.omega.tolist()),
                                   rot3.from_array(s.R), float(dt))
        self.state = QuadrotorState(np.array(x1[0:3]), np.array(x1[3:6]), np.array(R1), np.array(x1[6:9]))
        self.t += float(dt)

    def advance(self, duration: float, thrust: float, command, max_step: float = 1e-3) -> None:
        """Hold the inputs for ``duration`` s, in equal RKMK4 steps no longer than max_step."""
        n = max(1, math.ceil(duration / max_step - 1e-9))
        for _ in range(n):
            self.step(duration / n, thrust, command)

    def energy(self) -> float:
        """Kinetic plus potential energy (J), for conservation checks."""
        s, prm = self.state, self.params
        return float(
            0.5 * prm.mass * s.v @ s.v + 0.5 * s.omega @ prm.inertia @ s.omega + prm.mass * prm.gravity * s.p[2]
        )
