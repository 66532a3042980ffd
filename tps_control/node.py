"""``tps_controller``: the thin rclpy shell around the TPS controllers (see docs/interfaces.md).

Parameters are specified in tps_control.app.config, odometry acceptance in
tps_control.app.odom_gate, the output decision and limits in tps_control.app.safety, the modes in
tps_control.app.supervisor and the systems in tps_control.app.systems; this module only declares,
subscribes, publishes and times. With ``trigger: odometry`` the controller is evaluated
once a mocap frame is complete (every input has an accepted odometry with the vehicle's
newest stamp), else on a timer at rate_hz; every setpoint's header.stamp is the stamp of
the vehicle odometry used, and the control law's time is that stamp too (t = stamp - the
stamp at controller/start): state and reference belong to the same instant, and a
replayed flight evaluates at the same t. The node clock only ages the inputs. With
``yaw_reference_topic`` the yaw reference comes from that topic while it is fresh
(trajectories.ExternalYaw), e.g. from a sync_agent synchronizing headings.

Exit codes: 0 after SIGINT/SIGTERM, 2 invalid or missing parameter (the message names it).
"""
from __future__ import annotations

import math
import sys
import time
from typing import List, Optional

from tps_control.app.config import COMMON_PARAMS, TRAJECTORY_PARAMS, load_config
from tps_shell import cdr, stamps
from tps_shell.params import ConfigError
from tps_shell.runtime import EXIT_BAD_PARAMETER, EXIT_OK, LogThrottle, run_node  # noqa: F401

NODE_NAME = "tps_controller"
DIAGNOSTICS_PERIOD_S = 1.0
FALLBACK_RATE_HZ = 50.0     # the timer's rate with trigger: odometry


def make_node_class():
    """Import rclpy lazily (the pure modules never need it) and define the node class."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from std_msgs.msg import Bool, Float64, Float64MultiArray, String
    from std_srvs.srv import Trigger

    from tps_control.app import safety
    from tps_control.app.odom_gate import OdometryGate, Rejected
    from tps_control.app.supervisor import Supervisor
    from tps_control.app.systems import COMMON_STATE_LABELS, adapter_class
    from tps_shell import qos
    from tps_shell.ros_params import declare

    sensor_qos, setpoint_qos, latched_qos, state_qos = (qos.sensor(5), qos.sensor(1), qos.latched(1),
                                                        qos.sensor(10))

    class ControllerNode(Node):
        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            # the system first: it says which adapter's parameters exist
            raw = declare(self, [p for p in COMMON_PARAMS if p.name == "system"])
            if raw["system"] is None:
                raise ConfigError("system", "missing: it has no default, set it (see "
                                  "config/controller_*.yaml)")
            Adapter = adapter_class(raw["system"])
            raw.update(declare(self, [p for p in (*COMMON_PARAMS, *Adapter.params, *TRAJECTORY_PARAMS)
                                      if p.name != "system"]))
            cfg = load_config(raw, Adapter.params, self.get_namespace())
            self.cfg = cfg
            self.adapter = Adapter(cfg)
            self.sup = Supervisor(cfg.trajectory, cfg.land_z, cfg.land_speed, cfg.land_tolerance)
            self.level = cfg.output_level
            self._setup_io(cfg, Adapter)
            self._published_status = self._published_request = None
            self._compute_s: list[float] = []
            self._counts = {"published": 0, "withheld": 0, "core_errors": 0, "sat_thrust": 0,
                            "sat_tilt": 0}
            self._last_core_error = ""
            self._throttle = LogThrottle()
            self._publish_mode()
            self.get_logger().info(
                f"system={cfg.system} output_level={self.level} rate_hz={cfg.rate_hz} "
                f"odom={self.gates['vehicle'].topic} body_frame={cfg.body_frame} "
                f"trajectory={cfg.trajectory_spec}")

        # -- wiring ----------------------------------------------------------------------
        def _setup_io(self, cfg, Adapter):
            resolve = self.resolve_topic_name
            self.gates = {"vehicle": OdometryGate(cfg.checks, cfg.body_frame, resolve(cfg.odom_topic))}
            for name in Adapter.inputs[1:]:      # 'load', or another vehicle: its own parameters
                topic = cfg.load_odom_topic if name == "load" else cfg.values[f"{name}_odom_topic"]
                self.gates[name] = OdometryGate(cfg.checks, cfg.values[f"{name}_frame"], resolve(topic))
            for name, gate in self.gates.items():   # raw: unpacked by tps_shell.cdr
                self.create_subscription(Odometry, gate.topic, lambda m, g=gate: self._on_odom(g, m),
                                         sensor_qos, raw=True)
            self.tracking_lost = {}
            for topic in cfg.tracking_lost_topics:
                full = resolve(topic)
                self.tracking_lost[full] = None
                self.create_subscription(Bool, full, lambda m, t=full: self._on_lost(t, m), latched_qos)
            if self.level == "thrust_rates":
                self.setpoint_pub = self.create_publisher(TwistStamped, "setpoint/thrust_rates",
                                                          setpoint_qos)
            else:
                name = "setpoint/force" if self.level == "force" else "setpoint/thrust_torque"
                self.setpoint_pub = self.create_publisher(WrenchStamped, name, setpoint_qos)
            # further vehicles of the system (force level): one stream each, same limits and stamp
            self.other_pubs = [self.create_publisher(WrenchStamped, cfg.values[f"{name}_setpoint_topic"],
                                                     setpoint_qos) for name in Adapter.outputs]
            # a manipulator's torque goes to the plant's joint input (the autopilot has none)
            self.joint_pub = None
            if "joint_torque_topic" in cfg.values:
                self.joint_pub = self.create_publisher(WrenchStamped, cfg.values["joint_torque_topic"], setpoint_qos)
                self.joint_enc = cdr.Vector6StampedEncoder(cfg.checks.world_frame)
            if cfg.values.get("load_mass_topic") and hasattr(self.adapter, "set_load_mass"):
                self.create_subscription(Float64, cfg.values["load_mass_topic"], self._on_load_mass,
                                         qos.reliable(10))
            # setpoints and state rows go out serialized (tps_shell.cdr): same bytes, no
            # Python message object per evaluation
            self.setpoint_enc = cdr.Vector6StampedEncoder(
                cfg.checks.world_frame if self.level == "force" else cfg.body_frame)
            self.state_pub = self.create_publisher(Float64MultiArray, "controller/state", state_qos)
            self.status_pub = self.create_publisher(String, "controller/status", latched_qos)
            self.request_pub = self.create_publisher(String, "controller/abort", latched_qos)
            self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", qos.reliable(10))
            labels = COMMON_STATE_LABELS + Adapter.state_labels
            self.state_enc = cdr.Float64MultiArrayEncoder(",".join(labels), len(labels))
            for srv, handler in (("start", self.sup.start), ("hold", self.sup.hold),
                                 ("land", self.sup.land)):
                self.create_service(Trigger, f"controller/{srv}",
                                    lambda req, res, h=handler, s=srv: self._on_service(s, h, res))
            self.create_service(Trigger, "controller/reset_estimator", self._on_reset)
            self._last_frame_ns = self._evaluated_ns = None
            self._external_yaw = self._yaw_ref = None
            if cfg.values["yaw_reference_topic"]:
                self.create_subscription(Vector3Stamped, cfg.values["yaw_reference_topic"],
                                         self._on_yaw_reference, sensor_qos)
            # odometry trigger: the timer only keeps the stale check going; at 50 Hz it decides
            # within 20 ms and costs a quarter of a 200 Hz timer
            timer_hz = cfg.rate_hz if cfg.trigger == "timer" else min(cfg.rate_hz, FALLBACK_RATE_HZ)
            self.create_timer(1.0 / timer_hz, self._on_timer)
            self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)

        def _now(self) -> float:
            return stamps.now_s(self)

        # -- inputs ------------------------------------------------------------------------
        def _on_odom(self, gate, raw):
            m = cdr.decode_odometry(raw)
            now = self._now()      # once per callback: rclpy's Clock.now costs a few us
            try:
                gate.offer(now, m.stamp.ns, m.frame_id, m.child_frame_id, m.position,
                           m.orientation, m.linear, m.angular)
            except Rejected as err:
                if self._throttle(("rejected", gate.topic)):
                    self.get_logger().warning(f"rejected odometry ({err.reason}): {err}")
                return
            if self.cfg.trigger == "odometry" and self._frame_complete():
                self._tick(now)

        def _frame_complete(self) -> bool:
            """Every input holds a sample of the vehicle's newest stamp (mocap frames carry
            all bodies at one capture time; the last body to arrive completes the frame)."""
            vehicle = self.gates["vehicle"].latest
            if vehicle is None or vehicle.stamp_ns == self._last_frame_ns:
                return False
            if any(g.latest is None or g.latest.stamp_ns != vehicle.stamp_ns
                   for g in self.gates.values()):
                return False
            self._last_frame_ns = vehicle.stamp_ns
            return True

        def _on_lost(self, topic, msg):
            self.tracking_lost[topic] = bool(msg.data)

        def _samples(self):
            return {name: g.latest for name, g in self.gates.items()}

        def _verdict(self, now):
            by_topic = {g.topic: g.latest for g in self.gates.values()}
            return safety.assess(now, by_topic, self.cfg.checks.timeout, self.tracking_lost,
                                 self.cfg.limits, self.cfg.checks.max_future)

        def _anchor(self):
            return self.adapter.anchor(self._samples())

        # -- the control tick --------------------------------------------------------------
        def _on_timer(self):
            # odometry trigger: the timer only moves the supervisor (stale inputs -> hold
            # request); evaluations come from complete frames alone, so which samples a setpoint
            # is computed from never depends on when a timer fired (lock-step SITL relies on it)
            self._tick(self._now(), evaluate=self.cfg.trigger == "timer")

        def _control_time(self, now) -> float:
            """The law's time base: the newest vehicle stamp (the node clock before any)."""
            latest = self.gates["vehicle"].latest
            return now if latest is None else latest.stamp

        def _tick(self, now, evaluate=True):
            tc = self._control_time(now)
            vehicle = self.gates["vehicle"].latest
            verdict = self._verdict(now)
            fresh = self.cfg.trigger == "timer" or vehicle is None or vehicle.stamp_ns != self._evaluated_ns
            w = self.sup.withheld
            if w is not None and w.key == "core" and verdict.action == safety.OK and not (fresh and evaluate):
                self._publish_mode()   # the core refused: that stands until it evaluates a new sample
                return
            traj = self.sup.trajectory
            self.sup.tick(tc, verdict, self._anchor)
            self._adopt_trajectory(traj)
            if self._external_yaw is not None:
                self._external_yaw.now(tc)
            if self.sup.output:
                if fresh and evaluate:
                    self._evaluated_ns = vehicle.stamp_ns   # odometry trigger: once per sample
                    self._compute_and_publish(tc, now)
            elif self.sup.mode != "IDLE" and evaluate:
                self._counts["withheld"] += 1
            self._publish_mode()

        def _adopt_trajectory(self, before):
            """Give the adapter the supervisor's trajectory when it changed (from ``before``)."""
            if self.sup.trajectory is not before and self.sup.trajectory is not None:
                self.adapter.set_trajectory(self._with_yaw_reference(self.sup.trajectory))

        def _with_yaw_reference(self, trajectory):
            """The trajectory, its yaw replaced by the external reference while that is fresh."""
            if not self.cfg.values["yaw_reference_topic"]:
                return trajectory
            from tps_control.trajectories import ExternalYaw
            self._external_yaw = ExternalYaw(trajectory, self.cfg.values["yaw_reference_timeout_s"])
            if self._yaw_ref is not None:
                self._external_yaw.reference(*self._yaw_ref)
            return self._external_yaw

        def _on_yaw_reference(self, msg):
            ref = (stamps.to_s(msg.header.stamp), msg.vector.x, msg.vector.y)
            if not all(map(math.isfinite, ref)):
                if self._throttle("yaw_reference"):
                    self.get_logger().warning(f"dropped a non-finite yaw reference {ref}")
                return
            self._yaw_ref = ref
            if self._external_yaw is not None:
                self._external_yaw.reference(*ref)

        def _compute_and_publish(self, tc, now):
            t = self.sup.time(tc)
            samples = self._samples()
            c0 = time.perf_counter()
            try:
                self.adapter.set_mode(self.sup.mode)
                cmd = self.adapter.compute(t, samples)
                lim = safety.limit(cmd.force_world, cmd.thrust, self.cfg.limits,
                                   shape_force=self.level == "force")
                out = self._setpoint_values(cmd, lim)
                others = [safety.limit(o.force_world, o.thrust, self.cfg.limits, shape_force=True)
                          for o in cmd.others]
                other_out = [(*o_lim.force_world, o.yaw_reference) for o, o_lim in zip(cmd.others, others)]
                state = (t, samples["vehicle"].stamp, now - samples["vehicle"].stamp,
                         lim.thrust, lim.tilt, float(lim.thrust_saturated),
                         float(lim.tilt_saturated), *cmd.monitor)
                if len(other_out) != len(self.other_pubs):
                    raise ValueError(f"{len(other_out)} further setpoints for {len(self.other_pubs)} outputs")
                joint = () if cmd.joint_torque is None else tuple(float(x) for x in cmd.joint_torque)
                if not all(map(math.isfinite, (*out, *state, *(x for o in other_out for x in o), *joint))):
                    raise ValueError(f"non-finite output {out} {other_out} {joint} / state {state}")
            except ValueError as err:  # ControllerInputError, ControllerDomainError, ...
                self._counts["core_errors"] += 1
                self._last_core_error = str(err)
                if self._throttle("core"):
                    self.get_logger().error(f"controller error, output withheld: {err}")
                self.sup.fault(str(err))
                return
            self._compute_s.append(time.perf_counter() - c0)
            sec, nsec = stamps.split_ns(samples["vehicle"].stamp_ns)
            if joint and self.joint_pub is not None:    # torque field: the manipulator's torque, world
                self.joint_pub.publish(self.joint_enc.encode(sec, nsec, (0.0, 0.0, 0.0), joint))
            self._publish_setpoint(out, samples["vehicle"].stamp_ns)
            for pub, o, o_lim in zip(self.other_pubs, other_out, others):
                pub.publish(self.setpoint_enc.encode(sec, nsec, o[:3], (0.0, 0.0, o[3])))
                self._counts["sat_thrust"] += o_lim.thrust_saturated
                self._counts["sat_tilt"] += o_lim.tilt_saturated
            self.state_pub.publish(self.state_enc.encode(state))
            self._counts["published"] += 1
            self._counts["sat_thrust"] += lim.thrust_saturated
            self._counts["sat_tilt"] += lim.tilt_saturated

        def _setpoint_values(self, cmd, lim):
            if self.level == "force":
                return (*lim.force_world, cmd.yaw_reference)
            if self.level == "thrust_rates":
                return (lim.thrust, *cmd.body_rates)
            return (lim.thrust, *cmd.torque)

        def _publish_setpoint(self, out, ns):
            sec, nsec = stamps.split_ns(ns)
            if self.level == "thrust_rates":    # re-purposed linear.z: collective thrust (N)
                first, second = (0.0, 0.0, out[0]), out[1:]
            elif self.level == "force":         # re-purposed torque.z: yaw reference psi_star (rad)
                first, second = out[:3], (0.0, 0.0, out[3])
            else:
                first, second = (0.0, 0.0, out[0]), out[1:]
            self.setpoint_pub.publish(self.setpoint_enc.encode(sec, nsec, first, second))

        # -- status, request, diagnostics -----------------------------------------------------
        def _publish_mode(self):
            if self.sup.status_key != self._published_status:
                self._published_status = self.sup.status_key
                self.status_pub.publish(String(data=self.sup.status))
                self.get_logger().info(f"status: {self.sup.status}")
            if self.sup.request_key != self._published_request:
                self._published_request = self.sup.request_key
                self.request_pub.publish(String(data=self.sup.request))
                if self.sup.request != "NONE":
                    self.get_logger().warning(f"request: {self.sup.request}")

        def _on_service(self, name, handler, response):
            now = self._now()
            traj = self.sup.trajectory
            ok, message = handler(self._control_time(now), self._verdict(now), self._anchor)
            self._adopt_trajectory(traj)
            self._publish_mode()
            response.success, response.message = ok, message
            self.get_logger().info(f"controller/{name}: success={ok} {message}")
            return response

        def _on_load_mass(self, msg):
            """A grasp or a release: the manipulator law's end mass follows."""
            try:
                what = self.adapter.set_load_mass(msg.data)
            except ValueError as err:
                self.get_logger().warning(f"end mass on {self.cfg.values['load_mass_topic']} refused: {err}")
                return
            self.get_logger().info(f"{what} ({self.cfg.values['load_mass_topic']})")

        def _on_reset(self, request, response):
            response.success, response.message = self.adapter.reset_estimator()
            return response

        def _publish_diagnostics(self):
            now = self._now()
            level = (DiagnosticStatus.ERROR if self.sup.mode == "ABORT"
                     else DiagnosticStatus.WARN if (self.sup.withheld is not None
                                                    or any(g.rejected for g in self.gates.values()))
                     else DiagnosticStatus.OK)
            values = [("mode", self.sup.mode), ("status", self.sup.status),
                      ("request", self.sup.request)]
            for g in self.gates.values():
                age = g.age(now)
                values += [(f"{g.topic} age_s", "none" if age is None else f"{age:.4f}"),
                           (f"{g.topic} accepted", str(g.accepted))]
                values += [(f"{g.topic} rejected {r}", str(n)) for r, n in sorted(g.rejected.items())]
                if g.last_rejection:
                    values.append((f"{g.topic} last rejection", g.last_rejection))
            values += [(f"{t} tracking_lost", "unknown" if v is None else str(v))
                       for t, v in self.tracking_lost.items()]
            values += [(k, str(v)) for k, v in self._counts.items()]
            if self._last_core_error:
                values.append(("last controller error", self._last_core_error))
            if self._compute_s:
                s = sorted(self._compute_s)
                values += [("compute median_us", f"{1e6 * s[len(s) // 2]:.1f}"),
                           ("compute max_us", f"{1e6 * s[-1]:.1f}")]
                self._compute_s.clear()
            status = DiagnosticStatus(level=level, name=f"{NODE_NAME}: {self.get_fully_qualified_name()}",
                                      message=self.sup.status, hardware_id=self.cfg.body_frame,
                                      values=[KeyValue(key=k, value=v) for k, v in values])
            msg = DiagnosticArray(status=[status])
            msg.header.stamp = self.get_clock().now().to_msg()
            self.diag_pub.publish(msg)

    return ControllerNode, rclpy


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``tps_controller``; takes the usual ``--ros-args ...``."""
    ControllerNode, _ = make_node_class()
    return run_node(NODE_NAME, ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
