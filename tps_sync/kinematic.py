"""Kinematic synchronization laws of thesis 3.3: angular velocities from relative attitudes.

Each law takes only what agent i measures, in its own frame, and returns its body angular
velocity omega_i (R_i' = R_i S(omega_i), (3.3.12)-(3.3.13)):

* ``so3_rates`` (3.3.16): complete synchronization on SO(3), from h_ij = R_i^T R_j,
  omega_i = sum_j w_ij(theta(I, h_ij)) S^-1((h_ij - h_ij^T)/2), theta of Definition 3.3.6;
* ``s2_rates`` (3.3.30): incomplete synchronization on S2 of the body directions n_bar_i,
  from h_ij = R_i^T R_j n_bar_j, omega_i = sum_j w_ij(theta(n_bar_i, h_ij)) S(n_bar_i) h_ij,
  theta of Definition 3.3.10 (the extraction's (3.3.32) reads "R_i R_j n_bar_j": R_i^T, as
  (3.3.29) and (3.3.33) say);
* ``consensus_rates`` (3.3.35): consensus in R^n, x_i' = sum_j w_ij(|x_j - x_i|)(x_j - x_i).

``weights`` is one callable per neighbour, theta -> w_ij(theta) >= 0, positive on (0, pi]
((3.3.17), (3.3.31)). Fig 3.9's choices: ``constant_weight(c)``, ``weight_2_minus_cos(c)``
(c (2 - cos theta)), ``weight_1_minus_cos(c)`` (c (1 - cos theta), zero when synchronized).
Bad input (NaN, a non-rotation, a non-unit vector, a negative or non-finite weight) raises
ValueError naming it; nothing returns NaN. No rclpy.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control.errors import finite_vector
from tps_control.geometry import is_rotation

UNIT_TOL = 1e-6


def rotation(name: str, R) -> np.ndarray:
    """R as a float array, or ValueError naming it (tps_control.geometry.is_rotation's test)."""
    A = np.asarray(R, dtype=float)
    if not is_rotation(A):
        raise ValueError(f"{name} is not a rotation matrix (finite, orthonormal, det +1): {A.tolist()}")
    return A


def unit(name: str, n) -> np.ndarray:
    """n as a finite unit 3-vector, or a ValueError naming it."""
    a = finite_vector(name, n)
    if abs(float(a @ a) - 1.0) > 2 * UNIT_TOL:
        raise ValueError(f"{name} is not a unit vector: |{name}| = {math.sqrt(a @ a):.9g}")
    return a


def _weight(name: str, w, theta: float) -> float:
    value = float(w(theta))
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}({theta:.6g}) = {value!r}: weights must be finite and >= 0")
    return value


def _check_counts(h_ij, weights) -> None:
    if len(h_ij) != len(weights):
        raise ValueError(f"{len(h_ij)} neighbour measurements but {len(weights)} weights")


def rotation_angle(h) -> float:
    """theta(I, h) = arccos((tr h - 1)/2) in [0, pi] (Definition 3.3.6)."""
    return math.acos(min(1.0, max(-1.0, 0.5 * (float(np.trace(h)) - 1.0))))


def vector_angle(a, b) -> float:
    """theta(a, b) = arccos(a^T b) in [0, pi] (Definition 3.3.10)."""
    return math.acos(min(1.0, max(-1.0, float(np.dot(a, b)))))


def so3_rates(h_ij, weights) -> np.ndarray:
    """omega_i of (3.3.16) from the relative rotations h_ij = R_i^T R_j (3x3 each)."""
    _check_counts(h_ij, weights)
    omega = np.zeros(3)
    for k, (h, w) in enumerate(zip(h_ij, weights)):
        h = rotation(f"h_ij[{k}]", h)
        a = 0.5 * (h - h.T)
        omega += _weight(f"weights[{k}]", w, rotation_angle(h)) * np.array((a[2, 1], a[0, 2], a[1, 0]))
    return omega


def s2_rates(n_bar_i, h_ij, weights) -> np.ndarray:
    """omega_i of (3.3.30) from the neighbours' directions h_ij = R_i^T R_j n_bar_j (3,)."""
    _check_counts(h_ij, weights)
    nb = unit("n_bar_i", n_bar_i)
    omega = np.zeros(3)
    for k, (h, w) in enumerate(zip(h_ij, weights)):
        h = unit(f"h_ij[{k}]", h)
        omega += _weight(f"weights[{k}]", w, vector_angle(nb, h)) * np.cross(nb, h)
    return omega


def consensus_rates(x_i, x_j, weights) -> np.ndarray:
    """x_i' of (3.3.35) from the neighbours' states x_j (each like x_i)."""
    _check_counts(x_j, weights)
    xi = np.asarray(x_i, dtype=float)
    if not np.all(np.isfinite(xi)):
        raise ValueError(f"x_i contains NaN or inf: {xi.tolist()}")
    rate = np.zeros_like(xi)
    for k, (xj, w) in enumerate(zip(x_j, weights)):
        d = np.asarray(xj, dtype=float) - xi
        if d.shape != xi.shape or not np.all(np.isfinite(d)):
            raise ValueError(f"x_j[{k}] must be finite with the shape of x_i {xi.shape}")
        rate += _weight(f"weights[{k}]", w, float(np.linalg.norm(d))) * d
    return rate


def constant_weight(c: float):
    """w(theta) = c > 0 (Fig 3.9's even agents: c = j)."""
    c = float(c)
    if not c > 0.0:
        raise ValueError(f"a constant weight must be > 0, got {c}")
    return lambda theta: c


def weight_2_minus_cos(c: float):
    """w(theta) = c (2 - cos theta): Fig 3.9 simulation 1, odd agents (c = j)."""
    return lambda theta: c * (2.0 - math.cos(theta))


def weight_1_minus_cos(c: float):
    """w(theta) = c (1 - cos theta), zero when synchronized: Fig 3.9 simulation 2, odd agents."""
    return lambda theta: c * (1.0 - math.cos(theta))
