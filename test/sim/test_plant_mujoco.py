"""MuJoCo backends against the thesis model where it is exact: pendulum frequency, free
fall, hover thrust, rigid-body rotation; the tendon cable going slack and re-tensioning;
real ground contacts for take-off and landing."""
import math

import numpy as np
import pytest

from support.plant_helpers import (E3, G, L_CABLE, M, PRM, m_LOAD, measure_pendulum_period,
                           pendulum_period_formula, swinging)
from tps_control.geometry import exp_so3
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.mujoco_backend import split_inertia
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.quadrotor_load import QuadrotorLoadModel


def mujoco_load(**kw):
    return make_backend("mujoco", "slung_load", **kw)


def test_pendulum_frequency_agrees_between_formula_model_and_mujoco():
    expected = pendulum_period_formula()
    t_model = measure_pendulum_period(swinging(lambda **kw: make_backend("model", "slung_load", **kw), 0.01),
                                      lambda b: b.p)
    t_mujoco = measure_pendulum_period(swinging(mujoco_load, 0.01), lambda b: b.load_state()[0])
    for period in (t_model, t_mujoco):
        assert math.isclose(period, expected, rel_tol=1e-3), (period, expected)
    assert math.isclose(t_model, t_mujoco, rel_tol=1e-3)


@pytest.mark.parametrize("system", ["quadrotor", "slung_load"])
def test_free_fall_agrees_with_the_closed_form(system):
    st = QuadrotorState(p=np.array((1.0, -2.0, 20.0)), v=np.array((0.5, 0.0, 1.0)))
    kw = {"load_velocity": st.v} if system == "slung_load" else {}
    b = make_backend("mujoco", system, params=PRM, state=st, **kw)
    for _ in range(1500):
        b.step(1e-3, 0.0, np.zeros(3))
    t = 1.5
    expected = st.p + st.v * t - 0.5 * G * t * t * E3
    s = b.vehicle()
    assert np.allclose(s.p, expected, atol=1e-10) and np.allclose(s.v, st.v - G * t * E3, atol=1e-10)
    if system == "slung_load":  # hanging, same velocity: both fall together, the cable carries nothing
        p, v = b.load_state()
        assert np.allclose(p, expected - L_CABLE * E3, atol=1e-10) and np.allclose(v, s.v, atol=1e-10)
        assert b.cable_tension() < 1e-6


def test_hover_thrust_is_m_g_and_M_plus_m_g():
    quad = make_backend("mujoco", "quadrotor", params=PRM, state=QuadrotorState(p=np.array((0, 0, 2.0))))
    load = swinging(mujoco_load, 0.0)
    for _ in range(2000):
        quad.step(1e-3, M * G, np.zeros(3))
        load.step(1e-3, (M + m_LOAD) * G, np.zeros(3))
    assert np.allclose(quad.vehicle().p, (0, 0, 2.0), atol=1e-10)
    assert np.allclose(load.vehicle().p, (0, 0, 2.0), atol=1e-6) and np.linalg.norm(load.vehicle().v) < 1e-6
    assert math.isclose(load.cable_tension(), m_LOAD * G, rel_tol=1e-3)
    assert abs(load.cable_length_now - L_CABLE) < 1e-5  # stiff: microns of stretch


@pytest.mark.parametrize("inertia", [PRM.inertia, np.array(((0.03, 0.002, 0.0), (0.002, 0.04, 0.001), (0.0, 0.001, 0.06)))])
def test_rigid_body_rotation_agrees_with_the_rkmk4_model(inertia):
    """Thrust and a time-varying body torque from a tilted, spinning start: MuJoCo's RK4 and
    the model's RKMK4 integrate the same equations (IRIS inertia through the armature split)."""
    prm = QuadrotorPlantParams(inertia=inertia)
    st = QuadrotorState(p=np.array((0, 0, 5.0)), R=exp_so3(np.array((0.2, -0.1, 0.5))), omega=np.array((0.3, -0.2, 1.0)))
    a = make_backend("mujoco", "quadrotor", params=prm, state=st)
    b = make_backend("model", "quadrotor", params=prm, state=st)
    for k in range(1000):
        tau = np.array((0.02 * math.sin(5e-3 * k), -0.03, 0.01))
        a.step(1e-3, 1.1 * M * G, tau)
        b.step(1e-3, 1.1 * M * G, tau)
    sa, sb = a.vehicle(), b.vehicle()
    assert np.abs(sa.R - sb.R).max() < 1e-9 and np.abs(sa.omega - sb.omega).max() < 1e-9
    assert np.abs(sa.p - sb.p).max() < 1e-9 and np.abs(sa.v - sb.v).max() < 1e-9
    assert np.linalg.norm(sa.omega - st.omega) > 0.1  # the torques did act


def test_cable_goes_slack_then_retensions_with_a_jerk_like_the_model():
    """Load released 0.3 m above the hovering vehicle (5 cm aside): no tension while it
    falls, then a tension spike when the cable reaches its length, after which it is taut
    again. Momentum is the same as in the model throughout (the cable is internal); the
    soft limit rebounds a little where the model is perfectly inelastic, so the velocities
    meet the model's within 3 cm/s once the snap has settled (100 ms)."""
    P0 = np.array((0.0, 0.0, 3.0))
    start = P0 + np.array((0.05, 0.0, 0.3))
    mj = mujoco_load(params=PRM, state=QuadrotorState(p=P0), load_position=start)
    ref = QuadrotorLoadModel(PRM, QuadrotorState(p=P0), m_LOAD, L_CABLE, load_position=start)
    lengths, tensions = [], []
    for _ in range(450):  # free fall of 0.3 + ~0.5 m takes ~0.40 s; then the snap
        mj.step(1e-3, M * G, np.zeros(3))
        ref.step(1e-3, M * G, np.zeros(3))
        lengths.append(mj.cable_length_now)
        tensions.append(mj.cable_tension())
    lengths, tensions = np.array(lengths), np.array(tensions)
    slack = lengths < L_CABLE - 1e-3
    assert slack[:350].all() and np.all(tensions[slack] == 0.0)
    snap = int(np.argmax(tensions > 0))
    assert 350 < snap < 420 and abs(snap * 1e-3 - math.sqrt(2 * 0.8 / G)) < 0.01
    assert ref.retensions == 1 and ref.taut
    assert mj.max_tension > 20 * m_LOAD * G  # a jerk, not a gentle pick-up
    assert np.allclose(mj.momentum(), ref.momentum(), atol=1e-9)  # the cable is internal to both
    for _ in range(100):
        mj.step(1e-3, M * G, np.zeros(3))
        ref.step(1e-3, M * G, np.zeros(3))
    assert abs(mj.cable_length_now - L_CABLE) < 1e-3 and mj.cable_tension() > 0
    assert np.allclose(mj.vehicle().v, ref.V, atol=0.03) and np.allclose(mj.load_state()[1], ref.v, atol=0.03)


def test_take_off_and_landing_are_real_contacts():
    b = make_backend("mujoco", "quadrotor", params=PRM)
    for _ in range(500):
        b.step(1e-3, 0.9 * M * G, np.zeros(3))
    assert b.on_ground and abs(b.vehicle().p[2]) < 1e-3 and np.linalg.norm(b.vehicle().v) < 1e-4
    for _ in range(1000):
        b.step(1e-3, 1.3 * M * G, np.zeros(3))
    assert not b.on_ground and b.vehicle().p[2] > 0.3
    for _ in range(3000):
        b.step(1e-3, 0.7 * M * G, np.zeros(3))
    s = b.vehicle()
    assert b.on_ground and abs(s.p[2]) < 1e-3 and np.linalg.norm(s.v) < 1e-3
    assert np.allclose(s.R[:, 2], E3, atol=1e-3)  # landed on its four feet


def test_slung_load_rests_on_the_ground_and_is_lifted_on_take_off():
    b = mujoco_load(params=PRM)
    p0, _ = b.load_state()
    for _ in range(300):
        b.step(1e-3, 0.0, np.zeros(3))
    assert np.allclose(b.load_state()[0], p0, atol=1e-3) and b.cable_tension() == 0.0
    for _ in range(1500):
        b.step(1e-3, 1.3 * (M + m_LOAD) * G, np.zeros(3))
    assert b.load_state()[0][2] > p0[2] + 0.05 and b.cable_tension() > 0


def test_impulses_change_momentum_by_the_impulse():
    b = swinging(mujoco_load, 0.2)
    p0 = b.momentum()
    b.apply_impulse("load", (0.01, 0.02, 0.0))
    b.apply_impulse("uav1", (0.0, 0.0, 0.1))
    assert np.allclose(b.momentum() - p0, (0.01, 0.02, 0.1), atol=1e-12)
    with pytest.raises(ValueError, match="unknown body"):
        b.apply_impulse("uav2", (1, 0, 0))


def test_bad_arguments_are_refused_by_name():
    b = make_backend("mujoco", "quadrotor")
    b.step(1.5e-3, 1.0, np.zeros(3))  # two substeps of 0.75 ms
    assert math.isclose(b.t, 1.5e-3, rel_tol=1e-12) and b.model.opt.timestep == 0.75e-3
    with pytest.raises(ValueError, match="dt"):
        b.step(0.0, 1.0, np.zeros(3))
    b.t = 100.0  # the clock can start elsewhere, as the model backends' can
    b.step(1e-3, 1.0, np.zeros(3))
    assert math.isclose(b.t, 100.001, rel_tol=1e-12)
    with pytest.raises(ValueError, match="thrust"):
        b.step(1e-3, float("nan"), np.zeros(3))
    with pytest.raises(ValueError, match="not physical"):
        split_inertia(np.array(((0.01, 0.001, 0), (0.001, 0.01, 0), (0, 0, 0.05))))
    J, a = split_inertia(PRM.inertia)
    assert J[2, 2] == J[0, 0] + J[1, 1] and math.isclose(J[2, 2] + a, PRM.inertia[2, 2])
    with pytest.raises(ValueError, match="load_mass"):
        mujoco_load(load_mass=-1.0)
    with pytest.raises(TypeError, match="load_mass"):
        make_backend("mujoco", "quadrotor", load_mass=0.1)
