"""tps_shell.cdr against rclpy's own serialization, both directions, on random messages."""
import math

from hypothesis import given, settings, strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from tps_shell import cdr

num = st.floats(allow_nan=False, allow_infinity=True, width=64)
names = st.text(alphabet=st.characters(codec='utf-8', exclude_characters='\x00'), max_size=23)
sec = st.integers(-2 ** 31, 2 ** 31 - 1)
nsec = st.integers(0, 999_999_999)


def vec(n):
    return st.lists(num, min_size=n, max_size=n)


def same(a, b):
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b)) and len(a) == len(b)


@settings(max_examples=150, deadline=None)
@given(sec, nsec, names, names, vec(3), vec(4), vec(36), vec(3), vec(3), vec(36))
def test_odometry_both_ways(s, ns, frame, child, p, q, pc, v, w, tc):
    raw = cdr.OdometryEncoder(frame, child).encode(s, ns, p, q, pc, v, w, tc)
    m = deserialize_message(raw, Odometry)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.child_frame_id) == (s, ns, frame, child)
    pp, oo = m.pose.pose.position, m.pose.pose.orientation
    assert same((pp.x, pp.y, pp.z, oo.x, oo.y, oo.z, oo.w), (*p, *q))
    assert same(list(m.pose.covariance), pc) and same(list(m.twist.covariance), tc)
    tl, ta = m.twist.twist.linear, m.twist.twist.angular
    assert same((tl.x, tl.y, tl.z, ta.x, ta.y, ta.z), (*v, *w))
    d = cdr.decode_odometry(serialize_message(m))           # rclpy's bytes (padding not ours)
    assert d.stamp == (s, ns) and d.frame_id == frame and d.child_frame_id == child
    assert same(d.position + d.orientation + d.linear + d.angular, (*p, *q, *v, *w))
    assert same(d.pose_covariance, pc) and same(d.twist_covariance, tc)
    assert d.stamp.ns == s * 1_000_000_000 + ns


@settings(max_examples=150, deadline=None)
@given(sec, nsec, names, vec(3), vec(4))
def test_pose_stamped_both_ways(s, ns, frame, p, q):
    m = deserialize_message(cdr.PoseStampedEncoder(frame).encode(s, ns, p, q), PoseStamped)
    pp, oo = m.pose.position, m.pose.orientation
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (s, ns, frame)
    assert same((pp.x, pp.y, pp.z, oo.x, oo.y, oo.z, oo.w), (*p, *q))
    d = cdr.decode_pose_stamped(serialize_message(m))
    assert d.stamp == (s, ns) and d.frame_id == frame and same(d.position + d.orientation, (*p, *q))


@settings(max_examples=150, deadline=None)
@given(sec, nsec, names, vec(3), vec(3), st.booleans())
def test_twist_and_wrench_stamped_both_ways(s, ns, frame, a, b, twist):
    raw = cdr.Vector6StampedEncoder(frame).encode(s, ns, a, b)
    if twist:
        m = deserialize_message(raw, TwistStamped)
        x, y = m.twist.linear, m.twist.angular
    else:
        m = deserialize_message(raw, WrenchStamped)
        x, y = m.wrench.force, m.wrench.torque
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (s, ns, frame)
    assert same((x.x, x.y, x.z, y.x, y.y, y.z), (*a, *b))
    d = cdr.decode_vector6_stamped(serialize_message(m))
    assert d.stamp == (s, ns) and d.frame_id == frame and same(d.first + d.second, (*a, *b))


@given(sec, nsec)
def test_clock_both_ways(s, ns):
    m = deserialize_message(cdr.encode_clock(s, ns), Clock)
    assert (m.clock.sec, m.clock.nanosec) == (s, ns)
    assert cdr.decode_clock(serialize_message(m)) == (s, ns)


@settings(max_examples=100, deadline=None)
@given(names, st.lists(num, min_size=1, max_size=40))
def test_state_row_array(label, data):
    m = deserialize_message(cdr.Float64MultiArrayEncoder(label, len(data)).encode(data), Float64MultiArray)
    assert same(list(m.data), data) and m.layout.data_offset == 0
    assert [(d.label, d.size, d.stride) for d in m.layout.dim] == [(label, len(data), len(data))]
    ref = Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(
        label=label, size=len(data), stride=len(data))]), data=data)
    assert deserialize_message(serialize_message(ref), Float64MultiArray) == m
