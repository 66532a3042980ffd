"""SIL harness for mavlink_bridge tests: sil_plant + mocap_ingest + mavlink_bridge (+ optionally
tps_controller) as separate processes talking ROS 2 and real MAVLink over UDP on loopback,
and an in-process rclpy client (own Context on the test's domain id) that calls services and
watches topics."""
import math
import select
import socket
import threading
import time

from support.spin import spin_for, spin_until
from support.ros_helpers import REPO, Proc
from tps_sim_bridge.sitl.processes import free_udp_port  # noqa: F401  (tests import it from here)

PLANT_YAML = REPO / 'config' / 'sil_plant_quadrotor.yaml'
MOCAP_YAML = REPO / 'config' / 'mocap_ingest.yaml'
BRIDGE_YAML = REPO / 'config' / 'mavlink_bridge.yaml'
CONTROLLER_YAML = REPO / 'config' / 'controller_quadrotor.yaml'
# autopilot set-up a thrust path needs (the plant's YAML has ArduPilot's defaults there)
GOOD_AUTOPILOT = ('ardupilot.GUID_OPTIONS:=8.0', 'ardupilot.ATC_ANGLE_BOOST:=0.0')
LOCK_STEP = ('lock_step.enabled:=true',)   # the SITL scenarios' mode (sil/lockstep.py)


def _cmd(exe, yaml, params, ns=None):
    cmd = [str(exe), '--ros-args', '--params-file', str(yaml)]
    if ns:
        cmd += ['-r', f'__ns:={ns}']
    for p in params:
        cmd += ['-p', p]
    return cmd


class Sil:
    """Start with ``Sil(ros_env, console_script, ...)``; ``close()`` stops everything."""

    def __init__(self, env, console_script, plant_params=(), bridge_params=(), controller=None,
                 bridge_port=None, plant_udp_port=None):
        self.env = env
        self.port = bridge_port or free_udp_port()
        self.procs = {}
        self.procs['plant'] = Proc(_cmd(console_script('sil_plant'), PLANT_YAML,
                                        ['mavlink.tcp_port:=0',
                                         f'mavlink.udp_out:=127.0.0.1:{plant_udp_port or self.port}',
                                         *plant_params]), env)
        # staleness timeouts 3x config/'s, as the SITL scenarios: the plant is paced by the wall
        # clock, so a process descheduled on this 2-core machine looks like a mocap outage
        self.procs['mocap'] = Proc(_cmd(console_script('mocap_ingest'), MOCAP_YAML,
                                        ['use_sim_time:=true', 'stale_timeout_s:=0.3']), env)
        self.procs['bridge'] = Proc(_cmd(console_script('mavlink_bridge'), BRIDGE_YAML,
                                         [f'connection.url:=udpin:127.0.0.1:{self.port}', 'use_sim_time:=true',
                                          'extnav.message:=both', 'thrust.max_thrust_n:=28.29',
                                          *bridge_params], ns='/uav1'), env)
        if controller is not None:
            self.procs['controller'] = Proc(_cmd(console_script('tps_controller'), CONTROLLER_YAML,
                                                 ['use_sim_time:=true', 'odom_timeout_s:=0.3', *controller],
                                                 ns='/uav1'), env)

    def output(self, name):
        return self.procs[name].output_so_far()

    def close(self):
        for p in reversed(list(self.procs.values())):
            try:
                p.stop(timeout=10)
            except AssertionError:
                p.kill()


class Client:
    """In-process rclpy node on the test's domain: services, latched topics, odometry."""

    def __init__(self, domain_id: int, ns='/uav1'):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Bool, String

        self.rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node('bridge_test_client', namespace=ns, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        latched = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                             depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        events = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                            depth=50, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        sensor = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=5)
        self.armed = self.mode = None
        self.failsafe = []
        self.truth = []       # (t, x, y, z) of the plant's ground truth
        self.tilt = None      # latest ground-truth tilt (rad)
        self.tilts = []       # (t, tilt rad) of every ground-truth sample
        self.diag = {}
        self.node.create_subscription(Bool, 'mavlink/armed', lambda m: setattr(self, 'armed', m.data), latched)
        self.node.create_subscription(String, 'mavlink/mode', lambda m: setattr(self, 'mode', m.data), latched)
        self.node.create_subscription(String, 'mavlink/failsafe', lambda m: self.failsafe.append(m.data), events)
        self.node.create_subscription(Odometry, '/uav1/ground_truth', self._on_truth, sensor)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

    def _on_truth(self, m):
        p, q = m.pose.pose.position, m.pose.pose.orientation
        self.truth.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, p.x, p.y, p.z))
        # tilt: angle between body z and world z, from the quaternion (x, y, z, w)
        self.tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q.x * q.x + q.y * q.y))))
        self.tilts.append((self.truth[-1][0], self.tilt))

    def _on_diag(self, m):
        for st in m.status:
            if st.name.startswith('mavlink_bridge'):
                self.diag = {kv.key: kv.value for kv in st.values}

    def spin(self, seconds):
        spin_for(self.ex, seconds, 0.02)

    def wait_for(self, pred, timeout, what=''):
        return spin_until(self.ex, pred, timeout, 0.02)

    def call(self, service, timeout=15.0):
        from std_srvs.srv import Trigger
        cli = self.node.create_client(Trigger, service)
        try:
            if not cli.wait_for_service(timeout_sec=10.0):
                raise AssertionError(f'service {service} not available')
            fut = cli.call_async(Trigger.Request())
            end = time.monotonic() + timeout
            while not fut.done() and time.monotonic() < end:
                self.ex.spin_once(timeout_sec=0.02)
            if not fut.done():
                raise AssertionError(f'{service}: no answer within {timeout} s')
            r = fut.result()
            return r.success, r.message
        finally:
            self.node.destroy_client(cli)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


class UdpRelay:
    """A UDP hop between the plant (sends to ``listen_port``) and the bridge (``udpin`` on
    ``bridge_port``) that can drop everything in both directions (``cut``: a cut radio link)
    or the bridge's messages of the ids in ``drop_msgids`` (read by pymavlink's parser;
    ``dropped_ids`` counts them)."""

    def __init__(self, listen_port: int, bridge_port: int, drop_msgids=()):
        from pymavlink.dialects.v20 import ardupilotmega
        self.parser = ardupilotmega.MAVLink(None)
        self.parser.robust_parsing = True
        self.drop_msgids, self.dropped_ids = set(drop_msgids), 0
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # plant side
        self.a.bind(('127.0.0.1', listen_port))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # bridge side
        self.b.bind(('127.0.0.1', 0))
        self.bridge = ('127.0.0.1', bridge_port)
        self.plant = None
        self.cut = False
        self.dropped = 0
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self._stop:
            try:
                ready, _, _ = select.select([self.a, self.b], [], [], 0.05)
            except (OSError, ValueError):
                return
            for src in ready:
                try:
                    data, addr = src.recvfrom(65536)
                except OSError:
                    continue
                if src is self.a:
                    self.plant = addr
                if self.cut:
                    self.dropped += 1
                    continue
                if src is self.a:
                    self.b.sendto(data, self.bridge)
                elif self._dropped_by_id(data):
                    self.dropped_ids += 1
                elif self.plant is not None:
                    self.a.sendto(data, self.plant)

    def _dropped_by_id(self, data: bytes) -> bool:
        if not self.drop_msgids:
            return False
        msgs = self.parser.parse_buffer(data) or []
        return any(m.get_msgId() in self.drop_msgids for m in msgs)

    def close(self):
        self._stop = True
        self.thread.join(2)
        self.a.close()
        self.b.close()
