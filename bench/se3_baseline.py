"""Baseline, not a product feature: the geometric SE(3) tracking controller of Lee, Leok and
McClamroch ("Geometric tracking control of a quadrotor UAV on SE(3)", CDC 2010), at the
thrust + body-rate interface the lab flies (ArduPilot closes the rate loop), so that the
tracking table shows the TPS law beside what a user would otherwise pick.

World ENU (z up; the paper's NED signs flipped), body FLU:

    F_d = m (a_d + g e3) - k_x e_x - k_v e_v       (k_x = m k_p, k_v = m k_d)
    f = F_d^T R e3,  b3_d = F_d / |F_d|,  b2_d = b3_d x b1_c / |.|,  b1_d = b2_d x b3_d,
    e_R = vee(R_d^T R - R^T R_d) / 2,  omega_cmd = R^T R_d Omega_d - k_R e_R,

with b1_c = (cos psi_d, sin psi_d, 0) and Omega_d = vee(R_d^T R_d'), R_d' along the model
(F_d' = m j_d - k_x e_v - k_v (f R e3 / m - g e3 - a_d)), taken by a forward difference of
1 ms. No drag model and no integral action: the paper's law as printed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

E3 = np.array((0.0, 0.0, 1.0))


def vee(S: np.ndarray) -> np.ndarray:
    return np.array((S[2, 1], S[0, 2], S[1, 0]))


def desired_attitude(F: np.ndarray, psi: float) -> np.ndarray:
    b3 = F / np.linalg.norm(F)
    b1c = np.array((math.cos(psi), math.sin(psi), 0.0))
    b2 = np.cross(b3, b1c)
    b2 /= np.linalg.norm(b2)
    return np.column_stack((np.cross(b2, b3), b2, b3))


@dataclass(frozen=True)
class SE3Command:
    """The fields tps_sim_bridge.sil.closed_loop.fly_quadrotor reads."""

    thrust: float
    body_rates: np.ndarray
    torque: None
    reference: np.ndarray
    yaw_reference: float
    lyapunov: float = 0.0
    lyapunov_rate: float = 0.0


class SE3RateController:
    """Lee et al. (2010) at rate level; k_p (1/s^2), k_d (1/s) per unit mass, k_R (1/s)."""

    level = "rate"

    def __init__(self, mass: float, trajectory, k_p: float = 6.5, k_d: float = 4.0,
                 k_R: float = 6.0, gravity: float = 9.81):
        self.m, self.trajectory, self.g = mass, trajectory, gravity
        self.k_p, self.k_d, self.k_R = k_p, k_d, k_R

    def update(self, t, p, v, R, omega) -> SE3Command:
        ref = self.trajectory.sample(t)
        m, g = self.m, self.g
        e_x, e_v = p - ref.pos, v - ref.vel
        F = m * (ref.acc + g * E3) - m * self.k_p * e_x - m * self.k_d * e_v
        f = float(F @ R[:, 2])
        psi, psi_dot, _ = ref.yaw
        R_d = desired_attitude(F, psi)
        e_a = f / m * R[:, 2] - g * E3 - ref.acc
        F_dot = m * ref.jerk - m * self.k_p * e_v - m * self.k_d * e_a
        h = 1e-3
        R_d1 = desired_attitude(F + h * F_dot, psi + h * psi_dot)
        Omega_d = vee(R_d.T @ (R_d1 - R_d) / h)
        e_R = 0.5 * vee(R_d.T @ R - R.T @ R_d)
        rates = R.T @ R_d @ Omega_d - self.k_R * e_R
        return SE3Command(f, rates, None, ref.pos, float(psi))
