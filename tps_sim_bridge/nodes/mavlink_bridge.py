"""``mavlink_bridge``: ROS setpoints and mocap -> ArduPilot over MAVLink, telemetry back.

A thin shell (see docs/interfaces.md): the session logic -- autopilot state, operations
answered after COMMAND_ACK, setpoint gating, the failsafe ladder and its stale hold -- is
tps_sim_bridge.mavlink.session.Session; parameters in mavlink.config, encoding in
mavlink.setpoints / mavlink.extnav, the pymavlink link in mavlink.link, NED conversion in
mavlink.frames_ned. This module
subscribes, publishes and times. A setpoint is encoded and sent inside its subscription
callback (lowest latency); its SET_ATTITUDE_TARGET / SET_POSITION_TARGET time_boot_ms
carries the setpoint's header stamp in ms (mod 2^32: the measurement it was computed from;
ArduPilot does not read the field, the SIL plant's lock-step does). A steady (wall-clock)
timer drains incoming MAVLink. Services answer after the COMMAND_ACK (deferred services of
the node shell).

Exit codes: 0 after SIGINT/SIGTERM, 2 invalid or missing parameter (the message names it),
3 the link could not be opened.
"""
from __future__ import annotations

import math
import sys
import time
from typing import List, Optional

from tps_shell import cdr, stamps
from tps_shell.runtime import (EXIT_BAD_PARAMETER, EXIT_OK, LogThrottle,  # noqa: F401
                               create_deferred_service, run_node)
from tps_sim_bridge.mavlink import commands, extnav, setpoints
from tps_sim_bridge.mavlink.config import SPECS, load
from tps_sim_bridge.mavlink.link import Link, LinkError, read_signing_key
from tps_sim_bridge.mavlink.session import Session, SessionConfig

NODE_NAME = "mavlink_bridge"
EXIT_LINK = 3
MODE_SERVICES = ("GUIDED", "LAND", "BRAKE", "STABILIZE", "LOITER", "ALT_HOLD", "RTL")


def make_node_class():
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from sensor_msgs.msg import BatteryState
    from std_msgs.msg import Bool, String
    from std_srvs.srv import Trigger

    from tps_sim_bridge.mavlink import frames_ned

    from tps_shell import qos
    from tps_shell.ros_params import declare

    sensor_qos, latched, events_qos = qos.sensor(5), qos.latched(1), qos.latched(50)

    class MavlinkBridge(Node):
        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            raw = declare(self, SPECS)
            self.cfg = cfg = load(raw)
            key = read_signing_key(cfg.key_file) if cfg.key_file else None
            self.link = Link(cfg["connection.url"], cfg["connection.baud"], cfg["source_system"],
                             cfg["source_component"], cfg["target_system"], cfg["target_component"], key)
            del key
            self.body_frame = cfg["body_frame"] or f"{self.get_namespace().strip('/')}/base_link".lstrip("/")
            self.session = Session(SessionConfig(
                cfg["target_system"], cfg["target_component"], cfg["setpoint_max_age_s"],
                cfg["takeoff_altitude_m"], cfg["command_timeout_s"], cfg["command_retries"],
                extnav=cfg["extnav.enabled"], extnav_timeout_s=cfg["extnav.timeout_s"],
                origin=(cfg["origin.latitude_deg"], cfg["origin.longitude_deg"], cfg["origin.altitude_m"]),
                ladder=cfg.ladder, preflight=cfg.preflight),
                node_clock=self._now, wall_clock=time.monotonic, unix_time_us=lambda: time.time_ns() // 1000)
            self.forwarder = extnav.Forwarder(cfg["extnav.rate_hz"])
            self.last_setpoint_error = ""
            self._attitude = None
            self._throttle = LogThrottle()
            self._setup_io()

        # -- set-up -------------------------------------------------------------------------
        def _setup_io(self):
            cfg = self.cfg
            # the streams at the mocap rate are raw, unpacked by tps_shell.cdr
            if cfg.path == "rates":
                self.create_subscription(TwistStamped, "setpoint/thrust_rates", self._on_rates, sensor_qos,
                                         raw=True)
            else:
                self.create_subscription(WrenchStamped, "setpoint/force", self._on_force, sensor_qos, raw=True)
            self.create_subscription(Odometry, "odom", self._on_odom, sensor_qos, raw=True)
            self.create_subscription(Bool, "tracking_lost", self._on_tracking_lost, latched)
            self.create_subscription(String, "controller/abort", self._on_abort, latched)
            self.pubs = {"armed": self.create_publisher(Bool, "mavlink/armed", latched),
                         "mode": self.create_publisher(String, "mavlink/mode", latched),
                         "status": self.create_publisher(String, "mavlink/system_status", latched)}
            self.pub_odom = self.create_publisher(Odometry, "mavlink/odom", sensor_qos)
            self.pub_batt = self.create_publisher(BatteryState, "mavlink/battery", sensor_qos)
            self.pub_failsafe = self.create_publisher(String, "mavlink/failsafe", events_qos)
            self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos.reliable(10))
            s = self.session
            services = {"arm": s.arm, "takeoff": s.takeoff,
                        "disarm": lambda r: s.command(commands.disarm(), r),
                        "emergency_stop": lambda r: s.command(commands.emergency_stop(), r),
                        "land": lambda r: s.command(commands.set_mode("LAND"), r)}
            services.update({f"set_mode/{m.lower()}": (lambda r, m=m: s.command(commands.set_mode(m), r))
                             for m in MODE_SERVICES})
            for name, start in services.items():
                create_deferred_service(self, Trigger, f"mavlink/{name}",
                                        lambda req, reply, n=name, f=start: self._operation(n, f, reply))
            # the link is read on the wall clock: MAVLink arrives in real time whatever /clock does
            self.create_timer(1.0 / cfg["poll_rate_hz"], self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME))
            self.create_timer(1.0 / cfg["heartbeat_rate_hz"], self._heartbeat)
            self.create_timer(cfg["diagnostics_period_s"], self._diagnostics)
            self._heartbeat()

        def _now(self) -> float:
            return stamps.now_s(self)

        def _operation(self, name, start, reply):
            def answer(ok, message):
                self.get_logger().info(f"service {name}: success={ok} {message}")
                reply(Trigger.Response(success=ok, message=message))
                self._after()
            start(answer)
            self._after()

        def _on_tracking_lost(self, msg):
            self.forwarder.tracking(bool(msg.data))
            self.session.on_tracking_lost(msg.data)
            self._after()

        def _on_abort(self, msg):
            self.session.on_abort_request(msg.data)
            self._after()

        # -- session output -------------------------------------------------------------------
        def _after(self):
            """Send what the session queued; log and publish its events."""
            s = self.session
            mav = self.link.mav
            while s.outbox:
                name, fields = s.outbox.pop(0)
                getattr(mav, name + "_send")(**fields)
            while s.events:
                ev = s.events.pop(0)
                if ev[0] == "log":
                    self._log(ev[1], ev[2])
                elif ev[0] == "failsafe":
                    self.pub_failsafe.publish(String(data=ev[1]))
                else:
                    _, key, value = ev
                    self.pubs[key].publish(Bool(data=value) if key == "armed" else String(data=value))
                    if key != "status":
                        self.get_logger().info(f"autopilot {key}: {value}")

        def _log(self, level, text):
            # rclpy refuses one call site logging at different severities: one site per level
            log = self.get_logger()
            if level == "error":
                log.error(text)
            elif level == "warning":
                log.warning(text)
            elif level == "debug":
                log.debug(text)
            else:
                log.info(text)

        # -- setpoints ------------------------------------------------------------------------
        def _encode_failed(self, err):
            self.session.setpoint_invalid()
            if str(err) != self.last_setpoint_error:
                self.get_logger().error(f"setpoint dropped: {err}")
            self.last_setpoint_error = str(err)

        def _on_rates(self, raw):
            m = cdr.decode_vector6_stamped(raw)     # TwistStamped: linear, angular
            ns = m.stamp.ns
            ok = self.session.accept_setpoint(ns * 1e-9)
            self._after()
            if not ok:
                return
            try:                                    # linear.z re-purposed: thrust (N)
                t = setpoints.rates_target(m.first[2], m.second, self.cfg.model, self.session.voltage)
            except ValueError as err:
                return self._encode_failed(err)
            self._send_attitude(t, ns)

        def _on_force(self, raw):
            m = cdr.decode_vector6_stamped(raw)     # WrenchStamped: force, torque
            ns = m.stamp.ns
            ok = self.session.accept_setpoint(ns * 1e-9)
            self._after()
            if not ok:
                return
            force, yaw = m.first, m.second[2]       # torque.z re-purposed: psi_star
            c, s, v = self.cfg, self.session, self.session.voltage
            try:
                if c.path == "attitude":
                    self._send_attitude(setpoints.force_attitude_target(force, yaw, c.model, v), ns)
                elif c.path == "accel":
                    a = setpoints.accel_target(force, c["vehicle_mass_kg"])
                    self.link.mav.set_position_target_local_ned_send(
                        setpoints.time_boot_ms(ns), c["target_system"], c["target_component"],
                        a.coordinate_frame, a.type_mask, 0, 0, 0, 0, 0, 0, *a.accel_ned, 0, 0)
                    s.setpoint_sent()
                else:
                    rc = setpoints.rc_override(force, yaw, s.yaw_enu, c.model, c.rc, v)
                    self.link.mav.rc_channels_override_send(
                        c["target_system"], c["target_component"],
                        rc.roll, rc.pitch, rc.throttle, rc.yaw, 65535, 65535, 65535, 65535)
                    s.setpoint_sent(rc.saturated)
            except ValueError as err:
                self._encode_failed(err)

        def _send_attitude(self, t, stamp_ns):
            setpoints.check_attitude_mask(t.type_mask)
            self.link.mav.set_attitude_target_send(
                setpoints.time_boot_ms(stamp_ns), self.cfg["target_system"], self.cfg["target_component"], t.type_mask,
                list(t.q_wxyz), *t.body_rates_frd, t.thrust)
            self.session.setpoint_sent(t.saturated)

        # -- mocap ----------------------------------------------------------------------------
        def _on_odom(self, raw):
            m = cdr.decode_odometry(raw)
            p, (qx, qy, qz, qw), ns = m.position, m.orientation, m.stamp.ns
            qn = qx * qx + qy * qy + qz * qz + qw * qw
            if not (abs(qn - 1.0) < 0.1 and math.isfinite(sum(p))):
                self.session.counts["odom_invalid"] += 1
                return
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            self.session.on_odometry(ns * 1e-9, p, yaw)
            if not self.cfg["extnav.enabled"] or not self.forwarder.due(ns):
                return
            kind, mav, reset = self.cfg["extnav.message"], self.link.mav, self.forwarder.reset_counter
            try:
                if kind in ("vision", "both"):
                    e = extnav.vision_position(ns, p, m.orientation, m.pose_covariance, reset)
                    mav.vision_position_estimate_send(e.usec, *e.xyz_ned, *e.rpy, e.covariance, e.reset_counter)
                if kind in ("odometry", "both"):
                    o = extnav.odometry(ns, p, m.orientation, m.linear, m.angular, m.pose_covariance,
                                        m.twist_covariance, reset)
                    mav.odometry_send(o.time_usec, o.frame_id, o.child_frame_id, *o.xyz_ned,
                                      list(o.q_wxyz), *o.vel_frd, *o.rates_frd, o.pose_covariance,
                                      o.velocity_covariance, o.reset_counter, o.estimator_type, o.quality)
            except ValueError as err:
                self.session.counts["odom_invalid"] += 1
                if self._throttle("odom"):
                    self.get_logger().warning(f"odometry not forwarded: {err}")
                return
            self.session.on_extnav_sent()

        # -- incoming MAVLink -----------------------------------------------------------------
        def _poll(self):
            s = self.session
            for msg in self.link.poll():
                s.on_mavlink(msg)
                kind = msg.get_type()
                if kind == "ATTITUDE":
                    self._attitude = msg
                elif kind == "LOCAL_POSITION_NED" and self._attitude is not None:
                    self._publish_odom(msg)
                elif kind == "SYS_STATUS" and msg.voltage_battery not in (0, 65535):
                    self._publish_battery(msg)
            s.poll()
            self._after()

        def _publish_odom(self, m):
            p, q, vb, wb = frames_ned.odometry_from_telemetry(self._attitude, m)
            o = Odometry()
            o.header.stamp = self.get_clock().now().to_msg()   # receipt time (no clock sync)
            o.header.frame_id, o.child_frame_id = "world", self.body_frame
            pp, oo, tl, ta = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist.linear, o.twist.twist.angular
            pp.x, pp.y, pp.z = (float(c) for c in p)
            oo.x, oo.y, oo.z, oo.w = (float(c) for c in q)
            tl.x, tl.y, tl.z = (float(c) for c in vb)
            ta.x, ta.y, ta.z = (float(c) for c in wb)
            self.pub_odom.publish(o)

        def _publish_battery(self, m):
            b = BatteryState(voltage=m.voltage_battery / 1000.0, present=True)
            b.current = m.current_battery / 100.0 if m.current_battery >= 0 else math.nan
            b.percentage = m.battery_remaining / 100.0 if m.battery_remaining >= 0 else math.nan
            b.header.stamp = self.get_clock().now().to_msg()   # receipt time (no clock sync)
            b.temperature = b.charge = b.capacity = b.design_capacity = math.nan
            self.pub_batt.publish(b)

        def _heartbeat(self):
            self.link.send_heartbeat()
            self.link.send_timesync()

        # -- diagnostics ----------------------------------------------------------------------
        def _diagnostics(self):
            level, message, values = self.session.diagnostics(
                self.link.stats, self.link.signing, self.cfg.path, self.forwarder.reset_counter,
                self.last_setpoint_error)
            status = DiagnosticStatus(level=getattr(DiagnosticStatus, level),
                                      name=f"{NODE_NAME}: {self.get_fully_qualified_name()}",
                                      message=message, hardware_id=self.cfg["connection.url"],
                                      values=[KeyValue(key=k, value=v) for k, v in values])
            msg = DiagnosticArray(status=[status])
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub_diag.publish(msg)

        def destroy_node(self):
            self.link.close()
            super().destroy_node()

    return MavlinkBridge, rclpy


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``mavlink_bridge``; takes the usual ``--ros-args ...``."""
    MavlinkBridge, _ = make_node_class()
    return run_node(NODE_NAME, MavlinkBridge, args, start_failures={LinkError: EXIT_LINK})


if __name__ == "__main__":
    sys.exit(main())
