"""Section 2.6 in process: the quadrotor-manipulator model (2.6.7)-(2.6.11) keeps its bar,
the decoupling (2.6.13)-(2.6.24) turns it into the two subsystems of (2.6.25) (finite
differences of the model, the disturbance block Phi included), the reference derivatives are
exact, and Fig 2.19 converges: position and orientation errors to zero, b_hat to 0.1 N, the
composite Lyapunov function (2.6.26) non-increasing along the simulated trajectory."""
import math

import numpy as np
import pytest

from tps_control import ControllerInputError, trajectories as tr
from tps_control.geometry import exp_so3
from tps_control.manipulator import (ManipulatorController, ManipulatorParams, com_reference, decoupled_state,
                                     input_map, joint_tension, physical_state)
from tps_sim_bridge.plant.manipulator import ManipulatorPlant, ManipulatorState, field_of
from tps_sim_bridge.sil.closed_loop import fly_manipulator

PRM = ManipulatorParams(M=1.442, m=0.35, L=0.35)          # 2.6.6
E3 = np.array((0.0, 0.0, 1.0))
B = 0.1                                                   # N, the thrust disturbance of 2.6.6


def fig_2_19_controller(**kw):
    """Quadrotor circle of 1 m at 0.2 rev/s about the start (the thesis gives radius and rate;
    centre (0, 0, 0) and phase 0 chosen here), n_star = (0, sin gamma, cos gamma),
    gamma = pi/4 cos(pi t/5); the gains of 2.6.6 are the controller's defaults."""
    return ManipulatorController(PRM, tr.Circle(center=(0.0, 0.0, 0.0), radius=1.0, period=5.0),
                                 orientation_trajectory=tr.SwingDirection(math.pi / 4, 10.0), **kw)


def fig_2_19_plant(b=B):
    """z(0) = (-L e3, 0, 0, 0, e3): the quadrotor at the origin, the end mass L below, at rest."""
    return ManipulatorPlant(PRM, ManipulatorState(-PRM.L * E3, np.zeros(3), np.zeros(3), np.zeros(3)), b)


def random_state(rng, prm=PRM):
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    r = rng.normal(size=3)
    r /= np.linalg.norm(r)
    P, V = rng.normal(size=3), rng.normal(size=3)
    omega = np.cross(n, rng.normal(size=3))
    return P - prm.L * n, V - prm.L * np.cross(omega, n), P, V, r


def test_the_bar_keeps_its_length_2_6_12():
    """f_z(z, u) lies in T_z Omega_z for any state and input: |P - p| and (V - v)^T (P - p)
    do not change, whatever the thrust, rates and joint torque (the tension (2.6.11) as printed)."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        p, v, P, V, r = random_state(rng)
        f = field_of(PRM, np.concatenate((p, v, P, V, r)), rng.uniform(0, 30), rng.normal(size=3),
                     rng.normal(size=3), rng.normal())
        dp, dv, dP, dV, dr = f[0:3], f[3:6], f[6:9], f[9:12], f[12:15]
        assert abs((dP - dp) @ (P - p)) < 1e-12
        assert abs((dV - dv) @ (P - p) + (V - v) @ (dP - dp)) < 1e-9
        assert abs(r @ dr) < 1e-12


def test_torque_does_not_change_the_tension():
    rng = np.random.default_rng(2)
    p, v, P, V, r = random_state(rng)
    y = np.concatenate((p, v, P, V, r))
    a0 = field_of(PRM, y, 15.0, np.zeros(3), np.zeros(3))
    a1 = field_of(PRM, y, 15.0, np.zeros(3), rng.normal(size=3))
    n = (P - p) / PRM.L
    # the torque moves the masses only across the bar: the radial accelerations are unchanged
    assert abs((a1[3:6] - a0[3:6]) @ n) < 1e-12 and abs((a1[9:12] - a0[9:12]) @ n) < 1e-12
    assert joint_tension(PRM, 15.0, r, n, V, v) == pytest.approx(
        PRM.m / (PRM.M + PRM.m) * (15.0 * r @ n + PRM.M / PRM.L * (V - v) @ (V - v)))


def test_state_map_and_its_inverse():
    rng = np.random.default_rng(3)
    traj, nd = tr.Circle(center=(0, 0, 1), radius=1.0, period=5.0), tr.SwingDirection()
    for _ in range(20):
        p, v, P, V, r = random_state(rng)
        cref = com_reference(PRM, traj.sample(1.3).derivs, nd.sample(1.3))
        x1, x2 = decoupled_state(PRM, P, V, p, v, r, cref)
        back = physical_state(PRM, *x1, *x2, cref)
        for a, b in zip(back, (p, v, P, V, r)):
            assert np.allclose(a, b, atol=1e-12)


@pytest.mark.parametrize("b", [0.0, 0.3])
def test_decoupling_gives_the_field_2_6_25(b):
    """d/dt g_xz(t, z(t)) along the model under the input map (2.6.24), by central finite
    differences, equals (upsilon, u r - (g e3 + p_cm_star''), S(varpi) r; S(omega) n, S(n) alpha)
    + Phi b with Phi = (0, r/(M+m), 0; 0, S(n) r/(L M))."""
    rng = np.random.default_rng(4)
    traj, nd = tr.Circle(center=(0, 0, 1), radius=1.0, period=5.0), tr.SwingDirection()
    M, m, L = PRM.M, PRM.m, PRM.L

    def g(t, y):
        c = com_reference(PRM, traj.sample(t).derivs, nd.sample(t))
        (e, ups, r), (n, w) = decoupled_state(PRM, y[6:9], y[9:12], y[0:3], y[3:6], y[12:15], c)
        return np.concatenate((e, ups, r, n, w))
    for _ in range(10):
        t = rng.uniform(0, 10)
        p, v, P, V, r = random_state(rng)
        y = np.concatenate((p, v, P, V, r))
        u, alpha, varpi = rng.uniform(5, 15), rng.normal(size=3), rng.normal(size=3)
        U, tau = input_map(PRM, (P - p) / L, r, u, alpha)
        f = field_of(PRM, y, U, varpi, tau, b)
        h = 1e-6
        numeric = (g(t + h, y + h * f) - g(t - h, y - h * f)) / (2 * h)
        c = com_reference(PRM, traj.sample(t).derivs, nd.sample(t))
        (_, ups, _), (n, w) = decoupled_state(PRM, P, V, p, v, r, c)
        expected = np.concatenate((ups, u * r - (PRM.gravity * E3 + c[2]) + r * b / (M + m), np.cross(varpi, r),
                                   np.cross(w, n), np.cross(n, alpha) + np.cross(n, r) * b / (L * M)))
        assert np.max(np.abs(numeric - expected)) < 1e-6


def test_swing_direction_derivatives_are_exact():
    nd = tr.SwingDirection(math.pi / 4, 10.0)
    h = 1e-4
    for t in (0.0, 1.7, 4.2):
        d = nd.sample(t)
        assert abs(np.linalg.norm(d[0]) - 1.0) < 1e-15 and d[0][0] == 0.0
        assert d[0] == pytest.approx((0.0, math.sin(math.pi / 4 * math.cos(math.pi * t / 5)),
                                      math.cos(math.pi / 4 * math.cos(math.pi * t / 5))))
        for k in range(1, 5):
            fd = (nd.sample(t + h)[k - 1] - nd.sample(t - h)[k - 1]) / (2 * h)
            assert np.allclose(d[k], fd, atol=1e-6 * max(1.0, np.max(np.abs(d[k]))))


@pytest.fixture(scope="module")
def fig_2_19():
    ctl = fig_2_19_controller()
    plant = fig_2_19_plant()
    return fly_manipulator(ctl, plant, 30.0, control_rate=None, physics_step=4e-3, log_every=5), ctl


def test_fig_2_19_errors_converge_and_b_hat_to_the_disturbance(fig_2_19):
    """Continuous-time loop (the law at every RK4 stage): from 1 m and 44 deg away, the
    quadrotor's position error and the manipulator's orientation error fall below 1 cm and
    0.01 by 15 s and keep falling (2 mm and 3e-4 after 20 s); b_hat -> 0.1 N within 1e-3 after
    15 s and never leaves |b_hat| <= b_max + eps."""
    log, ctl = fig_2_19
    eP = np.linalg.norm(log.position_error, axis=1)
    en = log.orientation_error()
    bh = log.command_field("b_hat")
    after = lambda t: log.t >= t     # noqa: E731
    assert eP[0] == pytest.approx(1.0) and en[0] > 0.7
    assert eP[after(15)].max() < 0.01 and en[after(15)].max() < 0.01
    assert eP[after(20)].max() < 2e-3 and en[after(20)].max() < 3e-4
    assert eP[after(28)].max() < 1e-4 and en[after(28)].max() < 2e-5
    assert np.abs(bh[after(15)] - B).max() < 1e-3 and np.abs(bh[after(28)] - B).max() < 5e-5
    assert np.abs(bh).max() <= ctl.estimator.bound
    print(f"Fig 2.19: |P - P*| {eP[0]:.2f} -> {eP[-1]:.1e} m, |n - n*| {en[0]:.2f} -> {en[-1]:.1e}, "
          f"b_hat {bh[-1]:.6f} N")


def test_fig_2_19_composite_lyapunov_never_increases(fig_2_19):
    """V = k_b1 V_x1 + k_b2 V_x2 + (b_hat - b)^2/2 (2.6.26) along the trajectory."""
    log, _ = fig_2_19
    V = log.command_field("lyapunov") + 0.5 * (log.command_field("b_hat") - B) ** 2
    assert np.all(np.diff(V) <= 1e-12 * V[:-1] + 1e-15) and V[-1] < 1e-6 * V[0]


def test_without_the_estimator_the_disturbance_leaves_an_error():
    ctl = fig_2_19_controller(estimator=None)
    log = fly_manipulator(ctl, fig_2_19_plant(b=0.3), 20.0, control_rate=None, physics_step=4e-3, log_every=5)
    err = np.linalg.norm(log.position_error, axis=1)[log.t >= 15.0]
    assert err.min() > 1e-3


def test_sampled_at_200_hz_it_tracks_to_millimetres():
    """The law held for 5 ms (a ground station's rate): the errors settle to a few mm and
    b_hat near 0.1 N (the residual of the hold, not of the law: it shrinks with the period)."""
    log = fly_manipulator(fig_2_19_controller(), fig_2_19_plant(), 30.0, control_rate=200.0, physics_step=1e-3,
                          log_every=4)
    late = log.t >= 20.0
    eP = np.linalg.norm(log.position_error, axis=1)[late]
    en = log.orientation_error()[late]
    bh = log.command_field("b_hat")[late]
    assert eP.max() < 0.02 and en.max() < 0.03 and np.abs(bh - B).max() < 0.02, (eP.max(), en.max())
    print(f"200 Hz hold: |P - P*| <= {eP.max() * 1e3:.1f} mm, |n - n*| <= {en.max():.4f}, "
          f"b_hat {bh.min():.4f}..{bh.max():.4f} N")


def test_body_rates_and_bad_input():
    ctl = fig_2_19_controller()
    R = exp_so3(np.array((0.1, -0.2, 0.7)))
    r = R[:, 2]
    P = np.array((0.2, 0.1, 0.0))
    p = P - PRM.L * r
    with_R = ctl.law(1.0, P, np.zeros(3), p, np.zeros(3), R, 0.0)[0]
    with_r = ctl.law(1.0, P, np.zeros(3), p, np.zeros(3), r, 0.0)[0]
    assert with_r.body_rates is None and np.allclose(with_R.angular_velocity, with_r.angular_velocity)
    # the body rates turn the thrust axis as varpi does: R (omega_b x e3) = varpi x r
    assert np.allclose(R @ np.cross(with_R.body_rates, E3), np.cross(with_R.angular_velocity, r), atol=1e-12)
    with pytest.raises(ControllerInputError, match="manipulator length"):
        ctl.update(1.0, P, np.zeros(3), P - 0.5 * r, np.zeros(3), r)
    with pytest.raises(ControllerInputError, match="unit vector"):
        ctl.update(1.0, P, np.zeros(3), p, np.zeros(3), 2 * r)
    with pytest.raises(ControllerInputError, match="rotation"):
        ctl.update(1.0, P, np.zeros(3), p, np.zeros(3), 2 * R)
    with pytest.raises(ValueError, match="M"):
        ManipulatorParams(M=-1.0, m=0.35, L=0.35)
