"""Rotor-drag identification (tps_sim_bridge.bags.drag_fit): a flight on a plant with known
drag, through the mocap velocity filter, into a bag; the fit must find the plant's D."""
import math

import numpy as np
import pytest

from tps_control import BoundedDoubleIntegrator, QuadrotorController, QuadrotorParams, TPSController
from tps_control.geometry import rot_to_quat
from tps_control.trajectories import Trajectory
from tps_sim_bridge.bags import io
from tps_sim_bridge.bags.drag_fit import fit_bag, fit_rotor_drag, main
from tps_sim_bridge.plant import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.sil.closed_loop import MocapMeasurement

D = (0.30, 0.22, 0.12)


class Wander(Trajectory):
    """x = cos(w t), y = sin(2 w t)/2, z = 1 + 0.3 sin(1.3 w t): every body axis excited."""

    def _position(self, t):
        out = np.zeros((5, 3))
        for axis, (amp, f, ph, c) in enumerate(((1.0, 1.0, math.pi / 2, 0.0), (0.5, 2.0, 0.0, 0.0),
                                                (0.3, 1.3, 0.0, 1.0))):
            w = f * 2 * math.pi / 6.0
            for k in range(5):
                out[k, axis] = amp * w**k * math.sin(w * t + ph + k * math.pi / 2)
            out[0, axis] += c
        return out


@pytest.fixture(scope="module")
def flight():
    """20 s on a drag plant, 200 Hz mocap (0.5 mm noise, the ingest's velocity filter)."""
    traj = Wander()
    tps = TPSController(BoundedDoubleIntegrator.with_linear_gains(6.5, 4.0), k_theta=6.0)
    ctrl = QuadrotorController(QuadrotorParams(), traj, tps=tps, level="rate")
    plant = QuadrotorPlant(QuadrotorPlantParams(inner_loop="rate", rotor_drag=D),
                           QuadrotorState(p=traj.sample(0.0).pos.copy()))
    mocap = MocapMeasurement(1)
    rows = []
    for k in range(4000):
        s = plant.state
        (p_m, v_m), = mocap.measure(plant.t, (s.p, s.v))
        cmd = ctrl.update(plant.t, s.p, s.v, s.R, s.omega)
        rows.append((plant.t, p_m, v_m, s.R.copy(), cmd.thrust, cmd.body_rates))
        plant.advance(0.005, cmd.thrust, cmd.body_rates)
    return rows[200:]                     # after the velocity filter's start


def test_the_fit_finds_the_plants_drag_from_filtered_mocap(flight):
    t = np.array([r[0] for r in flight])
    v = np.array([r[2] for r in flight])
    R = np.array([r[3] for r in flight])
    T = np.array([r[4] for r in flight])
    f = fit_rotor_drag(t, v, R, T, mass=QuadrotorPlantParams().mass)
    print(f"fit d = {np.round(f.d, 4)} (true {D}), residual {np.round(f.residual_rms, 4)}")
    assert np.allclose(f.d, D, rtol=0.05)
    no_thrust = fit_rotor_drag(t, v, R)
    assert np.allclose(no_thrust.d[:2], D[:2], rtol=0.05) and math.isnan(no_thrust.d[2])
    with pytest.raises(ValueError, match="mass"):
        fit_rotor_drag(t, v, R, T)


def test_the_same_fit_from_a_bag_and_the_command_line(flight, tmp_path, capsys):
    T = io.typestore().types
    Header, Time = T['std_msgs/msg/Header'], T['builtin_interfaces/msg/Time']
    V3, Q = T['geometry_msgs/msg/Vector3'], T['geometry_msgs/msg/Quaternion']
    P = T['geometry_msgs/msg/Point']
    cov = np.zeros(36)
    path = tmp_path / "flight"
    with io.BagWriter(path) as w:
        w.add_topic('/uav1/odom', 'nav_msgs/msg/Odometry')
        w.add_topic('/uav1/setpoint/thrust_rates', 'geometry_msgs/msg/TwistStamped')
        for t, p, v, R, thrust, rates in flight:
            ns = int(round((100.0 + t) * 1e9))
            st = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            q = rot_to_quat(R)                           # (x, y, z, w)
            vb = R.T @ v                                  # Odometry twist: the child (body) frame
            pose = T['geometry_msgs/msg/PoseWithCovariance'](
                T['geometry_msgs/msg/Pose'](P(*p), Q(*q)), cov)
            tw = T['geometry_msgs/msg/TwistWithCovariance'](
                T['geometry_msgs/msg/Twist'](V3(*vb), V3(0.0, 0.0, 0.0)), cov)
            w.write_msg('/uav1/odom', ns, T['nav_msgs/msg/Odometry'](Header(st, 'world'), 'uav1/base_link', pose, tw))
            sp = T['geometry_msgs/msg/Twist'](V3(0.0, 0.0, thrust), V3(*rates))
            w.write_msg('/uav1/setpoint/thrust_rates', ns + 2_000_000,
                        T['geometry_msgs/msg/TwistStamped'](Header(st, 'uav1/base_link'), sp))
    f = fit_bag(path, "/uav1", mass=QuadrotorPlantParams().mass)
    assert np.allclose(f.d, D, rtol=0.05)
    assert main([str(path), "--mass", "1.442"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("rotor_drag: [0.") and "samples" in out
    assert main([str(path), "--ns", "/uav9"]) == 2
