"""Quadrotor with a cable-suspended point-mass load through the TPS law, thesis Section 2.4.

State z = (p, v, P, V): load and quadrotor positions/velocities, world ENU; the cable
of length L is taut: |P - p| = L. Input: the 3-D force U r on the quadrotor (thrust
magnitude U, thrust direction r), with a constant disturbance b on the magnitude:
the vehicle receives (U + b) r (2.4.5).

Cable direction and angular velocity (2.4.7)-(2.4.8): n = (P - p)/L, omega = S(n)(V - v)/L.
Tension (2.4.9), with the factor the extraction garbles ("M L ||V - v||^2") restored from
the cable constraint d^2/dt^2 |P - p|^2 = 0 (``test_core_slung_load`` derives it):

    T_bar = m/(M+m) (u^T n + (M/L) |V - v|^2) = m/(M+m) (u^T n + M L |omega|^2).

Transformation (2.4.15): x = (p - p_star, v - p_star', n, omega) is a TPS state, and the
TPS input (T, tau) maps to the force (2.4.18)-(2.4.19)

    U_x = n ((M+m) T - M L |omega|^2) - M L S(n) tau,    U = |U_x|, r = U_x / U,

for which p'' = T n - g e3 (so e'' = T n - g(t), g(t) = g e3 + p_star'') and
omega' = S(n) U_x/(M L) = Pi(n) tau: exactly the TPS field (2.2.10). The extraction of
(2.4.18) reads "m d |omega|^2" and "+ M L Pi(n) tau"; the first is M L |omega|^2 (the
tension must come out as m T), and "+ M L Pi(n) tau" would give omega' = S(n) tau, which
is not (2.2.10); -M L S(n) tau gives Pi(n) tau since -S(n)^2 = Pi(n) (1.3.5). Both
readings are tested against the plant model.

With the estimate, the force commanded is U_x - b_hat r, so the vehicle gets U_x + (b - b_hat) r
and the TPS sees x' = f_x + Phi (b - b_hat) with Phi = (0, n n^T r/(M+m), 0, S(n) r/(M L)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tps_control.disturbance import ThrustDisturbanceEstimator
from tps_control.errors import ControllerDomainError, ControllerInputError, finite_scalar, finite_vector, positive
from tps_control.geometry import cross
from tps_control.tps import TPSController, TPSOutput
from tps_control.trajectories import Trajectory

_E3 = np.array((0.0, 0.0, 1.0))
_ZERO = np.zeros(3)


@dataclass(frozen=True)
class SlungLoadParams:
    """M: quadrotor mass (kg); m: load mass (kg); L: cable length (m); gravity (m/s^2)."""

    M: float
    m: float
    L: float
    gravity: float = 9.81

    def __post_init__(self):
        for name in ("M", "m", "L", "gravity"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))


@dataclass(frozen=True)
class SlungLoadCommand:
    """One output. force_world = U r (N, world ENU) is what the vehicle should produce."""

    force_world: np.ndarray  # U r (N): the TPS force U_x minus the disturbance estimate along r
    thrust: float  # U (N)
    attitude: np.ndarray  # r, unit thrust direction (world)
    b_hat: float  # disturbance estimate (N)
    tension: float  # cable tension the law commands, m T (N)
    lyapunov: float  # V_x (2.2.43); add (b - b_hat)^2 / k_b for (2.4.27)
    lyapunov_rate: float  # W_x (2.2.46)
    position_error: np.ndarray  # p - p_star (m)
    reference: np.ndarray  # p_star (m)
    yaw_reference: float  # heading for the vehicle (rad); the load law leaves yaw free
    cable_direction: np.ndarray  # n
    tps: TPSOutput


def cable_state(P, V, p, v, L: float) -> tuple[np.ndarray, np.ndarray]:
    """(n, omega) of (2.4.7)-(2.4.8). n uses the measured |P - p| so that it is a unit vector."""
    d = P - p
    n = d / math.sqrt(float(d @ d))
    return n, cross(n, V - v) / L


def tps_state(t: float, P, V, p, v, trajectory: Trajectory, L: float):
    """g_xz of (2.4.15): (e, upsilon, n, omega) = (p - p_star, v - p_star', n, omega)."""
    ref = trajectory.sample(t)
    n, omega = cable_state(P, V, p, v, L)
    return p - ref.pos, v - ref.vel, n, omega


def physical_state(t: float, e, upsilon, n, omega, trajectory: Trajectory, L: float):
    """g_zx of (2.4.16), the inverse: (P, V, p, v) with p = e + p_star, P = p + L n,
    V = v + L S(omega) n."""
    ref = trajectory.sample(t)
    p, v = e + ref.pos, upsilon + ref.vel
    return p + L * n, v + L * cross(omega, n), p, v


def check_reference(params: SlungLoadParams, trajectory: Trajectory, tps: TPSController,
                    horizon: float, dt: float = 0.01) -> float:
    """Reject a load reference the law cannot fly; return its smallest required tension (N).

    Along a perfectly tracked reference the cable carries m |g e3 + p_star''| along
    n_star = (g e3 + p_star'')/|.| (from p'' = T n - g e3). Section 2.4 needs this tension
    positive with the load hanging below (n_star_z > 0), and Definition 2.2.4 needs
    g_z > u_inf; checked on [0, horizon] every dt s.
    """
    worst_gz, worst_t, min_tension = math.inf, 0.0, math.inf
    for t in np.arange(0.0, horizon + dt / 2, dt):
        g = params.gravity * _E3 + trajectory.sample(t).acc
        min_tension = min(min_tension, params.m * float(np.linalg.norm(g)))
        if g[2] < worst_gz:
            worst_gz, worst_t = float(g[2]), float(t)
    if not worst_gz > tps.di.u_inf:
        raise ControllerDomainError(
            f"the load reference needs g_z = g + p_star_z'' = {worst_gz:.3f} m/s^2 at t = {worst_t:.2f} s: "
            f"the cable tension would vanish or the law leave its domain (needs > u_inf = {tps.di.u_inf:.3f})"
        )
    return min_tension


def cable_tension(params: SlungLoadParams, force, n, omega) -> float:
    """(2.4.9) with the restored factor: m/(M+m) (u^T n + M L |omega|^2), N."""
    M, m, L = params.M, params.m, params.L
    return m / (M + m) * (float(force @ n) + M * L * float(omega @ omega))


def input_map(params: SlungLoadParams, n, omega, T: float, tau) -> np.ndarray:
    """U_x of (2.4.18) as resolved in the module docstring: the force for TPS input (T, tau)."""
    M, m, L = params.M, params.m, params.L
    return ((M + m) * T - M * L * float(omega @ omega)) * n - M * L * cross(n, tau)


class SlungLoadController:
    """TPS law steering the load along p_star; default gains and estimator those of 2.4.6.

    The reference is checked at construction (``check_reference``): one that needs a
    non-positive cable tension raises ControllerDomainError before anything flies.

    ``estimator=None`` flies without disturbance estimation (b_hat = 0). ``cable_tolerance``
    (m): a measured |P - p| further than this from L is reported as a ControllerInputError
    (mocap glitch or a slack cable), not flown. Between two updates b_hat advances by the
    elapsed time, at most ``max_estimator_step`` (s).
    """

    def __init__(self, params: SlungLoadParams, trajectory: Trajectory, tps: TPSController | None = None,
                 estimator: ThrustDisturbanceEstimator | None | str = "default",
                 cable_tolerance: float = 0.05, max_estimator_step: float = 0.05):
        self.params = params
        self.trajectory = trajectory
        self.tps = tps if tps is not None else TPSController()
        self.estimator = ThrustDisturbanceEstimator() if estimator == "default" else estimator
        self.cable_tolerance = positive("cable_tolerance", cable_tolerance)
        self._g_e3 = params.gravity * _E3
        if self.estimator is not None:
            self.estimator.max_step = positive("max_estimator_step", max_estimator_step)
        # one loop of a periodic reference, a minute otherwise (use check_reference for more)
        horizon = getattr(trajectory, "period", None) or 60.0
        self.min_reference_tension = check_reference(params, trajectory, self.tps, horizon)

    def update(self, t: float, P, V, p, v) -> SlungLoadCommand:
        """Command at time t (s) for quadrotor (P, V) and load (p, v), world ENU."""
        t = finite_scalar("t", t)
        P, V, p, v = (finite_vector(k, x) for k, x in (("P", P), ("V", V), ("p", p), ("v", v)))
        prm = self.params
        length = float(np.linalg.norm(P - p))
        if abs(length - prm.L) > self.cable_tolerance:
            raise ControllerInputError(
                f"cable constraint violated: |P - p| = {length:.4f} m, L = {prm.L} m "
                f"(tolerance {self.cable_tolerance} m): mocap glitch or slack cable"
            )
        est = self.estimator
        if est is not None:  # b_hat over the last hold interval
            est.advance_to(t)
        b_hat = est.b_hat if est is not None else 0.0
        ref = self.trajectory.sample(t)
        n, omega = cable_state(P, V, p, v, prm.L)
        g = self._g_e3 + ref.acc
        self.tps.check_gravity(g)
        out = self.tps.control(p - ref.pos, v - ref.vel, n, omega, g, ref.jerk, ref.snap, check=False)
        tension = prm.m * out.T
        if not tension > 0.0:
            raise ControllerDomainError(
                f"commanded cable tension {tension:.4g} N <= 0: the cable would go slack "
                "(Section 2.4 needs a taut cable)"
            )
        U_x = input_map(prm, n, omega, out.T, out.tau)
        U_norm = math.sqrt(float(U_x @ U_x))
        r = U_x / U_norm
        if est is not None:  # y = dV_x[Phi] for the next hold interval (2.4.26)
            d_v = (float(n @ r) / (prm.M + prm.m)) * n
            d_omega = cross(n, r) / (prm.M * prm.L) if est.regressor == "full" else _ZERO
            est.hold(self.tps.lyapunov_derivative(out, d_v, d_omega))
        U = U_norm - b_hat
        return SlungLoadCommand(
            force_world=U * r, thrust=U, attitude=r, b_hat=b_hat, tension=tension,
            lyapunov=out.V, lyapunov_rate=out.W, position_error=p - ref.pos, reference=ref.pos,
            yaw_reference=float(ref.yaw[0]), cable_direction=n, tps=out,
        )
