"""bag_replay as a console-script process publishing a bag written here with rosbags:
original timing, --rate, --topics, --clock (as fast as possible), received over real DDS."""
import time

import pytest
import rclpy
from geometry_msgs.msg import PointStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from support.ros_helpers import Proc
from tps_sim_bridge.bags import io

pytestmark = pytest.mark.ros
BASE = 1_700_000_000_000_000_000  # receive times in the bag (ns): an arbitrary epoch
# /a at these offsets (s), /b in between; the gaps are large against scheduling jitter
A_AT = [0.0, 0.25, 0.75, 0.85, 1.35]
B_AT = [0.1, 0.5, 1.0]


def write_bag(path, clock_topic=False, scale=1.0):
    ts = io.typestore()
    T = ts.types
    with io.BagWriter(path) as w:
        w.add_topic('/a', 'std_msgs/msg/String', [io.qos(True, depth=10)])
        w.add_topic('/b', 'geometry_msgs/msg/PointStamped', [io.qos(True, depth=10)])
        if clock_topic:
            w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [io.qos(True, depth=10)])
        recs = ([(scale * a, 'a', k) for k, a in enumerate(A_AT)]
                + [(scale * b, 'b', k) for k, b in enumerate(B_AT)])
        for at, which, k in sorted(recs):
            log = BASE + int(round(at * 1e9))
            if which == 'a':
                w.write_msg('/a', log, T['std_msgs/msg/String'](f'a{k}'))
            else:
                hdr = T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](42, k), 'world')
                w.write_msg('/b', log, T['geometry_msgs/msg/PointStamped'](
                    hdr, T['geometry_msgs/msg/Point'](float(k), 0.0, 0.0)))
            if clock_topic:
                w.write_msg('/clock', log, T['rosgraph_msgs/msg/Clock'](
                    T['builtin_interfaces/msg/Time'](1, 1)))   # must not be replayed with --clock


class Listener:
    def __init__(self, domain_id):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node('bag_replay_listener', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.got = {'/a': [], '/b': [], '/clock': []}
        for topic, cls in (('/a', String), ('/b', PointStamped), ('/clock', Clock)):
            self.node.create_subscription(
                cls, topic, lambda m, t=topic: self.got[t].append((time.monotonic(), m)), qos)

    def spin_while(self, proc, timeout=60):
        end = time.monotonic() + timeout
        while proc.popen.poll() is None and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.001)
        for _ in range(200):  # the last messages after the exit
            self.ex.spin_once(timeout_sec=0.005)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def replay(tmp_path, ros_env, console_script, *args, clock_topic=False, scale=1.0):
    bag = tmp_path / 'bag'
    write_bag(bag, clock_topic, scale)
    lis = Listener(int(ros_env['ROS_DOMAIN_ID']))
    try:
        proc = Proc([console_script('bag_replay'), bag, '--wait-for-subscribers', '15', *args],
                    env=ros_env)
        lis.spin_while(proc)
        res = proc.wait(10)
    finally:
        lis.close()
    assert res.returncode == 0, res.stdout + res.stderr
    return lis.got, res


def intervals(events):
    return [b[0] - a[0] for a, b in zip(events, events[1:])]


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_original_timing_and_rate(tmp_path, ros_env, console_script, rate):
    got, res = replay(tmp_path, ros_env, console_script, '--rate', str(rate))
    assert [m.data for _, m in got['/a']] == [f'a{k}' for k in range(len(A_AT))]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec, m.point.x) for _, m in got['/b']] == [
        (42, k, float(k)) for k in range(len(B_AT))]            # unchanged, header stamps as recorded
    merged = sorted(got['/a'] + got['/b'], key=lambda e: e[0])
    want = [d / rate for d in intervals([(t, None) for t in sorted(A_AT + B_AT)])]
    measured = intervals(merged)
    assert len(measured) == len(want)
    for m, w in zip(measured, want):
        assert abs(m - w) < 0.04, (measured, want)              # scheduling jitter on 2 busy cores
    assert got['/clock'] == []
    assert 'bag_replay summary: published=8 clock=0' in res.stdout


def test_topics_filter(tmp_path, ros_env, console_script):
    got, res = replay(tmp_path, ros_env, console_script, '--topics', '/b')
    assert got['/a'] == [] and len(got['/b']) == len(B_AT)
    assert 'published=3' in res.stdout


def test_clock_as_fast_as_possible(tmp_path, ros_env, console_script):
    # the bag's times stretched 10x (13.5 s): real-time pacing would be obvious
    got, res = replay(tmp_path, ros_env, console_script, '--clock', clock_topic=True, scale=10.0)
    want = sorted(BASE + int(round(10.0 * x * 1e9)) for x in A_AT + B_AT)
    clocks = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in got['/clock']]
    assert clocks == want          # the recorded receive times, not the recorded /clock (1.000000001 s)
    assert len(got['/a']) == len(A_AT) and len(got['/b']) == len(B_AT)
    wall = float(res.stdout.split('wall_s=')[1].split()[0])
    assert wall < 2.0              # 13.5 s of bag, not paced


def test_bad_arguments(tmp_path, ros_env, console_script):
    bag = tmp_path / 'bag'
    write_bag(bag)
    r = Proc([console_script('bag_replay'), bag, '--topics', '/nope'], env=ros_env).wait(30)
    assert r.returncode == 2 and "no topic ['/nope'] in the bag" in r.stderr
    r = Proc([console_script('bag_replay'), tmp_path / 'missing'], env=ros_env).wait(30)
    assert r.returncode == 2 and 'not a rosbag2 directory' in r.stderr
    r = Proc([console_script('bag_replay'), bag, '--rate', '-1'], env=ros_env).wait(30)
    assert r.returncode == 2 and '--rate -1.0 must be >= 0' in r.stderr
