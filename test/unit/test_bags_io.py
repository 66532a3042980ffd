"""Bags written with rosbags and with rclpy-serialized messages read back both ways.

rclpy leaves CDR padding bytes uninitialised, so the comparison is on the decoded
messages (every field), not on the bytes. Both storages (MCAP, SQLite3) and the
metadata.yaml that `ros2 bag` on a full Jazzy install reads are checked.
"""
import json
import math
import sys
from pathlib import Path

import pytest
import yaml
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from tps_sim_bridge.bags import io

ODOM = 'nav_msgs/msg/Odometry'
ARRAY = 'std_msgs/msg/Float64MultiArray'
STRING = 'std_msgs/msg/String'


def rclpy_odom(k):
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = 100 + k, 1000 * k + 7
    m.header.frame_id, m.child_frame_id = 'world', 'uav1/base_link'
    p = m.pose.pose.position
    p.x, p.y, p.z = 0.1 * k, -0.2 * k, 1.0 + 1e-9 * k
    q = m.pose.pose.orientation
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(0.01 * k), math.cos(0.01 * k)
    m.twist.twist.linear.x, m.twist.twist.angular.z = 0.5 * k, -0.25
    m.pose.covariance = [float(i + k) for i in range(36)]
    return m


def rosbags_odom(k):
    ts = io.typestore()
    T = ts.types
    H, Time = T['std_msgs/msg/Header'], T['builtin_interfaces/msg/Time']
    P, Q, V3 = T['geometry_msgs/msg/Point'], T['geometry_msgs/msg/Quaternion'], T['geometry_msgs/msg/Vector3']
    import numpy as np
    pose = T['geometry_msgs/msg/PoseWithCovariance'](
        T['geometry_msgs/msg/Pose'](P(0.1 * k, -0.2 * k, 1.0 + 1e-9 * k),
                                    Q(0.0, 0.0, math.sin(0.01 * k), math.cos(0.01 * k))),
        np.array([float(i + k) for i in range(36)]))
    twist = T['geometry_msgs/msg/TwistWithCovariance'](
        T['geometry_msgs/msg/Twist'](V3(0.5 * k, 0.0, 0.0), V3(0.0, 0.0, -0.25)), np.zeros(36))
    return T[ODOM](H(Time(100 + k, 1000 * k + 7), 'world'), 'uav1/base_link', pose, twist)


def rclpy_array(k):
    return Float64MultiArray(layout=_layout(), data=[k * 0.5, -1.0, 1e300, 3.0])


def _layout():
    from std_msgs.msg import MultiArrayLayout
    return MultiArrayLayout(dim=[MultiArrayDimension(label='t,stamp,e_x,e_y', size=4, stride=4)],
                            data_offset=0)


def odom_fields(m):
    """Every field as plain floats/strings (works on rclpy and rosbags objects)."""
    p, q = m.pose.pose.position, m.pose.pose.orientation
    tl, ta = m.twist.twist.linear, m.twist.twist.angular
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.child_frame_id,
            p.x, p.y, p.z, q.x, q.y, q.z, q.w, tl.x, tl.y, tl.z, ta.x, ta.y, ta.z,
            tuple(float(c) for c in m.pose.covariance), tuple(float(c) for c in m.twist.covariance))


def array_fields(m):
    d = m.layout.dim[0]
    return (d.label, d.size, d.stride, m.layout.data_offset, tuple(float(x) for x in m.data))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_rclpy_and_rosbags_messages_read_back_both_ways(tmp_path, storage):
    bag = tmp_path / 'bag'
    with io.BagWriter(bag, storage) as w:
        w.add_topic('/uav1/odom', ODOM, [io.qos(reliable=False, depth=5)])
        w.add_topic('/uav1/odom_rosbags', ODOM)
        w.add_topic('/uav1/controller/state', ARRAY)
        w.add_topic('/uav1/controller/status', STRING, [io.qos(True, True, 1)])
        for k in range(5):
            w.write('/uav1/odom', 1_000 + k, serialize_message(rclpy_odom(k)))
            w.write_msg('/uav1/odom_rosbags', 1_000 + k, rosbags_odom(k))
            w.write('/uav1/controller/state', 2_000 + k, serialize_message(rclpy_array(k)))
        w.write('/uav1/controller/status', 5_000, serialize_message(String(data='TRACKING ü')))

    ext = {'mcap': '.mcap', 'sqlite3': '.db3'}[storage]
    assert (bag / f'bag{ext}').is_file()
    assert io.topics(bag) == {'/uav1/odom': (ODOM, 5), '/uav1/odom_rosbags': (ODOM, 5),
                              '/uav1/controller/state': (ARRAY, 5),
                              '/uav1/controller/status': (STRING, 1)}
    recs = list(io.read(bag))
    assert [r.log_ns for r in recs] == sorted(r.log_ns for r in recs)
    by = {}
    for r in recs:
        by.setdefault(r.topic, []).append(r)
    for k in range(5):
        want = odom_fields(rclpy_odom(k))
        for topic in ('/uav1/odom', '/uav1/odom_rosbags'):
            r = by[topic][k]
            assert r.log_ns == 1_000 + k
            assert odom_fields(r.decode()) == want                             # rosbags reads
            assert odom_fields(deserialize_message(r.data, Odometry)) == want  # rclpy reads
        r = by['/uav1/controller/state'][k]
        assert array_fields(r.decode()) == array_fields(rclpy_array(k))
        assert array_fields(deserialize_message(r.data, Float64MultiArray)) == array_fields(rclpy_array(k))
    status = by['/uav1/controller/status'][0]
    assert status.decode().data == 'TRACKING ü'
    assert deserialize_message(status.data, String).data == 'TRACKING ü'
    assert [r.topic for r in io.read(bag, only=['/uav1/controller/status'])] == ['/uav1/controller/status']


def test_metadata_is_rosbag2_jazzy(tmp_path):
    """What `ros2 bag info/play` (rosbag2 on Jazzy) needs: version 9, storage, file list,
    per-topic type, type hash (RIHS01), serialization, offered QoS as a list of dicts."""
    bag = tmp_path / 'b'
    with io.BagWriter(bag) as w:
        w.add_topic('/uav1/odom', ODOM, [io.qos(reliable=False, depth=5)])
        w.write('/uav1/odom', 1_500_000_000, serialize_message(rclpy_odom(0)))
        w.write('/uav1/odom', 1_750_000_000, serialize_message(rclpy_odom(1)))
        w.set_custom_data('tps_lab.counts', '{}')
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['b.mcap']
    assert info['starting_time']['nanoseconds_since_epoch'] == 1_500_000_000
    assert info['duration']['nanoseconds'] == 250_000_000
    assert info['message_count'] == 2
    (t,) = info['topics_with_message_count']
    meta = t['topic_metadata']
    assert (meta['name'], meta['type'], meta['serialization_format'], t['message_count']) == (
        '/uav1/odom', ODOM, 'cdr', 2)
    # the hash the installed Jazzy interface package publishes for nav_msgs/Odometry
    desc = json.loads((Path(sys.prefix) / 'share/nav_msgs/msg/Odometry.json').read_text())
    assert meta['type_description_hash'] == desc['type_hashes'][0]['hash_string']
    (q,) = meta['offered_qos_profiles']
    assert (q['reliability'], q['durability'], q['history'], q['depth']) == (
        'best_effort', 'volatile', 'keep_last', 5)
    assert info['custom_data'] == {'tps_lab.counts': '{}'}
    assert (bag / 'b.mcap').read_bytes()[:8] == b'\x89MCAP0\r\n'   # MCAP magic


def test_refuses_to_overwrite_and_names_missing_topics(tmp_path):
    bag = tmp_path / 'x'
    with io.BagWriter(bag) as w:
        w.add_topic('/a', STRING)
    with pytest.raises(io.BagError, match='exists already'):
        io.BagWriter(bag)
    with pytest.raises(io.BagError, match=r"no topic \['/b'\]"):
        list(io.read(bag, only=['/b']))
    with pytest.raises(io.BagError, match='not a rosbag2 directory'):
        list(io.read(tmp_path))
    with pytest.raises(io.BagError, match='not in the Jazzy type store'):
        io.BagWriter(tmp_path / 'y').add_topic('/c', 'my_msgs/msg/Custom')
