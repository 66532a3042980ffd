"""Slung load (Section 2.4): tension, the TPS transformation, the estimator, Fig 2.10."""
import math

import numpy as np
import pytest

from tps_control import ControllerDomainError, ControllerInputError, trajectories
from tps_control.disturbance import ThrustDisturbanceEstimator, smooth_projection
from tps_control.slung_load import (SlungLoadController, SlungLoadParams, cable_state, cable_tension,
                                    input_map)
from tps_sim_bridge.sil.closed_loop import MocapMeasurement, fly_slung_load
from tps_sim_bridge.plant.slung_load import SlungLoadPlant, SlungLoadState

PRM = SlungLoadParams(M=1.442, m=0.144, L=0.5)
E3 = np.array((0.0, 0.0, 1.0))


def random_taut_state(rng, L=PRM.L):
    p, v = rng.normal(size=3), rng.normal(size=3)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    w = rng.normal(size=3)
    w -= n * (n @ w)
    return p, v, p + L * n, v + L * np.cross(w, n), n, w


def taut_accelerations(u, p, v, P, V, tension):
    """(2.4.6) with a given tension function."""
    n = (P - p) / np.linalg.norm(P - p)
    T = tension(u, n, V - v)
    return T / PRM.m * n - PRM.gravity * E3, (u - T * n) / PRM.M - PRM.gravity * E3


def test_tension_keeps_the_cable_length_and_the_extracted_reading_does_not():
    """d^2/dt^2 |P - p|^2 = 2 |V - v|^2 + 2 (P - p)^T (P'' - p'') must vanish on the taut branch."""
    rng = np.random.default_rng(1)
    M, m, L = PRM.M, PRM.m, PRM.L
    restored = lambda u, n, dv: cable_tension(PRM, u, n, np.cross(n, dv) / L)  # noqa: E731
    extracted = lambda u, n, dv: m / (M + m) * (u @ n + M * L * dv @ dv)  # noqa: E731 "M L ||V - v||^2"
    for _ in range(20):
        p, v, P, V, n, w = random_taut_state(rng)
        u = rng.normal(size=3) * 10 + 15 * E3
        for tension, should_hold in ((restored, True), (extracted, False)):
            a_l, a_q = taut_accelerations(u, p, v, P, V, tension)
            second = 2 * (V - v) @ (V - v) + 2 * (P - p) @ (a_q - a_l)
            assert (abs(second) < 1e-9) == should_hold, second


def test_input_map_gives_the_tps_field():
    """With force U_x(T, tau): load p'' = T n - g e3 and omega' = Pi(n) tau (2.2.10); the
    extraction's '+ M L Pi(n) tau' would give omega' = S(n) tau instead."""
    rng, h = np.random.default_rng(2), 1e-6
    for _ in range(20):
        p, v, P, V, n, w = random_taut_state(rng)
        T, tau = rng.uniform(5, 15), rng.normal(size=3)
        u = input_map(PRM, n, w, T, tau)
        tension = lambda u, n, dv: cable_tension(PRM, u, n, np.cross(n, dv) / PRM.L)  # noqa: E731
        a_l, a_q = taut_accelerations(u, p, v, P, V, tension)
        assert np.allclose(a_l, T * n - PRM.gravity * E3, atol=1e-10)
        assert math.isclose(cable_tension(PRM, u, n, w), PRM.m * T, rel_tol=1e-12)

        def omega_at(s):
            n1, w1 = cable_state(P + s * V + 0.5 * s * s * a_q, V + s * a_q, p + s * v + 0.5 * s * s * a_l,
                                 v + s * a_l, PRM.L)
            return w1

        w_dot = (omega_at(h) - omega_at(-h)) / (2 * h)
        assert np.allclose(w_dot, tau - n * (n @ tau), atol=1e-6)
        printed = ((PRM.M + PRM.m) * T - PRM.M * PRM.L * w @ w) * n + PRM.M * PRM.L * (tau - n * (n @ tau))
        a_l2, a_q2 = taut_accelerations(printed, p, v, P, V, tension)
        w_dot2 = np.cross(n, (a_q2 - a_l2)) / PRM.L
        assert np.allclose(w_dot2, np.cross(n, tau), atol=1e-9) and not np.allclose(w_dot2, w_dot, atol=1e-3)


def test_disturbance_enters_through_phi():
    """Force U_x + beta r: the TPS field moves by Phi beta, Phi = (0, n n^T r/(M+m), 0, S(n) r/(M L))."""
    rng = np.random.default_rng(3)
    tension = lambda u, n, dv: cable_tension(PRM, u, n, np.cross(n, dv) / PRM.L)  # noqa: E731
    for _ in range(10):
        p, v, P, V, n, w = random_taut_state(rng)
        u = input_map(PRM, n, w, rng.uniform(5, 15), rng.normal(size=3))
        r, beta = u / np.linalg.norm(u), 0.37
        a0 = taut_accelerations(u, p, v, P, V, tension)
        a1 = taut_accelerations(u + beta * r, p, v, P, V, tension)
        assert np.allclose(a1[0] - a0[0], beta * (n @ r) / (PRM.M + PRM.m) * n, atol=1e-12)
        dw = np.cross(n, (a1[1] - a1[0]) - (a0[1] - a0[0])) / PRM.L
        assert np.allclose(dw, beta * np.cross(n, r) / (PRM.M * PRM.L), atol=1e-12)


def test_projection_keeps_the_bound_and_the_lyapunov_inequality():
    rng = np.random.default_rng(4)
    est = ThrustDisturbanceEstimator(k_b=5.0, eps=0.3, b_max=0.5)
    for _ in range(2000):  # an adversarial input pushing outwards
        est.advance(0.01, 50.0 * np.sign(est.b_hat + 1e-9))
        assert abs(est.b_hat) <= est.bound + 1e-12
    assert est.b_hat > est.b_max  # it does use the margin eps
    for _ in range(2000):
        y, b_hat, b = rng.normal() * 10, rng.uniform(-0.8, 0.8), rng.uniform(-0.5, 0.5)
        proj = float(smooth_projection(y, b_hat, 0.5, 0.3))
        assert (b - b_hat) * (y - proj) <= 1e-12
        assert abs(proj) <= abs(y) + 1e-12


def test_estimator_freeze_and_reset():
    est = ThrustDisturbanceEstimator()
    est.advance(0.1, 1.0)
    b = est.b_hat
    assert b > 0
    est.freeze()
    est.advance(0.1, 1.0)
    assert est.b_hat == b
    est.resume()
    est.reset()
    assert est.b_hat == 0.0
    with pytest.raises(ValueError, match="b_hat"):
        est.reset(2.0)
    with pytest.raises(ValueError, match="k_b"):
        ThrustDisturbanceEstimator(k_b=0.0)


FIG_2_10 = trajectories.Circle(center=(0, 0, 0), radius=1.0, period=10.0)  # load circle, 0.1 rev/s


def fig_2_10(estimator):
    ctrl = SlungLoadController(PRM, FIG_2_10, estimator=estimator)
    plant = SlungLoadPlant(PRM, SlungLoadState.hanging((0, 0, 0), PRM.L), disturbance=0.2)
    return fly_slung_load(ctrl, plant, 40.0, control_rate=200.0)


@pytest.fixture(scope="module")
def with_estimator():
    return fig_2_10("default")


def test_fig_2_10_tracking_and_estimate_converge(with_estimator):
    """z(0) = (0, 0, L e3, 0), b = 0.2 N, gains of 2.4.6 (v_theta = 50, k_theta = 1, v_omega = 50,
    k_omega = 1, k_b = 5, eps = 0.3). Tolerances: RMS load error over [30, 40] s below 1 cm (the
    floor is the 200 Hz hold: 4.9 mm here, 1.0 mm at 1 kHz); |b_hat - 0.2| < 5 mN at 40 s."""
    log = with_estimator
    rms = log.rms_position_error(30.0, 40.0)
    print(f"Fig 2.10: RMS load error [30, 40] s = {rms * 1e3:.2f} mm, b_hat(40 s) = {log.b_hat[-1]:.4f} N")
    assert rms < 0.01
    assert abs(log.b_hat[-1] - 0.2) < 0.005
    assert np.all(log.taut)
    assert np.all(np.abs(log.b_hat) <= 0.5 + 0.3)


def test_fig_2_10_composite_lyapunov_non_increasing(with_estimator):
    """(2.4.27): V_x + (b - b_hat)^2 / k_b along the sampled closed loop."""
    log = with_estimator
    V = log.lyapunov + (0.2 - log.b_hat) ** 2 / 5.0
    assert np.max(np.diff(V)) <= 1e-9 * V[0]
    assert V[-1] < 1e-3 * V[0]


def test_fig_2_10_without_estimator_the_error_persists():
    log = fig_2_10(None)
    rms = log.rms_position_error(30.0, 40.0)
    print(f"Fig 2.10 without estimator: RMS load error [30, 40] s = {rms * 1e3:.1f} mm")
    assert rms > 0.1


def test_cable_glitch_and_slack_demand_are_reported():
    ctrl = SlungLoadController(PRM, trajectories.Hover((0, 0, 0)))
    p = np.zeros(3)
    with pytest.raises(ControllerInputError, match="cable constraint"):
        ctrl.update(0.0, p + 0.7 * E3, np.zeros(3), p, np.zeros(3))  # |P - p| = 0.7 m, L = 0.5 m
    with pytest.raises(ControllerInputError, match="NaN"):
        ctrl.update(0.0, p + 0.5 * E3, np.array((np.nan, 0, 0)), p, np.zeros(3))
    # vehicle under the load: the law would need a negative tension
    with pytest.raises(ControllerDomainError, match="slack"):
        ctrl.update(0.0, p - 0.5 * E3, np.zeros(3), p, np.zeros(3))


@pytest.mark.parametrize("kwargs", [dict(M=-1.0, m=0.1, L=0.5), dict(M=1.0, m=float("nan"), L=0.5),
                                    dict(M=1.0, m=0.1, L=0.0)])
def test_bad_parameters_are_named(kwargs):
    bad = next(k for k, v in kwargs.items() if not (v > 0))
    with pytest.raises(ValueError, match=bad):
        SlungLoadParams(**kwargs)


def test_state_map_and_its_inverse():
    """(2.4.15) and (2.4.16) are inverse to each other on the taut set."""
    from tps_control.slung_load import physical_state, tps_state
    rng = np.random.default_rng(9)
    for _ in range(10):
        p, v, P, V, n, w = random_taut_state(rng)
        t = rng.uniform(0, 20)
        x = tps_state(t, P, V, p, v, FIG_2_10, PRM.L)
        z = physical_state(t, *x, FIG_2_10, PRM.L)
        assert all(np.allclose(a, b, atol=1e-12) for a, b in zip(z, (P, V, p, v)))
        assert np.allclose(tps_state(t, *z, FIG_2_10, PRM.L)[3], w, atol=1e-12)


def test_reference_needing_a_slack_cable_is_refused_before_flight():
    """A load reference falling 3 m in 0.6 s would need p_z'' < -g: refused at construction."""
    drop = trajectories.Waypoints([(0, 0, 3), (0, 0, 0)], durations=0.6)
    with pytest.raises(ControllerDomainError, match="tension"):
        SlungLoadController(PRM, drop)
    ok = SlungLoadController(PRM, FIG_2_10)
    # a 1 m circle at 0.1 rev/s: tension m |g e3 + p''| = m sqrt(g^2 + (r w^2)^2) >= m g
    assert ok.min_reference_tension == pytest.approx(PRM.m * math.hypot(9.81, (2 * math.pi / 10) ** 2), rel=1e-9)


def test_estimator_does_not_integrate_over_a_gap():
    """After 3 s without updates (e.g. a slack cable during take-off) b_hat moves by at most
    one max_estimator_step of the last rate, not by 3 s of it."""
    ctrl = SlungLoadController(PRM, trajectories.Hover((0, 0, 0)))
    p = np.zeros(3)
    P = p + PRM.L * np.array((0.3, 0.0, 1.0)) / np.linalg.norm((0.3, 0.0, 1.0))  # swinging: y != 0
    ctrl.update(0.0, P, np.zeros(3), p, np.zeros(3))
    b1 = ctrl.update(0.005, P, np.zeros(3), p, np.zeros(3)).b_hat
    rate = (b1 - 0.0) / 0.005
    assert abs(rate) > 1e-3
    b2 = ctrl.update(3.005, P, np.zeros(3), p, np.zeros(3)).b_hat
    assert abs(b2 - b1) <= abs(rate) * 1.5 * ctrl.estimator.max_step


# -- the estimator's regressor under measurement noise --------------------------------------

def test_translational_regressor_is_the_velocity_block_of_dV_phi():
    """y('translational') = dV_x[(0, n n^T r/(M+m), 0, 0)], checked against central finite
    differences of V_x in the TPS velocity; y('full') - y('translational') = the omega block."""
    rng = np.random.default_rng(11)
    traj = trajectories.Hover((0.0, 0.0, 0.0))
    for _ in range(8):
        p, v, P, V, n, w = random_taut_state(rng)
        n = np.array((0.0, 0.0, 1.0)) + 0.3 * rng.normal(size=3)       # roughly hanging: U_x > 0
        n /= np.linalg.norm(n)
        w = 0.3 * rng.normal(size=3)
        w -= n * (n @ w)
        p, v = 0.5 * rng.normal(size=3), 0.3 * rng.normal(size=3)
        P, V = p + PRM.L * n, v + PRM.L * np.cross(w, n)
        ys = {}
        for reg in ("full", "translational"):
            ctrl = SlungLoadController(PRM, traj, estimator=ThrustDisturbanceEstimator(regressor=reg))
            cmd = ctrl.update(0.0, P, V, p, v)
            ys[reg] = ctrl.estimator.y_held
        r = cmd.attitude
        d_v = (n @ r) / (PRM.M + PRM.m) * n
        ref = traj.sample(0.0)
        g = PRM.gravity * E3 + ref.acc

        def V_x(dv, dw):
            return ctrl.tps.control(p - ref.pos, v - ref.vel + dv, n, w + dw, g, ref.jerk, ref.snap).V
        h = 1e-6
        fd_v = (V_x(h * d_v, 0.0) - V_x(-h * d_v, 0.0)) / (2 * h)
        d_w = np.cross(n, r) / (PRM.M * PRM.L)
        fd_w = (V_x(0.0, h * d_w) - V_x(0.0, -h * d_w)) / (2 * h)
        assert ys["translational"] == pytest.approx(fd_v, rel=1e-5, abs=1e-8)
        assert ys["full"] - ys["translational"] == pytest.approx(fd_w, rel=1e-5, abs=1e-8)


def test_unknown_regressor_is_named():
    with pytest.raises(ValueError, match="regressor = 'velocity'"):
        ThrustDisturbanceEstimator(regressor="velocity")


def fig_2_10_measured(regressor, duration=20.0):
    """Fig 2.10 seen through the SIL mocap chain: 0.5 mm position noise at 200 Hz and
    mocap_ingest's Kalman velocity filters (jerk_psd 1000: 0.037 m/s per body)."""
    ctrl = SlungLoadController(PRM, FIG_2_10, estimator=ThrustDisturbanceEstimator(regressor=regressor))
    plant = SlungLoadPlant(PRM, SlungLoadState.hanging((0, 0, 0), PRM.L), disturbance=0.2)
    return fly_slung_load(ctrl, plant, duration, control_rate=200.0, mocap=MocapMeasurement(2, seed=4))


def test_measurement_noise_biases_the_full_regressor_not_the_translational_one():
    """The omega block of dV_x[Phi] is quadratic in the cable-rate error (r depends on tau,
    which feeds back e_omega), so mocap noise gives y a negative mean: with the full
    regressor b_hat settles below zero against a true +0.2 N and the load climbs away;
    with the translational one it converges and the load tracks."""
    full, trans = fig_2_10_measured("full"), fig_2_10_measured("translational")
    print(f"Fig 2.10 with mocap noise: full b_hat(20 s) = {full.b_hat[-1]:.3f} N, RMS [10, 20] s "
          f"= {full.rms_position_error(10, 20) * 1e3:.0f} mm; translational b_hat = "
          f"{trans.b_hat[-1]:.3f} N, RMS = {trans.rms_position_error(10, 20) * 1e3:.1f} mm")
    assert full.b_hat[-1] < 0.0
    assert full.rms_position_error(10, 20) > 0.5
    assert abs(trans.b_hat[-1] - 0.2) < 0.03
    assert trans.rms_position_error(10, 20) < 0.03


def test_translational_regressor_fig_2_10_noise_free():
    """Without noise the translational regressor also reaches Fig 2.10's result, and (2.4.27)
    is non-increasing along this trajectory (checked, not guaranteed: see disturbance.py)."""
    ctrl = SlungLoadController(PRM, FIG_2_10, estimator=ThrustDisturbanceEstimator(regressor="translational"))
    plant = SlungLoadPlant(PRM, SlungLoadState.hanging((0, 0, 0), PRM.L), disturbance=0.2)
    log = fly_slung_load(ctrl, plant, 40.0, control_rate=200.0)
    assert log.rms_position_error(30.0, 40.0) < 0.01
    assert abs(log.b_hat[-1] - 0.2) < 0.005
    V = log.lyapunov + (0.2 - log.b_hat) ** 2 / 5.0
    assert np.max(np.diff(V)) <= 1e-9 * V[0]


def test_the_node_adapter_freezes_b_hat_while_landing():
    """the controller node tells the adapter the supervisor mode before each compute; LANDING
    (the load touches down, the cable goes slack) freezes b_hat, any other mode resumes."""
    from pathlib import Path

    from tps_sim_bridge.bags.shadow import build_adapter, yaml_parameters
    yaml = Path(__file__).resolve().parents[2] / 'config' / 'controller_slung_load.yaml'
    adapter, _, _ = build_adapter(yaml_parameters([yaml]), '/uav1')
    est = adapter.core.estimator
    assert est.regressor == 'translational'          # what the shipped file flies
    P, p = np.array((0.3, 0.0, 1.0)), np.zeros(3)
    P = p + PRM.L * P / np.linalg.norm(P)              # swinging: y != 0
    for mode, moves in (('TRACKING', True), ('LANDING', False), ('HOLD', True)):
        adapter.set_mode(mode)
        b0 = est.b_hat
        for k in range(3):
            adapter.core.update(10.0 * len(mode) + 0.005 * k, P, np.zeros(3), p, np.zeros(3))
        assert (est.b_hat != b0) == moves, (mode, b0, est.b_hat)


def test_command_delay_applies_the_force_computed_n_samples_earlier():
    """fly_slung_load's transport delay (the SITL reference in test_sitl_flights): the real
    plant, its advance() recorded, gets force k - n at sample k and force 0 before."""
    from tps_sim_bridge.sil.closed_loop import delay_in_samples

    class RecordingPlant(SlungLoadPlant):
        def advance(self, duration, force, max_step=1e-3):
            applied.append(np.array(force))
            super().advance(duration, force, max_step)

    n = 4
    applied = []
    plant = RecordingPlant(PRM, SlungLoadState.hanging((0.3, 0, 0), PRM.L), disturbance=0.2)
    log = fly_slung_load(SlungLoadController(PRM, FIG_2_10), plant, 0.5, command_delay_s=n / 200.0)
    computed = log.force
    assert len(applied) == len(computed) - 1 == 100
    for k, f in enumerate(applied):
        assert np.array_equal(f, computed[max(k - n, 0)]), k
    assert not np.allclose(computed[0], computed[n])      # the shift is visible
    with pytest.raises(ValueError, match=r"command delay 0.0123 s: must be a whole number"):
        delay_in_samples(0.0123, 200.0)
    with pytest.raises(ValueError, match=r"command delay -0.005 s"):
        delay_in_samples(-0.005, 200.0)
