"""Model backend ("model", "slung_load"): rigid-body quadrotor + load on a slack-able cable.
Constraint and energy, pendulum frequency, free fall, hover, slack + inelastic re-tension,
torque-free tumbling, ground, impulses, bad input."""
import math

import numpy as np
import pytest

from support.plant_helpers import (E3, G, L_CABLE, M, PRM, m_LOAD, measure_pendulum_period,
                           pendulum_period_formula, swinging)
from tps_control.geometry import exp_so3
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorState
from tps_sim_bridge.plant.quadrotor_load import QuadrotorLoadModel


def model(**kw):
    return make_backend("model", "slung_load", **kw)


def test_constraint_holds_and_energy_is_conserved_under_a_constant_tilted_thrust():
    """With zero torque and zero rate, R stays put, the thrust T R e3 is a constant world
    force f, and E - f^T P is conserved along the taut, swinging motion."""
    R0 = exp_so3(np.array((0.12, -0.05, 0.3)))
    b = QuadrotorLoadModel(PRM, QuadrotorState(p=np.array((0, 0, 3.0)), R=R0), m_LOAD, L_CABLE,
                           load_position=np.array((0, 0, 3.0)) - L_CABLE * np.array((math.sin(0.4), 0, math.cos(0.4))))
    T = 1.05 * (M + m_LOAD) * G
    f = T * R0[:, 2]
    E0 = b.energy() - f @ b.P
    for _ in range(4000):
        b.step(1e-3, T, np.zeros(3))
        d = b.P - b.p
        assert abs(np.linalg.norm(d) - L_CABLE) < 1e-12
        assert abs(d @ (b.V - b.v)) < 1e-12
    assert b.taut and b.retensions == 0
    assert np.allclose(b.R, R0, atol=1e-14)
    assert abs(b.energy() - f @ b.P - E0) < 1e-8 * abs(E0)


def test_torque_free_tumbling_conserves_energy_and_world_angular_momentum():
    """Thrust and torque zero: gravity only (conservative). The swinging pair keeps its
    energy, and the body's world angular momentum R J omega is constant (the cable pulls at
    the centre of mass, so it exerts no moment)."""
    st = QuadrotorState(p=np.array((0, 0, 50.0)), R=exp_so3(np.array((0.3, 0.2, -0.4))),
                        omega=np.array((1.0, -0.5, 2.0)))
    b = QuadrotorLoadModel(PRM, st, m_LOAD, L_CABLE, load_velocity=(0.8, 0.3, 0.0))
    h0 = b.R @ PRM.inertia @ b.omega
    E0 = b.energy()
    for _ in range(2000):
        b.step(1e-3, 0.0, np.zeros(3))
    assert b.taut  # the relative motion keeps the cable taut in free fall
    assert np.allclose(b.R @ PRM.inertia @ b.omega, h0, rtol=0, atol=1e-10)
    assert abs(b.energy() - E0) < 1e-9 * abs(E0)


def test_hanging_load_pendulum_frequency_matches_the_formula():
    b = swinging(model, 0.01)
    period = measure_pendulum_period(b, lambda be: be.p)
    assert math.isclose(period, pendulum_period_formula(), rel_tol=1e-4), period


def test_free_fall_is_exact_and_the_cable_carries_nothing():
    b = swinging(model, 0.0, height=10.0)
    P0, p0 = b.P.copy(), b.p.copy()
    for _ in range(1000):
        b.step(1e-3, 0.0, np.zeros(3))
    drop = 0.5 * G * 1.0**2
    assert np.allclose(b.P, P0 - drop * E3, atol=1e-12) and np.allclose(b.p, p0 - drop * E3, atol=1e-12)
    assert b.cable_tension() == 0.0


def test_hover_thrust_holds_vehicle_and_load_with_tension_m_g():
    b = swinging(model, 0.0)
    P0 = b.P.copy()
    for _ in range(2000):
        b.step(1e-3, (M + m_LOAD) * G, np.zeros(3))
    assert np.allclose(b.P, P0, atol=1e-12) and np.allclose(b.V, 0, atol=1e-12)
    assert math.isclose(b.cable_tension((M + m_LOAD) * G), m_LOAD * G, rel_tol=1e-12)
    assert math.isclose(b.last_tension, m_LOAD * G, rel_tol=1e-12)


def test_load_dropped_from_above_falls_free_then_retensions_inelastically():
    """Load 0.3 m above the hovering vehicle (thrust M g: the vehicle holds itself only):
    it falls 0.8 m freely, then the cable snaps taut. Momentum is kept across the snap and
    the energy drops by mu v_r^2 / 2 (v_r the relative radial speed, mu the reduced mass)."""
    P0 = np.array((0.0, 0.0, 3.0))
    b = QuadrotorLoadModel(PRM, QuadrotorState(p=P0), m_LOAD, L_CABLE, load_position=P0 + 0.3 * E3)
    assert not b.taut
    dt = 1e-4
    while not b.taut:
        before = (b.momentum(), b.energy(), b.v - b.V)
        assert b.cable_tension() == 0.0
        b.step(dt, M * G, np.zeros(3))
    assert b.retensions == 1
    assert abs(b.t - math.sqrt(2 * 0.8 / G)) < 2 * dt
    gravity_impulse = (M * G - (M + m_LOAD) * G) * E3 * dt  # net external force over the step
    assert np.allclose(b.momentum(), before[0] + gravity_impulse, atol=1e-9)
    mu = M * m_LOAD / (M + m_LOAD)
    assert math.isclose(before[1] - b.energy(), 0.5 * mu * before[2][2] ** 2, rel_tol=2e-3)
    assert abs(np.linalg.norm(b.P - b.p) - L_CABLE) < 1e-12
    assert abs((b.P - b.p) @ (b.V - b.v)) < 1e-12  # no relative radial speed left: inelastic
    for _ in range(100):  # now the vehicle carries the load: it is pulled down, cable taut
        b.step(1e-3, M * G, np.zeros(3))
    assert b.taut and b.cable_tension(M * G) > 0 and b.V[2] < 0


def test_take_off_lifts_the_load_off_the_ground_and_landing_settles_both():
    b = model()  # vehicle resting at the origin, load on the ground 0.25 m behind it
    assert b.on_ground and not b.taut and b.p[2] == 0.0
    for _ in range(300):  # below the vehicle's weight: nothing moves
        b.step(1e-3, 0.9 * M * G, np.zeros(3))
    assert b.on_ground and np.allclose(b.P, 0) and np.allclose(b.p, (-0.25, 0, 0))
    for _ in range(1500):
        b.step(1e-3, 1.3 * (M + m_LOAD) * G, np.zeros(3))
    assert not b.on_ground and b.retensions == 1 and b.taut and b.p[2] > 0.05
    for _ in range(6000):
        b.step(1e-3, 0.8 * M * G, np.zeros(3))
    assert b.on_ground and b.P[2] == 0.0 and b.p[2] == 0.0 and np.allclose(b.V, 0)


def test_impulse_on_the_taut_load_changes_total_momentum_by_it():
    b = swinging(model, 0.0)
    J = np.array((0.02, -0.01, -0.03))  # partly along the cable: transmitted to the vehicle at once
    b.apply_impulse("load", J)
    assert np.allclose(b.momentum(), J, atol=1e-15)
    assert abs((b.P - b.p) @ (b.V - b.v)) < 1e-15
    assert b.V[2] < 0  # the downward part pulled the vehicle along
    b.apply_impulse("uav1", (0.1, 0, 0))
    assert np.allclose(b.momentum(), J + (0.1, 0, 0), atol=1e-15)
    assert set(b.body_poses()) == {"uav1", "load"}


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="cable_length"):
        model(cable_length=0.0)
    with pytest.raises(ValueError, match="beyond cable_length"):
        model(state=QuadrotorState(p=np.array((0, 0, 2.0))), load_position=(0, 0, 0.5))
    b = swinging(model, 0.1)
    with pytest.raises(ValueError, match="thrust"):
        b.step(1e-3, float("nan"), np.zeros(3))
    with pytest.raises(ValueError, match="torque"):
        b.step(1e-3, 1.0, np.array((0, np.inf, 0)))
    with pytest.raises(ValueError, match="unknown body"):
        b.apply_impulse("uav2", (0, 0, 1))
