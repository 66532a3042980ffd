"""The multi-vehicle world (tps_sim_bridge.plant.world) and its new kinds on both engines:
the attitude stand (fixed pivot, free rotation, angular momentum), two quadrotors on one
load (statics, the linearized swing frequency, a cable going slack), the N = 1 world as
the single-vehicle backend, several vehicles in one world."""
import math

import numpy as np
import pytest

from tps_control.geometry import exp_so3
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.two_quad_load import equilibrium, hanging_load_position, swing_frequencies
from tps_sim_bridge.plant.world import Entry, World, build_world

PRM = QuadrotorPlantParams()            # IRIS: 1.442 kg, the RotorS inertia (non-physical: armature split in MuJoCo)
ENGINES = ("model", "mujoco")
G = 9.81


# -- attitude stand ---------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_attitude_stand_turns_freely_about_a_fixed_pivot_and_keeps_its_angular_momentum(engine):
    p0 = np.array((1.0, -2.0, 1.5))
    st = QuadrotorState(p=p0.copy(), R=exp_so3(np.array((0.3, -0.2, 1.0))), omega=np.array((2.0, -1.0, 0.5)))
    b = make_backend(engine, "attitude_stand", params=PRM, state=st)
    h0, e0 = b.angular_momentum(), float(st.omega @ PRM.inertia @ st.omega) / 2
    worst = 0.0
    for k in range(3000):                 # 3 s torque-free at 1 kHz, thrust at hover
        b.step(1e-3, PRM.mass * G, np.zeros(3))
        worst = max(worst, float(np.linalg.norm(b.vehicle().p - p0)))
    s = b.vehicle()
    assert worst <= 1e-9 and np.all(s.v == 0.0) and not b.on_ground
    assert np.linalg.norm(b.angular_momentum() - h0) <= 1e-7 * np.linalg.norm(h0), (b.angular_momentum(), h0)
    assert math.isclose(float(s.omega @ PRM.inertia @ s.omega) / 2, e0, rel_tol=1e-7)
    assert np.linalg.norm(s.omega - st.omega) > 0.1   # it did tumble (asymmetric inertia)
    b.apply_impulse("uav1", (5.0, 0.0, 0.0))          # through the pivot: the stand takes it
    b.step(1e-3, 0.0, np.zeros(3))
    assert np.linalg.norm(b.vehicle().p - p0) <= 1e-9


@pytest.mark.parametrize("engine", ENGINES)
def test_attitude_stand_torque_about_z_spins_it_at_tau_over_J(engine):
    b = make_backend(engine, "attitude_stand", params=PRM)
    tau = 0.05
    for _ in range(500):
        b.step(1e-3, 0.0, np.array((0.0, 0.0, tau)))
    assert math.isclose(b.vehicle().omega[2], tau / PRM.inertia[2, 2] * 0.5, rel_tol=1e-6)


# -- two quadrotors, one load -----------------------------------------------------------------
P1, P2, L, m_LOAD = np.array((-0.6, 0.0, 2.0)), np.array((0.6, 0.0, 2.0)), 1.0, 0.5


def _tilted(thrust_vector) -> np.ndarray:
    z = thrust_vector / np.linalg.norm(thrust_vector)
    x = np.cross((0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


def hanging(engine, dy=0.0):
    """Both vehicles holding the load at rest (thrust vectors of the statics); dy: the load
    displaced out of the plane, the vehicles back by m dy / (2 M) each (centre of mass kept)."""
    p = hanging_load_position(P1, P2, L, L)
    _, F = equilibrium(P1, P2, p, (PRM.mass, PRM.mass), m_LOAD)
    back = np.array((0.0, -m_LOAD * dy / (2 * PRM.mass), 0.0))
    rel = dy * (1 + m_LOAD / (2 * PRM.mass))
    load_at = np.array((0.0, dy, P1[2] - math.sqrt(L * L - 0.36 - rel * rel)))
    states = [QuadrotorState(p=P + back, R=_tilted(f)) for P, f in zip((P1, P2), F)]
    b = make_backend(engine, "two_quad_load", params=(PRM, PRM), states=states, load_mass=m_LOAD,
                     cable_lengths=(L, L), load_position=load_at)
    return b, [float(np.linalg.norm(f)) for f in F]


def test_linearized_swing_frequency_is_the_fixed_support_pendulum_when_the_vehicles_are_heavy():
    """Independent check of swing_frequencies: vehicles of 1e9 kg are fixed supports; the
    load then swings about the line P1 P2 as a pendulum of length r (its distance to that
    line), omega = sqrt(g / r)."""
    p = hanging_load_position(P1, P2, L, L)
    r = math.sqrt(L * L - 0.6 ** 2)
    assert np.allclose(p, (0.0, 0.0, 2.0 - r))
    w = swing_frequencies(P1, P2, p, (1e9, 1e9), m_LOAD)
    assert math.isclose(w[-1], math.sqrt(G / r), rel_tol=1e-9)
    assert np.all(w[:-1] < 1e-3)


@pytest.mark.parametrize("engine", ENGINES)
def test_two_quad_load_hangs_at_rest_with_equal_tensions(engine):
    b, thrusts = hanging(engine)
    beta = math.asin(0.6 / L)                        # cable angle from the vertical
    expected = m_LOAD * G / (2 * math.cos(beta))     # load statics, by hand
    for _ in range(1000):
        b.step_vehicles(1e-3, thrusts, [np.zeros(3)] * 2)
    T1, T2 = b.cable_tensions(thrusts)
    assert math.isclose(T1, T2, rel_tol=1e-9), (T1, T2)
    assert math.isclose(T1, expected, rel_tol=1e-6 if engine == "model" else 1e-3), (T1, expected)
    for i, P in enumerate((P1, P2)):
        assert np.linalg.norm(b.vehicle_state(i).p - P) < (1e-12 if engine == "model" else 1e-5)


def _swing_frequency(b, seconds=12.0, h=1e-3) -> float:
    ts, ys = [], []
    for _ in range(int(seconds / h)):
        b.step_vehicles(h, THRUSTS, [np.zeros(3)] * 2)
        ts.append(b.t)
        ys.append(b.body_poses()["load"][0][1])
    ts, ys = np.array(ts), np.array(ys)
    i = np.where((ys[:-1] < 0.0) & (ys[1:] >= 0.0))[0]
    tc = ts[i] - ys[i] * (ts[i + 1] - ts[i]) / (ys[i + 1] - ys[i])
    return 2 * math.pi * (len(tc) - 1) / (tc[-1] - tc[0])


THRUSTS = hanging("model")[1]


@pytest.mark.parametrize("engine", ENGINES)
def test_two_quad_load_swings_at_the_linearized_frequency(engine):
    b, _ = hanging(engine, dy=1e-3)
    p = hanging_load_position(P1, P2, L, L)
    expected = swing_frequencies(P1, P2, p, (PRM.mass, PRM.mass), m_LOAD)[-1]   # out of plane
    measured = _swing_frequency(b)
    assert math.isclose(measured, expected, rel_tol=1e-4), (measured, expected)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_cable_goes_slack_when_its_vehicle_moves_toward_the_load(engine):
    b, thrusts = hanging(engine)
    p = b.body_poses()["load"][0]
    toward = (p - P1) / np.linalg.norm(p - P1)
    b.apply_impulse("uav1", PRM.mass * 1.0 * toward)   # vehicle 1 at 1 m/s toward the load
    for _ in range(100):
        b.step_vehicles(1e-3, thrusts, [np.zeros(3)] * 2)
    T1, T2 = b.cable_tensions(thrusts)
    d1 = float(np.linalg.norm(b.vehicle_state(0).p - b.body_poses()["load"][0]))
    assert T1 == 0.0 and d1 < L - 0.05, (T1, d1)
    assert T2 > 0.5 * m_LOAD * G                       # the other cable carries the load alone


# -- the world ---------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_a_world_of_one_is_the_single_vehicle_backend(engine):
    st = QuadrotorState(p=np.array((0.0, 0.0, 1.0)), R=exp_so3(np.array((0.1, 0.0, 0.2))))
    single = make_backend(engine, "slung_load", params=PRM, state=st, load_mass=0.144, cable_length=0.5)
    world = build_world(engine, [Entry("slung_load", ("uav1",), PRM, (st,), dict(load_mass=0.144, cable_length=0.5))])
    assert world.vehicle_names == ("uav1",) and set(world.body_poses()) == {"uav1", "load"}
    for k in range(400):
        u = (15.0 + math.sin(0.01 * k), np.array((0.01, -0.02, 0.005)) * math.cos(0.02 * k))
        single.step(1e-3, *u)
        world.slots[0].step(1e-3, *u)
        world.advance()
    a, w = single.vehicle(), world.vehicle(0)
    assert np.array_equal(a.p, w.p) and np.array_equal(a.R, w.R)
    assert np.array_equal(single.body_poses()["load"][0], world.body_poses()["load"][0])


@pytest.mark.parametrize("engine", ENGINES)
def test_a_world_holds_several_kinds_with_their_own_bodies(engine):
    entries = [Entry("quadrotor", ("uav1",), PRM, (QuadrotorState(p=np.array((0.0, 0.0, 0.0))),)),
               Entry("slung_load", ("uav2",), PRM, (QuadrotorState(p=np.array((3.0, 0.0, 0.0))),)),
               Entry("attitude_stand", ("stand1",), PRM, (QuadrotorState(p=np.array((-3.0, 0.0, 1.0))),)),
               Entry("two_quad_load", ("uav3", "uav4"), PRM,
                     (QuadrotorState(p=np.array((0.0, 5.0, 2.0))), QuadrotorState(p=np.array((1.0, 5.0, 2.0)))))]
    world = build_world(engine, entries)
    assert world.vehicle_names == ("uav1", "uav2", "stand1", "uav3", "uav4")
    assert set(world.body_poses()) == {"uav1", "uav2", "uav2_load", "stand1", "uav3", "uav4", "uav3_load"}
    hover = PRM.mass * G * 1.2                          # uav1 climbs; the others get nothing
    for _ in range(500):
        world.step(1e-3, [hover, 0.0, 0.0, 0.0, 0.0], [np.zeros(3)] * 5)
    z = {n: world.vehicle(i).p[2] for i, n in enumerate(world.vehicle_names)}
    assert z["uav1"] == pytest.approx(0.5 * 0.2 * G * 0.5 ** 2, abs=0.02)   # 0.2 g up for 0.5 s
    assert abs(z["uav2"]) < 1e-3 and z["stand1"] == pytest.approx(1.0, abs=1e-9)
    assert z["uav3"] < 2.0 - 0.5 * G * 0.25 * 0.9                           # falling
    world.apply_impulse("uav2_load", (0.0, 0.0, 0.01))
    with pytest.raises(ValueError, match="unknown body"):
        world.apply_impulse("nobody", (0.0, 0.0, 1.0))


def test_duplicate_bodies_and_bad_kinds_are_refused_by_name():
    with pytest.raises(ValueError, match="appears twice"):
        World([make_backend("model", "quadrotor"), make_backend("model", "quadrotor")])
    with pytest.raises(ValueError, match="unknown vehicle kind 'hexacopter'"):
        Entry("hexacopter", ("uav1",))
    with pytest.raises(ValueError, match="two_quad_load has 2 vehicle"):
        Entry("two_quad_load", ("uav1",))
