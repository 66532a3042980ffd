"""Analysis of Chapter 3: the Lyapunov functions, regions of attraction and equilibria. No rclpy.

* ``cone_lyapunov`` (Theorem 3.3.17 via Definition 3.3.13): V = max_i |Q^T nu_i|^2 / 2 for
  unit vectors nu_i in the open pi/2-cone about nu_bar (Q completes nu_bar to an
  orthonormal basis); rotations enter as unit quaternions (``quaternions``), the cast of
  3.3.5 (Remark 3.3.7: within pi/2 of I <=> in the pi/4-cone about the identity quaternion).
* ``total_distance`` D (3.4.27) with per-edge distances, ``kinetic_energy`` H (3.4.42).
* ``roa_cone_deg``: the cone half-angle alpha (degrees) such that n(0) in C(alpha) and
  H(omega(0)) = H0 guarantee synchronization: Corollary 3.4.13 for a tree
  (V(x(0)) < d_min), Corollary 3.4.22 for any connected graph (V(x(0)) < d*). With
  per-edge distances f_k: d_min = min_k sup_s f_k(s) ((3.4.29): 2 gamma for f = gamma s),
  d* = min_k f_k(1 - cos(pi / (3 (N - 1)))) ((3.4.59): gamma (1 - cos(...))), and, since
  n in C(alpha) bounds every 1 - n_i^T n_j by 1 - cos(2 alpha) (Proposition 3.4.6), alpha
  solves sum_k f_k(1 - cos 2 alpha) + H0 = d_min (or d*). For equal linear distances this
  is (3.4.53) and (3.4.60) exactly when H0 = 0; with H0 > 0 the thesis's (3.4.60) divides
  by d_min where Theorem 3.4.21 needs d*: here H0 is held against the bound it must stay below.
* ``edge_residual`` |(B x I) E(n)|: zero exactly at the equilibria of (3.4.49);
  ``coplanarity`` the smallest singular value of [n_1 ... n_N] (0: a common plane,
  Theorems 3.4.18-3.4.19).
"""
from __future__ import annotations

import math

import numpy as np

from tps_control.geometry import rot_to_quat
from tps_sync.graphs import Graph
from tps_sync.torque import edge_error


def cone_basis(nu_bar) -> np.ndarray:
    """Q_nu_bar of Definition 3.3.13: columns completing nu_bar to an orthonormal basis."""
    nb = np.asarray(nu_bar, float)
    nb = nb / np.linalg.norm(nb)
    # the last columns of the SVD's U span the orthogonal complement of nu_bar
    u, _, _ = np.linalg.svd(nb.reshape(-1, 1))
    return u[:, 1:]


def cone_lyapunov(nu, nu_bar) -> float:
    """V(x) = max_i |x_i|^2 / 2 with x_i = Q^T nu_i (Definition 3.3.13, Theorem 3.3.17);
    ``nu`` is (N, n+1), every row in the open pi/2-cone about nu_bar (else ValueError)."""
    nu = np.atleast_2d(np.asarray(nu, float))
    nb = np.asarray(nu_bar, float) / np.linalg.norm(nu_bar)
    if np.any(nu @ nb <= 0.0):
        raise ValueError("a vector has left the open pi/2-cone about nu_bar: V is not defined there")
    x = nu @ cone_basis(nb)
    return float(0.5 * np.max(np.sum(x * x, axis=1)))


def quaternions(Rs, reference=(0.0, 0.0, 0.0, 1.0)) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotations, each with the sign that puts it on the
    reference's side (q^T q_ref >= 0): the S3 cast of 3.3.5."""
    ref = np.asarray(reference, float)
    q = np.array([rot_to_quat(R) for R in Rs])
    return q * np.where(q @ ref < 0.0, -1.0, 1.0)[:, None]


def total_distance(n, graph: Graph, distances) -> float:
    """D(n) = sum_k f_k(1 - n_i^T n_j) over the edges k = (i, j) (3.4.27)."""
    n = np.asarray(n, float)
    return float(sum(d(1.0 - float(n[i] @ n[j])) for (i, j), d in zip(graph.edges, distances)))


def kinetic_energy(omegas, inertias) -> float:
    """H = sum_i omega_i^T J_i omega_i / 2 (3.4.42), body rates and inertias."""
    return float(sum(0.5 * w @ J @ w for w, J in zip(np.asarray(omegas, float), inertias)))


def _sup(d, samples: int = 4001) -> float:
    if math.isinf(float(d(2.0))):
        return math.inf
    return float(max(d(float(s)) for s in np.linspace(0.0, 2.0, samples)))


def roa_cone_deg(graph: Graph, distances, H0: float = 0.0) -> float:
    """Cone half-angle (deg) of guaranteed synchronization (module docstring); 0 when H0
    already exceeds the bound. ``distances``: one per edge, in graph.edges order."""
    if len(distances) != graph.m:
        raise ValueError(f"{len(distances)} distances for {graph.m} edges")
    if not graph.is_connected():
        raise ValueError("the graph is not connected: no synchronization guarantee")
    H0 = float(H0)
    if not (math.isfinite(H0) and H0 >= 0.0):
        raise ValueError(f"H0 must be finite and >= 0, got {H0!r}")
    if graph.is_tree():
        bound = min(_sup(d) for d in distances)                      # d_min (3.4.29)
    else:
        s_star = 1.0 - math.cos(math.pi / (3.0 * (graph.n - 1)))
        bound = min(float(d(s_star)) for d in distances)             # d* (3.4.59)
    if not H0 < bound:
        return 0.0

    def V0(alpha):
        s = 1.0 - math.cos(2.0 * alpha)
        return sum(float(d(s)) for d in distances) + H0
    lo, hi = 0.0, math.pi / 2
    for _ in range(80):        # V0 increases with alpha on [0, pi/2]
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if V0(mid) < bound else (lo, mid)
    return math.degrees(lo)


def edge_residual(n, graph: Graph, distances) -> float:
    """|(B x I) E(n)|: per agent i, sum over its edges of +-e (zero at equilibrium (3.4.49))."""
    n = np.asarray(n, float)
    rows = np.zeros((graph.n, 3))
    for (i, j), d in zip(graph.edges, distances):
        e = edge_error(n[i], n[j], d)    # e(kn, kbar n): tail i, head j
        rows[i] += e
        rows[j] -= e
    return float(np.linalg.norm(rows))


def coplanarity(n) -> float:
    """Smallest singular value of the 3 x N matrix [n_1 ... n_N]: 0 iff a common plane."""
    return float(np.linalg.svd(np.asarray(n, float).T, compute_uv=False)[-1])


def max_neighbor_angle_deg(n, graph: Graph) -> float:
    n = np.asarray(n, float)
    return max(math.degrees(math.acos(min(1.0, max(-1.0, float(n[i] @ n[j]))))) for i, j in graph.edges)
