"""Inner loops and thrust mapping against closed forms, and closed-loop flights of the
emulated autopilot on the thesis quadrotor model (in process, no sockets)."""
import math

from hypothesis import given, settings, strategies as st

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tps_control.geometry import Pi, exp_so3
from tps_sim_bridge.autopilot.copter import GUIDED, Copter, CopterConfig
from tps_sim_bridge.autopilot.inner_loops import (AttitudeRateController, InnerLoopParams, ThrustMap,
                                                  angle_boost, log_so3, motor_thrust_fraction, thrust_curve)
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams
from tps_sim_bridge.sil.plant import SilPlant
from tps_sim_bridge.sil.simulated_mocap import MocapConfig, SimulatedMocap


@pytest.mark.parametrize("expo", [0.0, 0.3, 0.65, 1.0, -0.4])
def test_thrust_curve_linearises_the_motor_model(expo):
    for t in np.linspace(0.0, 1.0, 21):
        assert math.isclose(motor_thrust_fraction(thrust_curve(t, expo), expo), t, abs_tol=1e-12)
    assert math.isclose(ThrustMap(20.0, expo).force(0.4, expo), 8.0, rel_tol=1e-12)


def test_angle_boost():
    """AC_AttitudeControl_Multi::get_throttle_boosted: t * clamp(10 c, 0, 1) / clamp(c, 0.1, 1),
    c the cosine of the current lean (both factors)."""
    assert math.isclose(angle_boost(0.5, math.cos(0.4), math.cos(0.4)), 0.5 / math.cos(0.4))
    assert math.isclose(angle_boost(0.5, math.cos(1.5), math.cos(1.5)), 0.5 * 10 * math.cos(1.5) / 0.1)
    assert angle_boost(0.5, 0.05, 0.05) == pytest.approx(0.5 * 0.5 / 0.1)   # inverted factor, 0.1 floor
    assert angle_boost(0.5, -0.2, 1.0) == 0.0


def test_log_so3_inverts_exp():
    rng = np.random.default_rng(0)
    for _ in range(200):
        phi = rng.normal(size=3)
        phi *= rng.uniform(0, 3.1) / np.linalg.norm(phi)
        assert np.allclose(log_so3(exp_so3(phi)), phi, atol=1e-7)


def make_plant(**copter_params):
    prm = QuadrotorPlantParams()
    be = make_backend("model", "quadrotor", params=prm)
    cop = Copter(CopterConfig(require_external_nav=False), {"MOT_THST_HOVER": 0.5, **copter_params})
    return SilPlant.single(be, cop, AttitudeRateController(), ThrustMap(prm.thrust_max, 0.65),
                    SimulatedMocap(MocapConfig(), ["uav1"]), weight_n=prm.mass * prm.gravity), be, cop


def fly(plant, seconds):
    for _ in range(int(round(seconds / plant.dt))):
        plant.step()


def takeoff(plant, cop, alt=2.0):
    fly(plant, 0.01)   # the autopilot has an estimate
    cop.handle(mav.MAVLink_set_mode_message(1, 1, GUIDED), plant.t)
    cop.handle(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), plant.t)
    cop.handle(mav.MAVLink_command_long_message(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, alt), plant.t)
    fly(plant, 8.0)


def test_takeoff_and_hover_holds_altitude():
    plant, be, cop = make_plant()
    takeoff(plant, cop, 2.0)
    zs = []
    for _ in range(1200 * 2):
        plant.step()
        zs.append(be.vehicle().p[2])
    assert cop.takeoff_complete and max(abs(z - 2.0) for z in zs) < 0.03


def test_thrust_as_thrust_hover_at_mot_thst_hover_and_boost_on_tilt():
    """GUID_OPTIONS 8: thrust 0.5 = MOT_THST_HOVER holds altitude level; tilted by 0.3 rad
    with angle boost the vertical force still balances the weight (no sink)."""
    plant, be, cop = make_plant(GUID_OPTIONS=8)
    takeoff(plant, cop, 2.0)
    q_level = [1.0, 0.0, 0.0, 0.0]
    R_tilt = exp_so3(np.array((0.3, 0.0, 0.0)))   # NED/FRD roll 0.3 (a rotation about x)
    from tps_control.geometry import rot_to_quat
    x, y, z, w = rot_to_quat(R_tilt)
    for q in (q_level, [w, x, y, z]):
        v0 = be.vehicle().v[2]
        for _ in range(120):   # 1 s of 100 Hz setpoints
            cop.handle(mav.MAVLink_set_attitude_target_message(0, 1, 1, 0b111, q, 0, 0, 0, 0.5), plant.t)
            fly(plant, 0.01)
        acc_z = (be.vehicle().v[2] - v0) / 1.2
        assert abs(acc_z) < 0.15, acc_z


def test_accel_demand_is_followed():
    """3135 with afx = 1 m/s^2 (north): after the attitude transient the vehicle's north
    acceleration is ~1 m/s^2, altitude held."""
    plant, be, cop = make_plant()
    takeoff(plant, cop, 2.0)
    vs = []
    for k in range(200):   # 2 s at 100 Hz
        cop.handle(mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 3135, 0, 0, 0, 0, 0, 0,
                                                                     1.0, 0, 0, 0, 0), plant.t)
        fly(plant, 0.01)
        vs.append(be.vehicle().v.copy())
    a_north = (vs[-1][1] - vs[99][1]) / 1.0
    assert abs(a_north - 1.0) < 0.1 and abs(vs[-1][0]) < 0.05
    assert abs(be.vehicle().p[2] - 2.0) < 0.1


def test_first_order_attitude_model_2_5_26():
    """attitude_model first_order: r' = k_theta_bar Pi(r) r_d along the flight, checked by
    finite differences of the simulated r (rate-loop tracking error allowed)."""
    prm = QuadrotorPlantParams()
    be = make_backend("model", "quadrotor", params=prm)
    be.plant.state.p = np.array((0.0, 0.0, 5.0))
    be._on_ground = False
    inner = AttitudeRateController(InnerLoopParams(attitude_model="first_order", k_theta_bar=3.0,
                                                   rate_p=np.array((60.0, 60.0, 20.0))))
    R_d = exp_so3(np.array((0.4, -0.2, 0.0)))
    dt = 1 / 1200
    rs, errs = [], []
    for k in range(1200):
        s = be.vehicle()
        tau = inner.update(dt, s.R, s.omega, R_d=R_d)
        be.step(dt, prm.mass * prm.gravity, tau)
        rs.append(be.vehicle().R[:, 2])
    rs = np.array(rs)
    for k in range(300, 1100, 50):
        rdot = (rs[k + 1] - rs[k - 1]) / (2 * dt)
        model = 3.0 * Pi(rs[k]) @ R_d[:, 2]
        errs.append(np.linalg.norm(rdot - model) / max(np.linalg.norm(model), 1e-3))
    assert max(errs) < 0.1, errs
    assert np.linalg.norm(rs[-1] - R_d[:, 2]) < 0.05


@given(st.lists(st.floats(-30, 30), min_size=3, max_size=3), st.floats(-math.pi, math.pi),
       st.floats(0.1, 1.2))
@settings(max_examples=300, deadline=None)
def test_attitude_from_accel_points_thrust_along_the_tilt_limited_demand(a, yaw, angle_max):
    from tps_sim_bridge.autopilot.pos_control import attitude_from_accel
    R, tilt = attitude_from_accel(np.array(a), yaw, angle_max, 9.81)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
    f = np.array(a) + (0, 0, 9.81)
    f[2] = max(f[2], 0.981)
    h = math.hypot(f[0], f[1])
    if h <= f[2] * math.tan(angle_max):            # within the limit: exactly along the demand
        np.testing.assert_allclose(R[:, 2], f / np.linalg.norm(f), atol=1e-12)
    else:                                           # tilted back to angle_max, same direction
        assert tilt == pytest.approx(angle_max, abs=1e-9)
        assert R[0, 2] * f[1] - R[1, 2] * f[0] == pytest.approx(0.0, abs=1e-9)
    assert tilt == pytest.approx(math.acos(R[2, 2]), abs=1e-12) and tilt <= angle_max + 1e-9
    # heading (ArduPilot's construction): body y is perpendicular to the yaw direction, and
    # body x is the yaw direction projected onto the plane normal to the thrust
    x_c = np.array((math.cos(yaw), math.sin(yaw), 0.0))
    assert R[:, 1] @ x_c == pytest.approx(0.0, abs=1e-12)
    proj = x_c - (x_c @ R[:, 2]) * R[:, 2]
    np.testing.assert_allclose(R[:, 0], proj / np.linalg.norm(proj), atol=1e-12)
