"""bag_record as a console-script process: N messages published from the test over real DDS,
SIGINT / SIGTERM, then the bag read back (all N, stamps, receive times, metadata, counts)."""
import json
import signal
import time

import pytest
import rclpy
import yaml
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from support.spin import poll_until
from support.ros_helpers import Proc
from tps_sim_bridge.bags import io

pytestmark = pytest.mark.ros


def wait_for(pred, timeout, node_ctx=None):
    return poll_until(pred, timeout)


@pytest.mark.parametrize('storage,sig', [('mcap', signal.SIGINT), ('sqlite3', signal.SIGTERM)])
def test_records_every_message_and_closes_on_signal(tmp_path, ros_env, console_script, storage, sig):
    bag = tmp_path / 'rec'
    rec = Proc([console_script('bag_record'), '-o', bag, '--storage', storage,
                '/uav1/point', '/uav1/status:std_msgs/msg/String', '/never/published'], env=ros_env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('bag_record_test_pub', context=ctx)
    try:
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = node.create_publisher(PointStamped, '/uav1/point', best_effort)
        spub = node.create_publisher(String, '/uav1/status', latched)
        spub.publish(String(data='before the recorder subscribed'))  # latched: still recorded
        assert wait_for(lambda: pub.get_subscription_count() > 0
                        and spub.get_subscription_count() > 0, 15.0), rec.output_so_far()
        assert rec.wait_for_text('recording /uav1/status (std_msgs/msg/String, reliable, '
                                 'transient_local)', 5.0), rec.output_so_far()
        n = 200
        t_first = time.time_ns()
        for k in range(n):
            m = PointStamped()
            m.header.stamp.sec, m.header.stamp.nanosec = 7, 1_000_000 * k + 3
            m.header.frame_id = 'world'
            m.point.x = float(k)
            pub.publish(m)
            time.sleep(0.002)       # 500 Hz: a mocap-like stream
        t_last = time.time_ns()
        spub.publish(String(data='last'))
        time.sleep(1.0)
        res = rec.stop(sig, timeout=20)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        rec.kill()
    # the listed topic nobody published is reported (exit 1) and not in the bag
    assert res.returncode == 1, res.stdout + res.stderr
    assert 'bag_record summary: /uav1/point received=200 written=200 lost=0' in res.stdout
    assert 'bag_record summary: /never/published received=0 written=0 lost=0' in res.stdout
    assert 'NEVER PUBLISHED' in res.stdout
    assert io.topics(bag) == {'/uav1/point': ('geometry_msgs/msg/PointStamped', n),
                              '/uav1/status': ('std_msgs/msg/String', 2)}
    recs = list(io.read(bag, only=['/uav1/point']))
    msgs = [r.decode() for r in recs]
    assert [m.point.x for m in msgs] == [float(k) for k in range(n)]            # all, in order
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for m in msgs] == [
        (7, 1_000_000 * k + 3) for k in range(n)]                               # stamps as sent
    logs = [r.log_ns for r in recs]
    assert logs == sorted(logs)
    assert t_first <= logs[0] and logs[-1] <= t_last + 1_000_000_000  # receive time, system clock
    assert [r.decode().data for r in io.read(bag, only=['/uav1/status'])] == [
        'before the recorder subscribed', 'last']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['message_count'] == n + 2
    assert info['storage_identifier'] == storage
    assert info['relative_file_paths'] == ['rec.mcap' if storage == 'mcap' else 'rec.db3']
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'][0]
           for t in info['topics_with_message_count']}
    assert (qos['/uav1/point']['reliability'], qos['/uav1/status']['durability']) == (
        'best_effort', 'transient_local')
    counts = json.loads(info['custom_data']['tps_lab.counts'])
    assert counts['/uav1/point'] == {'received': n, 'written': n, 'write_failed': 0,
                                     'dds_lost': 0, 'subscribed': True}
    assert counts['/never/published']['subscribed'] is False


def test_bad_arguments_exit_2(tmp_path, ros_env, console_script):
    existing = tmp_path / 'exists'
    existing.mkdir()
    r = Proc([console_script('bag_record'), '-o', existing, '/a'], env=ros_env).wait(30)
    assert r.returncode == 2 and 'exists already' in r.stderr
    r = Proc([console_script('bag_record'), '-o', tmp_path / 'n', '--storage', 'rosbag1', '/a'],
             env=ros_env).wait(30)
    assert r.returncode == 2 and "--storage: invalid choice: 'rosbag1'" in r.stderr
