"""``mocap_ingest``: motion capture -> per-body nav_msgs/Odometry, tracking_lost, diagnostics.

Sources (parameter ``source``):

* ``topic``: geometry_msgs/PoseStamped per rigid body on ``input_topic_format`` (default
  ``/mocap/{body}/pose``), from any ROS mocap driver or the SIL plant. The header stamp is
  the capture time (``latency_s`` is subtracted, for drivers that stamp on receipt);
* ``qualisys``: QTM RT protocol via ``qtm-rt`` (QTM timestamp + clock-offset estimate);
* ``libmotioncapture``: PyPI ``motioncapture`` (Vicon, OptiTrack, Qualisys, VRPN, NOKOV,
  mock); receipt time - ``latency_s``.

Per body ``b`` with output namespace ``ns`` (relative names, so ``-r __ns:=`` prefixes):

* ``<ns>/odom`` nav_msgs/Odometry, best-effort keep-last 5, published on arrival of each
  accepted frame (lowest latency) while the body is tracked: header.stamp = capture time,
  frame_id ``world_frame_id`` (ENU), child_frame_id ``<ns>/base_link``; pose = base_link
  in world; twist = linear and angular velocity of base_link **in the child frame
  (base_link, FLU)**, as nav_msgs/Odometry defines it; covariances diagonal (row-major 6x6);
* ``<ns>/tracking_lost`` std_msgs/Bool, reliable + transient_local depth 10, on every change
  and every ``tracking_lost_period_s``;
* ``/diagnostics`` diagnostic_msgs/DiagnosticArray every ``diagnostics_period_s`` and on
  every tracking change: one status per body (ERROR when stale or never seen) and one for
  the source (unknown rigid bodies seen, connection).

The math is in ``tps_sim_bridge.mocap`` (no rclpy); this module only translates.
Exit codes: 0 after SIGINT/SIGTERM, 2 invalid parameter.
"""
from __future__ import annotations

import math
import threading
import re
import sys
from typing import Dict, List, Optional

import numpy as np

from tps_shell import cdr, stamps
from tps_shell.params import ConfigError
from tps_shell.runtime import EXIT_BAD_PARAMETER, EXIT_OK, run_node  # noqa: F401
from tps_sim_bridge.mocap import params
from tps_sim_bridge.mocap.checks import JumpLimits, Reject, StampLimits
from tps_sim_bridge.mocap.frames import BodyOffset, WorldTransform
from tps_sim_bridge.mocap.tracker import (BodyTracker, Estimate, RawPose, State,
                                          TrackerConfig)
from tps_sim_bridge.mocap.velocity_filter import FilterParams

NODE_NAME = 'mocap_ingest'
SOURCES = params.SOURCES
OK, WARN, ERROR = 0, 1, 2


def make_node_class():
    """Build the node class (deferred: importing this module needs no rclpy)."""
    import rclpy
    from rclpy.node import Node
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name
    from std_msgs.msg import Bool

    from tps_shell import qos
    from tps_shell.ros_params import load

    # depth 10, not 1: with keep-last-1 a change published right after the periodic message
    # replaces it before a slow reader acknowledged it, and the reader (a bag recorder)
    # reports a lost sample; a depth-1 subscriber still gets only the latest
    latched, diag_qos, sensor_qos = qos.latched(10), qos.reliable(10), qos.sensor(5)

    class MocapIngestNode(Node):
        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            self.p = params.check(load(self, params.SPECS))
            self.source = self.p['source']
            now_ns = stamps.now_ns(self)
            self._epoch_ns = now_ns - now_ns % stamps.NS_PER_S   # float seconds stay exact
            self.trackers: Dict[str, BodyTracker] = {}
            self.odom_pubs, self.lost_pubs, self.child_frames = {}, {}, {}
            self._subs = []
            self.unknown_bodies: Dict[str, int] = {}
            self._lost_sent: Dict[str, bool] = {}
            self._lock = threading.Lock()
            self._odom_enc, self._odom_cov = {}, {}
            self._threaded = None
            cfg_common = self._tracker_config_common()
            for body, ns in zip(self.p['bodies'], self.p['output_namespaces']):
                self.trackers[body] = BodyTracker(body, TrackerConfig(
                    offset=self._body_offset(body), **cfg_common))
                odom_topic = self._topic(f'{ns}/odom', 'output_namespaces')
                self.odom_pubs[body] = self.create_publisher(Odometry, odom_topic,
                                                             sensor_qos)
                self.lost_pubs[body] = self.create_publisher(
                    Bool, self._topic(f'{ns}/tracking_lost', 'output_namespaces'), latched)
                self.child_frames[body] = f"{ns.strip('/')}/base_link"
            self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diag_qos)
            self._start_source(PoseStamped)
            self.create_timer(self.p['stale_timeout_s'] / 5.0, self._locked(self._check_stale))
            self.create_timer(self.p['diagnostics_period_s'], self._locked(self.publish_diagnostics))
            self.create_timer(self.p['tracking_lost_period_s'],
                              self._locked(lambda: self._publish_lost(force=True)))
            self._publish_lost(force=True)
            self.get_logger().info(
                f"source={self.source} bodies={self.p['bodies']} -> "
                f"{[self.odom_pubs[b].topic_name for b in self.p['bodies']]}, "
                f"published on arrival")

        def _locked(self, fn):
            def run():
                with self._lock:
                    fn()
            return run

        # -- parameters ---------------------------------------------------------------
        def _body_offset(self, body: str) -> BodyOffset:
            spec = params.body_offset_spec(body)
            name, v = spec.name, load(self, [spec])[spec.name]
            try:
                return BodyOffset.from_xyz_rpy(v)
            except ValueError as e:
                raise ConfigError(name, str(e)) from None

        def _tracker_config_common(self) -> dict:
            p = self.p
            try:
                world = WorldTransform.from_params(p['up_axis'], p['world_rotation_rpy'],
                                                   p['world_offset'])
            except ValueError as e:
                raise ConfigError('world_rotation_rpy', str(e)) from None
            return dict(
                world=world,
                stamps=StampLimits(p['future_tolerance_s'], p['max_age_s']),
                jumps=JumpLimits(p['max_speed'], p['max_angular_rate'],
                                 p['position_jump_tolerance_m'],
                                 p['attitude_jump_tolerance_rad']),
                position_filter=FilterParams(p['position_noise_m'], p['jerk_psd'],
                                             p['max_speed'], 20.0),
                attitude_filter=FilterParams(p['attitude_noise_rad'], p['angular_jerk_psd'],
                                             p['max_angular_rate'], 100.0),
                stale_timeout_s=p['stale_timeout_s'],
                recovery_frames=p['recovery_frames'],
                quaternion_norm_tolerance=p['quaternion_norm_tolerance'])

        def _topic(self, name: str, param: str) -> str:
            try:
                full = expand_topic_name(name, self.get_name(), self.get_namespace())
                validate_full_topic_name(full)
            except Exception as e:
                raise ConfigError(param, f'{name!r} is not a valid topic name: {e}') from None
            return full

        # -- sources ------------------------------------------------------------------
        def now_s(self) -> float:
            """Node clock (honours use_sim_time) in seconds since the node's epoch."""
            return (stamps.now_ns(self) - self._epoch_ns) * 1e-9

        def _start_source(self, PoseStamped):
            p = self.p
            if self.source == 'topic':
                fmt = p['input_topic_format']
                for body in self.trackers:
                    topic = self._topic(fmt.replace('{body}', body), 'input_topic_format')
                    # raw: the pose is unpacked by tps_shell.cdr (rclpy's message
                    # conversion was most of this node's cost at 200 Hz)
                    self._subs.append(self.create_subscription(
                        PoseStamped, topic, lambda m, b=body: self._on_pose(b, m),
                        sensor_qos, raw=True))
                pattern = re.escape(self._topic(fmt.replace('{body}', 'BODY'),
                                                'input_topic_format'))
                self._unknown_re = re.compile(pattern.replace('BODY', '([^/]+)') + '$')
                self.create_timer(p['unknown_scan_period_s'], self._scan_unknown_topics)
                return
            # the source's thread processes and publishes each frame itself (the
            # EventsExecutor has no guard conditions; a hop through the executor would only
            # add latency): self._lock orders it with the timers
            if self.source == 'qualisys':
                from tps_sim_bridge.mocap.sources.qualisys import QualisysSource
                self._threaded = QualisysSource(
                    p['qualisys.host'], p['qualisys.port'], p['qualisys.version'],
                    p['qualisys.frames'], p['latency_s'], self.now_s, self._on_frames,
                    p['reconnect_period_s'])
            else:
                from tps_sim_bridge.mocap.sources.libmotioncapture import \
                    LibmotioncaptureSource
                self._threaded = LibmotioncaptureSource(
                    p['libmotioncapture.type'], p['libmotioncapture.options'], p['latency_s'],
                    self.now_s, self._on_frames, p['reconnect_period_s'])
            self._threaded.start()

        def _on_frames(self, frames, receipt):     # source thread
            with self._lock:
                for name, raw in frames:
                    self._process(name, raw, receipt)

        def _on_pose(self, body: str, raw: bytes):
            m = cdr.decode_pose_stamped(raw)
            stamp = (m.stamp.ns - self._epoch_ns) * 1e-9 - self.p['latency_s']
            self._process(body, RawPose(stamp=stamp, position=np.array(m.position),
                                        quat_xyzw=np.array(m.orientation)), self.now_s())

        def _scan_unknown_topics(self):
            for topic, types in self.get_topic_names_and_types():
                m = self._unknown_re.match(topic)
                if m and m.group(1) not in self.trackers and \
                        'geometry_msgs/msg/PoseStamped' in types and \
                        self.count_publishers(topic) > 0:
                    self.unknown_bodies.setdefault(m.group(1), 0)

        # -- core calls ---------------------------------------------------------------
        def _process(self, name: str, raw: RawPose, now: float):
            tracker = self.trackers.get(name)
            if tracker is None:
                self.unknown_bodies[name] = self.unknown_bodies.get(name, 0) + 1
                return
            was_lost = tracker.tracking_lost
            est, _ = tracker.process(raw, now)
            if est is not None:
                self.odom_pubs[name].publish(self._odometry(name, est))   # serialized bytes
            if tracker.tracking_lost != was_lost:
                self._on_tracking_change()

        def _check_stale(self):
            now = self.now_s()
            if any([t.check_stale(now) for t in self.trackers.values()]):
                self._on_tracking_change()

        def _on_tracking_change(self):
            self._publish_lost(force=False)
            self.publish_diagnostics()

        def _publish_lost(self, force: bool):
            for body, t in self.trackers.items():
                lost = t.tracking_lost
                if force or self._lost_sent.get(body) != lost:
                    self.lost_pubs[body].publish(Bool(data=lost))
                    self._lost_sent[body] = lost

        # -- messages -----------------------------------------------------------------
        def _odometry(self, body: str, e: Estimate) -> bytes:
            """The body's Odometry, serialized (tps_shell.cdr: one encoder per body; the
            covariance lists are rebuilt only when the filters' change, they settle fast)."""
            enc = self._odom_enc.get(body)
            if enc is None:
                enc = self._odom_enc[body] = cdr.OdometryEncoder(self.p['world_frame_id'],
                                                                 self.child_frames[body])
                self._odom_cov[body] = (None, None, None)
            var = (e.position_var, e.attitude_var, e.velocity_var, e.omega_var)
            if var != self._odom_cov[body][0]:
                self._odom_cov[body] = (var, _diag6(var[0], var[1]), _diag6(var[2], var[3]))
            _, pose_cov, twist_cov = self._odom_cov[body]
            ns = self._epoch_ns + round(e.stamp * 1e9)
            return enc.encode(*stamps.split_ns(ns), e.position.tolist(),
                              e.quat_xyzw.tolist(), pose_cov, e.velocity_body.tolist(),
                              e.omega_body.tolist(), twist_cov)

        def publish_diagnostics(self):
            now = self.now_s()
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            for body, t in self.trackers.items():
                arr.status.append(_body_status(body, t, now, self.source, DiagnosticStatus,
                                               KeyValue))
            arr.status.append(self._source_status(DiagnosticStatus, KeyValue))
            self.diag_pub.publish(arr)

        def _source_status(self, DiagnosticStatus, KeyValue):
            if self._threaded is not None:
                level, msg = self._threaded.status.get()
            else:
                level, msg = OK, f"subscribed to {self.p['input_topic_format']}"
            unknown = sorted(self.unknown_bodies)
            if unknown:
                level = max(level, WARN)
                msg += f'; unknown rigid bodies (not in bodies, not published): {unknown}'
            kv = [('source', self.source), ('unknown_bodies', ','.join(unknown)),
                  ('unknown_frames', str(sum(self.unknown_bodies.values())))]
            return DiagnosticStatus(level=bytes([level]), name=f'{NODE_NAME}: source',
                                    message=msg, hardware_id=self.source,
                                    values=[KeyValue(key=k, value=v) for k, v in kv])

        def destroy_node(self):
            if self._threaded is not None:
                self._threaded.stop()
            super().destroy_node()

    return MocapIngestNode, rclpy


def _diag6(a: float, b: float) -> List[float]:
    c = [0.0] * 36
    for i in range(3):
        c[7 * i] = float(a)
        c[7 * (i + 3)] = float(b)
    return c


def _fmt(x: float, scale: float = 1.0) -> str:
    return 'nan' if x != x else f'{x * scale:.3f}'


def _body_status(body: str, t: BodyTracker, now: float, source: str, DiagnosticStatus,
                 KeyValue):
    f = t.stats.figures(now)
    if t.state is State.TRACKING:
        level, msg = OK, 'tracking'
    elif t.state is State.ACQUIRING:
        level, msg = WARN, 'acquiring (not yet published)'
    elif t.state is State.STALE:
        level, msg = ERROR, (f'stale: no accepted frame for '
                             f'{now - t.last_stamp:.3f} s, odometry stopped')
    else:
        level, msg = ERROR, 'never seen since start'
    kv = [('state', t.state.value), ('tracking_lost', str(t.tracking_lost).lower()),
          ('frames', str(f.frames)), ('accepted', str(t.accepted)),
          ('rate_hz', _fmt(f.rate_hz)), ('latency_mean_ms', _fmt(f.latency_mean_s, 1e3)),
          ('latency_max_ms', _fmt(f.latency_max_s, 1e3)), ('jitter_ms', _fmt(f.jitter_s, 1e3)),
          ('dropouts', str(f.dropouts)),
          ('age_ms', _fmt(now - t.last_stamp if t.last_stamp is not None else math.nan,
                          1e3))]
    kv += [(f'rejected_{r.value}', str(t.rejected.get(r, 0))) for r in Reject]
    return DiagnosticStatus(level=bytes([level]), name=f'{NODE_NAME}: {body}', message=msg,
                            hardware_id=source,
                            values=[KeyValue(key=k, value=v) for k, v in kv])


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``mocap_ingest``; accepts the usual ``--ros-args ...``."""
    MocapIngestNode, _ = make_node_class()
    return run_node(NODE_NAME, MocapIngestNode, args)


if __name__ == '__main__':
    sys.exit(main())
