"""``mavlink_bridge``: ROS setpoints and mocap -> ArduPilot over MAVLink, telemetry back.

A thin shell around tps_sim_bridge.bridge (see README, Interface): parameters in
bridge.config, encoding in bridge.setpoints / bridge.extnav, arming checks in
bridge.preflight, the failsafe ladder in bridge.failsafe, commands in bridge.commands, the
pymavlink link in bridge.link. Setpoints are encoded and sent inside their subscription
callback (lowest latency); one timer drains incoming MAVLink. Services are coroutines that
answer only after COMMAND_ACK (or after the retries time out).

Exit codes: 0 after SIGINT/SIGTERM, 2 invalid or missing parameter (the message names it),
3 the link could not be opened.
"""
from __future__ import annotations

import math
import statistics
import sys
import time
from typing import List, Optional

from tps_control.node_runtime import EXIT_BAD_PARAMETER, EXIT_OK, run_node, spin_until_signalled  # noqa: F401

from .bridge import commands, extnav, preflight, setpoints
from .bridge.config import BOOL, DOUBLE, DOUBLE_ARRAY, INT, REQUIRED, SPECS, STRING, ConfigError, load
from .bridge.failsafe import Inputs, Ladder
from .bridge.link import Link, LinkError, mavlink, read_signing_key

NODE_NAME = "mavlink_bridge"
EXIT_LINK = 3
ON_GROUND_M = 0.3   # altitude below which an arm is "on the ground": wait for the take-off
HOLD_RESEND_S = 0.5  # the stale rung repeats its position hold: one lost datagram must not leave
                     # the last thrust+rate target acting open loop until GUID_TIMEOUT
SEVERITY = {0: "error", 1: "error", 2: "error", 3: "error", 4: "warning", 5: "info", 6: "info", 7: "debug"}
MAV_STATE = {0: "UNINIT", 1: "BOOT", 2: "CALIBRATING", 3: "STANDBY", 4: "ACTIVE", 5: "CRITICAL",
             6: "EMERGENCY", 7: "POWEROFF", 8: "FLIGHT_TERMINATION"}


def make_node_class():
    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor)
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.task import Future
    from sensor_msgs.msg import BatteryState
    from std_msgs.msg import Bool, String
    from std_srvs.srv import Trigger

    from tps_control.geometry import quat_to_rot, rot_to_quat
    from . import frames_ned

    T = Parameter.Type
    ros_type = {DOUBLE: T.DOUBLE, INT: T.INTEGER, BOOL: T.BOOL, STRING: T.STRING,
                DOUBLE_ARRAY: T.DOUBLE_ARRAY}
    sensor_qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                            history=HistoryPolicy.KEEP_LAST, depth=5)
    latched = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    events_qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                            depth=50, durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def stamp_s(st) -> float:
        return st.sec + 1e-9 * st.nanosec

    class MavlinkBridge(Node):
        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            raw = {s.name: self._declare(s) for s in SPECS}
            self.cfg = cfg = load(raw)
            key = read_signing_key(cfg.key_file) if cfg.key_file else None
            self.link = Link(cfg["connection.url"], cfg["connection.baud"], cfg["source_system"],
                             cfg["source_component"], cfg["target_system"], cfg["target_component"], key)
            del key
            self.body_frame = cfg["body_frame"] or f"{self.get_namespace().strip('/')}/base_link".lstrip("/")
            self.ladder = Ladder(cfg.ladder)
            self.inputs = Inputs()
            self.tracker = commands.CommandTracker(cfg["command_timeout_s"], cfg["command_retries"])
            self.forwarder = extnav.Forwarder(cfg["extnav.rate_hz"])
            self.params: dict[str, float] = {}
            self._param_waits: list = []   # (name, future, deadline, attempts)
            self.armed = False
            self.mode = "UNKNOWN"
            self.voltage: Optional[float] = None
            self.yaw_enu = 0.0
            self.last_extnav_t: Optional[float] = None
            self.origin_sent = False
            self.counts = {k: 0 for k in ("setpoints_in", "setpoints_sent", "setpoints_stale",
                                          "setpoints_invalid", "setpoints_withheld", "saturated",
                                          "extnav_sent", "odom_invalid", "statustext", "holds_sent")}
            self.last_setpoint_error = ""
            self.holdable = False   # setpoints went out since the last take-off request / hold
            self.hold: Optional[setpoints.PositionTarget] = None   # the stale rung's anchor
            self.hold_sent_t = 0.0
            self.takeoff_alt: Optional[float] = None   # set while a GUIDED take-off is climbing
            self.altitude: Optional[float] = None
            self.climb_rate = 0.0
            self._attitude = None
            self._setup_io()

        def _declare(self, s):
            d = ParameterDescriptor(description=s.description)
            if s.kind == DOUBLE and s.lo is not None:
                d.floating_point_range = [FloatingPointRange(from_value=float(s.lo), to_value=float(s.hi))]
            elif s.kind == INT and s.lo is not None:
                d.integer_range = [IntegerRange(from_value=int(s.lo), to_value=int(s.hi), step=1)]
            if s.choices:
                d.additional_constraints = "one of: " + ", ".join(s.choices)
            kind = ros_type[s.kind]
            default = None if s.default is REQUIRED else s.default
            try:
                if default is None or s.kind == DOUBLE_ARRAY:   # [] would be typed BYTE_ARRAY
                    p = self.declare_parameter(s.name, kind, d)
                else:
                    p = self.declare_parameter(s.name, default, d)
            except Exception as err:  # type mismatch or out of range from a YAML file / -p
                raise ConfigError(s.name, str(err)) from None
            v = p.value
            if v is None and s.kind == DOUBLE_ARRAY:
                v = default
            if s.kind == DOUBLE and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            return list(v) if s.kind == DOUBLE_ARRAY and v is not None else v

        # -- set-up -------------------------------------------------------------------------
        def _setup_io(self):
            cfg = self.cfg
            if cfg.path == "rates":
                self.create_subscription(TwistStamped, "setpoint/thrust_rates", self._on_rates, sensor_qos)
            else:
                self.create_subscription(WrenchStamped, "setpoint/force", self._on_force, sensor_qos)
            self.create_subscription(Odometry, "odom", self._on_odom, sensor_qos)
            self.create_subscription(Bool, "tracking_lost", self._on_tracking_lost, latched)
            self.create_subscription(String, "controller/abort", self._on_abort, latched)
            self.pub_armed = self.create_publisher(Bool, "mavlink/armed", latched)
            self.pub_mode = self.create_publisher(String, "mavlink/mode", latched)
            self.pub_status = self.create_publisher(String, "mavlink/system_status", latched)
            self.pub_odom = self.create_publisher(Odometry, "mavlink/odom", sensor_qos)
            self.pub_batt = self.create_publisher(BatteryState, "mavlink/battery", sensor_qos)
            self.pub_failsafe = self.create_publisher(String, "mavlink/failsafe", events_qos)
            self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
            # services are coroutines awaiting COMMAND_ACK: in the default (mutually exclusive)
            # group a pending one would block the timers that read the ACK, and one another
            self._srv_group = ReentrantCallbackGroup()
            for name, handler in (("arm", self._srv_arm), ("disarm", self._srv_simple(commands.disarm)),
                                  ("emergency_stop", self._srv_simple(commands.emergency_stop)),
                                  ("takeoff", self._srv_takeoff),
                                  ("land", self._srv_simple(lambda: commands.set_mode("LAND")))):
                self.create_service(Trigger, f"mavlink/{name}", handler, callback_group=self._srv_group)
            for mode in ("GUIDED", "LAND", "BRAKE", "STABILIZE", "LOITER", "ALT_HOLD", "RTL"):
                self.create_service(Trigger, f"mavlink/set_mode/{mode.lower()}",
                                    self._srv_simple(lambda m=mode: commands.set_mode(m)),
                                    callback_group=self._srv_group)
            self._published = {}
            self.create_timer(1.0 / cfg["poll_rate_hz"], self._poll)
            self.create_timer(1.0 / cfg["heartbeat_rate_hz"], self._heartbeat)
            self.create_timer(cfg["diagnostics_period_s"], self._diagnostics)
            self._heartbeat()

        def _now(self) -> float:
            return self.get_clock().now().nanoseconds * 1e-9

        # -- setpoints ------------------------------------------------------------------------
        def _accept_setpoint(self, header) -> bool:
            self.counts["setpoints_in"] += 1
            now = self._now()
            age = now - stamp_s(header.stamp)
            if age > self.cfg["setpoint_max_age_s"]:
                self.counts["setpoints_stale"] += 1
                return False
            self.inputs.last_setpoint_t = now
            self._step(now)
            if self.takeoff_alt is not None:
                # a SET_ATTITUDE_TARGET would end ArduPilot's take-off: wait until it is done
                done = (self.altitude is not None and self.altitude >= self.takeoff_alt - 0.05
                        and abs(self.climb_rate) < 0.3)
                if done:
                    self.get_logger().info(f"take-off complete at {self.altitude} m: forwarding setpoints")
                    self.takeoff_alt = None
                else:
                    self.counts["setpoints_withheld"] += 1
                    return False
            if not self.ladder.forwarding:
                self.counts["setpoints_withheld"] += 1
                return False
            return True

        def _encode_failed(self, err):
            self.counts["setpoints_invalid"] += 1
            if str(err) != self.last_setpoint_error:
                self.get_logger().error(f"setpoint dropped: {err}")
            self.last_setpoint_error = str(err)

        def _on_rates(self, msg):
            if not self._accept_setpoint(msg.header):
                return
            w = msg.twist.angular
            try:
                t = setpoints.rates_target(msg.twist.linear.z, (w.x, w.y, w.z), self.cfg.model, self.voltage)
            except ValueError as err:
                return self._encode_failed(err)
            self._send_attitude(t)

        def _on_force(self, msg):
            if not self._accept_setpoint(msg.header):
                return
            f = msg.wrench.force
            force, yaw = (f.x, f.y, f.z), msg.wrench.torque.z   # torque.z re-purposed: psi_star
            try:
                if self.cfg.path == "attitude":
                    self._send_attitude(setpoints.force_attitude_target(force, yaw, self.cfg.model, self.voltage))
                elif self.cfg.path == "accel":
                    a = setpoints.accel_target(force, self.cfg["vehicle_mass_kg"])
                    self.link.mav.set_position_target_local_ned_send(
                        self._boot_ms(), self.cfg["target_system"], self.cfg["target_component"],
                        a.coordinate_frame, a.type_mask, 0, 0, 0, 0, 0, 0, *a.accel_ned, 0, 0)
                    self.counts["setpoints_sent"] += 1
                    self.holdable = True
                else:
                    rc = setpoints.rc_override(force, yaw, self.yaw_enu, self.cfg.model, self.cfg.rc, self.voltage)
                    self.counts["saturated"] += rc.saturated
                    self.link.mav.rc_channels_override_send(
                        self.cfg["target_system"], self.cfg["target_component"],
                        rc.roll, rc.pitch, rc.throttle, rc.yaw, 65535, 65535, 65535, 65535)
                    self.counts["setpoints_sent"] += 1
                    self.holdable = True
            except ValueError as err:
                self._encode_failed(err)

        def _send_attitude(self, t):
            setpoints.check_attitude_mask(t.type_mask)
            self.counts["saturated"] += t.saturated
            self.link.mav.set_attitude_target_send(
                self._boot_ms(), self.cfg["target_system"], self.cfg["target_component"], t.type_mask,
                list(t.q_wxyz), *t.body_rates_frd, t.thrust)
            self.counts["setpoints_sent"] += 1
            self.holdable = True

        def _boot_ms(self) -> int:
            return int(time.monotonic() * 1000) & 0xFFFFFFFF

        # -- mocap ----------------------------------------------------------------------------
        def _on_odom(self, msg):
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            try:
                R = quat_to_rot(np.array((q.x, q.y, q.z, q.w)))
            except ValueError:
                self.counts["odom_invalid"] += 1
                return
            self.yaw_enu = math.atan2(R[1, 0], R[0, 0])
            self.inputs.last_mocap_t = ns * 1e-9
            self.inputs.position_enu = (p.x, p.y, p.z)
            if not self.cfg["extnav.enabled"] or not self.forwarder.due(ns):
                return
            v, w = msg.twist.twist.linear, msg.twist.twist.angular
            kind = self.cfg["extnav.message"]
            try:
                if kind in ("vision", "both"):
                    e = extnav.vision_position(ns, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w),
                                               msg.pose.covariance, self.forwarder.reset_counter)
                    self.link.mav.vision_position_estimate_send(e.usec, *e.xyz_ned, *e.rpy, e.covariance,
                                                                e.reset_counter)
                if kind in ("odometry", "both"):
                    o = extnav.odometry(ns, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w), (v.x, v.y, v.z),
                                        (w.x, w.y, w.z), msg.pose.covariance, msg.twist.covariance,
                                        self.forwarder.reset_counter)
                    self.link.mav.odometry_send(o.time_usec, o.frame_id, o.child_frame_id, *o.xyz_ned,
                                                list(o.q_wxyz), *o.vel_frd, *o.rates_frd,
                                                o.pose_covariance, o.velocity_covariance,
                                                o.reset_counter, o.estimator_type, o.quality)
            except ValueError as err:
                self.counts["odom_invalid"] += 1
                self.get_logger().warning(f"odometry not forwarded: {err}")
                return
            self.counts["extnav_sent"] += 1
            self.last_extnav_t = self._now()

        def _on_tracking_lost(self, msg):
            self.inputs.tracking_lost = bool(msg.data)
            self.forwarder.tracking(bool(msg.data))
            self._step(self._now())

        def _on_abort(self, msg):
            self.inputs.abort_request = msg.data
            self._step(self._now())

        # -- failsafe ladder ------------------------------------------------------------------
        def _step(self, now):
            hb = self.link.last_heartbeat_t
            self.inputs.last_heartbeat_t = None if hb is None else now - (time.monotonic() - hb)
            self.inputs.armed = self.armed
            for tr in self.ladder.update(now, self.inputs):
                text = str(tr)
                self._log("warning" if tr.command or tr.to == "LINK_LOST" else "info", f"failsafe {text}")
                self.pub_failsafe.publish(String(data=text))
                # only after setpoints went out: a stream that never started has nothing to hold
                if tr.to == "SETPOINT_STALE" and self.holdable and self._may_hold():
                    self._send_hold()
                if tr.command:
                    cmd = commands.set_mode(tr.command)
                    self.tracker.pending.pop(cmd.command, None)   # the failsafe mode wins
                    self.tracker.start(cmd, None, time.monotonic())

        def _may_hold(self) -> bool:
            # GUIDED only (ArduPilot ignores position targets elsewhere), never during a
            # take-off (a new target would end it)
            return self.mode == "GUIDED" and self.takeoff_alt is None

        def _send_hold(self):
            if self.inputs.position_enu is None:
                self._log("warning", "setpoint stream stale: no mocap position to hold; "
                          "GUID_TIMEOUT levels and holds altitude after the last setpoint")
                return
            self.hold = setpoints.hold_position_target(self.inputs.position_enu, self.yaw_enu)
            self.holdable = False                  # one anchor per stale episode
            self._put_hold(time.monotonic())
            x, y, z = self.inputs.position_enu
            self._log("warning", f"setpoint stream stale: sent a position hold at ({x:.2f}, {y:.2f}, "
                      f"{z:.2f}) m ENU, yaw {math.degrees(self.yaw_enu):.1f} deg, repeated every "
                      f"{HOLD_RESEND_S} s; ArduPilot's position controller holds until the stream resumes")

        def _put_hold(self, mono):
            h = self.hold
            self.link.mav.set_position_target_local_ned_send(
                self._boot_ms(), self.cfg["target_system"], self.cfg["target_component"],
                h.coordinate_frame, h.type_mask, *h.position_ned, 0, 0, 0, 0, 0, 0, h.yaw_ned, 0)
            self.counts["holds_sent"] += 1
            self.hold_sent_t = mono

        def _repeat_hold(self, mono):
            if self.hold is None:
                return
            if self.ladder.state != "SETPOINT_STALE" or not self._may_hold():
                self.hold = None                   # stream resumed, LAND, or another mode
            elif mono - self.hold_sent_t >= HOLD_RESEND_S:
                self._put_hold(mono)

        # -- incoming MAVLink -----------------------------------------------------------------
        def _poll(self):
            mono = time.monotonic()
            for msg in self.link.poll():
                handler = getattr(self, "_mav_" + msg.get_type(), None)
                if handler is not None:
                    handler(msg)
            self._repeat_hold(mono)
            for cmd, attempt in self.tracker.to_send(mono):
                self.link.mav.command_long_send(self.cfg["target_system"], self.cfg["target_component"],
                                                cmd.command, attempt, *cmd.params)
            for out in self.tracker.expired(mono):
                self._finish(out)
            for w in list(self._param_waits):
                name, fut, deadline, attempts = w
                if fut.done():
                    self._param_waits.remove(w)
                elif mono >= deadline:
                    self._param_waits.remove(w)
                    if attempts < self.cfg["command_retries"]:
                        self._request_param(name, fut, attempts + 1)
                    else:
                        fut.set_result(None)
            self._step(self._now())

        def _finish(self, out):
            if out.token is None:
                self._log("info" if out.success else "error", f"failsafe command {out.message}")
            elif not out.token.done():
                out.token.set_result(out)

        def _mav_HEARTBEAT(self, m):
            if m.get_srcComponent() != self.cfg["target_component"]:
                return
            armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            mode = commands.MODE_NAMES.get(m.custom_mode, f"MODE_{m.custom_mode}")
            self._latch("armed", armed, self.pub_armed, Bool(data=armed))
            self._latch("mode", mode, self.pub_mode, String(data=mode))
            st = MAV_STATE.get(m.system_status, str(m.system_status))
            self._latch("status", st, self.pub_status, String(data=st))
            if self.armed and not armed:
                self.takeoff_alt = None            # disarmed: no take-off to wait for
            self.armed, self.mode = armed, mode
            if self.cfg["extnav.enabled"] and not self.origin_sent:
                c = self.cfg
                self.link.mav.set_gps_global_origin_send(
                    c["target_system"], int(round(c["origin.latitude_deg"] * 1e7)),
                    int(round(c["origin.longitude_deg"] * 1e7)), int(round(c["origin.altitude_m"] * 1000)),
                    time.time_ns() // 1000)
                self.origin_sent = True
                self.get_logger().info("SET_GPS_GLOBAL_ORIGIN sent")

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

        def _latch(self, key, value, pub, msg):
            if self._published.get(key) != value:
                self._published[key] = value
                pub.publish(msg)
                if key != "status":
                    self.get_logger().info(f"autopilot {key}: {value}")

        def _mav_COMMAND_ACK(self, m):
            pending = self.tracker.pending.get(m.command)
            out = self.tracker.on_ack(m.command, m.result, time.monotonic())
            if out is None:
                return
            if out.success and pending.cmd.command == commands.MAV_CMD_DO_SET_MODE:
                # ArduPilot acks after switching; the 1 Hz heartbeat may say so only later, and
                # the stale rung must not send a GUIDED hold meanwhile
                self.mode = commands.MODE_NAMES[int(pending.cmd.params[1])]
            self._finish(out)

        def _mav_STATUSTEXT(self, m):
            self.counts["statustext"] += 1
            text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
            text = text.rstrip("\x00")
            self._log(SEVERITY.get(m.severity, "info"), f"autopilot: {text}")
            self.tracker.on_statustext(text)

        def _mav_PARAM_VALUE(self, m):
            name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
            name = name.rstrip("\x00")
            self.params[name] = float(m.param_value)
            for w in list(self._param_waits):
                if w[0] == name and not w[1].done():
                    w[1].set_result(float(m.param_value))

        def _mav_SYS_STATUS(self, m):
            if m.voltage_battery not in (0, 65535):
                self.voltage = m.voltage_battery / 1000.0
                b = BatteryState(voltage=self.voltage, present=True)
                b.current = m.current_battery / 100.0 if m.current_battery >= 0 else math.nan
                b.percentage = m.battery_remaining / 100.0 if m.battery_remaining >= 0 else math.nan
                b.header.stamp = self.get_clock().now().to_msg()   # receipt time (no clock sync)
                b.temperature = b.charge = b.capacity = b.design_capacity = math.nan
                self.pub_batt.publish(b)

        def _mav_BATTERY_STATUS(self, m):
            if m.id == 0 and m.voltages[0] not in (0, 65535):
                cells = [c for c in m.voltages if c not in (0, 65535)]
                self.voltage = sum(cells) / 1000.0

        def _mav_ATTITUDE(self, m):
            self._attitude = m

        def _mav_LOCAL_POSITION_NED(self, m):
            a = self._attitude
            if a is None:
                return
            R_ned = frames_ned.rot_from_euler_zyx(a.roll, a.pitch, a.yaw)
            R = frames_ned.rot_ned_frd_to_enu_flu(R_ned)
            q = rot_to_quat(R)
            o = Odometry()
            o.header.stamp = self.get_clock().now().to_msg()   # receipt time (no clock sync)
            o.header.frame_id, o.child_frame_id = "world", self.body_frame
            pe = frames_ned.ned_to_enu((m.x, m.y, m.z))
            self.altitude, self.climb_rate = float(pe[2]), -float(m.vz)
            o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = pe.tolist()
            (o.pose.pose.orientation.x, o.pose.pose.orientation.y, o.pose.pose.orientation.z,
             o.pose.pose.orientation.w) = (float(c) for c in q)
            vb = R.T @ frames_ned.ned_to_enu((m.vx, m.vy, m.vz))
            o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z = vb.tolist()
            wb = frames_ned.frd_to_flu((a.rollspeed, a.pitchspeed, a.yawspeed))
            o.twist.twist.angular.x, o.twist.twist.angular.y, o.twist.twist.angular.z = wb.tolist()
            self.pub_odom.publish(o)

        # -- outgoing housekeeping ----------------------------------------------------------------
        def _heartbeat(self):
            self.link.send_heartbeat()
            self.link.send_timesync()

        # -- services -----------------------------------------------------------------------------
        async def _command(self, cmd):
            fut = Future()
            err = self.tracker.start(cmd, fut, time.monotonic())
            if err:
                return False, err
            out = await fut
            return out.success, out.message

        def _srv_simple(self, make):
            async def handler(request, response):
                try:
                    cmd = make()
                except ValueError as err:
                    response.success, response.message = False, str(err)
                    return response
                response.success, response.message = await self._command(cmd)
                self.get_logger().info(f"service {cmd.description}: success={response.success} {response.message}")
                return response
            return handler

        async def _srv_takeoff(self, request, response):
            alt = self.cfg["takeoff_altitude_m"]
            # withhold from the request on: a setpoint reaching ArduPilot before the command
            # makes it "flying" (land_complete false) and the take-off is refused (FAILED)
            self.takeoff_alt = alt
            self.holdable = False                  # a stream from before the take-off is void
            response.success, response.message = await self._command(commands.takeoff(alt))
            if not response.success:
                self.takeoff_alt = None
            self.get_logger().info(f"service takeoff: success={response.success} {response.message}")
            return response

        def _request_param(self, name, fut, attempts=0):
            self.link.mav.param_request_read_send(self.cfg["target_system"], self.cfg["target_component"],
                                                  name.encode(), -1)
            self._param_waits.append((name, fut, time.monotonic() + self.cfg["command_timeout_s"], attempts))

        async def _srv_arm(self, request, response):
            names = preflight.required_parameters(self.cfg.preflight)
            futs = {}
            for n in names:
                self.params.pop(n, None)
                futs[n] = Future()
                self._request_param(n, futs[n])
            for n, f in futs.items():
                await f
            age = None if self.last_extnav_t is None else self._now() - self.last_extnav_t
            refusals = preflight.check(self.params, self.cfg.preflight, age, self.cfg["extnav.timeout_s"])
            if refusals:
                response.success = False
                response.message = "arming refused: " + "; ".join(str(r) for r in refusals)
                self.get_logger().error(response.message)
                return response
            response.success, response.message = await self._command(commands.arm())
            self.get_logger().info(f"service arm: success={response.success} {response.message}")
            if response.success and (self.altitude is None or self.altitude < ON_GROUND_M):
                # a controller holding on the ground would make ArduPilot "flying" (a
                # SET_ATTITUDE_TARGET with thrust ends land_complete) and refuse the take-off
                self.takeoff_alt = self.cfg["takeoff_altitude_m"]
                self.get_logger().info("armed on the ground: setpoints withheld until mavlink/takeoff "
                                       f"has reached {self.takeoff_alt} m")
            return response

        # -- diagnostics ----------------------------------------------------------------------------
        def _diagnostics(self):
            s = self.link.stats
            now = time.monotonic()
            hb_age = None if self.link.last_heartbeat_t is None else now - self.link.last_heartbeat_t
            rtt = sorted(s.rtt_s)
            values = [("link", self.ladder.link), ("heartbeat_age_s", "none" if hb_age is None else f"{hb_age:.3f}"),
                      ("rate_hz", f"{s.rate_hz(now):.1f}"), ("loss_fraction", f"{s.loss_fraction():.4f}"),
                      ("lost", str(s.lost)), ("latency_rtt_median_ms",
                                              f"{1e3 * statistics.median(rtt):.3f}" if rtt else "none"),
                      ("foreign_sysid_ignored", str(s.foreign_sysid)), ("bad_data", str(s.bad_data)),
                      ("signature_rejected", str(s.signature_rejected)), ("signing", str(self.link.signing)),
                      ("failsafe", self.ladder.state), ("armed", str(self.armed)), ("mode", self.mode),
                      ("setpoint_path", self.cfg.path), ("extnav_reset_counter", str(self.forwarder.reset_counter))]
            values += [(k, str(v)) for k, v in self.counts.items()]
            if self.last_setpoint_error:
                values.append(("last_setpoint_error", self.last_setpoint_error))
            level = (DiagnosticStatus.ERROR if self.ladder.link == "LINK_LOST" or self.ladder.state in ("LAND", "BRAKE")
                     else DiagnosticStatus.WARN if self.ladder.state == "SETPOINT_STALE" and self.armed
                     else DiagnosticStatus.OK)
            st = DiagnosticStatus(level=level, name=f"{NODE_NAME}: {self.get_fully_qualified_name()}",
                                  message=f"{self.ladder.link} {self.ladder.state}", hardware_id=self.cfg["connection.url"],
                                  values=[KeyValue(key=k, value=v) for k, v in values])
            msg = DiagnosticArray(status=[st])
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub_diag.publish(msg)

    return MavlinkBridge, rclpy


def _spin(node, executor, signals) -> int:
    try:
        return spin_until_signalled(node, executor, signals)
    finally:
        node.link.close()


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``mavlink_bridge``; takes the usual ``--ros-args ...``."""
    MavlinkBridge, _ = make_node_class()
    return run_node(NODE_NAME, MavlinkBridge, (ConfigError,), args, _spin, {LinkError: EXIT_LINK})


if __name__ == "__main__":
    sys.exit(main())
