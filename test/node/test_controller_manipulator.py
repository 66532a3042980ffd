"""tps_controller with system manipulator (thesis 2.6) over real DDS (in-process): vehicle and
end-mass odometry in; setpoint/thrust_rates (thrust + body rates) and the manipulator's torque on
joint_torque (world) out, equal to ManipulatorController's output for the same states and time,
with the Fig 2.19 swing while TRACKING and the hold direction before; a new end mass on
load_mass switches the law's m; the force level is refused by name."""
from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from scipy.spatial.transform import Rotation
from std_msgs.msg import Float64

from support.controller_ros import BEST_EFFORT, REPO, Harness, from_time, load_system_harness, odom_msg, world_state, yaml_params
from tps_control import BoundedDoubleIntegrator, TPSController, trajectories
from tps_control.app.config import ConfigError
from tps_control.manipulator import ManipulatorController, ManipulatorParams, NoTranslation
from tps_control.node import make_node_class
from tps_shell import qos

pytestmark = pytest.mark.ros
YAML = REPO / 'config' / 'controller_manipulator.yaml'
ControllerNode, _ = make_node_class()
T0, DT = 100.0, 0.005


def core(P, m=None) -> ManipulatorController:
    """The law of the YAML, built here from its numbers (no estimator: stateless)."""
    tps = TPSController(di=BoundedDoubleIntegrator.scaled_to(P['di_u_inf'], k=P['di_k']),
                        v_theta=P['v_theta'], k_theta=P['k_theta'], v_omega=P['v_omega'], k_omega=P['k_omega'])
    x2 = TPSController(NoTranslation(), v_theta=P['orientation_v_theta'], k_theta=P['orientation_k_theta'],
                       v_omega=P['orientation_v_omega'], k_omega=P['orientation_k_omega'])
    traj = trajectories.Circle(center=P['trajectory.center'], radius=P['trajectory.radius'],
                               period=P['trajectory.period'])
    swing = trajectories.SwingDirection(P['orientation.amplitude'], P['orientation.period'])
    return ManipulatorController(ManipulatorParams(P['mass'], m or P['load_mass'], P['manipulator_length']), traj,
                                 orientation_trajectory=swing, com_tps=tps, orientation_tps=x2, estimator=None,
                                 length_tolerance=P['length_tolerance_m'], k_yaw=P['k_yaw'])


def states(k, L=0.35, center=(1.0, 0.0, 1.0)):
    """(vehicle odom args, end-mass odom args), the bar at its length |P - p| = L."""
    s = 0.01 * k
    veh_p = np.array((center[0] + 0.05 * math.sin(s), center[1] + 0.1 * s, center[2]))
    n = np.array((0.1 * math.cos(s), 0.3 + 0.05 * s, 0.0))
    n[2] = math.sqrt(1.0 - n[0] ** 2 - n[1] ** 2)
    q = Rotation.from_euler('ZYX', (0.2, 0.05, -0.1)).as_quat()
    veh = (veh_p, q, np.array((0.2, 0.1, 0.0)), np.array((0.0, 0.1, 0.05)))
    end = (veh_p - L * n, (0.0, 0.0, 0.0, 1.0), np.array((0.15, 0.12, 0.01)), np.zeros(3))
    return veh, end


@pytest.fixture
def make(ros_env):
    made = []

    def joint(h):
        h.mass_pub = h.node.create_publisher(Float64, '/uav1/load_mass', qos.reliable(10))
        h.joints = []
        h.joint_sub = h.node.create_subscription(WrenchStamped, '/uav1/joint_torque', h.joints.append, BEST_EFFORT)
        return h.mass_pub, h.joint_sub

    def _make(params=()):
        h = load_system_harness(int(ros_env['ROS_DOMAIN_ID']), YAML, 'thrust_rates', params, ControllerNode,
                                extra=joint, clock=T0 - DT)
        made.append(h)
        return h

    yield _make
    for h in made:
        h.close()


def step(h, k, sent):
    t = T0 + DT * k
    veh, end = states(k)
    sent[int(round(t * 1e9))] = (veh, end)
    h.load_pub.publish(odom_msg(t, *end, child='load/base_link'))
    h.step(t, veh)


def check(h, sent, c, after_ns, hold_direction=None):
    """Every setpoint after after_ns against the core (thrust, body rates) and its joint torque."""
    labels, rows = h.state_rows()
    col = {n: i for i, n in enumerate(labels)}
    joints = {int(round(from_time(j.header.stamp) * 1e9)): j for j in h.joints}
    checked = 0
    for sp in h.setpoints:
        key = int(round(from_time(sp.header.stamp) * 1e9))
        if key <= after_ns:
            continue
        veh, end = sent[key]
        P, V, R, _ = world_state(*veh)
        p, v, _, _ = world_state(*end)
        got = np.array((sp.twist.linear.z, sp.twist.angular.x, sp.twist.angular.y, sp.twist.angular.z))
        jt = joints[key]
        assert jt.header.frame_id == 'world' and sp.header.frame_id == 'uav1/base_link'
        got_tau = np.array((jt.wrench.torque.x, jt.wrench.torque.y, jt.wrench.torque.z))
        errs = []
        for row in rows[np.round(rows[:, col['stamp']] * 1e9).astype(np.int64) == key]:
            if hold_direction is not None:
                c.orientation = trajectories.FixedDirection(hold_direction)
            cmd = c.update(row[col['t']], P, V, p, v, R)
            errs.append(max(np.max(np.abs(got - (cmd.thrust, *cmd.body_rates))),
                            np.max(np.abs(got_tau - cmd.joint_torque))))
            if errs[-1] <= 1e-9:
                assert abs(row[col['n_err']] - np.linalg.norm(cmd.orientation_error)) <= 1e-9
                assert np.allclose([row[col[f'joint_{a}']] for a in 'xyz'], cmd.joint_torque, atol=1e-12)
        assert min(errs) <= 1e-9, errs
        checked += 1
    return checked


def test_manipulator_thrust_rates_and_joint_torque_match_the_core(make):
    h = make(['use_estimator:=false'])
    sent = {}
    step(h, 0, sent)
    assert h.spin_until(lambda: h.last_status().startswith('HOLD output=on')), h.statuses
    assert 'holding (1.00, 0.00, 1.00)' in h.last_status()      # the VEHICLE position is held
    h.spin(0.1)
    # HOLD: the hold direction (hanging), the hover at the anchor
    P = yaml_params(YAML)
    hold = core(P)
    hold.trajectory = trajectories.Hover(position=states(0)[0][0], yaw=float(Rotation.from_quat(states(0)[0][1]).as_euler('ZYX')[0]))
    assert check(h, sent, hold, 0, hold_direction=P["hold_direction"]) >= 1
    assert h.call('start').success
    t0 = h.now
    for k in range(1, 30):
        step(h, k, sent)
    h.spin(0.1)
    assert check(h, sent, core(P), int(round(t0 * 1e9))) >= 20


def test_an_end_mass_on_load_mass_switches_the_law(make):
    h = make(['use_estimator:=false'])
    sent = {}
    step(h, 0, sent)
    assert h.call('start').success
    h.mass_pub.publish(Float64(data=0.5))                       # a grasp
    h.spin(0.2)
    t0 = h.now
    for k in range(1, 20):
        step(h, k, sent)
    h.spin(0.1)
    labels, rows = h.state_rows()
    assert rows[-1, labels.index('load_mass')] == 0.5
    assert check(h, sent, core(yaml_params(YAML), m=0.5), int(round(t0 * 1e9))) >= 10
    h.mass_pub.publish(Float64(data=-1.0))                      # refused, named in the log
    h.spin(0.2)
    step(h, 21, sent)
    h.spin(0.1)
    labels, rows = h.state_rows()
    assert rows[-1, labels.index('load_mass')] == 0.5


def test_manipulator_rejects_the_force_level_and_a_zero_direction(ros_env):
    for params, match in ((['output_level:=force'], "'output_level'.*supports \\['thrust_rates'\\]"),
                          (['orientation.type:=fixed', 'orientation.direction:=[0.0, 0.0, 0.0]'],
                           "'orientation.direction'.*non-zero")):
        args = ['--params-file', str(YAML)]
        for p in params:
            args += ['-p', p]
        h = Harness(int(ros_env['ROS_DOMAIN_ID']), 'thrust_rates', args)
        try:
            with pytest.raises(ConfigError, match=match):
                ControllerNode(context=h.context)
        finally:
            h.close()
