"""The saturated slung-load law of thesis Section 2.5, (2.5.10)-(2.5.11), with integral action.

Per axis k, u_k(e, e') = -k_p,k sat(e, sigma_p,k) - k_v,k sat(e', sigma_v,k) (2.5.10),
sat(x, s) = s x / sqrt(s^2 + x^2). The force on the vehicle (2.5.11):

    f_h = M u_h(P_h - P_star_h, V_h - P_star_h') + M L k_theta n_h        (h = x, y; vehicle)
    f_z = (M + m) (g + u_z(p_z - p_star_z, v_z - p_star_z') - sat(k_i,z I_z, sigma_i,z))   (load)

with n the cable direction and I_z = int (p_z - p_star_z) dt the integral action of Remark
2.5.4 (gains k_i,z, sigma_i,z of 2.5.7). The thesis states the law for a constant
reference (Remark 2.5.2 extends it to constant velocity). For a moving load reference p_star
the vehicle's horizontal reference is taken as P_star = p_star + L n_star, n_star =
(g e3 + p_star'')/|g e3 + p_star''| -- where the vehicle is when the load tracks perfectly
(the 1 m vehicle circle of 2.5.7 for the 1.04 m load circle). No feed-forward is added.

Anti-windup: I_z is held while k_i,z |I_z| exceeds 3 sigma_i,z and the error would grow it.

Sign of k_theta: (2.5.11) as printed adds + M L k_theta n_h; the linearisation of that law
gives p'''' = ... - (k_p + c - k_theta) p'' (c = (g/L)(M+m)/M), i.e. (2.5.17) with -k_theta
where the extraction prints +k_theta. The experiments' k_theta = -2 s^-2 is then the
swing-damping choice. ``delay_analysis`` uses this law's k_theta; the tests check its
bound against simulation of this law.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.errors import ControllerInputError, finite_scalar, finite_vector, positive
from tps_control.slung_load import SlungLoadParams, cable_state, cable_tension
from tps_control.trajectories import Trajectory

_E3 = np.array((0.0, 0.0, 1.0))


def sat(x, bar):
    """sigma(x, bar) = bar x / sqrt(bar^2 + x^2) of Section 2.5.2 (slope 1 at 0)."""
    return bar * x / np.sqrt(bar * bar + x * x)


def _vec3_positive(name, x):
    a = finite_vector(name, np.broadcast_to(np.asarray(x, dtype=float), (3,)))
    if np.any(a <= 0):
        raise ValueError(f"{name} must be positive, got {a}")
    return a


@dataclass(frozen=True)
class SaturatedGains:
    """Gains of (2.5.10)-(2.5.11) per axis (x, y, z); defaults: the experiments of 2.5.7."""

    k_p: np.ndarray = field(default_factory=lambda: np.array((3.5, 3.5, 1.0)))  # s^-2
    k_v: np.ndarray = field(default_factory=lambda: np.array((5.5, 5.5, 1.2)))  # s^-1
    sigma_p: np.ndarray = field(default_factory=lambda: np.array((0.5, 0.5, 0.5)))  # m
    sigma_v: np.ndarray = field(default_factory=lambda: np.array((0.5, 0.5, 0.5)))  # m/s
    k_theta: float = -2.0  # s^-2
    k_i_z: float = 0.25  # s^-3
    sigma_i_z: float = 0.5  # m/s^2

    def __post_init__(self):
        for name in ("k_p", "k_v", "sigma_p", "sigma_v"):
            object.__setattr__(self, name, _vec3_positive(name, getattr(self, name)))
        object.__setattr__(self, "k_theta", finite_scalar("k_theta", self.k_theta))
        if not (math.isfinite(self.k_i_z) and self.k_i_z >= 0):
            raise ValueError(f"k_i_z must be finite and >= 0, got {self.k_i_z!r}")
        object.__setattr__(self, "sigma_i_z", positive("sigma_i_z", self.sigma_i_z))


@dataclass(frozen=True)
class SaturatedLoadCommand:
    force_world: np.ndarray  # f of (2.5.11), N, world ENU
    thrust: float  # |f| (N)
    attitude: np.ndarray  # f / |f|
    tension: float  # predicted cable tension for this force (2.4.9), N
    integral: float  # I_z (m s)
    position_error: np.ndarray  # p - p_star (m), load
    reference: np.ndarray  # p_star (m)
    vehicle_reference: np.ndarray  # P_star (m)
    yaw_reference: float
    cable_direction: np.ndarray
    saturated: np.ndarray  # per axis: |position or velocity error| beyond its saturation level


class SaturatedLoadController:
    """(2.5.11) with integral action; ``update(t, P, V, p, v)`` like SlungLoadController."""

    def __init__(self, params: SlungLoadParams, trajectory: Trajectory, gains: SaturatedGains | None = None,
                 cable_tolerance: float = 0.05):
        self.params = params
        self.trajectory = trajectory
        self.gains = gains if gains is not None else SaturatedGains()
        self.cable_tolerance = positive("cable_tolerance", cable_tolerance)
        self.integral = 0.0
        self._t_last: float | None = None

    def reset_integral(self) -> None:
        self.integral = 0.0

    def update(self, t: float, P, V, p, v) -> SaturatedLoadCommand:
        t = finite_scalar("t", t)
        P, V, p, v = (finite_vector(k, x) for k, x in (("P", P), ("V", V), ("p", p), ("v", v)))
        prm, k = self.params, self.gains
        M, m, L, g = prm.M, prm.m, prm.L, prm.gravity
        length = float(np.linalg.norm(P - p))
        if abs(length - L) > self.cable_tolerance:
            raise ControllerInputError(
                f"cable constraint violated: |P - p| = {length:.4f} m, L = {L} m "
                f"(tolerance {self.cable_tolerance} m): mocap glitch or slack cable"
            )
        ref = self.trajectory.sample(t)
        g_vec = g * _E3 + ref.acc
        g_norm = float(np.linalg.norm(g_vec))
        n_star = g_vec / g_norm
        n_star_dot = (ref.jerk - n_star * float(n_star @ ref.jerk)) / g_norm
        P_star, P_star_dot = ref.pos + L * n_star, ref.vel + L * n_star_dot
        n, omega = cable_state(P, V, p, v, L)
        e_q, de_q = P - P_star, V - P_star_dot  # vehicle, horizontal axes
        e_l, de_l = p - ref.pos, v - ref.vel  # load, vertical axis
        e = np.array((e_q[0], e_q[1], e_l[2]))
        de = np.array((de_q[0], de_q[1], de_l[2]))
        u = -k.k_p * sat(e, k.sigma_p) - k.k_v * sat(de, k.sigma_v)  # (2.5.10)
        # integral action on z, advanced over the last hold interval
        if self._t_last is not None and t > self._t_last:
            grow = e_l[2] * self.integral > 0
            if not (grow and k.k_i_z * abs(self.integral) > 3.0 * k.sigma_i_z):
                self.integral += (t - self._t_last) * e_l[2]
        self._t_last = t
        f = np.array((
            M * u[0] + M * L * k.k_theta * n[0],
            M * u[1] + M * L * k.k_theta * n[1],
            (M + m) * (g + u[2] - float(sat(k.k_i_z * self.integral, k.sigma_i_z))),
        ))  # (2.5.11)
        U = float(np.linalg.norm(f))
        return SaturatedLoadCommand(
            force_world=f, thrust=U, attitude=f / U, tension=cable_tension(prm, f, n, omega),
            integral=self.integral, position_error=e_l, reference=ref.pos, vehicle_reference=P_star,
            yaw_reference=float(ref.yaw[0]), cable_direction=n,
            saturated=(np.abs(e) > k.sigma_p) | (np.abs(de) > k.sigma_v),
        )
