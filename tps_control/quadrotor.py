"""Quadrotor position and yaw tracking through the TPS law, thesis Section 2.3.

State z = (p, v, R, omega): ENU world position and velocity, R body-to-world (FLU
body), omega body angular velocity (rad/s). Model (2.3.6):
p' = v, v' = (T/m) R e3 - g e3, R' = R S(omega), J omega' = tau - S(omega) J omega.

Transformation (2.3.11)-(2.3.12) to the TPS state x = (e, v - p_star', r, varpi) with
r = R e3 and varpi = Pi(r) R omega (world frame), and input map (2.3.13)-(2.3.15):
T = m a and tau = S(omega) J omega + J e3 tau_3 + J (R^T alpha - S(e3) omega e3^T omega),
for which x' is the TPS field (2.3.20) with g(t) = g e3 + p_star''(t).

The free input tau_3 acts on the rotation about r only (omega_3' = tau_3 + r^T alpha);
the thesis leaves it free. Here it tracks a yaw reference psi_star: the heading error
e_psi is the angle about r from the body x axis to the projection of
(cos psi_star, sin psi_star, 0) onto the plane normal to r, and

    omega_3,ref = psi_star' r_z + k_yaw e_psi        (rate level: the commanded yaw rate)
    tau_3 = psi_star'' r_z + k_yaw_rate (omega_3,ref - omega_3) - r^T alpha   (torque level)

a first-order yaw loop with feed-forward (not part of the thesis; gains documented).

Rotor drag (Faessler, Franchi and Scaramuzza, RA-L 2018): the model gains the linear drag
-R D R^T v, D = diag(d_x, d_y, d_z) per unit mass (1/s, body axes). With d_h = (d_x + d_y)/2,
R D R^T v = d_h v + (d_z - d_h)(r^T v) r (exact when d_x = d_y), so

    e_v' = (T - (d_z - d_h) r^T v) r - g_D(t) - d_h e_v,   g_D(t) = g e3 + p_star'' + d_h p_star',

and the law flies g_D with its exact derivatives g_D' = p_star''' + d_h p_star'',
g_D'' = p_star'''' + d_h p_star''' (``reference_gravity``); the thrust adds
m (d_z - d_h) r^T v (measured r, v). What is left, -d_h e_v, is a damping of the error
velocity (zero on the reference); an anisotropy d_x != d_y is left to the feedback and the
force estimator. D = 0 is the law of (2.3.20) unchanged.

A force-disturbance estimator (tps_control.disturbance.ForceDisturbanceEstimator) replaces
g_D by g_D - b_hat/m (and g_D' by g_D' - b_hat'/m): the TPS then sees only (b - b_hat)/m.

Two output levels share one evaluation: torque level (thrust + body torque, the full
backstepping law) and rate level (thrust + body rates R^T Pi(r) omega_cl + e3 omega_3,ref
for autopilots that close the rate loop; the rate-level vehicle then only needs
Pi(r) R omega -> Pi(r) omega_cl, which its own rate loop achieves).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.disturbance import ForceDisturbanceEstimator
from tps_control.errors import ControllerInputError, finite_scalar, finite_vector, non_negative_vector, positive
from tps_control.geometry import is_rotation
from tps_control.vec3 import cross, dot, lin
from tps_control.tps import TPSController, TPSOutput
from tps_control.trajectories import Trajectory

_E3 = np.array((0.0, 0.0, 1.0))
_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

# IRIS+ figures: mass of the thesis (2.4.6), inertia of the RotorS "iris" model (kg m^2).
IRIS_MASS = 1.442
IRIS_INERTIA = np.diag((0.0347563, 0.0458929, 0.0977))


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters: mass (kg), inertia (kg m^2, body FLU), rotor_drag (d_x, d_y, d_z):
    linear drag per unit mass in body axes (1/s; the drag acceleration is -R diag(d) R^T v),
    gravity (m/s^2)."""

    mass: float = IRIS_MASS
    inertia: np.ndarray = field(default_factory=lambda: IRIS_INERTIA.copy())
    rotor_drag: tuple = (0.0, 0.0, 0.0)
    gravity: float = 9.81

    def __post_init__(self):
        object.__setattr__(self, "mass", positive("mass", self.mass))
        object.__setattr__(self, "rotor_drag", non_negative_vector("rotor_drag (1/s)", self.rotor_drag))
        object.__setattr__(self, "gravity", positive("gravity", self.gravity))
        J = np.asarray(self.inertia, dtype=float)
        if J.shape == (3,):
            J = np.diag(J)
        if J.shape != (3, 3) or not np.all(np.isfinite(J)):
            raise ValueError(f"inertia must be a 3x3 matrix or 3 diagonal entries, got {self.inertia!r}")
        if not np.allclose(J, J.T) or np.min(np.linalg.eigvalsh(J)) <= 0.0:
            raise ValueError(f"inertia must be symmetric positive definite, got {J.tolist()}")
        object.__setattr__(self, "inertia", J)


@dataclass(frozen=True)
class QuadrotorCommand:
    """One control output. Units: N, N m, rad/s; world ENU, body FLU."""

    thrust: float  # collective thrust T (N), along the body z axis (2.3.14)
    torque: np.ndarray | None  # body torque (N m) of (2.3.15); None at level "rate"
    body_rates: np.ndarray  # body angular-velocity demand (rad/s): R^T Pi(r) omega_cl + e3 w3_ref
    force_world: np.ndarray  # desired thrust force m T_cl (2.2.19), world (N)
    lyapunov: float  # V_x (2.2.43); V_xbar (2.2.33) at level "rate"
    lyapunov_rate: float  # W_x (2.2.46); W_xbar (2.2.37) at level "rate"
    position_error: np.ndarray  # p - p_star (m)
    yaw_error: float  # e_psi (rad)
    reference: np.ndarray  # p_star (m)
    yaw_reference: float  # psi_star (rad)
    tps: TPSOutput  # the TPS-level evaluation, for monitoring
    b_hat: np.ndarray | None = None  # force-disturbance estimate (N, world); None without one


LEVELS = ("torque", "rate")


def tps_state(p, v, R, omega, ref) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """g_xz of (2.3.12): (e, v - p_star', r, varpi) with varpi = Pi(r) R omega = R omega - r omega_3."""
    r = R[:, 2]
    return p - ref.pos, v - ref.vel, r, R @ omega - omega[2] * r


def reference_gravity(ref, gravity: float, d_h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g_D, g_D', g_D'') of the module docstring: g e3 + p_star'' + d_h p_star' and its two
    time derivatives, exact for the reference sample ``ref``."""
    g = gravity * _E3 + ref.acc
    if d_h == 0.0:
        return g, ref.jerk, ref.snap
    return g + d_h * ref.vel, ref.jerk + d_h * ref.acc, ref.snap + d_h * ref.jerk


def body_torque(R, omega, J, alpha, tau3) -> np.ndarray:
    """(2.3.15): tau = S(omega) J omega + J e3 tau3 + J (R^T alpha - S(e3) omega omega_3)."""
    w0, w1, w2 = omega
    inner = R.T @ alpha + np.array((w1 * w2, -w0 * w2, tau3))
    return np.array(cross(omega, J @ omega)) + J @ inner


class QuadrotorController:
    """TPS law (Section 2.2) on the quadrotor through (2.3.11)-(2.3.15), plus yaw tracking.

    ``tps`` is a configured TPSController (default: thesis gains of 2.4.6 with the
    double-integrator law of Example 2.2.1). ``level`` is "torque" (full backstepping:
    torque and body rates) or "rate" (steps 1-2 only: body rates, no torque).
    ``k_yaw`` (1/s) and ``k_yaw_rate`` (1/s) are the yaw-loop gains of the module docstring.
    ``estimator``: None, or a ForceDisturbanceEstimator (bound here to params' mass).
    """

    def __init__(self, params: QuadrotorParams, trajectory: Trajectory,
                 tps: TPSController | None = None, level: str = "torque",
                 k_yaw: float = 2.0, k_yaw_rate: float = 10.0,
                 estimator: ForceDisturbanceEstimator | None = None):
        if level not in LEVELS:
            raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
        if estimator is not None and not isinstance(estimator, ForceDisturbanceEstimator):
            raise ValueError(f"estimator must be None or a ForceDisturbanceEstimator, got {estimator!r}")
        self.params = params
        self.trajectory = trajectory
        self.tps = tps if tps is not None else TPSController()
        self.level = level
        self.k_yaw = positive("k_yaw", k_yaw)
        self.k_yaw_rate = positive("k_yaw_rate", k_yaw_rate)
        self.estimator = estimator.bind(params.mass, params.gravity) if estimator is not None else None
        d_x, d_y, d_z = params.rotor_drag
        self._d_h = 0.5 * (d_x + d_y)
        self._d_r = d_z - self._d_h   # the drag's component along r: (d_z - d_h) r^T v

    def update(self, t: float, p, v, R, omega) -> QuadrotorCommand:
        """Command for the state at time t (s): p, v world ENU; R body-to-world; omega body."""
        t = finite_scalar("t", t)
        p, v, omega = finite_vector("p", p), finite_vector("v", v), finite_vector("omega", omega)
        R = np.asarray(R, dtype=float)
        if not is_rotation(R):
            raise ControllerInputError(f"R is not a rotation matrix (orthonormal, det +1): {R.tolist()}")
        ref = self.trajectory.sample(t)
        e, e_v, r, varpi = tps_state(p, v, R, omega, ref)
        prm, est = self.params, self.estimator
        g, g_dot, g_ddot = reference_gravity(ref, prm.gravity, self._d_h)  # g(t) of (2.3.20)
        b_hat = None
        if est is not None:
            est.advance_to(t)
            b_hat = est.b_hat.copy()
            g = g - b_hat / prm.mass
            if est.y_held is not None:   # b_hat' over the coming hold interval
                g_dot = g_dot - est.rate(est.y_held) / prm.mass
        self.tps.check_gravity(g)
        torque_level = self.level == "torque"
        out = self.tps.control(e, e_v, r, varpi, g, g_dot, g_ddot, check=False, torque=torque_level)
        if est is not None:   # y_k = dV_xbar[(0, e_k, 0, 0)] (ForceDisturbanceEstimator: why V_xbar)
            zero = (0.0, 0.0, 0.0)
            est.hold(np.array([self.tps.lyapunov_derivative(out, axis, zero, reduced=True)
                               for axis in _AXES]))
        psi, psi_dot, psi_ddot = ref.yaw
        e_psi = heading_error(R, psi)
        w3_ref = psi_dot * r[2] + self.k_yaw * e_psi
        torque = None
        if torque_level:
            tau3 = psi_ddot * r[2] + self.k_yaw_rate * (w3_ref - omega[2]) - float(r @ out.tau)
            torque = body_torque(R, omega, self.params.inertia, out.tau, tau3)
        wcl_body = R.T @ out.omega_cl
        drag_r = self._d_r * float(r @ v)   # along-r drag, cancelled through the thrust
        return QuadrotorCommand(
            thrust=prm.mass * (out.T + drag_r),  # (2.3.14)
            torque=torque,
            body_rates=np.array((wcl_body[0], wcl_body[1], w3_ref)),
            force_world=prm.mass * (out.T_vec + (self._d_r * float(out.n_cl @ v)) * out.n_cl),
            lyapunov=out.V,
            lyapunov_rate=out.W,
            position_error=e,
            yaw_error=e_psi,
            reference=ref.pos,
            yaw_reference=float(psi),
            tps=out,
            b_hat=b_hat,
        )


def heading_error(R: np.ndarray, psi_ref: float) -> float:
    """Signed angle about r = R e3 from the body x axis to Pi(r)(cos psi, sin psi, 0).

    Zero when the desired heading is (numerically) parallel to r, where it is undefined.
    """
    (x0, _, z0), (x1, _, z1), (x2, _, z2) = R.tolist()
    r, b1 = (z0, z1, z2), (x0, x1, x2)
    d = (math.cos(psi_ref), math.sin(psi_ref), 0.0)
    c = lin(1.0, d, -dot(r, d), r)
    if dot(c, c) < 1e-12:
        return 0.0
    return math.atan2(dot(r, cross(b1, c)), dot(b1, c))
