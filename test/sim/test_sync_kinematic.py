"""Chapter 3.3 in process: the kinematic laws on S2 and SO(3) (Fig 3.9, six agents on the
switching digraph of Fig 3.10), their frame invariance, V of Theorem 3.3.17."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tps_control.geometry import exp_so3
from tps_sync import consensus_rates, s2_rates, so3_rates
from tps_sync.analysis import cone_lyapunov, quaternions
from tps_sync.figures import fig_3_10_schedule, fig_3_9_weight, rotation_in_cone
from tps_sync.kinematic import constant_weight, rotation_angle
from tps_sync.simulate import fly_kinematic, measure_directions, measure_rotations

E1 = np.array((1.0, 0.0, 0.0))
DURATION = 12.0
SCHEDULE = fig_3_10_schedule(DURATION)


def s2_law(sim):
    def rates(i, Rs, nbrs):
        return s2_rates(E1, measure_directions(Rs, [E1] * 6, i, nbrs),
                        [fig_3_9_weight(i, j, sim) for j in nbrs])
    return rates


def so3_law(sim):
    def rates(i, Rs, nbrs):
        return so3_rates(measure_rotations(Rs, i, nbrs), [fig_3_9_weight(i, j, sim) for j in nbrs])
    return rates


def initial(kind, seed=7):
    rng = np.random.default_rng(seed)
    if kind == "s2":     # directions in an open pi/2-cone about (1, 0, 0)
        return [rotation_in_cone(rng, E1, math.pi / 2) for _ in range(6)]
    out = []             # rotations within pi/2 of I
    while len(out) < 6:
        v = rng.normal(size=3)
        out.append(exp_so3(v / np.linalg.norm(v) * rng.uniform(0.0, 0.98 * math.pi / 2)))
    return out


@pytest.fixture(scope="module", params=["s2", "so3"])
def flights(request):
    kind = request.param
    law = s2_law if kind == "s2" else so3_law
    R0 = initial(kind)
    return kind, {sim: fly_kinematic(R0, law(sim), SCHEDULE.neighbors, DURATION, dt=4e-3, log_every=5)
                  for sim in (1, 2)}


def spread_deg(log, kind):
    """Largest angle between any two agents at each logged time (deg)."""
    out = []
    for Rs in log.R:
        if kind == "s2":
            n = Rs @ E1
            out.append(max(math.degrees(math.acos(min(1.0, n[a] @ n[b]))) for a in range(6) for b in range(a)))
        else:
            out.append(max(math.degrees(rotation_angle(Rs[a].T @ Rs[b])) for a in range(6) for b in range(a)))
    return np.array(out)


def lyapunov(log, kind):
    if kind == "s2":
        return np.array([cone_lyapunov(Rs @ E1, E1) for Rs in log.R])
    return np.array([cone_lyapunov(quaternions(Rs), (0.0, 0.0, 0.0, 1.0)) for Rs in log.R])


def test_fig_3_9_synchronizes_with_V_non_increasing(flights):
    """Theorem 3.3.17 along both simulations: V = max_i |x_i|^2/2 never rises (to the
    integrator's 1e-10), the group synchronizes, and every vector converges to a constant
    (iii): over the last 2 s agent 1 moves less than 1e-4 rad."""
    kind, logs = flights
    for sim, log in logs.items():
        V = lyapunov(log, kind)
        spread = spread_deg(log, kind)
        print(f"Fig 3.9 {kind} sim {sim}: V {V[0]:.4f} -> {V[-1]:.4f}, spread {spread[0]:.1f} -> "
              f"{spread[-1]:.2e} deg")
        assert np.max(np.diff(V)) <= 1e-10
        if sim == 1:
            assert spread[-1] < 0.01
            late = log.t >= DURATION - 2.0
            R1 = log.R[late, 0]
            assert max(rotation_angle(R1[0].T @ R) for R in R1) < 1e-4
        else:   # g(0) = 0 on the odd agents: algebraic, slow (6 deg still after 40 s)
            assert spread[-1] < 0.7 * spread[np.searchsorted(log.t, 2.0)]


def test_simulation_1_converges_faster_than_simulation_2(flights):
    """As the thesis says: odd agents with g(0) = 0 (simulation 2) barely pull when close."""
    kind, logs = flights
    spreads = {sim: spread_deg(log, kind) for sim, log in logs.items()}
    t = logs[1].t
    for at in (3.0, 6.0, DURATION):
        k = min(np.searchsorted(t, at), len(t) - 1)
        print(f"{kind} t = {at:.0f} s: spread {spreads[1][k]:.3g} deg (sim 1), {spreads[2][k]:.3g} deg (sim 2)")
        assert spreads[1][k] < spreads[2][k]


def test_the_schedule_is_connected_and_switches_with_a_dwell_time():
    """Fig 3.10's digraph is connected at all times; each agent switches every 1 s (tau_D = 1 s
    with chatter bound 1) and the network satisfies Proposition 3.3.4's bound tau_D / N."""
    assert SCHEDULE.connected_until(DURATION)
    rep = SCHEDULE.dwell_report(DURATION)
    for i, r in rep["agents"].items():
        assert r.tau_d == pytest.approx(1.0) and r.min_gap == pytest.approx(1.0)
    assert rep["network"].tau_d >= rep["proposition_3_3_4_tau_d"] - 1e-12
    assert SCHEDULE.neighbors(0, 0.5) == (1,) and SCHEDULE.neighbors(0, 1.5) == (1, 3)
    assert SCHEDULE.neighbors(1, 0.5) == (2, 5) and SCHEDULE.neighbors(1, 1.6) == (2,)


def test_laws_use_only_relative_attitudes():
    """Rotating every agent's frame by one common rotation changes no command."""
    rng = np.random.default_rng(3)
    Rs = [Rotation.random(random_state=int(s)).as_matrix() for s in rng.integers(1 << 30, size=4)]
    n_bars = [v / np.linalg.norm(v) for v in rng.normal(size=(4, 3))]
    weights = [constant_weight(1.0 + j) for j in range(3)]
    Q = Rotation.random(random_state=5).as_matrix()
    for i in range(4):
        nbrs = [j for j in range(4) if j != i]
        a = so3_rates(measure_rotations(Rs, i, nbrs), weights)
        b = so3_rates(measure_rotations([Q @ R for R in Rs], i, nbrs), weights)
        assert np.allclose(a, b, atol=1e-12)
        a = s2_rates(n_bars[i], measure_directions(Rs, n_bars, i, nbrs), weights)
        b = s2_rates(n_bars[i], measure_directions([Q @ R for R in Rs], n_bars, i, nbrs), weights)
        assert np.allclose(a, b, atol=1e-12)
        assert abs(a @ n_bars[i]) < 1e-12       # (3.3.33) is orthogonal to n_bar_i


def test_signs_move_each_agent_towards_its_neighbour():
    """Two agents: R_i' = R_i S(omega_i) with (3.3.16) shrinks the relative angle at the rate
    w (small angles), and (3.3.30) turns n_i towards n_j: d/dt n_i^T n_j > 0."""
    phi = np.array((0.0, 0.0, 0.1))
    R1, R2 = np.eye(3), exp_so3(phi)
    w = so3_rates([R1.T @ R2], [constant_weight(2.0)])
    assert np.allclose(w, 2.0 * math.sin(0.1) * np.array((0, 0, 1.0)))
    n_bar = E1
    h = R1.T @ R2 @ n_bar
    w = s2_rates(n_bar, [h], [constant_weight(1.0)])
    n_dot = R1 @ np.cross(w, n_bar)
    assert n_dot @ (R2 @ n_bar) > 0.0


def test_consensus_in_Rn_and_bad_input():
    x = np.array([0.0, 1.0])
    r = consensus_rates(x, [np.array([2.0, 1.0]), np.array([0.0, 0.0])], [constant_weight(1.0)] * 2)
    assert np.allclose(r, (2.0, -1.0))
    with pytest.raises(ValueError, match="rotation"):
        so3_rates([np.diag((1.0, 1.0, -1.0))], [constant_weight(1.0)])
    with pytest.raises(ValueError, match="unit"):
        s2_rates((1.0, 0.0, 0.1), [E1], [constant_weight(1.0)])
    with pytest.raises(ValueError, match="h_ij"):
        s2_rates(E1, [(math.nan, 0, 0)], [constant_weight(1.0)])
    with pytest.raises(ValueError, match="weights"):
        s2_rates(E1, [(0.0, 1.0, 0.0)], [lambda th: -1.0])
    with pytest.raises(ValueError, match="2 neighbour"):
        s2_rates(E1, [(0.0, 1.0, 0.0)] * 2, [constant_weight(1.0)])
