"""Model backend ("model", "manipulator"): rigid-body quadrotor + a rigid manipulator on a ball
joint at its centre of mass (thesis 2.6), the end mass switchable (grasp / release).

The vehicle is the rigid body of (2.3.6) (P, V, R, omega; collective thrust T along body z,
body torque tau, FLU); the manipulator a massless rigid bar of length L from the vehicle's
centre of mass to a point mass m at p (the thesis's load, Fig 2.18); n = (P - p)/|P - p|.
The manipulator torque tau_j (world, N m) turns the bar. A massless bar with a point mass at
its end carries no torque about its own axis, so only the part across the bar acts:
tau_perp = Pi(n) tau_j (the part along n is dropped -- it would spin nothing). The bar's
force on the end mass is then T_c n + S(n) tau_perp / L, and minus that on the vehicle:

    M P'' = T R e3 - M g e3 - T_c n - S(n) tau_perp / L
    m p'' = T_c n + S(n) tau_perp / L - m g e3                                   (2.6.8)-(2.6.9)
    J omega' = tau - k R^T tau_perp - omega x J omega,    R' = R S(omega)
    T_c = M m/(M+m) [n^T T R e3 / M + |V - v|^2 / L]                              (2.6.11)

-- the translational part is the thesis model (2.6.7)-(2.6.11) with U + b = T and r = R e3;
what the thesis leaves out is the vehicle's rotation (an input there), here the rigid body
under the autopilot's torque. Where the torque comes from decides k (``reaction``):
"vehicle" (k = 1, a motor in the joint: the vehicle takes -tau_perp, and the pair's angular
momentum about its centre of mass is kept) or "none" (k = 0, an actuator riding the bar --
its own rotor or reaction wheel -- and a passive ball joint: the vehicle feels the bar only
through the joint force, the thesis's assumption that the quadrotor's rotation is not
disturbed; the pair's angular momentum then changes by the integral of tau_perp). The tension
is ``cable.tension`` of a bar that also pushes (T_c < 0: compression), so the bar never goes
slack. Step: RKMK4 (``so3_integrator``) with the inputs held (tau_j in the world frame,
Pi(n) at every stage), then the bar is projected back onto |P - p| = L,
(P - p)^T (V - v) = 0 (``cable.project``: mass-weighted, centre of mass and momentum kept).

Ground at z = ground_z, as in ``backends.QuadrotorModel``: the vehicle rests on it (level,
immovable: inverse mass 0 for the bar) until the free coupled motion would lift it. The
vehicle stands on a landing gear taller than the bar (MuJoCo: its feet ``gear_height`` >
L below the centre of mass, ``mujoco_models``), so the end mass swings between the legs and
never reaches the floor: there is no end-mass contact. A resting vehicle holds the joint
fixed; the end mass then swings about it.

Inputs besides thrust and torque, held until changed: :meth:`set_joint_torque` (world N m,
its norm clipped to ``joint_torque_max``), and :meth:`set_load_mass` -- a grasp (the mass
grows: the object, at rest, joins the end mass inelastically: the end's momentum is kept and
the bar passes the radial part of the impulse to the vehicle) or a release (it shrinks: the
end keeps its velocity). Bodies: {vehicle_name: (P, R), load_name (default "load"): (p, I)}.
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
JOINT_TORQUE_MAX = 5.0       # N m, default limit of the joint motor
REACTIONS = ("vehicle", "none")  # who takes -tau_perp: the vehicle (motor in the joint) or nobody


def initial_end_position(P, L: float, direction=(0.0, 0.0, 1.0)) -> np.ndarray:
    """The end mass at P - L n for the unit direction n (load -> vehicle; default: hanging)."""
    n = finite_vector("manipulator direction", direction)
    k = float(np.linalg.norm(n))
    if not k > 1e-9:
        raise ValueError(f"manipulator direction must be non-zero, got {n.tolist()}")
    return np.asarray(P, float) - positive("manipulator length", L) * n / k


def perpendicular(tau, n) -> tuple:
    """Pi(n) tau on 3-sequences: the part of a joint torque a point mass on a bar along n feels."""
    d = tau[0] * n[0] + tau[1] * n[1] + tau[2] * n[2]
    return (tau[0] - d * n[0], tau[1] - d * n[1], tau[2] - d * n[2])


def clip_norm(tau, limit: float) -> np.ndarray:
    """tau scaled down to norm ``limit`` when longer (a world-frame torque: its norm is the
    frame-independent size)."""
    tau = finite_vector("joint torque", tau)
    k = float(np.linalg.norm(tau))
    return tau * (limit / k) if k > limit else tau


def grasp_velocity(v: np.ndarray, m_old: float, m_new: float) -> np.ndarray:
    """The end mass's velocity after its mass changes (the bar's response comes after): a
    grasp (m_new > m_old) joins an object at rest (momentum m_old v kept), a release leaves v."""
    return v * (m_old / m_new) if m_new > m_old else v.copy()


class QuadrotorManipulatorModel(VehicleWithPointMass):
    """Rigid-body quadrotor with a rigid manipulator on a ball joint; the PhysicsBackend
    interface, plus :meth:`set_joint_torque` and :meth:`set_load_mass`.

    params: vehicle (mass, inertia, thrust_max, torque_max; inner_loop must be "torque");
    load_mass (kg), length (m); direction: the bar's initial unit vector n (end -> vehicle;
    default (0, 0, 1): hanging straight down), or load_position (the end mass's start, at L
    from the vehicle); load_velocity: the end's initial velocity (its radial part relative to
    the vehicle is removed); joint_torque_max (N m); reaction: "vehicle" or "none" (module
    docstring).
    """

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 load_mass: float = 0.35, length: float = 0.35, direction=(0.0, 0.0, 1.0), load_position=None,
                 load_velocity=(0.0, 0.0, 0.0), vehicle_name: str = "uav1", ground_z: float = 0.0,
                 load_name: str = LOAD, joint_torque_max: float = JOINT_TORQUE_MAX, reaction: str = "vehicle"):
        self._init_vehicle(params, state, ground_z, "QuadrotorManipulatorModel")
        self.m = positive("load_mass", load_mass)
        self.L = positive("length", length)
        self.joint_torque_max = positive("joint_torque_max", joint_torque_max)
        if reaction not in REACTIONS:
            raise ValueError(f"reaction must be one of {REACTIONS}, got {reaction!r}")
        self.reaction = reaction
        if self.P[2] < self.ground_z:
            raise ValueError(f"the vehicle must start at or above ground_z = {self.ground_z}")
        if load_position is None:
            load_position = initial_end_position(self.P, self.L, direction)
        self.p = finite_vector("load_position", load_position)
        self.v = finite_vector("load_velocity", load_velocity)
        length = float(np.linalg.norm(self.P - self.p))
        if abs(length - self.L) > 1e-6 * self.L:
            raise ValueError(f"load_position is {length:.6g} m from the vehicle: the manipulator is {self.L} m")
        n = (self.P - self.p) / length
        self.v = self.v - float((self.v - self.V) @ n) * n     # the bar: no radial relative velocity
        self.vehicle_name, self.load_name = vehicle_name, load_name
        self.t = 0.0
        self.joint_torque = np.zeros(3)
        self.last_tension = 0.0
        self._J, self._Jinv = rot3.from_array(self.params.inertia), rot3.from_array(np.linalg.inv(self.params.inertia))
        self._ground_contact()
        self._project()

    # -- PhysicsBackend -------------------------------------------------------------
    def step(self, dt: float, thrust: float, torque) -> None:
        dt, T, tau = self._inputs(dt, thrust, torque)
        if self._on_ground and not self._lifts(T):
            self._step(dt, T, tau, resting=True)   # the ground holds the vehicle (and the joint)
        else:
            self._on_ground = False
            self._step(dt, T, tau, resting=False)
        self.t += dt
        self._ground_contact()

    def apply_impulse(self, body: str, impulse) -> None:
        """A linear impulse (N s, world) on a body; the bar passes its radial part on at once."""
        self._impulse(body, impulse)
        self._project()

    # -- the manipulator's inputs ----------------------------------------------------
    def set_joint_torque(self, torque) -> None:
        """The joint torque on the bar (N m, world), held until changed; norm clipped to
        joint_torque_max."""
        self.joint_torque = clip_norm(torque, self.joint_torque_max)

    def set_load_mass(self, mass: float) -> None:
        """A grasp (heavier: the object at rest joins the end mass) or a release (lighter)."""
        m = positive("load_mass", mass)
        self.v = grasp_velocity(self.v, self.m, m)
        self.m = m
        self._project()

    # -- diagnostics ----------------------------------------------------------------
    def load_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) of the end mass, world."""
        return self.p.copy(), self.v.copy()

    def direction(self) -> np.ndarray:
        """n = (P - p)/|P - p|."""
        return cable.direction(self.p, self.P)[0]

    def tension(self, thrust: float = 0.0) -> float:
        """T_c (N) the bar carries now under this thrust (> 0 pulls, < 0 pushes)."""
        return self._tension(self.P, self.V, self.R, self.p, self.v, thrust)

    def energy(self) -> float:
        """Kinetic + potential energy (J) of vehicle and end mass."""
        prm = self.params
        return float(0.5 * prm.mass * self.V @ self.V + 0.5 * self.omega @ prm.inertia @ self.omega
                     + 0.5 * self.m * self.v @ self.v + prm.gravity * (prm.mass * self.P[2] + self.m * self.p[2]))

    def momentum(self) -> np.ndarray:
        return self.params.mass * self.V + self.m * self.v

    def center_of_mass(self) -> tuple[np.ndarray, np.ndarray]:
        M, m = self.params.mass, self.m
        return (M * self.P + m * self.p) / (M + m), (M * self.V + m * self.v) / (M + m)

    def angular_momentum(self) -> np.ndarray:
        """About the pair's centre of mass, world (N m s): the vehicle's spin R J omega and the
        two masses' orbit (kept under a joint torque with reaction "vehicle")."""
        c, w = self.center_of_mass()
        M, m = self.params.mass, self.m
        return (self.R @ self.params.inertia @ self.omega + M * np.cross(self.P - c, self.V - w)
                + m * np.cross(self.p - c, self.v - w))

    # -- internals ------------------------------------------------------------------
    def _inv_M(self) -> float:
        return 0.0 if self._on_ground else 1.0 / self.params.mass

    def _tension(self, P, V, R, p, v, T, inv_M=None) -> float:
        inv_M = self._inv_M() if inv_M is None else inv_M
        c = T * inv_M                                # gravity is common to both ends: it cancels
        return cable.tension(inv_M, 1.0 / self.m, self.L, p, v, P, V,
                             (c * R[0][2], c * R[1][2], c * R[2][2]), (0.0, 0.0, 0.0))

    def _lifts(self, T: float) -> bool:
        """Whether the resting vehicle would accelerate upward in the free coupled motion."""
        M, g = self.params.mass, self.params.gravity
        Tc = self._tension(self.P, self.V, self.R, self.p, self.v, T, inv_M=1.0 / M)
        n = self.direction()
        tp = perpendicular(self.joint_torque, n)
        side_z = (n[0] * tp[1] - n[1] * tp[0]) / self.L
        return T * self.R[2, 2] - Tc * n[2] - side_z > M * g

    def _step(self, dt: float, T: float, tau: np.ndarray, resting: bool) -> None:
        """One RKMK4 step of vehicle + end mass on plain floats (so3_integrator): this runs at
        the SIL plant's physics rate. Resting: the vehicle does not move (the ground holds it)."""
        prm = self.params
        M, m, L, g = prm.mass, self.m, self.L, prm.gravity
        J, Jinv = self._J, self._Jinv
        tau_b = tuple(tau.tolist())
        tj = tuple(self.joint_torque.tolist())
        inv_M = 0.0 if resting else 1.0 / M
        k_r = 1.0 if self.reaction == "vehicle" else 0.0
        tensions = []

        def f(t, x, R):
            P, V, w, p, v = x[0:3], x[3:6], x[6:9], x[9:12], x[12:15]
            dx, dy, dz = P[0] - p[0], P[1] - p[1], P[2] - p[2]
            k = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
            n = (k * dx, k * dy, k * dz)                          # end -> vehicle
            tp = perpendicular(tj, n)
            side = ((n[1] * tp[2] - n[2] * tp[1]) / L, (n[2] * tp[0] - n[0] * tp[2]) / L,
                    (n[0] * tp[1] - n[1] * tp[0]) / L)            # S(n) tau_perp / L: on the end mass
            c = T * inv_M
            Tc = cable.tension(inv_M, 1.0 / m, L, p, v, P, V, (c * R[0][2], c * R[1][2], c * R[2][2]),
                               (0.0, 0.0, 0.0))
            tensions.append(Tc)
            al = [(Tc * n[i] + side[i]) / m for i in range(3)]
            al[2] -= g
            if resting:
                aq, wd = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
            else:
                aq = [c * R[i][2] - (Tc * n[i] + side[i]) * inv_M for i in range(3)]
                aq[2] -= g
                r = rot3.apply_t(R, tp)                           # the reaction, body frame
                wd = euler_omega_dot(J, Jinv, (tau_b[0] - k_r * r[0], tau_b[1] - k_r * r[1],
                                               tau_b[2] - k_r * r[2]), w)
            return (*V, *aq, *wd, *v, *al), w

        x0 = (*self.P.tolist(), *self.V.tolist(), *self.omega.tolist(), *self.p.tolist(), *self.v.tolist())
        x1, R1 = rkmk4_step_floats(f, self.t, x0, rot3.from_array(self.R), dt)
        self.P, self.V, self.omega, self.p, self.v = (np.array(x1[i:i + 3]) for i in range(0, 15, 3))
        if resting:
            self.omega = np.zeros(3)
        else:
            self.R = np.array(R1)
        self.last_tension = tensions[0]
        self._project()

    def _ground_contact(self) -> None:
        if self._vehicle_touchdown():
            self._project()
