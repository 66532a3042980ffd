"""sil_plant with system manipulator (thesis 2.6), both engines, over real DDS in process: the
mocap bodies are the vehicle and its end mass (hanging L below on the ground: the gear is
taller than the bar); a WrenchStamped on /uav1/joint_torque turns the bar (world torque), a
Float64 on /uav1/load_mass changes the end mass; bad inputs are dropped and logged, bad
parameters named."""
import math

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64

from support.spin import spin_until
from tps_shell import qos
from tps_shell.params import ConfigError
from tps_sim_bridge.nodes.sil_plant import make_node_class

pytestmark = pytest.mark.ros


def build(ros_env, *params):
    SilPlantNode, _ = make_node_class()
    ctx = rclpy.Context()
    args = ['--ros-args', '-p', 'mavlink.tcp_port:=0'] + [a for p in params for a in ('-p', p)]
    rclpy.init(args=args, context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    try:
        node = SilPlantNode(context=ctx)
    except ConfigError:
        rclpy.shutdown(context=ctx)
        raise
    return node, ctx


@pytest.mark.parametrize('engine', ['model', 'mujoco'])
def test_joint_torque_and_end_mass_inputs(ros_env, engine):
    node, ctx = build(ros_env, f'backend:={engine}', 'system:=manipulator', 'manipulator.length:=0.35',
                      'manipulator.load_mass:=0.35', 'vehicle.initial_position:=[0.0, 0.0, 30.0]')
    helper = rclpy.create_node('manipulator_test_helper', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(helper)
    try:
        plant = node.plant
        v = plant.vehicles[0]
        assert plant.mocap.bodies == ['uav1', 'load'] and v.manipulator == 'load'
        poses = plant.world.body_poses()
        assert np.allclose(poses['load'][0], (0.0, 0.0, 30.0 - 0.35), atol=1e-9)   # hanging
        tau_pub = helper.create_publisher(WrenchStamped, '/uav1/joint_torque', qos.sensor(5))
        mass_pub = helper.create_publisher(Float64, '/uav1/load_mass', qos.reliable(10))
        assert spin_until(ex, lambda: tau_pub.get_subscription_count() > 0 and mass_pub.get_subscription_count() > 0, 10.0)

        def torque(tau, stamp):
            m = WrenchStamped()
            m.header.stamp = _time(stamp)
            m.header.frame_id = 'world'
            m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = tau
            return m
        n0 = _direction(plant)
        for _ in range(50):                                  # keep it fresh while it falls
            tau_pub.publish(torque((0.0, 0.4, 0.0), plant.t))
            spin_until(ex, lambda: False, 0.002)
            for _ in range(24):
                plant.step()
        assert v.joint_counts['torques'] > 10
        n1 = _direction(plant)
        assert math.degrees(math.acos(float(n0 @ n1))) > 5.0 and n1[0] < -0.05   # S(n) tau/L pushes the end +x
        tau_pub.publish(torque((float('nan'), 0.0, 0.0), plant.t))           # dropped, logged
        mass_pub.publish(Float64(data=0.5))
        assert spin_until(ex, lambda: v.joint_counts['mass_changes'] == 1, 5.0)
        member = plant.world.members[0]         # MujocoWorld, or the model backend in its _Single
        assert (member.masses['load'] if engine == 'mujoco' else member.backend.m) == 0.5
    finally:
        v.link.close()
        ex.shutdown()
        helper.destroy_node()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _time(t):
    from builtin_interfaces.msg import Time
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _direction(plant):
    poses = plant.world.body_poses()
    d = poses['uav1'][0] - poses['load'][0]
    return d / np.linalg.norm(d)


def test_bad_manipulator_parameters_are_named(ros_env):
    with pytest.raises(ConfigError, match='manipulator.initial_direction'):
        build(ros_env, 'system:=manipulator', 'manipulator.initial_direction:=[0.0, 0.0, 0.0]')
    with pytest.raises(ConfigError, match='joint_torque_topic_format'):
        build(ros_env, 'system:=manipulator', 'joint_torque_topic_format:=/joint_torque')
    with pytest.raises(ConfigError, match='manipulator.reaction'):
        build(ros_env, 'system:=manipulator', 'manipulator.reaction:=sometimes')
