"""Test-side ROS harness for tps_controller: a helper node in its own rclpy Context (domain id
of the test) that drives /clock and odometry and records everything the controller says.

The controller runs either in the same Context (``in_process=True``: fast, no second
participant to discover) or as a console-script process started by the test.
"""
from __future__ import annotations

import atexit
import shutil
import tempfile
import time
from pathlib import Path

from support.spin import spin_for, spin_until
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64MultiArray, String
from std_srvs.srv import Trigger

REPO = Path(__file__).resolve().parents[2]
SHIPPED_QUAD_YAML = REPO / 'config' / 'controller_quadrotor.yaml'


def _stateless_copy() -> Path:
    """The shipped file with the force estimator off (everything else as shipped): the node
    tests compare each setpoint with a stateless core evaluated out of order, which an
    estimator's state would not match. test_force_estimator_runs_and_resets turns it on."""
    raw = yaml.safe_load(SHIPPED_QUAD_YAML.read_text())
    raw['/**']['ros__parameters']['use_force_estimator'] = False
    folder = tempfile.mkdtemp(prefix='tps_quad_yaml_')
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    path = Path(folder) / 'controller_quadrotor.yaml'
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


QUAD_YAML = _stateless_copy()
NS = '/uav1'
BODY = 'uav1/base_link'

BEST_EFFORT = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST, depth=100)
LATCHED = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                     depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
SETPOINT_TOPICS = {'force': ('setpoint/force', WrenchStamped),
                   'thrust_rates': ('setpoint/thrust_rates', TwistStamped),
                   'torque': ('setpoint/thrust_torque', WrenchStamped)}


def yaml_params(path=QUAD_YAML) -> dict:
    """The flat parameter dict of a controller YAML ('trajectory.type', ...)."""
    flat = {}

    def walk(prefix, d):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(f'{prefix}{k}.', v)
            else:
                flat[prefix + k] = v
    walk('', yaml.safe_load(Path(path).read_text())['/**']['ros__parameters'])
    return flat


def to_time(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def odom_msg(t, p, q_xyzw, v_body, w_body, frame='world', child=BODY) -> Odometry:
    m = Odometry()
    m.header.stamp = to_time(t)
    m.header.frame_id = frame
    m.child_frame_id = child
    pp, qq = m.pose.pose.position, m.pose.pose.orientation
    pp.x, pp.y, pp.z = (float(x) for x in p)
    qq.x, qq.y, qq.z, qq.w = (float(x) for x in q_xyzw)
    lv, av = m.twist.twist.linear, m.twist.twist.angular
    lv.x, lv.y, lv.z = (float(x) for x in v_body)
    av.x, av.y, av.z = (float(x) for x in w_body)
    return m


def flight_state(k: int):
    """A deterministic, varied state near the circle's start: (p, q_xyzw, v_body, w_body)."""
    s = 0.01 * k
    p = np.array((1.0 + 0.1 * np.sin(s), 0.2 * s, 1.0 + 0.05 * np.cos(3 * s)))
    rot = Rotation.from_euler('ZYX', (0.3 + 0.2 * s, 0.1 * np.sin(s), -0.15 + 0.05 * s))
    return p, rot.as_quat(), np.array((0.3, -0.2, 0.1 + 0.01 * k)), np.array((0.05, -0.1, 0.2))


def world_state(p, q, v_body, w_body):
    """(p, v_world, R, omega) for the core, computed here with scipy (independent of the node)."""
    R = Rotation.from_quat(q).as_matrix()
    return np.asarray(p, float), R @ np.asarray(v_body, float), R, np.asarray(w_body, float)


class Harness:
    """Helper node + executor; records setpoints, states, statuses, requests, diagnostics."""

    def __init__(self, domain_id: int, level: str = 'thrust_rates', controller_args=None):
        self.context = Context()
        args = ['--ros-args'] + list(controller_args or [])
        rclpy.init(args=args, context=self.context, domain_id=domain_id)
        self.node = Node('controller_test_helper', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        n = self.node
        self.clock_pub = n.create_publisher(Clock, '/clock', 10)
        self.odom_pub = n.create_publisher(Odometry, f'{NS}/odom', BEST_EFFORT)
        self.lost_pub = n.create_publisher(Bool, f'{NS}/tracking_lost', LATCHED)
        self.setpoints, self.states, self.statuses, self.requests, self.diags = [], [], [], [], []
        topic, mtype = SETPOINT_TOPICS[level]
        self.setpoint_sub = n.create_subscription(mtype, f'{NS}/{topic}', self.setpoints.append,
                                                  BEST_EFFORT)
        n.create_subscription(Float64MultiArray, f'{NS}/controller/state', self.states.append,
                              BEST_EFFORT)
        n.create_subscription(String, f'{NS}/controller/status',
                              lambda m: self.statuses.append(m.data), LATCHED)
        n.create_subscription(String, f'{NS}/controller/abort',
                              lambda m: self.requests.append(m.data), LATCHED)
        n.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.clients = {s: n.create_client(Trigger, f'{NS}/controller/{s}')
                        for s in ('start', 'hold', 'land', 'reset_estimator')}
        self.controller = None
        self.now = 0.0
        self.clock_values = []

    def add_controller(self, node):
        self.controller = node
        self.executor.add_node(node)

    def close(self):
        self.executor.shutdown()
        if self.controller is not None:
            self.controller.destroy_node()
        self.node.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)

    # -- driving -------------------------------------------------------------------------
    def spin(self, seconds: float):
        spin_for(self.executor, seconds, 0.005)

    def spin_until(self, pred, timeout: float = 10.0) -> bool:
        return spin_until(self.executor, pred, timeout)

    def wait_for_discovery(self, timeout: float = 15.0):
        ok = self.spin_until(lambda: self.odom_pub.get_subscription_count() > 0
                             and self.setpoint_sub.get_publisher_count() > 0
                             and self.clock_pub.get_subscription_count() > 0
                             and all(c.service_is_ready() for c in self.clients.values()),
                             timeout)
        assert ok, 'tps_controller not discovered'

    def set_clock(self, t: float):
        self.now = t
        self.clock_values.append(t)
        self.clock_pub.publish(Clock(clock=to_time(t)))

    def hold_clock(self, t: float, seconds: float = 0.5):
        """Publish the clock t repeatedly for a while: right after discovery a message can
        still be lost while the far side completes matching (best-effort reader)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.set_clock(t)
            self.spin(0.02)

    def send_odom(self, t, p, q, v_body, w_body, **frames):
        self.odom_pub.publish(odom_msg(t, p, q, v_body, w_body, **frames))

    def step(self, t, state=None, settle: float = 0.01, lead: float = 0.005, **frames):
        """Odometry stamped t (if state), then the clock to t, each followed by a short spin.

        The odometry goes out while the clock reads t - lead at the latest (the clock is
        moved there first if it is further behind), so that it is not 'from the future'
        (max_future_s = 0.02) and the tick at t can use it."""
        if state is not None:
            if self.now < t - lead - 1e-12:
                self.set_clock(t - lead)
                self.spin(settle)
            self.send_odom(t, *state, **frames)
            self.spin(settle)
        self.set_clock(t)
        self.spin(settle)

    def call(self, service: str, timeout: float = 10.0):
        fut = self.clients[service].call_async(Trigger.Request())
        assert self.spin_until(fut.done, timeout), f'controller/{service} did not answer'
        return fut.result()

    # -- reading -------------------------------------------------------------------------
    def state_rows(self):
        """(labels, rows) of controller/state."""
        if not self.states:
            return [], np.zeros((0, 0))
        labels = self.states[0].layout.dim[0].label.split(',')
        return labels, np.array([m.data for m in self.states])

    def last_status(self) -> str:
        return self.statuses[-1] if self.statuses else ''

    def last_request(self) -> str:
        return self.requests[-1] if self.requests else ''

    def diag_values(self) -> dict:
        """key -> value of the latest tps_controller diagnostic status."""
        for arr in reversed(self.diags):
            for st in arr.status:
                if st.name.startswith('tps_controller'):
                    level = st.level if isinstance(st.level, int) else ord(st.level)
                    return {kv.key: kv.value for kv in st.values} | {'_level': level,
                                                                    '_message': st.message}
        return {}


def load_system_harness(domain_id: int, yaml_path, level: str, params, node_class, extra=None,
                        clock: float | None = None) -> Harness:
    """tps_controller of a load system (slung load, manipulator, two quadrotors) in process in
    /uav1 on sim time, with the shipped ``yaml_path`` and ``params`` overrides: the harness,
    ``h.load_pub`` on /load/odom, whatever ``extra(h)`` adds (it returns the publishers and
    subscriptions whose matching to wait for), discovered, and the clock at ``clock``."""
    args = ['--params-file', str(yaml_path), '-r', f'__ns:={NS}', '-p', 'use_sim_time:=true']
    for p in params:
        args += ['-p', p]
    h = Harness(domain_id, level, args)
    try:
        h.load_pub = h.node.create_publisher(Odometry, '/load/odom', BEST_EFFORT)
        wait = [h.load_pub] + list(extra(h) if extra is not None else ())
        h.add_controller(node_class(context=h.context))
        h.wait_for_discovery()
        assert h.spin_until(lambda: all((e.get_subscription_count() if hasattr(e, 'get_subscription_count')
                                         else e.get_publisher_count()) > 0 for e in wait))
        if clock is not None:
            h.set_clock(clock)
            h.spin(0.05)
    except BaseException:
        h.close()
        raise
    return h
