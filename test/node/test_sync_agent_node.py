"""``sync_agent`` over real DDS, in process: it publishes its own sync message from its
odometry, forms the relative attitudes from its neighbours' messages, and sends the law's body
rates as a thrust+rates setpoint stamped with its odometry; a message from an agent outside
its graph row or with a non-unit quaternion changes nothing; a bad parameter is named."""
import numpy as np
import pytest
import rclpy

from support.spin import spin_until
from tps_control.geometry import exp_so3, rot_to_quat
from tps_shell.params import ConfigError
from tps_sync import s2_rates
from tps_sync.kinematic import constant_weight

E3 = np.array((0.0, 0.0, 1.0))


def _build(ros_env, *params):
    from tps_sync.node import make_node_class
    Node, _ = make_node_class()
    ctx = rclpy.Context()
    args = ['--ros-args', '-r', '__ns:=/a1', '-p', 'agent:=a1', '-p', 'neighbours:=[a2, a3]',
            '-p', 'thrust_n:=14.0', '-p', 'rate_max:=5.0', '-p', 'dwell_s:=0.0'] + \
        [a for p in params for a in ('-p', p)]
    rclpy.init(args=args, context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    try:
        return Node(context=ctx), ctx
    except ConfigError:
        rclpy.shutdown(context=ctx)
        raise


def test_rates_from_relative_attitudes_over_dds(ros_env):
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor

    from tps_shell import qos
    node, ctx = _build(ros_env)
    probe = rclpy.create_node('sync_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    got, mine = [], []
    probe.create_subscription(TwistStamped, '/a1/setpoint/thrust_rates', got.append, qos.sensor(5))
    probe.create_subscription(PoseStamped, '/a1/sync/attitude', mine.append, qos.sensor(5))
    odom = probe.create_publisher(Odometry, '/a1/odom', qos.sensor(5))
    pubs = {j: probe.create_publisher(PoseStamped, f'/{j}/sync/attitude', qos.sensor(5)) for j in ('a2', 'a3', 'a9')}
    R1, R2, R3 = exp_so3(np.array((0.3, 0.0, 0.1))), exp_so3(np.array((0.0, -0.4, 0.0))), np.eye(3)

    def now():      # the node clock (wall time here): the agent ages samples against it
        return node.get_clock().now().to_msg()

    def pose(R, q=None):
        m = PoseStamped()
        m.header.frame_id = 'world'
        m.header.stamp = now()
        x, y, z, w = rot_to_quat(R) if q is None else q
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = x, y, z, w
        d = R @ E3
        m.pose.position.x, m.pose.position.y, m.pose.position.z = d
        return m

    def own():
        m = Odometry()
        m.header.frame_id, m.child_frame_id = 'world', 'a1/base_link'
        m.header.stamp = now()
        x, y, z, w = rot_to_quat(R1)
        m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z = x, y, z
        m.pose.pose.orientation.w = w
        odom.publish(m)

    try:
        assert spin_until(ex, lambda: all(p.get_subscription_count() > 0 for p in pubs.values() if p is not pubs['a9'])
                          and odom.get_subscription_count() > 0, 10.0)
        # a stranger and a broken quaternion first: neither may move the command
        pubs['a9'].publish(pose(exp_so3(np.array((1.0, 0.0, 0.0)))))
        pubs['a2'].publish(pose(R2, q=(0.0, 0.0, 0.0, 0.7)))
        pubs['a2'].publish(pose(R2))
        pubs['a3'].publish(pose(R3))
        spin_until(ex, lambda: node.agent.diag.dropped['invalid'] == 1, 2.0)
        spin_until(ex, lambda: False, 0.1)
        own()
        assert spin_until(ex, lambda: bool(got) and bool(mine), 5.0)
        w1 = constant_weight(1.0)
        expected = s2_rates(E3, [R1.T @ R2 @ E3, R1.T @ R3 @ E3], [w1, w1])
        sp = got[-1]
        assert np.allclose((sp.twist.angular.x, sp.twist.angular.y, sp.twist.angular.z), expected, atol=1e-9)
        assert sp.twist.linear.z == 14.0 and sp.header.frame_id == 'a1/base_link'
        p = mine[-1].pose.position
        assert np.allclose((p.x, p.y, p.z), R1 @ E3, atol=1e-12)
        d = node.agent.diag
        # a9 is not in its row of the graph: not even subscribed (the core would drop it too)
        assert d.dropped['unknown'] == 0 and d.dropped['invalid'] == 1 and set(d.neighbours) == {'a2', 'a3'}
    finally:
        ex.shutdown()
        probe.destroy_node()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_bad_parameters_are_named(ros_env):
    with pytest.raises(ConfigError, match='n_bar'):
        _build(ros_env, 'n_bar:=[0.0, 0.0, 2.0]')
    with pytest.raises(ConfigError, match='law'):
        _build(ros_env, 'law:=torque_so3')
    with pytest.raises(ConfigError, match='n_bar'):     # (3.4.40): not a principal axis of inertia
        _build(ros_env, 'law:=torque_s2_constrained', 'n_bar:=[0.6, 0.0, 0.8]', 'inertia:=[1.0, 2.0, 3.0]')
    with pytest.raises(ConfigError, match='neighbours'):
        _build(ros_env, 'neighbours:=[a1]')
    with pytest.raises(ConfigError, match='edge_gains'):
        _build(ros_env, 'edge_gains:=[1.0]')
    with pytest.raises(ConfigError, match='edge_weights'):
        _build(ros_env, 'edge_weights:=[constant, cubic]')
    with pytest.raises(ConfigError, match='schedule_neighbours'):
        _build(ros_env, 'schedule_times:=[0.0, 1.0]', 'schedule_neighbours:=[a2]')
    with pytest.raises(ConfigError, match='schedule_neighbours'):
        _build(ros_env, 'schedule_times:=[0.0]', 'schedule_neighbours:=[a7]')


def test_edge_gains_schedule_and_command_rate_over_dds(ros_env):
    """Per-edge gains, a schedule that allows a2 only and command_rate_hz = 10: from 50 Hz
    odometry every fifth sample gets a command (its stamp), and it is a2's edge alone at gain 2."""
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor

    from support.spin import spin_for
    from tps_shell import qos
    node, ctx = _build(ros_env, 'edge_gains:=[2.0, 3.0]', 'schedule_times:=[0.0]', "schedule_neighbours:=['a2']",
                       'command_rate_hz:=10.0', 'timeout_s:=5.0')
    probe = rclpy.create_node('sync_probe2', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    got = []
    probe.create_subscription(TwistStamped, '/a1/setpoint/thrust_rates', got.append, qos.sensor(50))
    odom = probe.create_publisher(Odometry, '/a1/odom', qos.sensor(5))
    pubs = {j: probe.create_publisher(PoseStamped, f'/{j}/sync/attitude', qos.sensor(5)) for j in ('a2', 'a3')}
    R1, R2, R3 = exp_so3(np.array((0.2, 0.1, 0.0))), exp_so3(np.array((0.0, -0.4, 0.0))), exp_so3(np.array((0.5, 0, 0)))
    base = node.get_clock().now().nanoseconds

    def stamp(m, ns):
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)

    try:
        assert spin_until(ex, lambda: all(p.get_subscription_count() > 0 for p in pubs.values())
                          and odom.get_subscription_count() > 0
                          and node.setpoint_pub.get_subscription_count() > 0, 10.0)
        for j, R in (('a2', R2), ('a3', R3)):
            m = PoseStamped()
            stamp(m, node.get_clock().now().nanoseconds)
            x, y, z, w = rot_to_quat(R)
            m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = x, y, z, w
            m.pose.position.x, m.pose.position.y, m.pose.position.z = R @ E3
            pubs[j].publish(m)
        assert spin_until(ex, lambda: len(node.agent._samples) == 2, 5.0)
        for k in range(20):
            m = Odometry()
            stamp(m, base + k * 20_000_000)
            x, y, z, w = rot_to_quat(R1)
            m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z = x, y, z
            m.pose.pose.orientation.w = w
            odom.publish(m)
            spin_for(ex, 0.01)
        spin_until(ex, lambda: len(got) >= 4, 2.0)
        ks = [((s.header.stamp.sec * 10**9 + s.header.stamp.nanosec) - base) / 20_000_000 for s in got]
        assert len(ks) >= 2 and all(abs(k - round(k)) < 1e-6 and round(k) % 5 == 0 for k in ks), ks
        expected = s2_rates(E3, [R1.T @ R2 @ E3], [constant_weight(2.0)])
        sp = got[-1].twist.angular
        assert np.allclose((sp.x, sp.y, sp.z), expected, atol=1e-9) and np.linalg.norm(expected) > 0.1
        assert node.agent.diag.neighbours == ('a2',)
    finally:
        ex.shutdown()
        probe.destroy_node()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
