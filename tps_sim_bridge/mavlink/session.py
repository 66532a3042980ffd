"""The bridge's MAVLink session as a pure state machine with injected clocks (no rclpy).

What the session decides, the node only translates (ROS messages in, MAVLink bytes out):

* **autopilot state** from HEARTBEAT (armed, mode, MAV_STATE), LOCAL_POSITION_NED (altitude,
  climb rate), SYS_STATUS / BATTERY_STATUS (voltage for the thrust model), PARAM_VALUE;
* **operations** started by a service, each answered once through its ``reply(success,
  message)``: ``arm`` (PARAM_REQUEST_READ of every parameter the setpoint path relies on,
  with retries; the preflight check; COMMAND_LONG arm; an arm on the ground withholds
  setpoints until a take-off completes), ``takeoff`` (withholds from the request on),
  plain commands (mode changes, disarm, emergency stop). A command is answered on its
  COMMAND_ACK or after its retries (``commands.CommandTracker``); an accepted mode change
  sets the mode at once (the 1 Hz heartbeat says so later);
* **setpoint gating** (:meth:`Session.accept_setpoint`): too old, withheld during a
  take-off (a SET_ATTITUDE_TARGET with thrust makes ArduPilot "flying" on the ground, and
  refuses or ends the take-off), or not forwarded by the failsafe ladder;
* the **failsafe ladder** (``failsafe.Ladder``) and its commands (BRAKE / LAND), and the
  **stale hold**: on ACTIVE -> SETPOINT_STALE a position-only SET_POSITION_TARGET_LOCAL_NED
  at the last mocap position and heading (``setpoints.hold_position_target``), repeated
  every ``hold_resend_s`` while stale, in GUIDED, outside a take-off, and only after
  setpoints went out since the last take-off request (a stream that never started has
  nothing to hold);
* the EKF origin (SET_GPS_GLOBAL_ORIGIN once, at the first heartbeat).

Clocks: ``node_clock()`` (s) is the node's ROS clock (sim time under use_sim_time): setpoint
and mocap ages, the ladder. ``wall_clock()`` (s, monotonic) times the link: command and
parameter retries, hold repeats, heartbeat age. MAVLink goes out through :attr:`outbox`,
a list of (pymavlink message name, keyword fields) the node sends with
``getattr(mav, name + "_send")(**fields)``; what the node logs or publishes is in
:attr:`events`: ("log", level, text), ("failsafe", text), ("state", key, value).
"""
from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Callable, Optional

from tps_sim_bridge.mavlink import commands, preflight, setpoints
from tps_sim_bridge.mavlink.dialect import enum_name, mavlink
from tps_sim_bridge.mavlink.failsafe import Inputs, Ladder, LadderConfig

ON_GROUND_M = 0.3       # an arm below this altitude is "on the ground": wait for the take-off
TAKEOFF_DONE_M = 0.05   # a take-off is complete within this of its altitude ...
TAKEOFF_DONE_MPS = 0.3  # ... and slower than this
# MAV_SEVERITY -> our log level: EMERGENCY..ERROR are errors, WARNING a warning, DEBUG debug
SEVERITY = {mavlink.MAV_SEVERITY_EMERGENCY: "error", mavlink.MAV_SEVERITY_ALERT: "error",
            mavlink.MAV_SEVERITY_CRITICAL: "error", mavlink.MAV_SEVERITY_ERROR: "error",
            mavlink.MAV_SEVERITY_WARNING: "warning", mavlink.MAV_SEVERITY_NOTICE: "info",
            mavlink.MAV_SEVERITY_INFO: "info", mavlink.MAV_SEVERITY_DEBUG: "debug"}
COUNTS = ("setpoints_in", "setpoints_sent", "setpoints_stale", "setpoints_invalid",
          "setpoints_withheld", "saturated", "extnav_sent", "odom_invalid", "statustext",
          "holds_sent")


@dataclass(frozen=True)
class SessionConfig:
    target_system: int = 1
    target_component: int = 1
    setpoint_max_age_s: float = 0.2
    takeoff_altitude_m: float = 1.0
    command_timeout_s: float = 1.0
    command_retries: int = 2
    hold_resend_s: float = 0.5   # one lost hold datagram must not leave the last thrust+rate
                                 # target acting open loop until GUID_TIMEOUT
    extnav: bool = True
    extnav_timeout_s: float = 0.5
    origin: tuple = (59.3497, 18.0707, 30.0)   # lat deg, lon deg, alt m AMSL
    ladder: LadderConfig = LadderConfig()
    preflight: Optional[preflight.PreflightConfig] = None


def _text(field) -> str:
    return (field if isinstance(field, str) else field.decode(errors="replace")).rstrip("\x00")


class Session:
    def __init__(self, cfg: SessionConfig, node_clock: Callable[[], float],
                 wall_clock: Callable[[], float], unix_time_us: Callable[[], int] = lambda: 0):
        self.cfg = cfg
        self.node_clock, self.wall_clock, self.unix_time_us = node_clock, wall_clock, unix_time_us
        self.ladder = Ladder(cfg.ladder)
        self.inputs = Inputs()
        self.tracker = commands.CommandTracker(cfg.command_timeout_s, cfg.command_retries)
        self.outbox: list[tuple[str, dict]] = []
        self.events: list[tuple] = []
        self.counts = dict.fromkeys(COUNTS, 0)
        self.armed = False
        self.mode = "UNKNOWN"
        self.system_status = "UNKNOWN"
        self.params: dict[str, float] = {}
        self.voltage: Optional[float] = None
        self.altitude: Optional[float] = None
        self.climb_rate = 0.0
        self.yaw_enu = 0.0
        self.last_heartbeat_wall: Optional[float] = None
        self.last_extnav_t: Optional[float] = None
        self.origin_sent = False
        self.takeoff_alt: Optional[float] = None   # set while setpoints wait for a take-off
        self.holdable = False                      # setpoints went out since the last take-off request
        self.hold: Optional[setpoints.PositionTarget] = None
        self.hold_sent_wall = -math.inf
        self._param_reads: list[list] = []         # [name, deadline, attempts]
        self._arming: Optional[dict] = None        # the arm operation waiting for its reads
        self._reported: dict = {}                  # latched values as last reported

    # -- helpers --------------------------------------------------------------------------
    def _log(self, level: str, text: str) -> None:
        self.events.append(("log", level, text))

    def _send(self, name: str, **fields) -> None:
        self.outbox.append((name, fields))

    def _state(self, key: str, value) -> None:
        """A latched value (armed, mode, status) as an event when it differs from the last
        one reported (the first heartbeat reports all three)."""
        if self._reported.get(key, self) != value:
            self._reported[key] = value
            self.events.append(("state", key, value))

    @property
    def target(self) -> dict:
        return {"target_system": self.cfg.target_system, "target_component": self.cfg.target_component}

    # -- incoming MAVLink -------------------------------------------------------------------
    def on_mavlink(self, msg) -> None:
        handler = getattr(self, "_mav_" + msg.get_type(), None)
        if handler is not None:
            handler(msg)

    def _mav_HEARTBEAT(self, m) -> None:
        if m.get_srcComponent() != self.cfg.target_component:
            return
        self.last_heartbeat_wall = self.wall_clock()
        armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        mode = commands.MODE_NAMES.get(m.custom_mode, f"MODE_{m.custom_mode}")
        status = enum_name("MAV_STATE", m.system_status)
        for key, new in (("armed", armed), ("mode", mode), ("status", status)):
            self._state(key, new)
        if self.armed and not armed:
            self.takeoff_alt = None               # disarmed: no take-off to wait for
        self.armed, self.mode, self.system_status = armed, mode, status
        if self.cfg.extnav and not self.origin_sent:
            lat, lon, alt = self.cfg.origin
            self._send("set_gps_global_origin", target_system=self.cfg.target_system,
                       latitude=int(round(lat * 1e7)), longitude=int(round(lon * 1e7)),
                       altitude=int(round(alt * 1000)), time_usec=self.unix_time_us())
            self.origin_sent = True
            self._log("info", "SET_GPS_GLOBAL_ORIGIN sent")
        self.step()

    def _mav_COMMAND_ACK(self, m) -> None:
        pending = self.tracker.pending.get(m.command)
        out = self.tracker.on_ack(m.command, m.result, self.wall_clock())
        if out is None:
            return
        if out.success and pending.cmd.command == commands.MAV_CMD_DO_SET_MODE:
            # ArduPilot acks after switching; the heartbeat may say so a second later, and
            # the stale rung must not send a GUIDED hold meanwhile
            self.mode = commands.MODE_NAMES[int(pending.cmd.params[1])]
            self._state("mode", self.mode)
        self._finish(out)

    def _mav_STATUSTEXT(self, m) -> None:
        self.counts["statustext"] += 1
        text = _text(m.text)
        self._log(SEVERITY.get(m.severity, "info"), f"autopilot: {text}")
        self.tracker.on_statustext(text)

    def _mav_PARAM_VALUE(self, m) -> None:
        name = _text(m.param_id)
        self.params[name] = float(m.param_value)
        self._param_reads = [r for r in self._param_reads if r[0] != name]
        self._arm_when_read()

    def _mav_SYS_STATUS(self, m) -> None:
        if m.voltage_battery not in (0, 65535):
            self.voltage = m.voltage_battery / 1000.0

    def _mav_BATTERY_STATUS(self, m) -> None:
        if m.id == 0 and m.voltages[0] not in (0, 65535):
            self.voltage = sum(c for c in m.voltages if c not in (0, 65535)) / 1000.0

    def _mav_LOCAL_POSITION_NED(self, m) -> None:
        self.altitude, self.climb_rate = -float(m.z), -float(m.vz)

    # -- inputs from ROS ----------------------------------------------------------------------
    def on_odometry(self, stamp_s: float, position_enu, yaw_enu: float) -> None:
        self.inputs.last_mocap_t = stamp_s
        self.inputs.position_enu = tuple(position_enu)
        self.yaw_enu = yaw_enu

    def on_extnav_sent(self) -> None:
        self.counts["extnav_sent"] += 1
        self.last_extnav_t = self.node_clock()

    def on_tracking_lost(self, lost: bool) -> None:
        self.inputs.tracking_lost = bool(lost)
        self.step()

    def on_abort_request(self, text: str) -> None:
        self.inputs.abort_request = text
        self.step()

    def accept_setpoint(self, stamp_s: float) -> bool:
        """Whether a setpoint stamped ``stamp_s`` goes out now (else it is counted)."""
        self.counts["setpoints_in"] += 1
        now = self.node_clock()
        if now - stamp_s > self.cfg.setpoint_max_age_s:
            self.counts["setpoints_stale"] += 1
            return False
        self.inputs.last_setpoint_t = now
        self.step(now)
        if self.takeoff_alt is not None:
            done = (self.altitude is not None
                    and self.altitude >= self.takeoff_alt - TAKEOFF_DONE_M
                    and abs(self.climb_rate) < TAKEOFF_DONE_MPS)
            if not done:
                self.counts["setpoints_withheld"] += 1
                return False
            self._log("info", f"take-off complete at {self.altitude} m: forwarding setpoints")
            self.takeoff_alt = None
        if not self.ladder.forwarding:
            self.counts["setpoints_withheld"] += 1
            return False
        return True

    def setpoint_sent(self, saturated: bool = False) -> None:
        self.counts["setpoints_sent"] += 1
        self.counts["saturated"] += bool(saturated)
        self.holdable = True

    def setpoint_invalid(self) -> None:
        self.counts["setpoints_invalid"] += 1

    # -- periodic -------------------------------------------------------------------------------
    def poll(self) -> None:
        """Retries, timeouts, hold repeats and the ladder; call at the node's poll rate."""
        wall = self.wall_clock()
        self._repeat_hold(wall)
        for cmd, attempt in self.tracker.to_send(wall):
            self._send("command_long", **self.target, command=cmd.command, confirmation=attempt,
                       **{f"param{i + 1}": float(v) for i, v in enumerate(cmd.params)})
        for out in self.tracker.expired(wall):
            self._finish(out)
        for r in self._param_reads:
            if wall >= r[1]:
                if r[2] < self.cfg.command_retries:
                    r[1], r[2] = wall + self.cfg.command_timeout_s, r[2] + 1
                    self._request_param(r[0])
                else:
                    r[1] = math.inf             # given up: the preflight names it unread
        self._arm_when_read()
        self.step()

    def step(self, now: Optional[float] = None) -> None:
        """The failsafe ladder on the current inputs (``now``: the node clock, read here
        unless given); its transitions and commands."""
        if now is None:
            now = self.node_clock()
        hb = self.last_heartbeat_wall
        self.inputs.last_heartbeat_t = None if hb is None else now - (self.wall_clock() - hb)
        self.inputs.armed = self.armed
        for tr in self.ladder.update(now, self.inputs):
            text = str(tr)
            self._log("warning" if tr.command or tr.to == "LINK_LOST" else "info", f"failsafe {text}")
            self.events.append(("failsafe", text))
            if tr.to == "SETPOINT_STALE" and self.holdable and self._may_hold():
                self._start_hold()
            if tr.command:
                cmd = commands.set_mode(tr.command)
                self.tracker.pending.pop(cmd.command, None)   # the failsafe mode wins
                self.tracker.start(cmd, None, self.wall_clock())

    # -- the stale hold ----------------------------------------------------------------------------
    def _may_hold(self) -> bool:
        # GUIDED only (ArduPilot ignores position targets elsewhere), never during a take-off
        # (a new target would end it)
        return self.mode == "GUIDED" and self.takeoff_alt is None

    def _start_hold(self) -> None:
        if self.inputs.position_enu is None:
            self._log("warning", "setpoint stream stale: no mocap position to hold; "
                      "GUID_TIMEOUT levels and holds altitude after the last setpoint")
            return
        self.hold = setpoints.hold_position_target(self.inputs.position_enu, self.yaw_enu)
        self.holdable = False                  # one anchor per stale episode
        self._put_hold(self.wall_clock())
        x, y, z = self.inputs.position_enu
        self._log("warning", f"setpoint stream stale: sent a position hold at ({x:.2f}, {y:.2f}, "
                  f"{z:.2f}) m ENU, yaw {math.degrees(self.yaw_enu):.1f} deg, repeated every "
                  f"{self.cfg.hold_resend_s} s; ArduPilot's position controller holds until the "
                  "stream resumes")

    def _put_hold(self, wall: float) -> None:
        h = self.hold
        x, y, z = h.position_ned
        # time_boot_ms: the stamp (ms) of the mocap sample held at, as for every target the
        # bridge sends (ArduPilot ignores it; the SIL plant's lock-step reads it)
        stamp = self.inputs.last_mocap_t
        self._send("set_position_target_local_ned",
                   time_boot_ms=int(math.floor(stamp * 1000.0 + 0.5)) & 0xFFFFFFFF, **self.target,
                   coordinate_frame=h.coordinate_frame, type_mask=h.type_mask, x=x, y=y, z=z,
                   vx=0, vy=0, vz=0, afx=0, afy=0, afz=0, yaw=h.yaw_ned, yaw_rate=0)
        self.counts["holds_sent"] += 1
        self.hold_sent_wall = wall

    def _repeat_hold(self, wall: float) -> None:
        if self.hold is None:
            return
        if self.ladder.state != "SETPOINT_STALE" or not self._may_hold():
            self.hold = None                   # stream resumed, LAND, or another mode
        elif wall - self.hold_sent_wall >= self.cfg.hold_resend_s:
            self._put_hold(wall)

    # -- operations -------------------------------------------------------------------------------
    def _finish(self, out) -> None:
        if out.token is None:
            self._log("info" if out.success else "error", f"failsafe command {out.message}")
        else:
            out.token(out.success, out.message)

    def diagnostics(self, link_stats, signing: bool, path: str, reset_counter: int,
                    last_setpoint_error: str) -> tuple[str, str, list]:
        """(level 'OK' | 'WARN' | 'ERROR', message, [(key, value)]) of the bridge's /diagnostics:
        link statistics (tps_sim_bridge.mavlink.link.LinkStats), ladder, autopilot, counts."""
        s, ladder, now = link_stats, self.ladder, self.wall_clock()
        hb = self.last_heartbeat_wall
        rtt = sorted(s.rtt_s)
        values = [("link", ladder.link), ("heartbeat_age_s", "none" if hb is None else f"{now - hb:.3f}"),
                  ("rate_hz", f"{s.rate_hz(now):.1f}"), ("loss_fraction", f"{s.loss_fraction():.4f}"),
                  ("lost", str(s.lost)),
                  ("latency_rtt_median_ms", f"{1e3 * statistics.median(rtt):.3f}" if rtt else "none"),
                  ("foreign_sysid_ignored", str(s.foreign_sysid)), ("bad_data", str(s.bad_data)),
                  ("signature_rejected", str(s.signature_rejected)), ("signing", str(signing)),
                  ("failsafe", ladder.state), ("armed", str(self.armed)), ("mode", self.mode),
                  ("setpoint_path", path), ("extnav_reset_counter", str(reset_counter))]
        values += [(k, str(v)) for k, v in self.counts.items()]
        if last_setpoint_error:
            values.append(("last_setpoint_error", last_setpoint_error))
        level = ("ERROR" if ladder.link == "LINK_LOST" or ladder.state in ("LAND", "BRAKE")
                 else "WARN" if ladder.state == "SETPOINT_STALE" and self.armed else "OK")
        return level, f"{ladder.link} {ladder.state}", values

    def command(self, cmd: commands.Command, reply: Callable[[bool, str], None]) -> None:
        """Send ``cmd`` (COMMAND_LONG) and answer ``reply`` on its ACK or after the retries."""
        err = self.tracker.start(cmd, reply, self.wall_clock())
        if err:
            reply(False, err)
            return
        self.poll()                            # first send now, not at the next poll

    def takeoff(self, reply: Callable[[bool, str], None]) -> None:
        alt = self.cfg.takeoff_altitude_m
        # withhold from the request on: a setpoint reaching ArduPilot before the command makes
        # it "flying" (land_complete false) and the take-off is refused (FAILED)
        self.takeoff_alt = alt
        self.holdable = False                  # a stream from before the take-off is void

        def done(ok, message):
            if not ok:
                self.takeoff_alt = None
            reply(ok, message)
        self.command(commands.takeoff(alt), done)

    def arm(self, reply: Callable[[bool, str], None]) -> None:
        """Read the parameters the setpoint path relies on, check them, then arm."""
        if self._arming is not None:
            reply(False, "arm: an arm request is still reading parameters")
            return
        names = preflight.required_parameters(self.cfg.preflight)
        self._arming = {"reply": reply, "names": names}
        wall = self.wall_clock()
        for n in names:
            self.params.pop(n, None)
            self._param_reads = [r for r in self._param_reads if r[0] != n]
            self._param_reads.append([n, wall + self.cfg.command_timeout_s, 0])
            self._request_param(n)
        self._arm_when_read()

    def _request_param(self, name: str) -> None:
        self._send("param_request_read", **self.target, param_id=name.encode(), param_index=-1)

    def _arm_when_read(self) -> None:
        a = self._arming
        if a is None:
            return
        waiting = {r[0] for r in self._param_reads if r[1] != math.inf}
        if any(n in waiting for n in a["names"]):
            return
        self._arming = None
        self._param_reads = [r for r in self._param_reads if r[0] not in a["names"]]
        age = None if self.last_extnav_t is None else self.node_clock() - self.last_extnav_t
        refusals = preflight.check(self.params, self.cfg.preflight, age, self.cfg.extnav_timeout_s)
        if refusals:
            message = "arming refused: " + "; ".join(str(r) for r in refusals)
            self._log("error", message)
            a["reply"](False, message)
            return

        def armed(ok, message):
            if ok and (self.altitude is None or self.altitude < ON_GROUND_M):
                # a controller holding on the ground would make ArduPilot "flying" (a
                # SET_ATTITUDE_TARGET with thrust ends land_complete) and refuse the take-off
                self.takeoff_alt = self.cfg.takeoff_altitude_m
                self._log("info", "armed on the ground: setpoints withheld until mavlink/takeoff "
                          f"has reached {self.takeoff_alt} m")
            a["reply"](ok, message)
        self.command(commands.arm(), armed)
