"""Rotor drag and force disturbances on the quadrotor law (tps_control.quadrotor, .disturbance):
the drag feedforward's derivatives, its sign, the estimator's extended V, a 1 N wind."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from tps_control import (BoundedDoubleIntegrator, ForceDisturbanceEstimator, QuadrotorController,
                         QuadrotorParams, TPSController, trajectories)
from tps_control.quadrotor import reference_gravity
from tps_sim_bridge.plant import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.sil.closed_loop import fly_quadrotor

E3 = np.array((0.0, 0.0, 1.0))
STIFF = dict(k_p=6.5, k_d=4.0)   # a lab's linear gains (bench/bench_drag_tracking.py)
REFERENCES = (trajectories.Circle(center=(0, 0, 1), radius=(1.0, 0.6), period=5.0, ramp_time=1.0),
              trajectories.Lemniscate(center=(0, 0, 1), size=1.0, period=8.0))


def stiff_tps(k_theta=6.0):
    return TPSController(BoundedDoubleIntegrator.with_linear_gains(**STIFF), k_theta=k_theta)


@pytest.mark.parametrize("traj", REFERENCES, ids=("circle", "lemniscate"))
def test_drag_feedforward_derivatives_match_finite_differences(traj):
    """g_D = g e3 + p'' + d_h p' (module docstring): g_D' and g_D'' against central differences."""
    d_h, h = 0.37, 1e-5
    for t in np.linspace(0.3, 7.7, 9):
        g, g1, g2 = reference_gravity(traj.sample(t), 9.81, d_h)
        gp, g1p, _ = reference_gravity(traj.sample(t + h), 9.81, d_h)
        gm, g1m, _ = reference_gravity(traj.sample(t - h), 9.81, d_h)
        assert np.allclose((gp - gm) / (2 * h), g1, rtol=1e-6, atol=1e-7)
        assert np.allclose((g1p - g1m) / (2 * h), g2, rtol=1e-6, atol=1e-7)
        assert np.allclose(g, 9.81 * E3 + traj.sample(t).acc + d_h * traj.sample(t).vel)


def test_on_the_reference_the_command_beats_the_drag_exactly():
    """The sign check: on the reference (p = p*, v = v*, body z along the desired thrust), the
    commanded thrust and the plant's drag -R D R^T v (d_x = d_y) give exactly p*''."""
    D = (0.3, 0.3, 0.1)
    rng = np.random.default_rng(3)
    for traj in REFERENCES:
        ctrl = QuadrotorController(QuadrotorParams(rotor_drag=D), traj, tps=stiff_tps(), level="rate")
        for t in rng.uniform(0.5, 8.0, 6):
            ref = traj.sample(t)
            g_D = 9.81 * E3 + ref.acc + 0.3 * ref.vel
            r = g_D / np.linalg.norm(g_D)
            yaw = Rotation.from_rotvec(rng.uniform(-3, 3) * r)
            b1 = np.cross(np.cross(r, (1.0, 0.0, 0.0)), r)
            R0 = np.column_stack((b1 / np.linalg.norm(b1), np.cross(r, b1 / np.linalg.norm(b1)), r))
            R = yaw.as_matrix() @ R0
            cmd = ctrl.update(t, ref.pos, ref.vel, R, np.zeros(3))
            accel = cmd.thrust / ctrl.params.mass * R[:, 2] - 9.81 * E3 - R @ np.diag(D) @ R.T @ ref.vel
            assert np.allclose(accel, ref.acc, atol=1e-9)
            drag = R @ np.diag(D) @ R.T @ ref.vel       # the force setpoint says the same
            assert np.allclose(cmd.force_world / ctrl.params.mass - 9.81 * E3 - drag, ref.acc, atol=1e-9)
            # without the model the desired force leaves the whole drag uncompensated
            bare = QuadrotorController(QuadrotorParams(), traj, tps=stiff_tps(), level="rate")
            cmd = bare.update(t, ref.pos, ref.vel, R, np.zeros(3))
            miss = cmd.force_world / bare.params.mass - 9.81 * E3 - drag - ref.acc
            assert np.allclose(miss, -drag, atol=1e-9)


def recording_b_hat(ctrl) -> list:
    """Wrap ctrl.update so that every command's b_hat is appended to the returned list."""
    b_hat, update = [], ctrl.update

    def logged(*state):
        cmd = update(*state)
        b_hat.append(cmd.b_hat)
        return cmd
    ctrl.update = logged
    return b_hat


def first_time_within(t, b_hat, b, fraction=0.05) -> float:
    """The time from which |b_hat - b| stays within fraction |b|."""
    rel = np.linalg.norm(np.asarray(b_hat) - b, axis=1) / np.linalg.norm(b)
    return float(t[np.nonzero(rel > fraction)[0][-1] + 1])


def flight_with_force(b, traj, duration, rate_time_constant, control_rate, physics_step, start=None):
    est = ForceDisturbanceEstimator(k_b=4.0)     # the shipped rate-level gain
    ctrl = QuadrotorController(QuadrotorParams(), traj, tps=stiff_tps(), level="rate", estimator=est)
    b_hat = recording_b_hat(ctrl)
    plant = QuadrotorPlant(QuadrotorPlantParams(inner_loop="rate", rate_time_constant=rate_time_constant,
                                                F_ext=np.asarray(b, float)),
                           QuadrotorState(p=traj.sample(0.0).pos + (start if start is not None else 0.0)))
    log = fly_quadrotor(ctrl, plant, duration, control_rate=control_rate, physics_step=physics_step)
    return log, np.array(b_hat), est


def test_extended_lyapunov_function_is_non_increasing_along_a_closed_loop():
    """V_tilde = V_xbar + |b - b_hat|^2 / (k_b m^2) (ForceDisturbanceEstimator) along a circle
    under a constant force b, at rate level with a fast rate loop (2 ms, control at 1 kHz) so
    that omega follows omega_cl, as the claim assumes. The vehicle starts at rest (omega = 0
    while omega_cl != 0): V may rise until the rate loop has caught up (the first 0.1 s =
    50 rate time constants); from then on it must not."""
    b, m = np.array((0.6, -0.4, 0.5)), QuadrotorParams().mass
    log, b_hat, est = flight_with_force(b, REFERENCES[0], 6.0, 0.002, 1000.0, 2e-4,
                                        start=np.array((0.3, -0.2, 0.0)))
    V = log.lyapunov + np.sum((b - b_hat) ** 2, axis=1) / (est.k_b * m * m)
    rises = np.diff(V)[log.t[:-1] > 0.1]
    print(f"V_tilde: {V[0]:.3g} -> {V[-1]:.3g}; largest step after 0.1 s {rises.max():.3g}")
    assert rises.max() <= 1e-9 * V[0]
    assert V[-1] < 1e-2 * V[0]


def test_a_constant_1_N_wind_is_estimated_and_rejected():
    """IRIS hovering under a constant 1 N force (wind), at rate level with the lab's 50 ms rate
    loop and 200 Hz control: b_hat within 5 % of b after 1.0 s (measured 1.02 s: stated bound
    1.5 s), the position error -> 0 (below 0.1 mm after 30 s)."""
    b = np.array((1.0, 0.0, 0.0))
    log, b_hat, _ = flight_with_force(b, trajectories.Hover((0, 0, 1)), 30.0, 0.05, 200.0, 1e-3)
    t5 = first_time_within(log.t, b_hat, b)
    print(f"1 N wind: |b_hat - b| < 5 % from t = {t5:.2f} s; final error "
          f"{np.linalg.norm(log.position_error[-1]) * 1e3:.4f} mm")
    assert t5 < 1.5
    assert np.linalg.norm(log.position_error[-1]) < 1e-4
    assert np.linalg.norm(b_hat[-1] - b) < 1e-3


def test_at_torque_level_the_default_estimator_rejects_the_wind_too():
    """Torque level (thrust + body torque), the thesis gains, the default k_b = 1 (slower than
    the k_omega = 1 /s omega loop, ForceDisturbanceEstimator): the 1 N wind is estimated within
    5 % after 3.3 s hovering (stated bound 5 s), 4.7 s on the circle, and its offset -> 0."""
    b = np.array((1.0, 0.0, 0.0))
    for traj, bound in ((trajectories.Hover((0, 0, 1)), 5.0),
                        (trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0), 7.0)):
        ctrl = QuadrotorController(QuadrotorParams(), traj, level="torque", estimator=ForceDisturbanceEstimator())
        b_hat = recording_b_hat(ctrl)
        plant = QuadrotorPlant(QuadrotorPlantParams(F_ext=b), QuadrotorState(p=traj.sample(0.0).pos.copy()))
        log = fly_quadrotor(ctrl, plant, 40.0)
        t5 = first_time_within(log.t, b_hat, b)
        print(f"torque level, {type(traj).__name__}: b_hat within 5 % from {t5:.1f} s, final error "
              f"{np.linalg.norm(log.position_error[-1]) * 1e3:.2f} mm")
        assert t5 < bound and np.linalg.norm(log.position_error[-1]) < 1e-3


def test_without_the_estimator_the_wind_leaves_an_offset():
    ctrl = QuadrotorController(QuadrotorParams(), trajectories.Hover((0, 0, 1)), tps=stiff_tps(), level="rate")
    plant = QuadrotorPlant(QuadrotorPlantParams(inner_loop="rate", F_ext=np.array((1.0, 0, 0))),
                           QuadrotorState(p=np.array((0.0, 0.0, 1.0))))
    log = fly_quadrotor(ctrl, plant, 15.0)
    # at least where the bounded law's u(e, 0) balances b/m (0.114 m; 0.107 by the linear gain
    # alone): at rest omega_cl = 0 also tilts n from n_cl by the cross term of (2.2.35), which
    # adds to it (0.178 m here)
    di = ctrl.tps.di
    e_ss = brentq(lambda e: di.control((e, 0.0, 0.0), (0.0, 0.0, 0.0))[0] + 1.0 / 1.442, 0.0, 2.0)
    assert e_ss > 1.0 / (1.442 * 6.5)
    assert e_ss < log.position_error[-1][0] < 2.0 * e_ss
    assert np.linalg.norm(log.v[-1]) < 1e-4      # settled: an offset, not a drift


def test_estimator_defaults_bounds_freeze_reset_and_levels():
    est = ForceDisturbanceEstimator()
    QuadrotorController(QuadrotorParams(mass=0.03), REFERENCES[0], level="rate", estimator=est)
    assert est.b_max == pytest.approx(0.3 * 0.03 * 9.81) and est.eps == pytest.approx(0.1 * est.b_max)
    est.advance(10.0, np.array((1e6, 0.0, 0.0)))           # pushed hard outwards: stays bounded
    assert np.linalg.norm(est.b_hat) <= est.bound + 1e-12
    est.freeze()
    kept = est.b_hat.copy()
    est.advance(0.1, np.array((-1e3, 0.0, 0.0)))
    assert np.array_equal(est.b_hat, kept) and np.array_equal(est.rate((1.0, 0, 0)), np.zeros(3))
    est.resume()
    est.reset()
    assert np.array_equal(est.b_hat, np.zeros(3))
    with pytest.raises(ValueError, match="k_b"):
        ForceDisturbanceEstimator(k_b=0.0)
    with pytest.raises(ValueError, match="rotor_drag"):
        QuadrotorParams(rotor_drag=(0.1, math.nan, 0.0))
    assert QuadrotorController(QuadrotorParams(), REFERENCES[0], level="rate").update(
        0.0, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3)).b_hat is None


def test_the_thesis_circle_on_an_iris_with_drag():
    """The SITL quadrotor scenarios' flight in process: thesis gains (2.4.6), the 1 m / 10 s
    circle, rate level with a 50 ms rate loop, a plant with IRIS-like rotor drag (plant.aero).
    With the drag model and the estimator (config/controller_quadrotor.yaml) the RMS over
    [30, 40] s is that of the vehicle without drag (3.77 mm, test_core_quadrotor); without
    them the drag's 0.09 m/s^2 against the soft k_p = 0.425 /s^2 costs decimetres."""
    from tps_sim_bridge.plant.aero import IRIS_ROTOR_DRAG
    circle = trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0)
    rms = {}
    for label, drag, est in (("compensated", IRIS_ROTOR_DRAG, ForceDisturbanceEstimator(k_b=4.0)),
                             ("uncompensated", (0.0, 0.0, 0.0), None)):
        ctrl = QuadrotorController(QuadrotorParams(rotor_drag=drag), circle, level="rate", estimator=est)
        plant = QuadrotorPlant(QuadrotorPlantParams(inner_loop="rate", rate_time_constant=0.05,
                                                    rotor_drag=IRIS_ROTOR_DRAG),
                               QuadrotorState(p=np.array((0.0, 0.0, 1.0))))
        rms[label] = fly_quadrotor(ctrl, plant, 40.0).rms_position_error(30.0, 40.0)
    # torque level (the in-process stand-in for the force-level SITL flight): drag feedforward
    # only, the estimator needs rate level
    ctrl = QuadrotorController(QuadrotorParams(rotor_drag=IRIS_ROTOR_DRAG), circle, level="torque")
    plant = QuadrotorPlant(QuadrotorPlantParams(rotor_drag=IRIS_ROTOR_DRAG), QuadrotorState(p=np.array((0.0, 0.0, 1.0))))
    rms["torque"] = fly_quadrotor(ctrl, plant, 40.0).rms_position_error(30.0, 40.0)
    print(f"IRIS circle with drag: rate level compensated {rms['compensated'] * 1e3:.2f} mm, "
          f"uncompensated {rms['uncompensated'] * 1e3:.1f} mm; torque level with the drag "
          f"feedforward {rms['torque'] * 1e3:.2f} mm")
    assert rms["compensated"] < 0.005
    assert rms["uncompensated"] > 10 * rms["compensated"]
    assert rms["torque"] < 0.001


def test_the_node_adapter_estimates_only_while_tracking():
    """config/controller_quadrotor.yaml as shipped: b_hat moves in TRACKING only; in the
    automatic first HOLD (the vehicle may be on the ground or in the autopilot's take-off,
    the bridge withholding these setpoints) and while LANDING it is kept."""
    from pathlib import Path

    from tps_sim_bridge.bags.shadow import build_adapter, yaml_parameters
    yaml = Path(__file__).resolve().parents[2] / 'config' / 'controller_quadrotor.yaml'
    adapter, _, _ = build_adapter(yaml_parameters([yaml]), '/uav1')
    est = adapter.core.estimator
    assert est is not None
    class Sample:   # the vehicle 1 m below the circle's start: y != 0
        p, v, R, omega = np.array((0.0, 0.0, 0.0)), np.zeros(3), np.eye(3), np.zeros(3)
    for mode, moves in (('HOLD', False), ('TRACKING', True), ('LANDING', False), ('HOLD', False)):
        adapter.set_mode(mode)
        b0 = est.b_hat.copy()
        for k in range(4):
            adapter.compute(10.0 * len(mode) + 0.005 * k, {'vehicle': Sample})
        assert (not np.array_equal(est.b_hat, b0)) == moves, (mode, b0, est.b_hat)
