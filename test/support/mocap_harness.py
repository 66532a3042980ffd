"""In-process ROS harness for mocap_ingest tests: a probe node that publishes PoseStamped and
records Odometry, tracking_lost and diagnostics, on its own rclpy Context whose domain id is
the test's ``ros_env`` id (tests never hear each other)."""
from __future__ import annotations

import math
import time
from typing import Callable, Dict, List

from support.spin import spin_for, spin_until
import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from std_msgs.msg import Bool

from tps_shell.stamps import to_ns as stamp_ns  # noqa: F401  (the tests import it from here)

# best-effort like the node's publisher, deep enough that a busy test never overwrites one
PROBE_ODOM = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, depth=500)
LATCHED = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST, depth=1)


def status_of(arr: DiagnosticArray, name: str):
    """(level int, message, {key: value}) of the status called ``name``, or None."""
    for s in arr.status:
        if s.name == name:
            return s.level[0] if isinstance(s.level, bytes) else s.level, s.message, \
                {kv.key: kv.value for kv in s.values}
    return None


class Harness:
    def __init__(self, domain_id: int):
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.probe = Node('probe', context=self.ctx)
        self.ex.add_node(self.probe)
        self.nodes: List[Node] = []
        self.pose_pubs: Dict[str, object] = {}
        self.odom: Dict[str, List[Odometry]] = {}
        self.lost: Dict[str, List[bool]] = {}
        self.diags: List[DiagnosticArray] = []
        self.probe.create_subscription(DiagnosticArray, '/diagnostics',
                                       self.diags.append, 50)

    def start_node(self, **params):
        from tps_sim_bridge.nodes.mocap_ingest import make_node_class
        cls, _ = make_node_class()
        node = cls(context=self.ctx,
                   parameter_overrides=[Parameter(k.replace('__', '.'), value=v)
                                        for k, v in params.items()])
        self.ex.add_node(node)
        self.nodes.append(node)
        return node

    def watch(self, ns: str):
        self.odom[ns] = []
        self.lost[ns] = []
        self.probe.create_subscription(Odometry, f'/{ns}/odom', self.odom[ns].append,
                                       PROBE_ODOM)
        self.probe.create_subscription(Bool, f'/{ns}/tracking_lost',
                                       lambda m: self.lost[ns].append(m.data), LATCHED)

    def pose_pub(self, body: str):
        if body not in self.pose_pubs:
            self.pose_pubs[body] = self.probe.create_publisher(
                PoseStamped, f'/mocap/{body}/pose', qos_profile_sensor_data)
        return self.pose_pubs[body]

    def now_ns(self) -> int:
        return self.probe.get_clock().now().nanoseconds

    def spin_for(self, seconds: float):
        spin_for(self.ex, seconds)

    def spin_until(self, pred: Callable[[], bool], timeout: float) -> bool:
        return spin_until(self.ex, pred, timeout)

    def wait_matched(self, body: str, ns: str, timeout: float = 10.0):
        pub = self.pose_pub(body)
        assert self.spin_until(lambda: pub.get_subscription_count() > 0 and
                               self.probe.count_publishers(f'/{ns}/odom') > 0, timeout), \
            'mocap_ingest not discovered'

    def last_status(self, name: str):
        for arr in reversed(self.diags):
            st = status_of(arr, name)
            if st is not None:
                return st
        return None

    def close(self):
        for n in self.nodes:
            n.destroy_node()
        self.probe.destroy_node()
        self.ex.shutdown()
        rclpy.shutdown(context=self.ctx)


def pose_msg(t_ns: int, p, q) -> PoseStamped:
    m = PoseStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    m.header.frame_id = 'mocap'
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in p)
    (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
     m.pose.orientation.w) = (float(c) for c in q)
    return m


def stream(h: Harness, body: str, frames, rate_hz: float = 200.0):
    """Publish ``frames`` = [(stamp_ns or None (= now), p, q)] at ``rate_hz`` in real time,
    spinning in between. Returns the stamps (ns) actually used."""
    pub = h.pose_pub(body)
    period = 1.0 / rate_hz
    next_t = time.monotonic()
    used = []
    for stamp, p, q in frames:
        while time.monotonic() < next_t:
            h.ex.spin_once(timeout_sec=max(0.0, min(0.002, next_t - time.monotonic())))
        next_t += period
        s = h.now_ns() if stamp is None else stamp
        pub.publish(pose_msg(s, p, q))
        used.append(s)
    return used


def hover(n: int, p=(0.0, 0.0, 1.0), q=(0.0, 0.0, 0.0, 1.0)):
    return [(None, p, q)] * n


def yaw_quat(yaw: float):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def finite_odometry(m: Odometry) -> bool:
    vals = [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
            m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
            m.pose.pose.orientation.w, m.twist.twist.linear.x, m.twist.twist.linear.y,
            m.twist.twist.linear.z, m.twist.twist.angular.x, m.twist.twist.angular.y,
            m.twist.twist.angular.z]
    return all(math.isfinite(v) for v in vals) and \
        all(math.isfinite(v) for v in m.pose.covariance) and \
        all(math.isfinite(v) for v in m.twist.covariance)


def odom_array(msgs: List[Odometry], field: str) -> np.ndarray:
    out = []
    for m in msgs:
        if field == 'p':
            v = m.pose.pose.position
            out.append((v.x, v.y, v.z))
        elif field == 'q':
            v = m.pose.pose.orientation
            out.append((v.x, v.y, v.z, v.w))
        elif field == 'v':
            v = m.twist.twist.linear
            out.append((v.x, v.y, v.z))
        elif field == 'w':
            v = m.twist.twist.angular
            out.append((v.x, v.y, v.z))
    return np.array(out)
