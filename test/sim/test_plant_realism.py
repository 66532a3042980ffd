"""Vehicle realism pieces, each checked through the physics it drives against a closed
form: limits, first-order motor lag, battery sag, thrust disturbance, wind, pushes."""
import math

import numpy as np
import pytest

from support.plant_helpers import E3, G, M, PRM, m_LOAD, swinging
from tps_control.geometry import exp_so3
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorState
from tps_sim_bridge.plant.realism import (Battery, BatteryParams, RealismParams, ScheduledPush,
                                          VehicleRealism, Wind)

DT = 1e-3


def flying(R=None, v=(0.0, 0.0, 0.0)):
    st = QuadrotorState(p=np.array((0.0, 0.0, 50.0)), v=np.array(v, dtype=float), R=np.eye(3) if R is None else R)
    return make_backend("model", "quadrotor", params=PRM, state=st)


def run(real, n, thrust, torque=np.zeros(3)):
    for _ in range(n):
        real.step(DT, thrust, torque)


def test_limits_clip_thrust_and_torque():
    b = flying()
    real = VehicleRealism(b, RealismParams(thrust_max=1.5 * M * G, torque_max=(0.1, 0.2, 0.05)))
    run(real, 200, 3.0 * M * G, np.array((1.0, -1.0, 1.0)))
    assert real.thrust == 1.5 * M * G and np.array_equal(real.torque, (0.1, -0.2, 0.05))
    run(real, 1, -5.0)
    assert real.thrust == 0.0


def test_motor_lag_is_the_exact_first_order_response():
    """Thrust demand U from T(0) = 0 with lag tau: v_z(t) = (U/M)(t - tau (1 - e^(-t/tau))) - g t."""
    tau, U = 0.05, 1.3 * M * G
    b = flying()
    real = VehicleRealism(b, RealismParams(motor_time_constant=tau))
    run(real, 300, U)
    t = 0.3
    expected = U / M * (t - tau * (1 - math.exp(-t / tau))) - G * t
    assert math.isclose(b.vehicle().v[2], expected, rel_tol=1e-9)
    assert math.isclose(real.thrust_state, U * (1 - math.exp(-t / tau)), rel_tol=1e-12)


def test_battery_voltage_current_and_charge_follow_the_pack_model():
    bp = BatteryParams()
    bat = Battery(bp)
    T = M * G
    for _ in range(10000):
        bat.update(DT, T)
    P = bat.power(T)
    assert math.isclose(bat.voltage * bat.current, P, rel_tol=1e-12)  # the power is delivered
    E = bp.v_full - bp.k_soc * (1 - bat.soc)
    assert math.isclose(bat.voltage, E - bp.r_internal * bat.current, rel_tol=1e-6)  # E of the step's start
    # hover induced power of an IRIS+: (M g)^1.5 / sqrt(2 rho A) = 75 W; with efficiency 0.6
    # and 5 W of avionics that is ~131 W, ~11 A at ~12.4 V
    assert 10.0 < bat.current < 11.5
    assert math.isclose(bat.soc, 1 - bat.current * 10.0 / (3600 * bp.capacity_ah), rel_tol=1e-4)
    drained = Battery(BatteryParams(soc0=0.0))
    drained.update(DT, T)
    assert drained.soc == 0.0 and drained.voltage < bp.v_full - bp.k_soc


def test_battery_sag_scales_the_produced_thrust_by_v_over_v_nominal_squared():
    bp = BatteryParams(soc0=0.2)
    b = flying()
    real = VehicleRealism(b, RealismParams(battery=bp))
    run(real, 1000, M * G)
    s = (real.battery.voltage / bp.v_nominal) ** 2  # the voltage under load of the last step
    run(real, 1, M * G)
    assert s < 1.0  # a 20 % pack under load sits below the nominal voltage: the vehicle sinks
    assert math.isclose(real.thrust, s * M * G, rel_tol=1e-12)
    assert b.vehicle().v[2] < -0.05


def test_thrust_disturbance_acts_along_body_z():
    R = exp_so3(np.array((0.2, 0.1, 0.0)))
    b = flying(R=R)
    real = VehicleRealism(b, RealismParams(thrust_disturbance=-0.7))
    run(real, 500, M * G)
    expected = ((M * G - 0.7) / M * R[:, 2] - G * E3) * 0.5
    assert np.allclose(b.vehicle().v, expected, atol=1e-12)


def test_constant_wind_drags_the_vehicle_to_the_wind_speed():
    """Hovering under a drag c: v' = (c/M)(w - v), v(t) = w (1 - exp(-c t / M))."""
    w, c = np.array((3.0, -1.0, 0.0)), 0.5
    b = flying()
    real = VehicleRealism(b, RealismParams(wind=Wind(mean=tuple(w), drag={"uav1": c})))
    run(real, 2000, M * G)
    expected = w * (1 - math.exp(-c * 2.0 / M))
    assert np.allclose(b.vehicle().v, expected, rtol=1e-3, atol=1e-9)


def test_gust_shape_and_wind_on_the_load():
    wind = Wind(mean=(1.0, 0, 0), gust_amplitude=(0, 2.0, 0), gust_start=1.0, gust_duration=0.4, drag={"load": 0.1})
    assert np.allclose(wind.velocity(0.99), (1, 0, 0)) and np.allclose(wind.velocity(1.2), (1, 2, 0))
    assert np.allclose(wind.velocity(1.1), (1, 1, 0)) and np.allclose(wind.velocity(1.41), (1, 0, 0))
    b = swinging(lambda **kw: make_backend("model", "slung_load", **kw), 0.0)
    real = VehicleRealism(b, RealismParams(wind=wind))
    run(real, 10, (M + m_LOAD) * G)
    # the load, nearly at rest (7 mm/s after 10 ms), feels 0.1 * (1, 0, 0) N: the momentum
    # grows by that times t (the vehicle has no drag)
    assert np.allclose(b.momentum(), (0.1 * 0.01, 0, 0), rtol=1e-2, atol=1e-9)


def test_scheduled_pushes_change_momentum_once_at_their_time():
    b = swinging(lambda **kw: make_backend("model", "slung_load", **kw), 0.0)
    real = VehicleRealism(b, RealismParams(pushes=(ScheduledPush(0.0105, "load", (0.03, 0.0, 0.0)),
                                                   ScheduledPush(0.0055, "uav1", (0.0, 0.02, 0.0)))))
    run(real, 5, (M + m_LOAD) * G)
    assert np.allclose(b.momentum(), 0, atol=1e-15)
    run(real, 1, (M + m_LOAD) * G)
    assert np.allclose(b.momentum(), (0, 0.02, 0), atol=1e-12)
    run(real, 100, (M + m_LOAD) * G)
    assert np.allclose(b.momentum(), (0.03, 0.02, 0), atol=1e-12)


def test_bad_parameters_name_the_piece():
    b = flying()
    with pytest.raises(ValueError, match="push body 'load'"):
        VehicleRealism(b, RealismParams(pushes=(ScheduledPush(1.0, "load", (1, 0, 0)),)))
    with pytest.raises(ValueError, match="wind drag body 'load'"):
        VehicleRealism(b, RealismParams(wind=Wind(drag={"load": 0.1})))
    with pytest.raises(ValueError, match="motor_time_constant"):
        RealismParams(motor_time_constant=-0.1)
    with pytest.raises(ValueError, match="capacity_ah"):
        BatteryParams(capacity_ah=0.0)
    with pytest.raises(ValueError, match="gust_duration"):
        Wind(gust_duration=0.0)
    with pytest.raises(ValueError, match="thrust"):
        VehicleRealism(b, RealismParams()).step(DT, float("nan"), np.zeros(3))
