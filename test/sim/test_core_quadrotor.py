"""The quadrotor through the TPS law (Section 2.3): transformation, closed loops, bad input."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tps_control import (BoundedDoubleIntegrator, ControllerDomainError, ControllerInputError,
                         QuadrotorController, QuadrotorParams, TPSController, trajectories)
from tps_control.geometry import S, exp_so3, heading
from tps_control.quadrotor import body_torque, tps_state
from tps_sim_bridge.sil.closed_loop import fly_quadrotor, settle_time
from tps_sim_bridge.plant import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState

CIRCLE = trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0, yaw_rate=0.1)


def test_transformation_gives_the_tps_vector_field():
    """(2.3.16)-(2.3.20): d/dt g_xz(t, z) along (2.3.6) with tau = (2.3.15) equals
    (v, a r - g(t), S(varpi) r, Pi(r) alpha), for any TPS input (a, alpha) and any tau_3."""
    prm, rng, h = QuadrotorParams(), np.random.default_rng(2), 1e-6
    J, m = prm.inertia, prm.mass
    for _ in range(20):
        p, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        R = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
        a, alpha, tau3, t = rng.uniform(5, 15), rng.normal(size=3), rng.normal(), rng.uniform(0, 20)
        tau = body_torque(R, w, J, alpha, tau3)

        def x_at(dt):  # first-order step of (2.3.6) with (T, tau) = (m a, tau)
            p1 = p + dt * v
            v1 = v + dt * (a * R[:, 2] - prm.gravity * np.array((0, 0, 1.0)))
            R1 = R @ exp_so3(dt * w)
            w1 = w + dt * np.linalg.solve(J, tau - np.cross(w, J @ w))
            return tps_state(p1, v1, R1, w1, CIRCLE.sample(t + dt))

        fd = [(xp - xm) / (2 * h) for xp, xm in zip(x_at(h), x_at(-h))]
        e, ev, r, varpi = tps_state(p, v, R, w, CIRCLE.sample(t))
        g = prm.gravity * np.array((0, 0, 1.0)) + CIRCLE.sample(t).acc
        assert np.allclose(fd[0], ev, atol=1e-6)  # (2.3.16)
        assert np.allclose(fd[1], a * r - g, atol=1e-6)  # (2.3.17)
        assert np.allclose(fd[2], S(varpi) @ r, atol=1e-6)  # (2.3.18)
        assert np.allclose(fd[3], alpha - r * (r @ alpha), atol=1e-5)  # (2.3.19)
        # tau_3 only turns the vehicle about r: omega_3' = tau_3 + r^T alpha
        w_dot = np.linalg.solve(J, tau - np.cross(w, J @ w))
        assert math.isclose(w_dot[2], tau3 + r @ alpha, rel_tol=1e-9, abs_tol=1e-9)


def fly(level, trajectory=CIRCLE, start=None, duration=40.0, tps=None):
    ctrl = QuadrotorController(QuadrotorParams(), trajectory, tps=tps, level=level)
    plant = QuadrotorPlant(QuadrotorPlantParams(inner_loop=level, rate_time_constant=0.05),
                           start or QuadrotorState(p=np.array((0.0, 0.0, 1.0))))
    return fly_quadrotor(ctrl, plant, duration, control_rate=200.0)


@pytest.fixture(scope="module")
def torque_flight():
    return fly("torque")


@pytest.fixture(scope="module")
def rate_flight():
    return fly("rate")


def test_circle_at_torque_level_tracks_to_under_1cm(torque_flight):
    """Radius 1 m, period 10 s, 1 m altitude, IRIS+ 1.442 kg, from rest at the centre."""
    rms = torque_flight.rms_position_error(30.0, 40.0)
    print(f"torque level: RMS error over [30, 40] s = {rms * 1e3:.3f} mm")
    assert rms < 0.01
    assert torque_flight.max_yaw_error(30.0, 40.0) < 0.01  # yaw follows psi_star = 0.1 t


def test_circle_at_rate_level_tracks_to_under_5cm(rate_flight):
    """Same flight with a first-order rate loop (time constant 0.05 s) closing body rates."""
    rms = rate_flight.rms_position_error(30.0, 40.0)
    print(f"rate level: RMS error over [30, 40] s = {rms * 1e3:.3f} mm")
    assert rms < 0.05
    assert rate_flight.max_yaw_error(30.0, 40.0) < 0.01


def test_lyapunov_decreases_along_the_torque_level_flight(torque_flight):
    """Sampled control (200 Hz hold) perturbs V_x' = -W_x only at O(dt): V still falls
    by orders of magnitude and never rises by more than a hold step's worth."""
    V = torque_flight.lyapunov
    assert V[-1] < 1e-6 * V[0]
    assert np.max(np.diff(V)) < 1e-6 * V[0]


def test_fig_2_8_converges_from_the_origin_at_rest():
    """Fig 2.8: z(0) = (0, 0, e3, 0), i.e. at the origin, at rest, level; reference 1 m up."""
    log = fly("torque", trajectory=trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0),
              start=QuadrotorState(), duration=30.0)
    t_settle = settle_time(log, 0.01)
    print(f"Fig 2.8: |p - p*| < 1 cm from t = {t_settle:.2f} s")
    assert t_settle < 20.0
    assert log.max_position_error(25.0, 30.0) < 1e-3


def test_ecc16_case_converges():
    """Second, independent case (ECC'16): p_d = (2(1-e^-t) cos(pi t/4), 0.5(1-e^-t) sin(pi t/4), 1),
    bounded DI with u_inf = 0.5, V_theta(s) = 5 s, k_theta = 2, v_omega = 10, k_omega = 2, from
    the origin at rest. Example 2.2.1's sigma, rho are scaled to the bound (their shape is not given)."""
    traj = trajectories.Circle(center=(0, 0, 1), radius=(2.0, 0.5), period=8.0, ramp_time=1.0)
    tps = TPSController(di=BoundedDoubleIntegrator.scaled_to(0.5), v_theta=5.0, k_theta=2.0,
                        v_omega=10.0, k_omega=2.0)
    log = fly("torque", trajectory=traj, start=QuadrotorState(), duration=60.0, tps=tps)
    err = np.linalg.norm(log.position_error, axis=1)
    print(f"ECC'16 case: |e| at 20/40/60 s = {err[4000]:.4f} / {err[8000]:.4f} / {err[-1]:.4f} m")
    assert err[-1] < 0.01 and err[-1] < err[8000] < err[4000]
    assert np.max(np.diff(log.lyapunov)) < 1e-6 * log.lyapunov[0]
    assert np.max(np.abs(log.command)) < 1.0  # body torque stays within IRIS-sized limits


def test_rate_level_outputs_no_torque():
    ctrl = QuadrotorController(QuadrotorParams(), CIRCLE, level="rate")
    cmd = ctrl.update(0.0, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
    full = QuadrotorController(QuadrotorParams(), CIRCLE).update(0.0, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3))
    assert cmd.torque is None and full.torque is not None
    assert np.allclose(cmd.body_rates, full.body_rates) and math.isclose(cmd.thrust, full.thrust)


def test_force_setpoint_is_the_desired_thrust_force():
    ctrl = QuadrotorController(QuadrotorParams(), trajectories.Hover((0, 0, 1)))
    cmd = ctrl.update(0.0, np.array((0, 0, 1.0)), np.zeros(3), np.eye(3), np.zeros(3))
    assert np.allclose(cmd.force_world, (0, 0, 1.442 * 9.81))  # at the hover point, at rest
    assert math.isclose(cmd.thrust, 1.442 * 9.81)


@pytest.mark.parametrize("bad, match", [
    (dict(p=(np.nan, 0, 0)), "p contains NaN"),
    (dict(v=(0, np.inf, 0)), "v contains NaN"),
    (dict(omega=(0, 0)), "omega must have shape"),
    (dict(R=np.diag((1.0, 1.0, -1.0))), "not a rotation"),
    (dict(R=1.001 * np.eye(3)), "not a rotation"),
    (dict(t=float("nan")), "t is not finite"),
])
def test_bad_state_raises_a_named_error(bad, match):
    ctrl = QuadrotorController(QuadrotorParams(), CIRCLE)
    state = dict(t=0.0, p=np.zeros(3), v=np.zeros(3), R=np.eye(3), omega=np.zeros(3)) | bad
    with pytest.raises(ControllerInputError, match=match):
        ctrl.update(**state)


def test_reference_falling_faster_than_the_law_allows_is_a_domain_error():
    """A reference with p_star_z'' < -(g - u_inf) leaves Definition 2.2.4's box."""
    drop = trajectories.Waypoints([(0, 0, 10), (0, 0, 0)], durations=0.6)
    ctrl = QuadrotorController(QuadrotorParams(), drop)
    with pytest.raises(ControllerDomainError, match="u_inf"):
        for t in np.linspace(0, 0.6, 61):
            ctrl.update(t, drop.sample(t).pos, drop.sample(t).vel, np.eye(3), np.zeros(3))


def test_yaw_tracking_from_a_large_heading_error():
    traj = trajectories.Hover((0, 0, 1), yaw=2.5)
    log = fly("torque", trajectory=traj, duration=8.0)
    assert abs(heading(log.R[0]) - 0.0) < 1e-12
    assert log.max_yaw_error(6.0, 8.0) < 1e-3
