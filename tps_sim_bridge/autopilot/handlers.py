"""The MAVLink input of the emulated ArduCopter.

``MavlinkHandlers.handle`` routes a decoded message to its ``_on_<name>`` handler:
COMMAND_LONG / COMMAND_INT, SET_MODE, the PARAM_* protocol, external nav
(VISION_POSITION_ESTIMATE, ODOMETRY), RC_CHANNELS_OVERRIDE and the GUIDED setpoints
(SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED). Each checks the message as
ArduPilot's GCS handler does, then calls the state (arming) or the modes (targets);
acks, parameter values and status texts go to ``outbox``.
"""
from __future__ import annotations

import math

import numpy as np
from tps_sim_bridge.mavlink.dialect import mavlink

from tps_control.geometry import heading, quat_to_rot, rot_z, wrap_angle
from tps_sim_bridge.mavlink import frames_ned as fn

from tps_sim_bridge.autopilot.vehicle_state import GUID_OPT_THRUST_AS_THRUST, GUIDED, INT_TYPES, LAND, PARAM_SPECS, VehicleState

# SET_POSITION_TARGET_* type_mask: the three bits of each vector
POS_IGNORE = (mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
              | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE)
VEL_IGNORE = (mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
              | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
ACC_IGNORE = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
              | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
BODY_RATES_IGNORE = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
                     mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
                     mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)


def _constrain(x: float, lo: float, hi: float) -> float:
    """AP_Math constrain_float: NaN gives the middle of the range (with an INTERNAL_ERROR)."""
    if math.isnan(x):
        return 0.5 * (lo + hi)
    return min(max(x, lo), hi)


class MavlinkHandlers(VehicleState):
    """Messages in, checked, as calls on the state. Used beside ``FlightModes``: the
    command and setpoint handlers call its set_mode, _takeoff and GUIDED setters."""

    def handle(self, msg, t: float) -> None:
        self._t = t
        kind = msg.get_type()
        handler = getattr(self, "_on_" + kind.lower(), None)
        if handler is None:
            return
        if kind not in ("HEARTBEAT", "VISION_POSITION_ESTIMATE", "ODOMETRY") and self._targeted_elsewhere(msg):
            return
        handler(msg, t)

    def _ack(self, command: int, result: int) -> None:
        self.outbox.append(("COMMAND_ACK", {"command": command, "result": result}))

    def _targeted_elsewhere(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        # system 0 is broadcast (MAVLink has no enum for it), component 0 MAV_COMP_ID_ALL
        return (ts not in (0, self.cfg.sysid)) or (tc not in (mavlink.MAV_COMP_ID_ALL, self.cfg.compid))

    def _on_heartbeat(self, msg, t):
        pass

    def _on_command_long(self, msg, t):
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                    msg.param5, msg.param6, msg.param7], mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, t)

    def _on_command_int(self, msg, t):
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4,
                                    msg.x, msg.y, msg.z], msg.frame, t)

    def _command(self, cmd: int, p: list, frame: int, t: float) -> None:
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self._ack(cmd, self._arm_disarm(p[0], p[1], t))
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            if frame != mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT:
                self._ack(cmd, mavlink.MAV_RESULT_DENIED)
            else:
                ok = self._takeoff(float(p[6]), t)
                self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED if self.set_mode(LAND, t) else mavlink.MAV_RESULT_FAILED)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            self._ack(cmd, self._set_mode_common(int(p[0]), int(p[1]), t))
        elif cmd in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE):
            self.outbox.append(("_STREAM", {"command": cmd, "params": list(p)}))
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
        else:
            self._ack(cmd, mavlink.MAV_RESULT_UNSUPPORTED)

    def _on_set_mode(self, msg, t):
        # GCS_MAVLINK::handle_set_mode acks with command = the SET_MODE message id
        result = self._set_mode_common(int(msg.base_mode), int(msg.custom_mode), t)
        self._ack(mavlink.MAVLINK_MSG_ID_SET_MODE, result)

    def _set_mode_common(self, base_mode: int, custom_mode: int, t: float) -> int:
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED if self.set_mode(custom_mode, t) else mavlink.MAV_RESULT_FAILED

    def _on_param_request_read(self, msg, t):
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.rstrip("\x00")
        names = list(PARAM_SPECS)
        if name == "" and 0 <= msg.param_index < len(names):
            name = names[msg.param_index]
        if name in PARAM_SPECS:
            self._param_value(name)

    def _on_param_request_list(self, msg, t):
        for name in PARAM_SPECS:
            self._param_value(name)

    def _param_value(self, name: str) -> None:
        names = list(PARAM_SPECS)
        self.outbox.append(("PARAM_VALUE", {
            "param_id": name, "param_value": float(self.params[name]),
            "param_type": PARAM_SPECS[name][1], "param_count": len(names),
            "param_index": names.index(name)}))

    def _on_param_set(self, msg, t):
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.rstrip("\x00")
        if name not in PARAM_SPECS:
            self.events.append(f"PARAM_SET of unknown parameter {name!r} ignored")
            return
        value = float(msg.param_value)
        if not math.isfinite(value):   # AP_Param ignores NaN/inf sets
            self.events.append(f"PARAM_SET {name} = {value} ignored (not finite)")
            return
        if PARAM_SPECS[name][1] in INT_TYPES:
            value = int(round(value))
        self.params[name] = value
        self._param_value(name)

    def _on_vision_position_estimate(self, msg, t):
        vals = (msg.x, msg.y, msg.z, msg.yaw)
        if not all(math.isfinite(float(v)) for v in vals):
            self.events.append("VISION_POSITION_ESTIMATE with NaN/inf ignored")
            return
        self._ext_sample(t, fn.ned_to_enu((msg.x, msg.y, msg.z)), math.pi / 2 - float(msg.yaw))

    def _on_odometry(self, msg, t):
        if msg.frame_id != mavlink.MAV_FRAME_LOCAL_FRD or msg.child_frame_id != mavlink.MAV_FRAME_BODY_FRD:
            self.events.append(f"ODOMETRY frame {msg.frame_id}/{msg.child_frame_id} ignored "
                               "(ArduPilot takes only LOCAL_FRD/BODY_FRD)")
            return
        q = [float(c) for c in msg.q]
        vals = [msg.x, msg.y, msg.z] + q
        if not all(math.isfinite(float(v)) for v in vals) or abs(sum(c * c for c in q) - 1.0) > 1e-3:
            self.events.append("ODOMETRY with NaN/inf or non-unit quaternion ignored")
            return
        qn = np.array(q) / math.sqrt(sum(c * c for c in q))
        R = fn.rot_ned_frd_to_enu_flu(quat_to_rot(fn.from_wxyz(qn)))
        self._ext_sample(t, fn.ned_to_enu((msg.x, msg.y, msg.z)), heading(R))

    def _ext_sample(self, t, p_enu, yaw_enu):
        tr = self._truth
        self._ext = (t, np.asarray(p_enu, float), yaw_enu,
                     None if tr is None else tr.p.copy(), None if tr is None else heading(tr.R))

    def _on_rc_channels_override(self, msg, t):
        raw = [msg.chan1_raw, msg.chan2_raw, msg.chan3_raw, msg.chan4_raw]
        for i, v in enumerate(raw):
            if 800 <= v <= 2200:       # 0 and UINT16_MAX release the channel
                self._rc[i] = int(v)
        self._rc_t = t

    def _on_set_attitude_target(self, msg, t):
        """GCS_MAVLINK_Copter::handle_message_set_attitude_target (ArduCopter/GCS_MAVLink_Copter.cpp):
        GUIDED only; THROTTLE_IGNORE -> ModeGuided::init(true); the quaternion must pass
        Quaternion::is_unit_length (| |q|^2 - 1 | < 1e-3; ArduPilot does not normalise it,
        here it is normalised, a difference below that tolerance); body rates all three
        given or all three ignored, else init(true); thrust through constrain_float
        ([-1, 1] as thrust with GUID_OPTIONS bit 3, else [0, 1] mapped to a climb rate
        about 0.5). Emulator-only guard: non-finite body rates -> init(true) (ArduPilot
        passes them on)."""
        if self.mode != GUIDED:
            return
        m = int(msg.type_mask)
        if m & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
            return self._guided_init(t, "SET_ATTITUDE_TARGET: thrust ignored")
        if m & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            R_d = None
        else:
            q = [float(c) for c in msg.q]
            n2 = sum(c * c for c in q)
            if not math.isfinite(n2) or abs(n2 - 1.0) > 1e-3:
                return self._guided_init(t, f"SET_ATTITUDE_TARGET: quaternion not unit (|q|^2={n2:.4g})")
            qn = np.array(q) / math.sqrt(n2)
            R_d = fn.rot_ned_frd_to_enu_flu(quat_to_rot(fn.from_wxyz(qn)))
        bits = [bool(m & b) for b in BODY_RATES_IGNORE]
        if not any(bits):
            rates = [float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate)]
            if not all(map(math.isfinite, rates)):
                return self._guided_init(t, "SET_ATTITUDE_TARGET: body rates not finite")
            omega = fn.frd_to_flu(rates)
        elif all(bits):
            omega = np.zeros(3)
        else:
            return self._guided_init(t, "SET_ATTITUDE_TARGET: body-rate ignore bits mixed")
        thrust = float(msg.thrust)
        use_thrust = bool(int(self.params["GUID_OPTIONS"]) & GUID_OPT_THRUST_AS_THRUST)
        if use_thrust:
            value = _constrain(thrust, -1.0, 1.0)
        else:
            th = _constrain(thrust, 0.0, 1.0)
            if th == 0.5:
                value = 0.0
            elif th > 0.5:
                value = (th - 0.5) * 2.0 * self.params["WPNAV_SPEED_UP"] * 0.01
            else:
                value = (0.5 - th) * 2.0 * -self.params["WPNAV_SPEED_DN"] * 0.01
        self._set_angle(R_d, omega, value, use_thrust, t)

    def _on_set_position_target_local_ned(self, msg, t):
        """GCS_MAVLINK_Copter::handle_message_set_position_target_local_ned: GUIDED only;
        frames LOCAL_NED / LOCAL_OFFSET_NED / BODY_NED / BODY_OFFSET_NED (else init(true));
        FORCE_SET with acceleration not ignored -> init(true); offsets added to the current
        position for every frame but LOCAL_NED; velocity through sane_vel_or_acc_vector
        (NaN or any |component| > 1000 -> init(true)); then pos+vel(+acc) -> posvelaccel,
        vel(+acc) -> velaccel, acc -> accel, pos -> pos, anything else -> init(true).
        Emulator-only guards: non-finite position or acceleration -> init(true) (ArduPilot
        checks neither in this handler)."""
        if self.mode != GUIDED:
            return
        frame = int(msg.coordinate_frame)
        if frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                         mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
            return self._guided_init(t, f"SET_POSITION_TARGET_LOCAL_NED: frame {frame} not supported")
        m = int(msg.type_mask)
        pos_ign, vel_ign, acc_ign = bool(m & POS_IGNORE), bool(m & VEL_IGNORE), bool(m & ACC_IGNORE)
        if m & mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET and not acc_ign:
            return self._guided_init(t, "SET_POSITION_TARGET_LOCAL_NED: force setpoints not supported")
        est = self.estimate
        yaw_now = heading(est.R) if est is not None else 0.0
        body = frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)

        def to_enu(xyz):   # LOCAL_* frames: NED -> ENU; BODY_*: forward/right/down by yaw
            if body:
                return self._body_to_enu(xyz, yaw_now)
            v = [float(c) for c in xyz]
            return fn.ned_to_enu(v) if all(map(math.isfinite, v)) else None

        p = v = a = None
        if not pos_ign:
            p = to_enu((msg.x, msg.y, msg.z))
            if p is None:
                return self._guided_init(t, "SET_POSITION_TARGET_LOCAL_NED: position not finite")
            if frame != mavlink.MAV_FRAME_LOCAL_NED and est is not None:
                p = p + est.p
        if not vel_ign:
            v = to_enu((msg.vx, msg.vy, msg.vz))
            if v is None or np.any(np.abs(v) > 1000.0):
                return self._guided_init(t, "SET_POSITION_TARGET_LOCAL_NED: velocity not sane")
        if not acc_ign:
            a = to_enu((msg.afx, msg.afy, msg.afz))
            if a is None:
                return self._guided_init(t, "SET_POSITION_TARGET_LOCAL_NED: acceleration not finite")
        # ModeGuided::set_yaw_state_rad: a yaw in a BODY_* frame is relative
        # (AutoYaw::set_fixed_yaw_rad, relative to the current yaw target) and any yaw rate
        # is then dropped; an absolute yaw with a rate is ANGLE_RATE, a rate alone RATE.
        # Left out: AutoYaw's slew-rate limit on fixed yaw and the default (no yaw, no rate)
        # yaw mode from WP_YAW_BEHAVIOR -- here the heading simply holds.
        yaw_target, yaw_rate = None, 0.0
        yaw_given = not m & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE and math.isfinite(float(msg.yaw))
        if yaw_given:
            base = self._yaw_target if self._yaw_target is not None else yaw_now
            yaw_target = wrap_angle(base - float(msg.yaw)) if body else math.pi / 2 - float(msg.yaw)
        if (not m & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE and math.isfinite(float(msg.yaw_rate))
                and not (yaw_given and body)):
            yaw_rate = -float(msg.yaw_rate)
        if not pos_ign and not vel_ign:
            sub, pt, vt, at = "posvelaccel", p, v, (a if a is not None else np.zeros(3))
        elif pos_ign and not vel_ign:
            sub, pt, vt, at = "velaccel", None, v, (a if a is not None else np.zeros(3))
        elif pos_ign and vel_ign and not acc_ign:
            sub, pt, vt, at = "accel", None, None, a
        elif not pos_ign and vel_ign and acc_ign:
            sub, pt, vt, at = "pos", p, np.zeros(3), np.zeros(3)
        else:
            return self._guided_init(t, "SET_POSITION_TARGET_LOCAL_NED: type_mask combination not supported")
        self._start_pva(sub)
        if pt is not None:
            self.pos.p_t = pt.copy()
        if vt is not None:
            self.pos.v_t = vt.copy()
        self.pos.a_t = at.copy()
        self._set_yaw(yaw_target, yaw_rate)
        self._last_target_t = t

    @staticmethod
    def _body_to_enu(xyz, yaw_enu):
        x, y, z = (float(c) for c in xyz)
        if not all(map(math.isfinite, (x, y, z))):
            return None
        # forward x, right y, down z -> ENU: right = -left
        return rot_z(yaw_enu) @ np.array((x, -y, -z))
