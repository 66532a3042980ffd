"""``sync_agent``: one agent of a synchronizing group (thesis 3.3), around tps_sync.agent.

Per own odometry sample (the mocap rate): publish this agent's sync message, evaluate the
law from the neighbours' newest messages (every sample, or at ``command_rate_hz``) and publish the body rates as a thrust-plus-rates
setpoint for the agent's mavlink_bridge (``setpoint_path: rates``). Topics (docs/interfaces.md):

* in: ``odom`` (nav_msgs/Odometry, the agent's own), ``/<j>/sync/attitude`` of every neighbour j;
* out: ``/<agent>/sync/attitude`` (geometry_msgs/PoseStamped, ``world``: orientation = R_i;
  **re-purposed position = R_i n_bar_i**, a unit direction), ``setpoint/thrust_rates``
  (TwistStamped, ``<ns>/base_link``: angular = omega_i, linear.z = ``thrust_n``; stamp = the
  odometry's) -- or, torque laws, ``torque_command`` (WrenchStamped, ``<ns>/base_link``:
  torque = T_i, force = 0; the SIL plant's torque input, ``torque_topic_format``) -- or, law
  ``heading``, ``yaw_reference`` (geometry_msgs/Vector3Stamped,
  **re-purposed x = psi_star (rad, ENU), y = its rate (rad/s)**) for the agent's
  tps_controller (``yaw_reference_topic``) -- and ``/diagnostics`` (neighbours in use, angle
  to each, saturation, drops).

The stamps are the odometry's (mocap capture time), so agents on different machines compare
samples of one clock; the relative attitudes are formed here, from the common world frame.
Without a fresh own odometry nothing is published (the bridge then holds position).
Exit codes: 0 after SIGINT/SIGTERM, 2 invalid or missing parameter.
"""
from __future__ import annotations

import sys
from typing import List, Optional

from tps_shell import cdr, stamps
from tps_shell.runtime import LogThrottle, run_node

NODE_NAME = 'sync_agent'


def make_node_class():
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from tps_control.geometry import rot_to_quat
    from tps_shell import qos
    from tps_shell.ros_params import load
    from tps_sync.agent import SPECS, TORQUE_LAWS, CommandRate, SyncAgent, config_from

    sensor_qos, setpoint_qos = qos.sensor(5), qos.sensor(1)

    class SyncAgentNode(Node):
        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            self.p = load(self, SPECS)
            self.agent = SyncAgent(config_from(self.p))
            fmt = self.p['neighbour_topic_format']
            body = self.p['body_frame'] or f"{self.get_namespace().strip('/')}/base_link".lstrip('/')
            self.create_subscription(Odometry, self.p['odom_topic'], self._on_odom, sensor_qos, raw=True)
            for j in self.agent.cfg.neighbours:
                self.create_subscription(PoseStamped, fmt.format(agent=j),
                                         lambda m, j=j: self._on_neighbour(j, m), sensor_qos, raw=True)
            self.sync_pub = self.create_publisher(PoseStamped, fmt.format(agent=self.agent.cfg.name), sensor_qos)
            self.heading = self.agent.cfg.law == 'heading'
            self.torque = self.agent.cfg.law in TORQUE_LAWS
            if self.heading:      # a yaw reference for the agent's tps_controller
                self.setpoint_pub = self.create_publisher(Vector3Stamped, 'yaw_reference', setpoint_qos)
            elif self.torque:     # the plant's torque input (ArduPilot has none)
                self.setpoint_pub = self.create_publisher(WrenchStamped, 'torque_command', setpoint_qos)
            else:
                self.setpoint_pub = self.create_publisher(TwistStamped, 'setpoint/thrust_rates', setpoint_qos)
            self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos.reliable(10))
            self._pose_enc = cdr.PoseStampedEncoder(self.p['world_frame_id'])
            self._rate_enc = cdr.Vector6StampedEncoder(body)
            self._thrust = (0.0, 0.0, self.p['thrust_n'])
            self._sent = 0
            self._rate = CommandRate(self.p['command_rate_hz'])
            self._throttle = LogThrottle()
            self.create_timer(self.p['diagnostics_period_s'], self._diagnostics)
            c = self.agent.cfg
            self.get_logger().info(f'agent {c.name}: law {c.law}, neighbours {list(c.neighbours)}, '
                                   f'n_bar {list(c.n_bar)}, weights {c.edge_weights or c.weight} x '
                                   f'{c.edge_gains or c.gain}')
            if c.schedule:          # Assumption 3.3.3, reported over ten periods (or the schedule)
                span = 10 * c.schedule_period_s or max(c.schedule[-1][0], 1.0)
                self.get_logger().info(f'schedule {list(c.schedule)} (period {c.schedule_period_s} s): '
                                       f'{self.agent.schedule_dwell(span)}')

        def _on_neighbour(self, name, raw):
            m = cdr.decode_pose_stamped(raw)
            ok = self.agent.neighbour(name, m.stamp.ns * 1e-9, m.orientation, m.position, stamps.now_s(self))
            if not ok and self._throttle(('neighbour', name)):
                self.get_logger().warning(f'dropped a sync message of {name}: {self.agent.diag.dropped}')

        def _on_odom(self, raw):
            m = cdr.decode_odometry(raw)
            t = m.stamp.ns * 1e-9
            if not self.agent.own(t, m.orientation):
                if self._throttle('own'):
                    self.get_logger().warning(f'dropped own odometry (not a unit quaternion): {m.orientation}')
                return
            sec, ns = stamps.split_ns(m.stamp.ns)
            _, R, d = self.agent.own_message()
            self.sync_pub.publish(self._pose_enc.encode(sec, ns, d.tolist(), rot_to_quat(R).tolist()))
            if not self._rate(t):
                return
            if self.heading:
                ref = self.agent.heading_command(stamps.now_s(self))
                if ref is not None:
                    msg = Vector3Stamped()
                    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, ns
                    msg.header.frame_id = self.p['world_frame_id']
                    msg.vector.x, msg.vector.y = float(ref[0]), float(ref[1])
                    self.setpoint_pub.publish(msg)
                    self._sent += 1
                return
            if self.torque:
                T = self.agent.torque_command(stamps.now_s(self), m.angular)
                if T is not None:
                    self.setpoint_pub.publish(self._rate_enc.encode(sec, ns, (0.0, 0.0, 0.0), T.tolist()))
                    self._sent += 1
                return
            omega = self.agent.command(stamps.now_s(self))
            if omega is not None:
                self.setpoint_pub.publish(self._rate_enc.encode(sec, ns, self._thrust, omega.tolist()))
                self._sent += 1

        def _diagnostics(self):
            d = self.agent.diag
            level = DiagnosticStatus.WARN if (d.saturated or not d.neighbours) else DiagnosticStatus.OK
            values = [KeyValue(key='neighbours', value=','.join(d.neighbours)),
                      KeyValue(key='scheduled', value=','.join(self.agent.scheduled(stamps.now_s(self)))),
                      KeyValue(key='saturated', value=str(d.saturated)),
                      KeyValue(key='setpoints_sent', value=str(self._sent))]
            values += [KeyValue(key=f'angle_deg.{n}', value=f'{a:.3f}') for n, a in d.angles_deg.items()]
            values += [KeyValue(key=f'dropped.{k}', value=str(v)) for k, v in d.dropped.items()]
            msg = DiagnosticArray()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.status = [DiagnosticStatus(level=level, name=f'{NODE_NAME}: {self.get_namespace()}',
                                           message=f'{len(d.neighbours)} neighbours in use', values=values)]
            self.diag_pub.publish(msg)

    return SyncAgentNode, rclpy


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``sync_agent``; accepts the usual ``--ros-args ...``."""
    SyncAgentNode, _ = make_node_class()
    return run_node(NODE_NAME, SyncAgentNode, args)


if __name__ == '__main__':
    sys.exit(main())
