"""Quadrotor with a rigid manipulator on a ball joint, thesis Section 2.6.

State z = (p, v, P, V, r) (2.6.1): load (the manipulator's end mass m) and quadrotor (mass M)
positions and velocities, world ENU, and the thrust direction r; |P - p| = L (2.6.3). Input
(U, varpi, tau) (2.6.2): thrust (N), the quadrotor's angular velocity (world, r' = S(varpi) r)
and the torque the joint applies to the manipulator (N m, world). The thrust is U + b with a
constant unknown b (2.6.8)-(2.6.9). n = (P - p)/L points from the load to the quadrotor and
omega = S(n)(V - v)/L (2.6.10), as the cable of 2.4 (``slung_load.cable_state``).

Decoupling (2.6.13)-(2.6.21): the centre of mass p_cm = (M P + m p)/(M+m) tracks
p_cm_star = P_star - L m/(M+m) n_star (2.6.14), so that P -> P_star when n -> n_star, and

    x1 = (e, upsilon, r) = (p_cm - p_cm_star, v_cm - p_cm_star', r):  e'' = u r - (g e3 + p_cm_star'')
    x2 = (n, omega):                                                   n' = S(omega) n, omega' = S(n) alpha

(2.6.25) with the input map (2.6.24) U = (M+m) u, tau = L^2 M m/(M+m) S(n)(alpha - (M+m) u/(L M) r);
b enters as Phi b = (0, r/(M+m), 0; 0, S(n) r/(L M)) (the extraction prints Phi's blocks run
together: "(0, r/(M+m), 0, 0, S(n), r/(LM))"; read as the velocity block r/(M+m) and the
omega block S(n) r/(L M), which the tests derive from the model (2.6.7)).

Both subsystems are flown by the TPS core (2.2.47): x1 at rate level (input (u, varpi), the
quadrotor's thrust and angular velocity: T and omega_cl of (2.2.26), (2.2.35)); x2 at torque
level with no translation: the TPS with g(t) = n_star(t) and a zero double-integrator law
(Remark 2.2.5 allows any law; with u_di = 0, n_cl = n_star, and (2.2.45) tracks n_star), whose
torque tau_tps gives omega' = Pi(n) tau_tps = S(n) alpha for alpha = -S(n) tau_tps.

Estimator (2.6.26)-(2.6.31): V = k_b1 V_x1 + k_b2 V_x2 + (b_hat - b)^2/2, b_hat' =
Proj(k_b1 dV_x1[Phi_1] + k_b2 dV_x2[Phi_2], b_hat) (ThrustDisturbanceEstimator with k_b = 2:
its rate is (k_b/2) Proj(y)), and the command is U - b_hat (2.6.29). Defaults: the gains of
2.6.6 (v_theta 50, k_theta 1 for x1; 20, 1, 20, 1 for x2; k_b1 = 1, k_b2 = 0.05, b_max 0.3,
eps 0.1; double-integrator law of Example 2.2.1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tps_control.disturbance import ThrustDisturbanceEstimator
from tps_control.double_integrator import DoubleIntegratorJet
from tps_control.errors import ControllerInputError, finite_scalar, finite_vector, positive
from tps_control.geometry import cross, is_rotation
from tps_control.quadrotor import heading_error
from tps_control.slung_load import cable_state
from tps_control.tps import TPSController, TPSOutput
from tps_control.trajectories import Direction, Trajectory, direction_from

_E3 = np.array((0.0, 0.0, 1.0))
_ZERO = np.zeros(3)


@dataclass(frozen=True)
class ManipulatorParams:
    """M: quadrotor mass (kg); m: the mass at the manipulator's end (kg, load and bar lumped);
    L: manipulator length (m), joint at the quadrotor's centre of mass; gravity (m/s^2)."""

    M: float
    m: float
    L: float
    gravity: float = 9.81

    def __post_init__(self):
        for name in ("M", "m", "L", "gravity"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))

    def with_end_mass(self, m: float) -> "ManipulatorParams":
        """The same vehicle with another end mass (a grasp or a release, 2.6.7)."""
        return replace(self, m=m)


@dataclass(frozen=True)
class ManipulatorCommand:
    """One output. Units N, rad/s, N m; world ENU unless named body."""

    thrust: float                  # U - b_hat (2.6.29), along r
    force_world: np.ndarray        # thrust * r
    angular_velocity: np.ndarray   # varpi (world), the quadrotor's rate input (2.6.24)
    body_rates: np.ndarray | None  # R^T Pi(r) varpi + e3 (yaw loop) when R was given, else None
    joint_torque: np.ndarray       # tau on the manipulator (world) (2.6.24)
    b_hat: float                   # thrust-disturbance estimate (N)
    lyapunov: float                # k_b1 V_x1 + k_b2 V_x2 ((2.6.26) without the unknown b term)
    lyapunov_rate: float           # k_b1 W_x1 + k_b2 W_x2 (2.6.27)
    position_error: np.ndarray     # P - P_star (m)
    orientation_error: np.ndarray  # n - n_star
    com_error: np.ndarray          # e = p_cm - p_cm_star (m)
    reference: np.ndarray          # P_star (m)
    direction_reference: np.ndarray  # n_star
    yaw_reference: float           # psi_star (rad)
    com: np.ndarray                # p_cm (m)
    tps_com: TPSOutput
    tps_orientation: TPSOutput


class NoTranslation:
    """The zero double-integrator law (u = 0, V = W = 0): the TPS then tracks n_cl = g(t)/|g(t)|
    alone (Remark 2.2.5), the orientation subsystem x2 of (2.6.25)."""

    u_inf = 0.0
    _jet = DoubleIntegratorJet(*([(0.0, 0.0, 0.0)] * 9), 0.0, 0.0)

    def jet(self, p, v) -> DoubleIntegratorJet:
        return self._jet


def center_of_mass(params: ManipulatorParams, P, V, p, v) -> tuple[np.ndarray, np.ndarray]:
    """(p_cm, v_cm) of (2.6.13)."""
    M, m = params.M, params.m
    return (M * P + m * p) / (M + m), (M * V + m * v) / (M + m)


def com_reference(params: ManipulatorParams, P_star: np.ndarray, n_star: np.ndarray) -> np.ndarray:
    """p_cm_star = P_star - L m/(M+m) n_star (2.6.14), derivatives 0..4 as (5, 3) rows."""
    return P_star - (params.L * params.m / (params.M + params.m)) * n_star


def decoupled_state(params: ManipulatorParams, P, V, p, v, r, com_ref: np.ndarray):
    """g_xz of (2.6.20): ((e, upsilon, r), (n, omega)) for the reference rows com_ref (5, 3)."""
    pcm, vcm = center_of_mass(params, P, V, p, v)
    n, omega = cable_state(P, V, p, v, params.L)
    return (pcm - com_ref[0], vcm - com_ref[1], r), (n, omega)


def physical_state(params: ManipulatorParams, e, upsilon, r, n, omega, com_ref: np.ndarray):
    """g_zx of (2.6.21): (p, v, P, V, r)."""
    M, m, L = params.M, params.m, params.L
    pcm, vcm, w = e + com_ref[0], upsilon + com_ref[1], cross(omega, n)
    return (pcm - L * M / (M + m) * n, vcm - L * M / (M + m) * w,
            pcm + L * m / (M + m) * n, vcm + L * m / (M + m) * w, r)


def input_map(params: ManipulatorParams, n, r, u: float, alpha) -> tuple[float, np.ndarray]:
    """u_z^cl of (2.6.24): (U, tau) for the decoupled inputs u (m/s^2) and alpha (rad/s^2)."""
    M, m, L = params.M, params.m, params.L
    U = (M + m) * u
    return U, (L * L * M * m / (M + m)) * cross(n, alpha - ((M + m) * u / (L * M)) * r)


def joint_tension(params: ManipulatorParams, U: float, r, n, V, v) -> float:
    """T of (2.6.11), N (positive: the bar pulls the load towards the quadrotor)."""
    M, m, L = params.M, params.m, params.L
    d = V - v
    return m / (M + m) * (U * float(r @ n) + M / L * float(d @ d))


class ManipulatorController:
    """The decoupled law (2.6.29)-(2.6.31): ``trajectory`` is P_star (the quadrotor's
    position, a tps_control.trajectories.Trajectory), ``orientation_trajectory`` n_star (a
    trajectories.Direction or a constant unit vector: n points from the load to the
    quadrotor, (0, 0, 1) = the manipulator straight down). ``com_tps`` / ``orientation_tps``
    replace the TPS laws of x1 / x2, ``estimator`` the ThrustDisturbanceEstimator (None: b_hat
    = 0), ``k_b`` = (k_b1, k_b2) its weights (Remark 2.6.2). ``length_tolerance`` (m): a measured
    |P - p| further than this from L is a ControllerInputError (a mocap glitch), not flown.
    ``k_yaw`` (1/s): the heading loop of the body rates (quadrotor.py), when R is given."""

    def __init__(self, params: ManipulatorParams, trajectory: Trajectory,
                 orientation_trajectory: Direction | tuple = (0.0, 0.0, 1.0),
                 com_tps: TPSController | None = None, orientation_tps: TPSController | None = None,
                 estimator: ThrustDisturbanceEstimator | None | str = "default", k_b=(1.0, 0.05),
                 length_tolerance: float = 0.05, k_yaw: float = 2.0, max_estimator_step: float = 0.05):
        self.params = params
        self.trajectory = trajectory
        self.orientation = direction_from(orientation_trajectory)
        self.com_tps = com_tps if com_tps is not None else TPSController(v_theta=50.0, k_theta=1.0)
        self.orientation_tps = orientation_tps if orientation_tps is not None else TPSController(
            NoTranslation(), v_theta=20.0, k_theta=1.0, v_omega=20.0, k_omega=1.0)
        self.estimator = (ThrustDisturbanceEstimator(k_b=2.0, eps=0.1, b_max=0.3)
                          if estimator == "default" else estimator)
        if self.estimator is not None:
            self.estimator.max_step = positive("max_estimator_step", max_estimator_step)
        k_b = tuple(k_b)
        if len(k_b) != 2:
            raise ValueError(f"k_b must be (k_b1, k_b2), got {k_b!r}")
        self.k_b = (positive("k_b1", k_b[0]), positive("k_b2", k_b[1]))
        self.length_tolerance = positive("length_tolerance", length_tolerance)
        self.k_yaw = positive("k_yaw", k_yaw)

    def set_params(self, params: ManipulatorParams) -> None:
        """New end mass (a grasp or a release): the centre of mass and its reference follow.
        The vehicle and the bar are the same: another M, L or gravity is refused."""
        old = self.params
        if (params.M, params.L, params.gravity) != (old.M, old.L, old.gravity):
            raise ValueError(f"set_params changes the end mass only: M, L, gravity are "
                             f"({old.M}, {old.L}, {old.gravity}), got ({params.M}, {params.L}, {params.gravity})")
        self.params = params

    def update(self, t: float, P, V, p, v, r) -> ManipulatorCommand:
        """Command at t (s) for quadrotor (P, V), end mass (p, v) (world ENU) and r: the thrust
        direction (3,), or the attitude R (3, 3, body-to-world) to get body rates as well.
        The estimate advances over the last hold interval first (2.6.31)."""
        t = finite_scalar("t", t)
        est = self.estimator
        if est is not None:
            est.advance_to(t)
        cmd, y = self.law(t, P, V, p, v, r, est.b_hat if est is not None else 0.0)
        if est is not None:
            est.hold(y)
        return cmd

    def law(self, t: float, P, V, p, v, r, b_hat: float) -> tuple[ManipulatorCommand, float]:
        """The static part of (2.6.29) at a given b_hat, and y = Phi^T dV of (2.6.28) (b_hat' =
        Proj(y, b_hat)): what ``update`` uses, and a continuous-time simulation's vector field."""
        P, V, p, v = (finite_vector(k, x) for k, x in (("P", P), ("V", V), ("p", p), ("v", v)))
        R = None
        r_in = np.asarray(r, dtype=float)
        if r_in.shape == (3, 3):
            if not is_rotation(r_in):
                raise ControllerInputError(f"R is not a rotation matrix: {r_in.tolist()}")
            R, r = r_in, r_in[:, 2].copy()
        else:
            r = finite_vector("r", r_in)
            if abs(float(r @ r) - 1.0) > 1e-6:
                raise ControllerInputError(f"r must be a unit vector, |r| = {math.sqrt(float(r @ r)):.9g}")
        prm = self.params
        M, m, L = prm.M, prm.m, prm.L
        length = float(np.linalg.norm(P - p))
        if abs(length - L) > self.length_tolerance:
            raise ControllerInputError(
                f"manipulator length |P - p| = {length:.4f} m, L = {L} m (tolerance "
                f"{self.length_tolerance} m): a mocap glitch or the wrong bodies")
        ref = self.trajectory.sample(t)
        n_star = self.orientation.sample(t)
        cref = com_reference(prm, ref.derivs, n_star)
        (e, ups, _), (n, omega) = decoupled_state(prm, P, V, p, v, r, cref)
        g1 = prm.gravity * _E3 + cref[2]
        self.com_tps.check_gravity(g1)
        out1 = self.com_tps.control(e, ups, r, _ZERO, g1, cref[3], cref[4], check=False, torque=False)
        out2 = self.orientation_tps.control(_ZERO, _ZERO, n, omega, n_star[0], n_star[1], n_star[2], check=False)
        alpha = -cross(n, out2.tau)                      # S(n) alpha = Pi(n) tau_tps
        U, tau = input_map(prm, n, r, out1.T, alpha)
        kb1, kb2 = self.k_b
        y = (kb1 * self.com_tps.lyapunov_derivative(out1, r / (M + m), _ZERO)
             + kb2 * self.orientation_tps.lyapunov_derivative(out2, _ZERO, cross(n, r) / (L * M)))
        varpi = out1.omega_cl
        psi, psi_dot, _ = ref.yaw
        body = None
        if R is not None:
            w_body = R.T @ (varpi - float(r @ varpi) * r)
            body = np.array((w_body[0], w_body[1], psi_dot * r[2] + self.k_yaw * heading_error(R, psi)))
        thrust = U - b_hat
        cmd = ManipulatorCommand(
            thrust=thrust, force_world=thrust * r, angular_velocity=varpi, body_rates=body, joint_torque=tau,
            b_hat=b_hat, lyapunov=kb1 * out1.V + kb2 * out2.V, lyapunov_rate=kb1 * out1.W + kb2 * out2.W,
            position_error=P - ref.pos, orientation_error=n - n_star[0], com_error=e, reference=ref.pos,
            direction_reference=n_star[0], yaw_reference=float(psi), com=e + cref[0],
            tps_com=out1, tps_orientation=out2)
        return cmd, y
