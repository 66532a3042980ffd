"""Chapter 3.4 in process: torque laws on the sphere. Figs 3.20 and 3.21 (ten rigid bodies on
the graph of Fig 3.19), V = D + H of (3.4.44), the torque bound (3.4.35), the regions of
attraction of Corollaries 3.4.13 and 3.4.22, the equilibria of Theorem 3.4.18."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tps_sync import Graph, linear, roa_cone_deg, s2_torque, tan_squared
from tps_sync.analysis import (coplanarity, edge_residual, kinetic_energy, max_neighbor_angle_deg,
                               total_distance)
from tps_sync.figures import fig_3_19_graph, fig_3_20_distances, random_inertias, rotation_in_cone
from tps_sync.simulate import fly_torque, measure_directions
from tps_sync.torque import is_principal_axis, torque_bound

E1, E2, E3 = np.eye(3)
GRAPH = fig_3_19_graph()
DIST = fig_3_20_distances(GRAPH)
K, SIGMA_X = 10.0, 1.0
SEED, DURATION = 2, 30.0


def setup(fig):
    """Fig 3.20: n_bar = e1 (agents 1-5), e2 (6-10), full torque (L_bar empty); Fig 3.21:
    agents 1-5 their largest principal axis with the constrained law (3.4.39), 6-10 e1."""
    rng = np.random.default_rng(SEED)
    J = random_inertias(10, rng)
    R0 = [Rotation.random(random_state=int(s)).as_matrix() for s in rng.integers(1 << 30, size=10)]
    if fig == 20:
        n_bar, constrained = [E1] * 5 + [E2] * 5, [False] * 10
    else:
        n_bar = [np.linalg.eigh(J[i])[1][:, -1] for i in range(5)] + [E1] * 5
        constrained = [True] * 5 + [False] * 5
    return J, R0, n_bar, constrained


def law(n_bar, constrained):
    def torque(i, Rs, ws, nbrs):
        return s2_torque(n_bar[i], measure_directions(Rs, n_bar, i, nbrs), ws[i],
                         [DIST[GRAPH.edge_index(i, j)] for j in nbrs], K, SIGMA_X,
                         constrained=constrained[i])
    return torque


@pytest.fixture(scope="module", params=[20, 21])
def figure(request):
    fig = request.param
    J, R0, n_bar, constrained = setup(fig)
    noise = [0.1 * np.max(np.linalg.eigvalsh(Ji)) * E3 for Ji in J]   # 0.1 lambda_i e3, body
    logs = {kind: fly_torque(R0, [np.zeros(3)] * 10, J, law(n_bar, constrained),
                             lambda i, t: GRAPH.neighbors(i), DURATION, dt=2e-2,
                             disturbance=noise if kind == "noise" else None, log_every=10)
            for kind in ("clean", "noise")}
    return fig, J, n_bar, logs


def test_synchronization_with_V_non_increasing_and_a_residual_under_noise(figure):
    """From random attitudes at rest (seed 2): without noise V = D + H never rises and the
    largest angle between neighbours falls below 1 deg by 30 s; with the constant 0.1 lambda_i
    body torque the group stays close, a residual of a few degrees (thesis: about 5 deg)."""
    fig, J, n_bar, logs = figure
    clean, noisy = logs["clean"], logs["noise"]
    n = clean.directions(n_bar)
    V = np.array([total_distance(x, GRAPH, DIST) + kinetic_energy(w, J) for x, w in zip(n, clean.omega)])
    angle = [max_neighbor_angle_deg(x, GRAPH) for x in n]
    residual = [max_neighbor_angle_deg(x, GRAPH) for x in noisy.directions(n_bar)[-20:]]
    print(f"Fig 3.{fig}: V {V[0]:.2f} -> {V[-1]:.4f}; neighbour angle {angle[0]:.1f} -> {angle[-1]:.3f} "
          f"deg; with noise {min(residual):.2f}-{max(residual):.2f} deg over the last 2 s")
    assert np.max(np.diff(V)) <= 1e-9 * V[0]
    assert angle[-1] < 1.0
    assert 1.0 < max(residual) < 10.0


def test_constrained_agents_get_no_torque_along_their_axis():
    """Fig 3.21's agents 1-5: n_bar_i a principal axis (3.4.40), (3.4.39) has T_i^T n_bar_i = 0;
    the full law (3.4.34) does not ((3.4.38): n_bar^T T = -n_bar^T sigma(omega))."""
    J, _, n_bar, _ = setup(21)
    rng = np.random.default_rng(0)
    for i in range(5):
        assert is_principal_axis(J[i], n_bar[i]) and not is_principal_axis(J[i], E1)
        h = [v / np.linalg.norm(v) for v in rng.normal(size=(3, 3))]
        w = rng.normal(size=3)
        T = s2_torque(n_bar[i], h, w, [linear(5.0)] * 3, K, SIGMA_X, constrained=True)
        full = s2_torque(n_bar[i], h, w, [linear(5.0)] * 3, K, SIGMA_X)
        assert abs(T @ n_bar[i]) < 1e-12 and abs(full @ n_bar[i]) > 1e-3


def test_torque_bound_3_4_35():
    """|T_i| <= k sigma_x + |N_i| gamma for linear distances, over random measurements."""
    rng = np.random.default_rng(1)
    d = [linear(5.0)] * 3
    bound = torque_bound(d, K, SIGMA_X)
    assert bound == pytest.approx(K * SIGMA_X + 3 * 5.0, rel=1e-6)
    worst = 0.0
    for _ in range(2000):
        h = [v / np.linalg.norm(v) for v in rng.normal(size=(3, 3))]
        T = s2_torque(E1, h, 100.0 * rng.normal(size=3), d, K, SIGMA_X)
        worst = max(worst, float(np.linalg.norm(T)))
    assert worst <= bound


def test_torque_bound_within_a_cone_is_finite_for_tan_squared():
    """tan_squared is unbounded at the antipode (bound inf); within angles <= theta_max the
    edge's |e| = f'(s) sin(theta) = 2 gamma sin(theta) / (1 + cos theta)^2 is increasing, so the
    bound is k sigma_x + its value at theta_max; measured torques from inside the cone stay below."""
    d = [tan_squared(10.0), linear(5.0)]
    assert torque_bound(d, K, SIGMA_X) == math.inf
    th = math.radians(60.0)
    s_max = 1.0 - math.cos(th)
    bound = torque_bound(d, K, SIGMA_X, s_max=s_max)
    assert bound == pytest.approx(K * SIGMA_X + 2 * 10.0 * math.sin(th) / (1 + math.cos(th)) ** 2
                                  + 5.0 * math.sin(th), rel=1e-6)
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(2000):
        h = [rotation_in_cone(rng, E1, th, n_bar=E1) @ E1 for _ in range(2)]
        worst = max(worst, float(np.linalg.norm(s2_torque(E1, h, 100.0 * rng.normal(size=3), d, K, SIGMA_X))))
    assert 0.9 * bound < worst <= bound
    with pytest.raises(ValueError, match="s_max"):
        torque_bound(d, K, SIGMA_X, s_max=0.0)


def test_regions_of_attraction_of_corollaries_3_4_13_and_3_4_22():
    """Fig 3.19's graph: about 1 deg (Corollary 3.4.22; the thesis: "C(~1 deg)"). Without
    edges (1, 2) and (6, 7) it is a tree: Corollary 3.4.13 gives 19.3 deg here; the thesis
    says "~18 deg", which is (3.4.53) with M = 10 (18.4 deg) where the tree has 9 edges."""
    a = roa_cone_deg(GRAPH, DIST)
    tree = GRAPH.without((0, 1), (5, 6))
    assert tree.is_tree() and not GRAPH.is_tree()
    b = roa_cone_deg(tree, fig_3_20_distances(tree))
    print(f"ROA: Fig 3.19 {a:.3f} deg, as a tree {b:.2f} deg")
    assert 0.9 < a < 1.1
    assert 17.0 < b < 20.0
    # equal linear distances: (3.4.53) and (3.4.60) in closed form
    lin = [linear(5.0)] * GRAPH.m
    assert roa_cone_deg(GRAPH, lin) == pytest.approx(
        math.degrees(0.5 * math.acos(1 - (1 - math.cos(math.pi / 27)) / 11)), rel=1e-6)
    assert roa_cone_deg(tree, [linear(5.0)] * 9) == pytest.approx(math.degrees(0.5 * math.acos(1 - 2 / 9)), rel=1e-6)
    assert roa_cone_deg(tree, [linear(5.0)] * 9, H0=10.0) == 0.0   # H0 >= d_min: no guarantee


def test_starts_inside_the_tree_cone_always_synchronize():
    """Random starts inside the tree's cone (Corollary 3.4.13), at rest: each converges (a
    chain of ten with linear coupling is slow: the angle falls tenfold in 15 s, steadily)."""
    tree = GRAPH.without((0, 1), (5, 6))
    dist = fig_3_20_distances(tree)
    alpha = math.radians(roa_cone_deg(tree, dist))
    J = random_inertias(10, np.random.default_rng(4))
    for seed in range(2):
        rng = np.random.default_rng(100 + seed)
        axis = rng.normal(size=3)
        R0 = [rotation_in_cone(rng, axis, alpha) for _ in range(10)]

        def torque(i, Rs, ws, nbrs):
            return s2_torque(E1, measure_directions(Rs, [E1] * 10, i, nbrs), ws[i],
                             [dist[tree.edge_index(i, j)] for j in nbrs], K, SIGMA_X)
        log = fly_torque(R0, [np.zeros(3)] * 10, J, torque, lambda i, t: tree.neighbors(i), 15.0, dt=2e-2,
                         log_every=25)
        n = log.directions([E1] * 10)
        angles = [max_neighbor_angle_deg(x, tree) for x in n]
        print(f"tree, start in the {math.degrees(alpha):.1f} deg cone: neighbour angle {angles[0]:.1f} -> "
              f"{angles[-1]:.2f} deg in 15 s")
        assert angles[-1] < 0.1 * angles[0] and np.all(np.diff(angles[len(angles) // 2:]) < 0)


def test_theorem_3_4_18_a_cycle_settles_in_a_plane_and_k4_has_a_tetrahedron():
    """Three agents on a cycle (one independent cycle) end in a common plane from any start;
    four on K4 (cycles sharing edges) have the regular tetrahedron as an equilibrium."""
    k3 = Graph(3, [(0, 1), (1, 2), (0, 2)])
    d3 = [linear(1.0)] * 3
    J = [np.eye(3)] * 3
    rng = np.random.default_rng(9)
    for _ in range(3):
        R0 = [Rotation.random(random_state=int(s)).as_matrix() for s in rng.integers(1 << 30, size=3)]

        def torque(i, Rs, ws, nbrs):
            return s2_torque(E1, measure_directions(Rs, [E1] * 3, i, nbrs), ws[i], [d3[0]] * len(nbrs), 2.0, 1.0)
        log = fly_torque(R0, [np.zeros(3)] * 3, J, torque, lambda i, t: k3.neighbors(i), 30.0, dt=1e-2,
                         log_every=100)
        n = log.directions([E1] * 3)
        assert coplanarity(n[0]) > 1e-3          # not planar to begin with
        assert coplanarity(n[-1]) < 1e-4
        assert edge_residual(n[-1], k3, d3) < 1e-3
    # the equilateral triangle in a plane is an equilibrium too
    tri = np.array([(math.cos(a), math.sin(a), 0.0) for a in (0.0, 2 * math.pi / 3, 4 * math.pi / 3)])
    assert edge_residual(tri, k3, d3) < 1e-12
    k4 = Graph(4, [(a, b) for a in range(4) for b in range(a + 1, 4)])
    assert not k4.has_only_independent_cycles() and k3.has_only_independent_cycles()
    tet = np.array([(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)], float) / math.sqrt(3)
    assert edge_residual(tet, k4, [linear(1.0)] * 6) < 1e-12
    assert coplanarity(tet) > 0.5


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="n_bar_i"):
        s2_torque((1.0, 0.0, 0.2), [E2], np.zeros(3), [linear(1.0)], K, SIGMA_X)
    with pytest.raises(ValueError, match="omega_i"):
        s2_torque(E1, [E2], (math.nan, 0, 0), [linear(1.0)], K, SIGMA_X)
    with pytest.raises(ValueError, match="antipodal"):
        s2_torque(E1, [-E1], np.zeros(3), [tan_squared(1.0)], K, SIGMA_X)
    with pytest.raises(ValueError, match="distances"):
        s2_torque(E1, [E2, E3], np.zeros(3), [linear(1.0)], K, SIGMA_X)
    # a plain callable works (slope by central difference)
    T = s2_torque(E1, [E2], np.zeros(3), [lambda s: 5.0 * s], K, SIGMA_X)
    assert np.allclose(T, 5.0 * np.cross(E1, E2), atol=1e-6)
