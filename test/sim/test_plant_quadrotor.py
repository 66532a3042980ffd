"""The quadrotor plant: SO(3) integration, conservation laws, exact solutions, limits."""
import math

import numpy as np
import pytest

from tps_control.geometry import exp_so3, is_rotation
from tps_sim_bridge.plant import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState

J_ASYM = np.diag((0.03, 0.05, 0.09))  # distinct moments: tumbling is not a trivial spin


def spinning(omega=(3.0, 0.2, 1.0), **kw):
    prm = QuadrotorPlantParams(inertia=J_ASYM, torque_max=10.0, **kw)
    return QuadrotorPlant(prm, QuadrotorState(omega=np.array(omega)))


def test_rotation_stays_orthonormal_over_a_long_tumble():
    plant = spinning()
    for _ in range(50_000):
        plant.step(1e-3, 0.0, np.zeros(3))
    R = plant.state.R
    assert np.linalg.norm(R.T @ R - np.eye(3)) < 1e-12
    assert is_rotation(R)


def test_torque_free_tumble_conserves_energy_and_world_angular_momentum():
    plant = spinning()
    J = plant.params.inertia

    def invariants():
        s = plant.state
        return 0.5 * s.omega @ J @ s.omega, s.R @ J @ s.omega

    E0, L0 = invariants()
    for _ in range(20_000):
        plant.step(1e-3, 0.0, np.zeros(3))
    E1, L1 = invariants()
    assert math.isclose(E1, E0, rel_tol=1e-9)
    assert np.allclose(L1, L0, rtol=0, atol=1e-9 * np.linalg.norm(L0))


def test_fourth_order_convergence():
    """Halving the step divides the error after 2 s of tumbling by about 2^4."""
    def final_R(h):
        plant = spinning()
        for _ in range(int(round(2.0 / h))):
            plant.step(h, 0.0, np.array((0.1, -0.05, 0.02)))
        return plant.state.R

    ref = final_R(1e-4)
    e1 = np.linalg.norm(final_R(0.02) - ref)
    e2 = np.linalg.norm(final_R(0.01) - ref)
    assert 12.0 < e1 / e2 < 20.0, e1 / e2


def test_free_fall_and_hover_are_exact():
    fall = QuadrotorPlant(QuadrotorPlantParams(), QuadrotorState(p=np.array((0, 0, 10.0))))
    fall.advance(1.0, 0.0, np.zeros(3))
    assert np.allclose(fall.state.p, (0, 0, 10.0 - 0.5 * 9.81), atol=1e-12)
    prm = QuadrotorPlantParams()
    hover = QuadrotorPlant(prm, QuadrotorState(p=np.array((0, 0, 1.0))))
    hover.advance(5.0, prm.mass * prm.gravity, np.zeros(3))
    assert np.allclose(hover.state.p, (0, 0, 1.0), atol=1e-12) and np.allclose(hover.state.v, 0, atol=1e-12)


def test_energy_balance_under_thrust():
    """Work done by thrust along the flight equals the change in energy."""
    prm = QuadrotorPlantParams()
    R0 = exp_so3(np.array((0.2, -0.1, 0.0)))
    plant = QuadrotorPlant(prm, QuadrotorState(R=R0))
    T, work, h = 1.1 * prm.mass * prm.gravity, 0.0, 1e-3
    E0 = plant.energy()
    for _ in range(2000):
        v0, r0 = plant.state.v.copy(), plant.state.R[:, 2].copy()
        plant.step(h, T, np.zeros(3))
        work += T * 0.5 * (r0 @ v0 + plant.state.R[:, 2] @ plant.state.v) * h  # trapezoid
    assert math.isclose(plant.energy() - E0, work, rel_tol=1e-5)


def test_rate_loop_is_a_first_order_lag():
    prm = QuadrotorPlantParams(inner_loop="rate", rate_time_constant=0.05)
    plant = QuadrotorPlant(prm)
    cmd = np.array((1.0, -0.5, 0.2))
    plant.advance(0.05, prm.mass * prm.gravity, cmd)
    assert np.allclose(plant.state.omega, cmd * (1 - math.exp(-1.0)), rtol=1e-9)


def test_limits_clip_thrust_torque_and_rates():
    prm = QuadrotorPlantParams(thrust_max=20.0, torque_max=(1.0, 1.0, 0.2))
    plant = QuadrotorPlant(prm)
    T, tau = plant.saturate(50.0, np.array((5.0, -5.0, 5.0)))
    assert T == 20.0 and np.allclose(tau, (1.0, -1.0, 0.2))
    assert plant.saturate(-3.0, np.zeros(3))[0] == 0.0
    rate = QuadrotorPlant(QuadrotorPlantParams(inner_loop="rate", rate_max=2.0))
    assert np.allclose(rate.saturate(10.0, np.array((9.0, -9.0, 1.0)))[1], (2.0, -2.0, 1.0))


def test_disturbance_force_accelerates_the_vehicle():
    prm = QuadrotorPlantParams(F_ext=np.array((0.2, 0.0, 0.0)))
    plant = QuadrotorPlant(prm)
    plant.advance(2.0, prm.mass * prm.gravity, np.zeros(3))
    assert math.isclose(plant.state.p[0], 0.5 * 0.2 / prm.mass * 4.0, rel_tol=1e-9)


@pytest.mark.parametrize("kwargs, name", [
    (dict(mass=0.0), "mass"), (dict(inner_loop="attitude"), "inner_loop"),
    (dict(inertia=np.diag((1.0, -1.0, 1.0))), "inertia"), (dict(torque_max=(1.0, 0.0, 1.0)), "torque_max"),
    (dict(F_ext=(np.nan, 0, 0)), "F_ext"),
])
def test_bad_plant_parameters_are_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        QuadrotorPlantParams(**kwargs)


def test_nan_command_is_refused():
    plant = QuadrotorPlant()
    with pytest.raises(ValueError, match="command"):
        plant.step(1e-3, 10.0, np.array((np.nan, 0, 0)))
    with pytest.raises(ValueError, match="thrust"):
        plant.step(1e-3, float("nan"), np.zeros(3))


def test_float_rkmk4_matches_the_numpy_scheme():
    """so3_integrator's two forms of one scheme agree on a tumbling body with thrust."""
    from tps_control import rot3
    from tps_control.geometry import cross, exp_so3
    from tps_sim_bridge.plant.so3_integrator import rkmk4_step, rkmk4_step_floats
    J = np.diag((0.03, 0.05, 0.09))
    Jinv = np.linalg.inv(J)
    tau = np.array((0.1, -0.2, 0.05))

    def f_np(t, x, R):
        w = x[6:9]
        return np.concatenate((x[3:6], 2.0 * R[:, 2] - (0, 0, 9.81), Jinv @ (tau - cross(w, J @ w)))), w

    def f_fl(t, x, R):
        xd, w = f_np(t, np.array(x), np.array(R))
        return tuple(xd.tolist()), tuple(w.tolist())

    x = np.array((0.1, 0.2, 0.3, 1.0, -0.5, 0.2, 3.0, -2.0, 1.5))
    R = exp_so3(np.array((0.4, -0.3, 1.2)))
    for h in (1e-3, 0.02):
        x1, R1 = rkmk4_step(f_np, 0.0, x, R, h)
        y1, Q1 = rkmk4_step_floats(f_fl, 0.0, tuple(x.tolist()), rot3.from_array(R), h)
        np.testing.assert_allclose(y1, x1, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(Q1, R1, atol=1e-13)
