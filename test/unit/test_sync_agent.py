"""tps_sync.agent: the sync_agent node's core. The law sees only relative attitudes (a common
rotation of the world changes no command); neighbours come and go by freshness with a dwell;
bad input is dropped with a count, never a NaN command; a group of agents wired only through
their messages synchronizes."""
import math

import numpy as np
import pytest

from tps_control.geometry import exp_so3, rot_to_quat
from tps_sync import s2_rates, so3_rates
from tps_sync.agent import AgentConfig, SyncAgent
from tps_sync.kinematic import constant_weight

E3 = np.array((0.0, 0.0, 1.0))


def _agent(law="kinematic_s2", **kw):
    return SyncAgent(AgentConfig("a1", ("a2", "a3"), law=law, **kw))


def _feed(agent, R_own, Rs, t=1.0, now=1.0):
    agent.own(t, rot_to_quat(R_own))
    for name, R in Rs.items():
        assert agent.neighbour(name, t, rot_to_quat(R), R @ agent.n_bar, now)


@pytest.mark.parametrize("law", ["kinematic_s2", "kinematic_so3"])
def test_commands_are_the_laws_of_the_relative_attitudes_and_ignore_the_world_frame(law):
    rng = np.random.default_rng(3)
    R1, R2, R3 = (exp_so3(rng.normal(size=3) * 0.4) for _ in range(3))
    a = _agent(law, rate_max=10.0, dwell_s=0.0)
    _feed(a, R1, {"a2": R2, "a3": R3})
    w = a.command(1.0)
    w1 = constant_weight(1.0)
    if law == "kinematic_s2":   # (3.3.30) with h_ij = R_i^T R_j n_bar_j, computed by hand here
        expected = s2_rates(E3, [R1.T @ R2 @ E3, R1.T @ R3 @ E3], [w1, w1])
    else:                       # (3.3.16) with h_ij = R_i^T R_j
        expected = so3_rates([R1.T @ R2, R1.T @ R3], [w1, w1])
    assert np.allclose(w, expected, atol=1e-12) and np.linalg.norm(w) > 0.05
    Q = exp_so3(np.array((1.0, -2.0, 0.5)))         # the world turned: the same command
    b = _agent(law, rate_max=10.0, dwell_s=0.0)
    _feed(b, Q @ R1, {"a2": Q @ R2, "a3": Q @ R3})
    assert np.allclose(b.command(1.0), w, atol=1e-9)


def test_saturation_is_per_axis_and_flagged():
    a = _agent(rate_max=0.1, dwell_s=0.0, gain=5.0)
    _feed(a, np.eye(3), {"a2": exp_so3(np.array((1.0, 0.0, 0.0))), "a3": exp_so3(np.array((0.0, 1.2, 0.0)))})
    w = a.command(1.0)
    assert np.max(np.abs(w)) == pytest.approx(0.1) and a.diag.saturated


def test_a_silent_neighbour_is_dropped_at_once_and_a_new_one_waits_for_the_dwell():
    a = _agent(timeout_s=0.2, dwell_s=0.5)
    R = exp_so3(np.array((0.3, 0.0, 0.0)))
    a.own(0.0, rot_to_quat(np.eye(3)))
    a.neighbour("a2", 0.0, rot_to_quat(R), R @ E3, 0.0)
    assert a.active(0.0) == ("a2",)                  # the first set is taken at once
    a.neighbour("a3", 0.1, rot_to_quat(R), R @ E3, 0.1)
    assert a.active(0.1) == ("a2",)                  # a3 waits: 0.1 s after the last change
    a.neighbour("a3", 0.55, rot_to_quat(R), R @ E3, 0.55)
    a.neighbour("a2", 0.55, rot_to_quat(R), R @ E3, 0.55)
    assert a.active(0.55) == ("a2", "a3")           # dwell passed
    a.neighbour("a3", 0.7, rot_to_quat(R), R @ E3, 0.7)
    assert a.active(0.8) == ("a3",)                  # a2 silent 0.25 s > timeout: gone at once
    assert a.diag.dropped["stale"] == 1
    a.own(0.8, rot_to_quat(np.eye(3)))
    assert a.command(1.2) is None                    # own odometry stale: no command


def test_bad_input_is_dropped_and_counted_never_a_nan_command():
    a = _agent(dwell_s=0.0)
    assert not a.own(1.0, (0.0, 0.0, 0.0, 0.5))               # not a unit quaternion
    assert a.command(1.0) is None
    assert a.own(1.0, (0.0, 0.0, 0.0, 1.0))
    q = (0.0, 0.0, 0.0, 1.0)
    assert not a.neighbour("a9", 1.0, q, E3, 1.0)              # not in the graph
    assert not a.neighbour("a2", 1.0, (math.nan, 0.0, 0.0, 1.0), E3, 1.0)
    assert not a.neighbour("a2", 1.0, q, (0.0, 0.0, 2.0), 1.0)  # not a unit direction
    assert not a.neighbour("a2", 2.0, q, E3, 1.0)              # from the future
    assert a.diag.dropped == {"unknown": 1, "invalid": 3, "future": 1, "stale": 0}
    w = a.command(1.0)
    assert np.all(np.isfinite(w)) and np.all(w == 0.0) and a.diag.neighbours == ()


def test_bad_configuration_is_refused_by_name():
    with pytest.raises(ValueError, match="n_bar"):
        AgentConfig("a1", ("a2",), n_bar=(0.0, 0.0, 2.0))
    with pytest.raises(ValueError, match="neighbours"):
        AgentConfig("a1", ("a1",))
    with pytest.raises(ValueError, match="law"):
        AgentConfig("a1", ("a2",), law="torque_so3")
    with pytest.raises(ValueError, match="not a principal axis"):
        AgentConfig("a1", ("a2",), law="torque_s2_constrained", n_bar=(0.6, 0.0, 0.8), inertia=(1.0, 2.0, 3.0))
    AgentConfig("a1", ("a2",), law="torque_s2_constrained", n_bar=(0.0, 0.0, 1.0), inertia=(1.0, 2.0, 3.0))


def test_six_agents_on_a_cycle_synchronize_through_their_messages_alone():
    """Six SyncAgents, each fed only its own attitude and its two cycle neighbours' messages
    (one sample of delay, like the topics), integrated R_i' = R_i S(omega_i): the thrust axes
    align from within a 45 deg cone."""
    rng = np.random.default_rng(7)
    names = [f"a{i}" for i in range(6)]
    agents = [SyncAgent(AgentConfig(n, (names[i - 1], names[(i + 1) % 6]), rate_max=2.0, dwell_s=0.0))
              for i, n in enumerate(names)]
    Rs = []
    for _ in names:
        axis = rng.normal(size=3)
        axis[2] = 0.0
        Rs.append(exp_so3(axis / np.linalg.norm(axis) * rng.uniform(0.2, 0.78)))
    dt, t = 0.01, 0.0

    def spread():
        d = [R @ E3 for R in Rs]
        return max(math.degrees(math.acos(min(1.0, float(x @ y)))) for x in d for y in d)

    start = spread()
    for _ in range(1000):                     # 10 s at 100 Hz
        msgs = [(n, rot_to_quat(R), R @ E3) for n, R in zip(names, Rs)]
        t += dt
        for ag, R in zip(agents, Rs):
            ag.own(t, rot_to_quat(R))
            for n, q, d in msgs:
                if n in ag.cfg.neighbours:
                    ag.neighbour(n, t - dt, q, d, t)
        omegas = [ag.command(t) for ag in agents]
        Rs = [R @ exp_so3(w * dt) for R, w in zip(Rs, omegas)]
    assert start > 20.0 and spread() < 0.5, (start, spread())


def test_heading_law_aligns_headings_from_relative_headings_only():
    """law heading: three agents (a complete graph) whose headings follow their references
    through a yaw loop psi' = k (psi_star - psi) + psi_star' (k = 2 /s): they align; a common
    turn about the vertical changes no rate; the reference stays psi + lead u (no wind-up)."""
    from tps_control.geometry import rot_z
    names = ("h1", "h2", "h3")
    agents = [SyncAgent(AgentConfig(n, tuple(m for m in names if m != n), law="heading", rate_max=2.0,
                                    dwell_s=0.0, heading_lead_s=0.5)) for n in names]

    def feed(psi, t):
        for ag, p in zip(agents, psi):
            ag.own(t, rot_to_quat(rot_z(p)))
            for n, q in zip(names, psi):
                if n != ag.cfg.name:
                    ag.neighbour(n, t, rot_to_quat(rot_z(q)), E3, t)
        return [ag.heading_command(t) for ag in agents]

    psi = [0.3, -1.2, 2.5]
    refs = feed(psi, 0.0)
    turned = feed([p + 1.0 for p in psi], 0.0)
    assert np.allclose([r[1] for r in refs], [r[1] for r in turned], atol=1e-12)
    assert max(abs(r[1]) for r in refs) > 0.1
    for (ref, rate), p in zip(refs, psi):
        assert math.isclose(math.remainder(ref - p - 0.5 * rate, 2 * math.pi), 0.0, abs_tol=1e-12)
    t, dt = 0.0, 0.01
    for _ in range(1500):
        refs = feed(psi, t)
        psi = [p + dt * (2.0 * math.remainder(r - p, 2 * math.pi) + rate) for p, (r, rate) in zip(psi, refs)]
        t += dt
    spread = max(abs(math.remainder(a - b, 2 * math.pi)) for a in psi for b in psi)
    assert math.degrees(spread) < 0.5, psi


def test_external_yaw_replaces_the_trajectory_yaw_while_fresh():
    from tps_control.trajectories import ExternalYaw, Hover
    base = Hover((1.0, 2.0, 3.0), yaw=0.4, yaw_rate=0.1)
    t = ExternalYaw(base, timeout_s=0.5)
    t.now(100.0)
    s = t.sample(2.0)
    assert np.allclose(s.yaw, (0.6, 0.1, 0.0)) and np.allclose(s.derivs[0], (1.0, 2.0, 3.0))   # none yet
    t.reference(100.0, -1.0, 0.2)
    t.now(100.25)
    assert np.allclose(t.sample(2.0).yaw, (-1.0 + 0.05, 0.2, 0.0))                       # extrapolated
    t.now(100.6)
    assert np.allclose(t.sample(2.0).yaw, (0.6, 0.1, 0.0))                                # stale: the base's


@pytest.mark.parametrize("law", ["torque_s2", "torque_s2_constrained"])
def test_torque_laws_are_3_4_34_and_3_4_39_of_the_relative_directions(law):
    from tps_sync import linear, s2_torque
    rng = np.random.default_rng(5)
    R1, R2, R3 = (exp_so3(rng.normal(size=3) * 0.5) for _ in range(3))
    w = np.array((0.3, -0.2, 0.4))
    kw = dict(law=law, rate_max=100.0, dwell_s=0.0, distance_gamma=2.0, k_omega=3.0, sigma_x=0.5,
              inertia=(1.0, 2.0, 3.0))
    a = _agent(**kw)
    _feed(a, R1, {"a2": R2, "a3": R3})
    T = a.torque_command(1.0, w)
    expected = s2_torque(E3, [R1.T @ R2 @ E3, R1.T @ R3 @ E3], w, [linear(2.0)] * 2, 3.0, 0.5,
                         constrained=law == "torque_s2_constrained")
    assert np.allclose(T, expected, atol=1e-12) and np.linalg.norm(T) > 0.1
    Q = exp_so3(np.array((0.7, 0.1, -1.3)))
    b = _agent(**kw)
    _feed(b, Q @ R1, {"a2": Q @ R2, "a3": Q @ R3})
    assert np.allclose(b.torque_command(1.0, w), T, atol=1e-9)       # body rates are body quantities
    assert a.torque_command(1.0, (math.nan, 0.0, 0.0)) is None         # a bad rate: no command


def _fig_3_9_agents(sim, law):
    """Fig 3.9's six agents as sync_agent configurations: per-edge weights g_ij (3.3.9) and
    each agent's own period-2 schedule of Fig 3.10 (set a, at 1/i set b, at 1 + 1/i set a)."""
    from tps_sync.figures import FIG_3_10_SETS
    names = [f"a{i}" for i in range(6)]
    agents = []
    for i, (a, b) in enumerate(FIG_3_10_SETS):
        nbrs = tuple(sorted(set(a) | set(b)))
        kind = "constant" if (i + 1) % 2 == 0 else ("2_minus_cos" if sim == 1 else "1_minus_cos")
        sched = [(0.0, [names[j] for j in a]), (1.0 / (i + 1), [names[j] for j in b])]
        if 1.0 + 1.0 / (i + 1) < 2.0:
            sched.append((1.0 + 1.0 / (i + 1), [names[j] for j in a]))
        agents.append(SyncAgent(AgentConfig(
            names[i], tuple(names[j] for j in nbrs), law=law, n_bar=(1.0, 0.0, 0.0), rate_max=100.0,
            dwell_s=0.5, edge_weights=(kind,) * len(nbrs), edge_gains=tuple(float(j + 1) for j in nbrs),
            schedule=tuple(sched), schedule_period_s=2.0)))
    return names, agents


@pytest.mark.parametrize("law", ["kinematic_s2", "kinematic_so3"])
def test_fig_3_9_through_agents_with_edge_weights_and_schedules_is_the_librarys_simulation(law):
    """The six agents' own schedules and per-edge weights, fed only messages, fly the same
    trajectories as the library's Fig 3.9 simulation on the schedule of Fig 3.10 (3.3.9); the
    dwell of 0.5 s does not delay a scheduled switch."""
    from tps_sync.figures import fig_3_10_schedule, fig_3_9_weight
    from tps_sync.simulate import fly_kinematic, measure_directions, measure_rotations
    from tps_sync.figures import rotation_in_cone
    e1 = np.array((1.0, 0.0, 0.0))
    R0 = [rotation_in_cone(np.random.default_rng(3 + k), e1, 1.2) for k in range(6)]
    duration, sim = 4.0, 1
    sched = fig_3_10_schedule(duration)

    def library(i, Rs, nbrs):
        w = [fig_3_9_weight(i, j, sim) for j in nbrs]
        if law == "kinematic_s2":
            return s2_rates(e1, measure_directions(Rs, [e1] * 6, i, nbrs), w)
        return so3_rates(measure_rotations(Rs, i, nbrs), w)

    names, agents = _fig_3_9_agents(sim, law)
    clock = {"t": 0.0}

    def step_start(i, t):            # the library samples the graph at each step's start
        clock["t"] = t
        return ()

    def through_agents(i, Rs, _):
        t, ag = clock["t"], agents[i]
        ag.own(t, rot_to_quat(Rs[i]))
        for j, n in enumerate(names):
            if n in ag.cfg.neighbours:
                assert ag.neighbour(n, t, rot_to_quat(Rs[j]), Rs[j] @ e1, t)
        return ag.command(t)

    ref = fly_kinematic(R0, library, sched.neighbors, duration, dt=0.01, log_every=10)
    got = fly_kinematic(R0, through_agents, step_start, duration, dt=0.01, log_every=10)
    assert np.max(np.abs(got.R - ref.R)) < 1e-9
    assert np.max(np.abs(ref.R[-1] - ref.R[0])) > 0.3          # it did move
    for i, ag in enumerate(agents):                              # its schedule is the figure's
        assert ag.schedule_dwell(duration).switches == len(sched.switch_times(i, duration))
        assert ag.schedule_dwell(duration).tau_d == pytest.approx(1.0)


def test_schedule_switches_at_once_and_freshness_and_dwell_apply_within_it():
    R = exp_so3(np.array((0.3, 0.0, 0.0)))
    a = _agent(dwell_s=0.5, timeout_s=0.2, schedule=((0.0, ("a2",)), (1.0, ("a2", "a3"))),
               schedule_start_s=10.0)
    for t in (10.0, 10.5, 10.95):
        a.own(t, rot_to_quat(np.eye(3)))
        a.neighbour("a2", t, rot_to_quat(R), R @ E3, t)
        a.neighbour("a3", t, rot_to_quat(R), R @ E3, t)
        assert a.active(t) == ("a2",)                 # a3 fresh, but not scheduled before 11 s
    a.neighbour("a2", 11.0, rot_to_quat(R), R @ E3, 11.0)
    a.neighbour("a3", 11.0, rot_to_quat(R), R @ E3, 11.0)
    assert a.active(11.0) == ("a2", "a3")             # the switch at once, dwell or not
    assert a.active(11.25) == ()                      # both stale (> 0.2 s): dropped at once
    a.neighbour("a3", 11.3, rot_to_quat(R), R @ E3, 11.3)
    assert a.active(11.3) == ()                       # back, but within the dwell (0.5 s)
    a.neighbour("a3", 11.76, rot_to_quat(R), R @ E3, 11.76)
    assert a.active(11.76) == ("a3",)
    assert a.scheduled(5.0) == ("a2",) and a.scheduled(1e6) == ("a2", "a3")   # once: the last holds


def test_per_edge_distances_are_the_torque_laws_f_ij():
    from tps_sync import linear, s2_torque, tan_squared
    rng = np.random.default_rng(9)
    R1, R2, R3 = (exp_so3(rng.normal(size=3) * 0.5) for _ in range(3))
    w = np.array((0.1, 0.2, -0.3))
    a = _agent("torque_s2", rate_max=100.0, dwell_s=0.0, edge_distances=("tan_squared", "linear"),
               edge_distance_gammas=(10.0, 5.0), k_omega=2.0)
    _feed(a, R1, {"a2": R2, "a3": R3})
    expected = s2_torque(E3, [R1.T @ R2 @ E3, R1.T @ R3 @ E3], w, [tan_squared(10.0), linear(5.0)], 2.0, 1.0)
    uniform = s2_torque(E3, [R1.T @ R2 @ E3, R1.T @ R3 @ E3], w, [linear(1.0)] * 2, 2.0, 1.0)
    T = a.torque_command(1.0, w)
    assert np.allclose(T, expected, atol=1e-12) and not np.allclose(T, uniform, atol=1e-3)


def test_command_rate_is_phase_locked_to_the_samples():
    from tps_sync.agent import CommandRate
    rng = np.random.default_rng(1)
    r = CommandRate(50.0)                         # 200 Hz samples with 1 ms jitter: 50 Hz, not 40
    ts = [k * 0.005 + rng.uniform(-1e-3, 1e-3) for k in range(2000)]
    sent = [t for t in ts if r(t)]
    assert len(sent) == pytest.approx(500, abs=1) and min(np.diff(sent)) > 0.012
    r = CommandRate(50.0)                         # after a gap it restarts from the sample
    assert r(0.0) and not r(0.005) and r(0.02) and r(5.0) and not r(5.015) and r(5.02)
    every = CommandRate(0.0)
    assert all(every(t) for t in ts[:50])


@pytest.mark.parametrize("kw, name", [
    (dict(edge_gains=(1.0,)), "edge_gains"),
    (dict(edge_weights=("constant", "cubic")), "edge_weights"),
    (dict(edge_distance_gammas=(1.0, -2.0)), "edge_distance_gammas"),
    (dict(schedule=((0.5, ("a2",)),)), "schedule"),
    (dict(schedule=((0.0, ("a2",)), (0.0, ("a3",)))), "schedule"),
    (dict(schedule=((0.0, ("a9",)),)), "schedule names"),
    (dict(schedule=((0.0, ("a2",)), (2.0, ("a3",))), schedule_period_s=2.0), "schedule"),
])
def test_bad_edge_and_schedule_configuration_is_refused_by_name(kw, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        AgentConfig("a1", ("a2", "a3"), **kw)
