"""Torque laws for synchronization on the sphere, thesis 3.4: rigid bodies
J_i omega_i' = -S(omega_i) J_i omega_i + T_i (3.4.11) whose body directions n_i = R_i n_bar_i
should align, each agent using only its neighbours' directions in its own frame and its own
body rate (3.4.32). No rclpy.

Distances (3.4.24): d_k(n1, n2) = f_k(1 - n1^T n2) with f_k of Definition 3.4.8. Edge error
(3.4.25): e(n1, n2) = S(n1) dd/dn1 = -f'(s) S(n1) n2, s = 1 - n1^T n2 (the extraction prints
"k S(n1) n2", its sign lost: with this sign the Lyapunov function V = D + H of (3.4.44) has
V' = -W <= 0, which ``test_sync_torque`` checks along simulated trajectories). The law
(3.4.34), with sigma(x) = k sigma_x x / sqrt(sigma_x^2 + x^T x):

    T_i = -sigma(omega_i) - sum_l e(n_bar_i, h_il) = -sigma(omega_i) + sum_l f_l'(s_l) S(n_bar_i) h_il,

and the constrained law (3.4.39), torque orthogonal to n_bar_i, for agents whose n_bar_i is
a principal axis of J_i (3.4.40): sigma(Pi(n_bar_i) omega_i) in place of sigma(omega_i).
The torque bound (3.4.35): |T_i| <= k sigma_x + sum_l sup_s f_l'(s) sqrt(s (2 - s)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from tps_control.errors import finite_vector
from tps_sync.kinematic import unit


@dataclass(frozen=True)
class Distance:
    """f of (3.4.24) with its derivative; ``name`` for reports. f(s) for s in [0, 2]."""

    f: Callable[[float], float]
    df: Callable[[float], float]
    name: str = ""

    def __call__(self, s: float) -> float:
        return self.f(s)

    def derivative(self, s: float) -> float:
        return self.df(s)


def linear(gamma: float) -> Distance:
    """f(s) = gamma s (the thesis's choice in 3.4.4; class P0-bar, bounded at s = 2)."""
    g = float(gamma)
    if not g > 0.0:
        raise ValueError(f"gamma must be > 0, got {gamma!r}")
    return Distance(lambda s: g * s, lambda s: g, f"{g:g} s")


def tan_squared(gamma: float) -> Distance:
    """f(s) = gamma tan^2(arccos(1 - s)/2) = gamma s / (2 - s) (tan^2(theta/2) =
    (1 - cos theta)/(1 + cos theta)): unbounded at s = 2, so the edge never reaches the
    antipodal configuration (edge 1 of Figs 3.20-3.21). f'(s) = 2 gamma / (2 - s)^2."""
    g = float(gamma)
    if not g > 0.0:
        raise ValueError(f"gamma must be > 0, got {gamma!r}")
    return Distance(lambda s: g * s / (2.0 - s) if s < 2.0 else math.inf,
                    lambda s: 2.0 * g / (2.0 - s) ** 2 if s < 2.0 else math.inf,
                    f"{g:g} tan^2(arccos(1 - s)/2)")


def slope(distance, s: float) -> float:
    """f'(s): the distance's own derivative, or for a plain callable a central difference
    (h = 1e-6, one-sided at the ends of [0, 2])."""
    if hasattr(distance, "derivative"):
        value = float(distance.derivative(s))
    else:
        h = 1e-6
        a, b = max(0.0, s - h), min(2.0, s + h)
        value = (float(distance(b)) - float(distance(a))) / (b - a)
    if not math.isfinite(value):
        raise ValueError(f"distance slope f'({s:.6g}) = {value!r}: the neighbour is antipodal "
                         "for an unbounded distance")
    return value


def edge_error(n1, n2, distance) -> np.ndarray:
    """e(n1, n2) of (3.4.25) = -f'(1 - n1^T n2) S(n1) n2."""
    s = 1.0 - float(np.dot(n1, n2))
    return -slope(distance, min(2.0, max(0.0, s))) * np.cross(n1, n2)


def saturation(x, k: float, sigma_x: float) -> np.ndarray:
    """sigma(x) = k sigma_x x / sqrt(sigma_x^2 + x^T x), |sigma| < k sigma_x."""
    x = np.asarray(x, dtype=float)
    return (k * sigma_x / math.sqrt(sigma_x * sigma_x + float(x @ x))) * x


def s2_torque(n_bar_i, h_ij, omega_i, distances, k: float, sigma_x: float,
              constrained: bool = False) -> np.ndarray:
    """T_i of (3.4.34), or of (3.4.39) with ``constrained``: body torque (3,) from
    n_bar_i, the neighbours' directions h_ij = R_i^T R_j n_bar_j in agent i's frame, its body
    rate omega_i and one distance function per neighbour (a ``Distance`` or s -> f(s))."""
    nb = unit("n_bar_i", n_bar_i)
    w = finite_vector("omega_i", omega_i)
    if len(h_ij) != len(distances):
        raise ValueError(f"{len(h_ij)} neighbour measurements but {len(distances)} distances")
    k, sigma_x = float(k), float(sigma_x)
    if not (k > 0.0 and sigma_x > 0.0 and math.isfinite(k * sigma_x)):
        raise ValueError(f"k and sigma_x must be finite and > 0, got {k!r}, {sigma_x!r}")
    if constrained:
        w = w - nb * float(nb @ w)
    T = -saturation(w, k, sigma_x)
    for idx, (h, d) in enumerate(zip(h_ij, distances)):
        T -= edge_error(nb, unit(f"h_ij[{idx}]", h), d)
    return T


def torque_bound(distances, k: float, sigma_x: float, samples: int = 2001, s_max: float = 2.0) -> float:
    """(3.4.35) for one agent: k sigma_x + sum_l sup_s f_l'(s) sqrt(s (2 - s)) (|S(n1) n2| =
    sin theta = sqrt(s (2 - s))); for linear distances gamma_l: k sigma_x + sum_l gamma_l;
    inf when a distance is unbounded at s = 2 (tan_squared). ``s_max`` < 2: the sup over
    s <= s_max only (every edge's angle within arccos(1 - s_max)), finite for tan_squared."""
    if not 0.0 < s_max <= 2.0:
        raise ValueError(f"s_max must be in (0, 2], got {s_max!r}")
    s = np.linspace(0.0, s_max, samples)
    if s_max == 2.0:
        s = s[:-1]
    total = k * sigma_x
    for d in distances:
        if s_max == 2.0 and math.isinf(float(d(2.0))):      # unbounded at the antipode: f' sin(theta) too
            return math.inf
        total += max(slope(d, float(x)) * math.sqrt(x * (2.0 - x)) for x in s)
    return total


def is_principal_axis(J, n_bar, tol: float = 1e-9) -> bool:
    """J n_bar = lambda n_bar (3.4.40): the constrained law is allowed for this agent."""
    J, n = np.asarray(J, float), np.asarray(n_bar, float)
    v = J @ n
    return float(np.linalg.norm(v - n * float(n @ v))) <= tol * max(1.0, float(np.linalg.norm(v)))
