"""ArduCopter's mode / arming / parameter / GUIDED state machine, as the bridge sees it.

Pure logic: ``Copter.handle(msg, t)`` takes decoded pymavlink messages (any object with
``get_type()`` and the message's fields) and the sim time; ``Copter.update(t, truth)``
returns the ``Demand`` for the inner loops; outgoing messages collect in ``outbox`` as
(MESSAGE_NAME, fields) pairs for ``telemetry``/``mavlink_link`` to encode. World ENU, body
FLU inside; MAVLink's NED/FRD only through ``tps_sim_bridge.frames_ned``.

Verified in ArduPilot master (read for this module) and emulated:

* ArduCopter/mode.h: mode numbers STABILIZE 0, GUIDED 4, LAND 9, BRAKE 17; GUID_OPTIONS
  bits (Option enum): 3 = SetAttitudeTarget_ThrustAsThrust, 4 = DoNotStabilizePositionXY,
  5 = DoNotStabilizeVelocityXY.
* ArduCopter/mode.cpp Copter::set_mode: modes that need a position (GUIDED, BRAKE) are
  refused while armed without one ("requires position"); any mode may be set disarmed.
* GCS_MAVLINK_Copter::handle_message_set_attitude_target: ignored outside GUIDED; the
  throttle-ignore bit, a non-unit quaternion (unless the attitude is ignored) and
  mixed body-rate ignore bits all make ModeGuided::init(true) (stop and hold, VelAccel
  with zero velocity); thrust as thrust (GUID_OPTIONS bit 3) clamped to [-1, 1], else a
  climb rate: 0.5 holds, above climbs up to WPNAV_SPEED_UP, below descends up to
  WPNAV_SPEED_DN; a NaN thrust becomes the range's middle (constrain_float).
* ModeGuided::set_angle / angle_control_run: after GUID_TIMEOUT (max(GUID_TIMEOUT, 0.1) s,
  get_timeout_ms) without a target the attitude levels at the current yaw target, climb
  rate 0, and thrust-as-thrust falls back to climb-rate control; positive thrust or climb
  rate arms auto-take-off (auto_armed) and clears land_complete; landed without it, the
  motors idle. Thrust goes through set_throttle_out(thrust, apply_angle_boost=true), and
  angle boost divides by the cosine of the CURRENT lean (see ``Demand``). Left out: the
  spool-up to THROTTLE_UNLIMITED ArduPilot waits for before clearing land_complete.
* handle_message_set_position_target_local_ned: GUIDED only; frames LOCAL_NED,
  LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED (others -> init(true)); the FORCE bit with
  acceleration not ignored -> init(true); pos+vel, vel(+accel), accel only, pos only;
  any other combination -> init(true). Velocity must be finite and below 1000 m/s.
  ModeGuided::accel/velaccel/posvelaccel_control_run zero velocity and acceleration after
  GUID_TIMEOUT. Acceleration excludes gravity (it is what the position controller adds
  to the thrust vector).
* GCS_MAVLINK_Copter::handle_MAV_CMD_NAV_TAKEOFF and Mode::do_user_takeoff: COMMAND_INT
  needs frame GLOBAL_RELATIVE_ALT (else DENIED; COMMAND_LONG assumes it); FAILED unless
  armed, landed, in a mode with user take-off (GUIDED) and above the current altitude.
  MAV_CMD_NAV_LAND sets LAND (FAILED if refused).
* COMPONENT_ARM_DISARM (ArduCopter's GCS handler; magic values from GCS_MAVLink/GCS.h):
  arm runs the checks unless param2 = 2989; disarm only when landed unless param2 = 21196;
  ACCEPTED / FAILED; param1 neither 0 nor 1 -> UNSUPPORTED.
* ModeLand (mode_land.cpp ModeLand::gps_run / nogps_run): disarms once land_complete and
  the motors have spooled down to GROUND_IDLE (spool-down, MOT_SPOOL_TIME, left out:
  disarm is immediate); ModeLand::allows_arming is false, so Copter::set_land_complete's
  own disarm-on-land (PILOT_THR_BHV) never applies to it. GCS_MAVLINK::handle_odometry
  accepts ODOMETRY only with frame_id LOCAL_FRD and child_frame_id BODY_FRD.
* Copter::auto_disarm_check (motors.cpp): armed, motors at ground idle, pilot throttle low
  and land_complete for DISARM_DELAY (10 s) -> disarm, in every mode (``_auto_disarm``).
* Copter::update_land_detector (land_detector.cpp), LAND_DETECTOR_TRIGGER_SEC = 1 s
  (config.h): criteria and what stands in for them in ``_land_detector``.
* External nav: arming needs AP_VisualOdom healthy, a sample less than 300 ms old
  (AP_VISUALODOM_TIMEOUT_MS, strict); the EKF3 keeps the position usable (position_ok,
  so GUIDED/BRAKE stay selectable) until posRetryTimeNoVel_ms = 7 s after the last one.
* Parameters.cpp: LAND_ALT_LOW default 1000 cm (AP_Int16), PILOT_Y_RATE default 202.5
  deg/s (config.h PILOT_Y_RATE_DEFAULT, AC_CommandModel "PILOT_Y_").
* GCS_MAVLINK_Copter::base_mode/custom_mode, vehicle_system_status: see ``telemetry``.

Emulated more simply than ArduPilot (stated, not verified as identical): the EKF (the
estimate is the true state, with position and yaw replaced by the last external-nav
sample -- moved on by the true motion since -- when EK3_SRC1_POSXY / EK3_SRC1_YAW = 6, so
sign errors in the external nav show); the land detector (physics contact, |v_z| < 1 m/s,
lean request <= 15 deg and throttle at or below hover for 1 s); LAND's descent (LAND_SPEED
below LAND_ALT_LOW, WPNAV_SPEED_DN above -- ArduPilot's Mode::land_run_vertical_control
slows through a sqrt controller towards LAND_ALT_LOW and lets LAND_SPEED_HIGH replace
WPNAV_SPEED_DN); BRAKE (hold at a stronger deceleration); STABILIZE's pilot mapping
(RC_CHANNELS_OVERRIDE channels 1-4, 1000..2000 us, lean up to ANGLE_MAX, yaw rate up to
PILOT_Y_RATE; throttle through Mode::get_pilot_desired_throttle's expo curve, verified),
overrides lapse after
RC_OVERRIDE_TIME). Left out: failsafes, spool-up/down times, hover learning, fences,
missions and every mode not listed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20.ardupilotmega import (  # noqa: F401  (sil_plant imports these from here)
    MAV_CMD_REQUEST_MESSAGE, MAV_CMD_SET_MESSAGE_INTERVAL, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED)

from tps_control.geometry import heading, quat_to_rot, rot_z, wrap_angle
from tps_sim_bridge import frames_ned as fn

from .pos_control import PosControl, PosControlParams, attitude_from_accel

STABILIZE, GUIDED, LAND, BRAKE = (mavlink.COPTER_MODE_STABILIZE, mavlink.COPTER_MODE_GUIDED,
                                  mavlink.COPTER_MODE_LAND, mavlink.COPTER_MODE_BRAKE)
MODE_NAMES = {m: mavlink.enums["COPTER_MODE"][m].name.removeprefix("COPTER_MODE_")
              for m in (STABILIZE, GUIDED, LAND, BRAKE)}
REQUIRES_POSITION = {GUIDED, BRAKE}
# ArduCopter/mode.h: ModeStabilize::allows_arming true, ModeLand / ModeBrake false;
# mode_guided.cpp ModeGuided::allows_arming: true for GCS (MAVLink) and scripting arming,
# from the transmitter only with GUID_OPTIONS bit 0 -- this emulation arms only over MAVLink.
ALLOWS_ARMING = {STABILIZE, GUIDED}

# COMPONENT_ARM_DISARM param2: 21196 is MAVLink's force value (common.xml names it only in
# the param's description), 2989 ArduPilot's arm-without-checks (GCS_MAVLink/GCS.h).
MAGIC_FORCE_ARM, MAGIC_FORCE_DISARM = 2989.0, 21196.0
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
# ArduPilot's own numbers, not MAVLink's: GUID_OPTIONS bits (mode.h) and EK3_SRC source 6
GUID_OPT_THRUST_AS_THRUST, GUID_OPT_NO_POS_XY, GUID_OPT_NO_VEL_XY = 1 << 3, 1 << 4, 1 << 5
EXT_NAV = 6

_INT8, _INT16, _INT32, _REAL32 = (mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_INT16,
                                  mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_REAL32)
# name -> (default, MAV_PARAM_TYPE). Defaults are ArduCopter's.
PARAM_SPECS = {
    "GUID_OPTIONS": (0, _INT32),
    "GUID_TIMEOUT": (3.0, _REAL32),     # s
    "ATC_ANGLE_BOOST": (1, _INT8),
    "MOT_THST_HOVER": (0.35, _REAL32),
    "MOT_THST_EXPO": (0.65, _REAL32),
    "EK3_SRC1_POSXY": (3, _INT8),
    "EK3_SRC1_VELXY": (3, _INT8),
    "EK3_SRC1_POSZ": (1, _INT8),
    "EK3_SRC1_VELZ": (3, _INT8),
    "EK3_SRC1_YAW": (1, _INT8),
    "WPNAV_SPEED_UP": (250.0, _REAL32),  # cm/s
    "WPNAV_SPEED_DN": (150.0, _REAL32),  # cm/s
    "LAND_SPEED": (50.0, _INT16),        # cm/s
    "LAND_ALT_LOW": (1000.0, _INT16),    # cm
    "ANGLE_MAX": (3000.0, _INT16),       # cdeg
    "PILOT_Y_RATE": (202.5, _REAL32),    # deg/s
    "RC_OVERRIDE_TIME": (3.0, _REAL32),  # s
    "DISARM_DELAY": (10, _INT8),         # s (config.h AUTO_DISARMING_DELAY 10); 0 = off
}
INT_TYPES = {mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_UINT16,
             mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_UINT32, mavlink.MAV_PARAM_TYPE_INT32}


def _constrain(x: float, lo: float, hi: float) -> float:
    """AP_Math constrain_float: NaN gives the middle of the range (with an INTERNAL_ERROR)."""
    if math.isnan(x):
        return 0.5 * (lo + hi)
    return min(max(x, lo), hi)


@dataclass
class VehicleTruth:
    """The simulated vehicle: p, v (ENU), R (FLU->ENU), omega (FLU), on_ground."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    on_ground: bool


@dataclass
class Demand:
    """What the inner loops get. kind: "off" (disarmed), "idle" (armed, motors at ground
    idle: zero thrust and torque), "attitude" (R_d + feed-forward omega_d) or "rates"
    (omega_d). throttle: normalised thrust 0..1 before angle boost; boost_cos_target: the
    cosine angle boost divides by, None = no boost. In ArduPilot that is cos(_thrust_angle)
    (AC_AttitudeControl_Multi::get_throttle_boosted, local name cos_tilt_target), and
    _thrust_angle is the CURRENT body lean angle (AC_AttitudeControl::
    thrust_vector_rotation_angles: "the dot product is used to calculate the current lean
    angle"), so it is the estimate's R[2, 2] here, not the target's."""

    kind: str
    throttle: float = 0.0
    R_d: np.ndarray | None = None
    omega_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    boost_cos_target: float | None = None


@dataclass(frozen=True)
class CopterConfig:
    sysid: int = 1
    compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1
    require_external_nav: bool = True
    # AP_VisualOdom.h AP_VISUALODOM_TIMEOUT_MS 300: AP_VisualOdom_Backend::healthy() is
    # (now - last_update_ms) < 300 (strict); AP_VisualOdom::pre_arm_check -> "VisOdom: not healthy"
    ext_nav_timeout_s: float = 0.3
    # AP_NavEKF3 NavEKF3_core::setAidingMode: with no position (and no velocity) fusion the
    # loss of position aiding becomes critical after posRetryTimeNoVel_ms = 7000 ms
    # (NavEKF3.cpp); until then the EKF dead-reckons and Copter::position_ok() holds
    ext_nav_pos_timeout_s: float = 7.0
    land_detector_s: float = 1.0       # config.h LAND_DETECTOR_TRIGGER_SEC 1.0
    brake_accel: float = 7.5           # BRAKE_MODE_DECEL_RATE 750 cm/s^2
    takeoff_tolerance_m: float = 0.1
    gravity: float = 9.81


class Copter:
    def __init__(self, config: CopterConfig | None = None, params: dict | None = None,
                 pos_params: PosControlParams | None = None):
        self.cfg = config if config is not None else CopterConfig()
        self.params = {k: v for k, (v, _) in PARAM_SPECS.items()}
        for k, v in (params or {}).items():
            if k not in PARAM_SPECS:
                raise ValueError(f"unknown autopilot parameter {k!r}; known: {sorted(PARAM_SPECS)}")
            self.params[k] = v
        self.pos = PosControl(pos_params)
        self.outbox: list[tuple[str, dict]] = []
        self.events: list[str] = []   # for the node's log: what was rejected and why
        self.mode = STABILIZE
        self.armed = False
        self.auto_armed = False
        self.land_complete = True
        self._ground_since: float | None = None
        self.submode = "velaccel"
        self._last_target_t = -math.inf
        self._ang = None            # (R_d or None, omega_d, thrust, climb, use_thrust)
        self._yaw_target: float | None = None
        self._yaw_rate = 0.0
        self._takeoff_alt: float | None = None
        self.takeoff_complete = False
        self._ext: tuple | None = None   # (t, p_enu, yaw_enu or None, truth p, truth yaw)
        self._rc = [1500, 1500, 1000, 1500]
        self._rc_t = -math.inf
        self._last_throttle = 0.0
        self._need_init = False
        self._timed_out_held = False
        self._last_R_d: np.ndarray | None = None
        self._disarm_timer_start: float | None = None
        self._t = 0.0
        self.estimate: VehicleTruth | None = None

    # -- small helpers ----------------------------------------------------------------
    def _text(self, severity: int, text: str) -> None:
        self.outbox.append(("STATUSTEXT", {"severity": severity, "text": text[:50]}))
        self.events.append(text)

    def _ack(self, command: int, result: int) -> None:
        self.outbox.append(("COMMAND_ACK", {"command": command, "result": result}))

    def _targeted_elsewhere(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        # system 0 is broadcast (MAVLink has no enum for it), component 0 MAV_COMP_ID_ALL
        return (ts not in (0, self.cfg.sysid)) or (tc not in (mavlink.MAV_COMP_ID_ALL, self.cfg.compid))

    def timeout_s(self) -> float:
        return max(float(self.params["GUID_TIMEOUT"]), 0.1)

    def ext_nav_healthy(self, t: float) -> bool:
        """AP_VisualOdom_Backend::healthy: a sample less than AP_VISUALODOM_TIMEOUT_MS ago."""
        return self._ext is not None and t - self._ext[0] < self.cfg.ext_nav_timeout_s

    def position_ok(self, t: float) -> bool:
        """Copter::position_ok as the EKF3 sees external nav: the position stays usable
        (dead-reckoned) until posRetryTimeNoVel_ms after the last sample (setAidingMode).
        Left out: EKF variances / innovation checks and the EKF failsafe."""
        if not self.cfg.require_external_nav:
            return True
        return (int(self.params["EK3_SRC1_POSXY"]) == EXT_NAV and self._ext is not None
                and t - self._ext[0] <= self.cfg.ext_nav_pos_timeout_s)

    # -- messages ----------------------------------------------------------------------
    def handle(self, msg, t: float) -> None:
        self._t = t
        kind = msg.get_type()
        handler = getattr(self, "_on_" + kind.lower(), None)
        if handler is None:
            return
        if kind not in ("HEARTBEAT", "VISION_POSITION_ESTIMATE", "ODOMETRY") and self._targeted_elsewhere(msg):
            return
        handler(msg, t)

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

    def _set_angle(self, R_d, omega, value, use_thrust, t):
        tr = self.estimate
        if self.submode != "angle":
            self.submode = "angle"
            if not self.pos.active_z and tr is not None:
                self.pos.init_z(tr.p, tr.v)
        elif not use_thrust and self._ang is not None and self._ang[4] and tr is not None:
            self.pos.init_z(tr.p, tr.v)
        self._ang = (R_d, omega, value if use_thrust else 0.0, 0.0 if use_thrust else value, use_thrust)
        self._last_target_t = t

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

    def _set_yaw(self, yaw_target, yaw_rate):
        if yaw_target is not None:
            self._yaw_target, self._yaw_rate = yaw_target, yaw_rate
        elif yaw_rate != 0.0:
            self._yaw_rate = yaw_rate
        else:
            self._yaw_rate = 0.0

    def _start_pva(self, sub: str) -> None:
        """pva_control_start: targets start at the current position and velocity."""
        est = self.estimate
        if self.submode != sub:
            self.submode = sub
            if est is not None:
                self.pos.hold(est.p, est.v)
                self.pos.v_t = est.v.copy()
        self._timed_out_held = False

    def _guided_init(self, t: float, why: str | None = None) -> None:
        """ModeGuided::init(true): VelAccel with zero velocity and acceleration (stop, hold)."""
        if why:
            self.events.append(why + " -> stop and hold")
        self.submode = "velaccel"
        est = self.estimate
        if est is not None:
            self.pos.hold(est.p, est.v)
        else:
            self._need_init = True
        self.pos.v_t = np.zeros(3)
        self.pos.a_t = np.zeros(3)
        self._yaw_rate = 0.0
        self._last_target_t = t

    # -- modes, arming, take-off ---------------------------------------------------------
    def set_mode(self, mode: int, t: float) -> bool:
        if mode == self.mode:
            return True
        if mode not in MODE_NAMES:
            self._text(mavlink.MAV_SEVERITY_WARNING, f"No such mode {mode}")
            return False
        if self.armed and mode in REQUIRES_POSITION and not self.position_ok(t):
            self._text(mavlink.MAV_SEVERITY_WARNING, f"Mode change failed: {MODE_NAMES[mode]} requires position")
            return False
        self.mode = mode
        est = self.estimate
        if mode == GUIDED:
            self._guided_init(t)
            self._ang = None
        elif mode in (LAND, BRAKE) and est is not None:
            self.pos.hold(est.p, est.v)
        self._yaw_target = heading(est.R) if est is not None else None
        self._yaw_rate = 0.0
        self._takeoff_alt = None
        return True

    def _arm_disarm(self, p1: float, p2: float, t: float) -> int:
        if p1 == mavlink.MAV_BOOL_TRUE:
            if self.armed:
                return mavlink.MAV_RESULT_ACCEPTED
            if p2 != MAGIC_FORCE_ARM:
                failure = self._arming_failure(t)
                if failure:
                    self._text(mavlink.MAV_SEVERITY_CRITICAL, "PreArm: " + failure)
                    return mavlink.MAV_RESULT_FAILED
            self.armed = True
            self.auto_armed = False
            self.land_complete = True
            self._yaw_target = heading(self.estimate.R) if self.estimate is not None else None
            return mavlink.MAV_RESULT_ACCEPTED
        if p1 == mavlink.MAV_BOOL_FALSE:
            if not self.armed:
                return mavlink.MAV_RESULT_ACCEPTED
            if self.land_complete or p2 == MAGIC_FORCE_DISARM:
                self.disarm("MAVLink")
                return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_FAILED
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _arming_failure(self, t: float) -> str | None:
        if self.mode not in ALLOWS_ARMING:
            return f"Mode {MODE_NAMES[self.mode]} not armable"
        if self.cfg.require_external_nav:
            if int(self.params["EK3_SRC1_POSXY"]) != EXT_NAV:
                return "EK3_SRC1_POSXY is not ExternalNav (6)"
            if not self.ext_nav_healthy(t):
                return "VisOdom: not healthy"
        if self.mode in REQUIRES_POSITION and not self.position_ok(t):
            return "Need Position Estimate"
        return None

    def disarm(self, why: str) -> None:
        self.armed = False
        self.auto_armed = False
        self.takeoff_complete = False
        self._text(mavlink.MAV_SEVERITY_INFO, f"Disarmed ({why})")

    def _takeoff(self, alt_m: float, t: float) -> bool:
        est = self.estimate
        if not (self.armed and self.land_complete and self.mode == GUIDED and est is not None):
            return False
        if not math.isfinite(alt_m) or alt_m <= est.p[2]:
            return False
        self.submode = "takeoff"
        self.pos.hold(est.p, est.v)
        self._takeoff_alt = alt_m
        self.takeoff_complete = False
        self.auto_armed = True
        self.land_complete = False
        self._last_target_t = t
        return True

    # -- estimate ----------------------------------------------------------------------
    _truth: VehicleTruth | None = None

    def _estimate(self, truth: VehicleTruth) -> VehicleTruth:
        """Truth, with position / yaw from the external nav when that is the source."""
        p, R = truth.p, truth.R
        if self._ext is not None and self.cfg.require_external_nav:
            t_s, p_ext, yaw_ext, p_truth_s, yaw_truth_s = self._ext
            if int(self.params["EK3_SRC1_POSXY"]) == EXT_NAV and p_truth_s is not None:
                p = p_ext + (truth.p - p_truth_s)
            if int(self.params["EK3_SRC1_YAW"]) == EXT_NAV and yaw_truth_s is not None:
                R = rot_z(wrap_angle(yaw_ext - yaw_truth_s)) @ truth.R
        return VehicleTruth(np.array(p, float), truth.v.copy(), np.array(R, float), truth.omega.copy(),
                            truth.on_ground)

    # -- the 400 Hz loop ---------------------------------------------------------------
    def update(self, t: float, dt: float, truth: VehicleTruth) -> Demand:
        self._t = t
        self._truth = truth
        est = self.estimate = self._estimate(truth)
        if self._need_init:
            self._need_init = False
            self.pos.hold(est.p, est.v)
        if self._yaw_target is None:
            self._yaw_target = heading(est.R)
        self._land_detector(t, est)
        if not self.armed:
            self.pos.hold(est.p, est.v)
            self._yaw_target = heading(est.R)
            self._last_throttle, self._last_R_d = 0.0, None
            self._disarm_timer_start = t
            return Demand("off")
        if self.mode == GUIDED:
            d = self._run_guided(t, dt, est)
        elif self.mode == LAND:
            d = self._run_land(t, dt, est)
        elif self.mode == BRAKE:
            d = self._run_brake(t, dt, est)
        else:
            d = self._run_stabilize(t, dt, est)
        self._last_throttle = d.throttle
        self._last_R_d = d.R_d
        self._auto_disarm(t, d)
        return d if self.armed else Demand("off")

    def _land_detector(self, t: float, est: VehicleTruth) -> None:
        """Copter::update_land_detector (ArduCopter/land_detector.cpp): land_complete once
        every criterion has held for LAND_DETECTOR_TRIGGER_SEC (1 s) -- motors at their
        lower limit with the throttle mix at minimum, no lean request above 15 deg
        (LAND_CHECK_LARGE_ANGLE_CD), attitude error <= 30 deg, filtered acceleration
        <= 1 m/s^2 (LAND_DETECTOR_ACCEL_MAX), |v_z| < 1 m/s (LAND_DETECTOR_VEL_Z_MAX); any
        miss restarts the count. Emulated: ground contact stands in for the acceleration
        and attitude-error checks, and "throttle at or below MOT_THST_HOVER" for the
        motors' lower limit (the emulated z loop's acceleration clamp never winds the
        thrust to zero as ArduPilot's z-accel PID does). Left out: LAND_DETECTOR_MAYBE,
        airmode, rangefinder and weight-on-wheels checks. Clearing: ArduPilot's modes
        clear land_complete at take-off (angle_control_run, auto take-off); the detector's
        own fallback is throttle above get_non_takeoff_throttle -- here leaving the ground
        with positive throttle."""
        if not est.on_ground:
            self._ground_since = None
            if self.armed and self.land_complete and self._last_throttle > 0.0:
                self.land_complete = False
            return
        hover = float(self.params["MOT_THST_HOVER"])
        large_angle_request = (self._last_R_d is not None
                               and float(self._last_R_d[2, 2]) < math.cos(math.radians(15.0)))
        criteria = (self._last_throttle <= hover and not large_angle_request
                    and abs(float(est.v[2])) < 1.0)
        if not criteria:
            self._ground_since = None
            return
        if self._ground_since is None:
            self._ground_since = t
        if not self.land_complete and t - self._ground_since >= self.cfg.land_detector_s:
            self.land_complete = True
            self.takeoff_complete = False
            self._text(mavlink.MAV_SEVERITY_INFO, "Land complete")

    def _auto_disarm(self, t: float, d: Demand) -> None:
        """Copter::auto_disarm_check (ArduCopter/motors.cpp): disarm after DISARM_DELAY s
        (default 10, config.h AUTO_DISARMING_DELAY; 0 = off) armed with the motors at or
        below ground idle, the pilot throttle low (ap.throttle_zero) and land_complete.
        Left out: interlock / emergency-stop halving, sprung-throttle deadband."""
        delay = min(max(int(self.params["DISARM_DELAY"]), 0), 127)
        thr_low = self._rc_effective()[2] <= 1000
        if not (self.armed and delay > 0 and d.kind in ("idle", "off") and thr_low and self.land_complete):
            self._disarm_timer_start = t
            return
        if self._disarm_timer_start is None:
            self._disarm_timer_start = t
        if t - self._disarm_timer_start >= delay:
            self.disarm("DISARMDELAY")
            self._disarm_timer_start = t

    def _idle(self, est) -> Demand:
        self.pos.hold(est.p, est.v)
        self.pos.integral_z = 0.0
        self._yaw_target = heading(est.R)
        return Demand("idle")

    def _pos_demand(self, dt, est, stab_pos_xy=True, stab_vel_xy=True) -> Demand:
        a = self.pos.update(dt, est.p, est.v, stab_pos_xy, stab_vel_xy)
        self._yaw_target = wrap_angle(self._yaw_target + self._yaw_rate * dt)
        R_d, _ = attitude_from_accel(a, self._yaw_target, self.pos.params.angle_max, self.cfg.gravity)
        hover = float(self.params["MOT_THST_HOVER"])
        throttle = hover * (self.cfg.gravity + a[2]) / self.cfg.gravity
        return Demand("attitude", throttle=min(max(throttle, 0.0), 1.0), R_d=R_d,
                      omega_d=np.array((0.0, 0.0, self._yaw_rate)),
                      boost_cos_target=float(est.R[2, 2]) if self.params["ATC_ANGLE_BOOST"] else None)

    def _run_guided(self, t, dt, est) -> Demand:
        timed_out = t - self._last_target_t > self.timeout_s()
        if self.submode == "angle":
            return self._angle_run(t, dt, est, timed_out)
        if self.submode == "takeoff":
            if not self.auto_armed:
                return self._idle(est)
            prm = self.pos.params
            self.pos.v_t = np.zeros(3)
            self.pos.a_t = np.zeros(3)
            dz = self._takeoff_alt - self.pos.p_t[2]
            self.pos.p_t[2] += min(dz, prm.speed_up * dt) if dz > 0 else 0.0
            if not self.takeoff_complete and abs(self._takeoff_alt - est.p[2]) < self.cfg.takeoff_tolerance_m:
                self.takeoff_complete = True
            return self._pos_demand(dt, est)
        if not self.auto_armed or self.land_complete:
            return self._idle(est)
        opts = int(self.params["GUID_OPTIONS"])
        if self.submode in ("accel", "velaccel", "posvelaccel") and timed_out:
            if not self._timed_out_held:   # zero velocity and acceleration: stop here
                self._timed_out_held = True
                self.pos.hold(est.p, est.v)
            self._yaw_rate = 0.0
        if self.submode == "pos" and timed_out:
            self._yaw_rate = 0.0
        return self._pos_demand(dt, est, not opts & GUID_OPT_NO_POS_XY, not opts & GUID_OPT_NO_VEL_XY)

    def _angle_run(self, t, dt, est, timed_out) -> Demand:
        R_d, omega, thrust, climb, use_thrust = self._ang
        prm = self.pos.params
        if not use_thrust:
            climb = min(max(climb, -prm.speed_down), prm.speed_up)
        if timed_out:
            R_d = rot_z(self._yaw_target)
            omega = np.zeros(3)
            climb = 0.0
            if use_thrust:
                self.pos.init_z(est.p, est.v)
                use_thrust = False
            self._ang = (R_d, omega, 0.0, 0.0, False)
        positive = (thrust if use_thrust else climb) > 0.0
        if self.armed and positive:
            self.auto_armed = True
        if not self.auto_armed or (self.land_complete and not positive):
            self.pos.init_z(est.p, est.v)
            return self._idle(est)
        if self.land_complete and positive:
            self.land_complete = False
            self.pos.init_z(est.p, est.v)
        if R_d is not None:
            self._yaw_target = heading(R_d)
        # ModeGuided::angle_control_run: thrust -> set_throttle_out(thrust, true, ...), i.e.
        # with angle boost; climb rate -> D_set_pos_target_from_climb_rate_ms and the z
        # controller, whose set_throttle_out also boosts. Both divide by the current lean.
        boost = self.params["ATC_ANGLE_BOOST"]
        if use_thrust:
            throttle = max(thrust, 0.0)   # AP_Motors constrains the throttle to 0..1
        else:
            self.pos.set_climb_rate(climb)
            a = self.pos.update(dt, est.p, est.v)
            hover = float(self.params["MOT_THST_HOVER"])
            throttle = min(max(hover * (self.cfg.gravity + a[2]) / self.cfg.gravity, 0.0), 1.0)
        kind = "rates" if R_d is None else "attitude"
        return Demand(kind, throttle=throttle, R_d=R_d, omega_d=np.array(omega, float),
                      boost_cos_target=float(est.R[2, 2]) if boost else None)

    def _run_land(self, t, dt, est) -> Demand:
        if self.land_complete:
            self.disarm("landed")
            return Demand("off")
        if not self.auto_armed and self.land_complete:
            return self._idle(est)
        alt = est.p[2]
        speed = float(self.params["LAND_SPEED"]) * 0.01
        if alt > float(self.params["LAND_ALT_LOW"]) * 0.01:
            speed = max(speed, float(self.params["WPNAV_SPEED_DN"]) * 0.01)
        self.pos.v_t[:2] = 0.0
        self.pos.a_t = np.zeros(3)
        self.pos.v_t[2] = -speed
        self._yaw_rate = 0.0
        stab = self.position_ok(t)
        return self._pos_demand(dt, est, stab, stab)

    def _run_brake(self, t, dt, est) -> Demand:
        if self.land_complete:
            return self._idle(est)
        self.pos.v_t = np.zeros(3)
        self.pos.a_t = np.zeros(3)
        self._yaw_rate = 0.0
        saved = self.pos.params
        self.pos.params = PosControlParams(**{**saved.__dict__, "accel_xy": self.cfg.brake_accel})
        try:
            return self._pos_demand(dt, est)
        finally:
            self.pos.params = saved

    def _rc_effective(self) -> list:
        """RC_CHANNELS_OVERRIDE values while fresh (RC_OVERRIDE_TIME), else sticks centred
        and throttle down."""
        if self._t - self._rc_t <= float(self.params["RC_OVERRIDE_TIME"]):
            return self._rc
        return [1500, 1500, 1000, 1500]

    def _run_stabilize(self, t, dt, est) -> Demand:
        rc = self._rc_effective()
        norm = [min(max((c - 1500) / 500.0, -1.0), 1.0) for c in rc]
        thr_in = min(max((rc[2] - 1000) / 1000.0, 0.0), 1.0)
        if thr_in <= 0.0 and self.land_complete:
            return self._idle(est)
        angle_max = float(self.params["ANGLE_MAX"]) * 0.01 * math.pi / 180.0
        roll_ned, pitch_ned = norm[0] * angle_max, norm[1] * angle_max
        yaw_rate_ned = norm[3] * math.radians(float(self.params["PILOT_Y_RATE"]))
        self._yaw_target = wrap_angle(self._yaw_target - yaw_rate_ned * dt)
        yaw_ned = math.pi / 2 - self._yaw_target
        R_d = fn.rot_ned_frd_to_enu_flu(fn.rot_from_euler_zyx(roll_ned, pitch_ned, yaw_ned))
        # Mode::get_pilot_desired_throttle: mid stick = hover, expo curve through it
        # (mid stick 500 of 0..1000: the normalised input equals thr_in)
        mid = float(self.params["MOT_THST_HOVER"])
        expo = min(max(-(mid - 0.5) / 0.375, -0.5), 1.0)
        throttle = thr_in * (1.0 - expo) + expo * thr_in ** 3
        return Demand("attitude", throttle=min(max(throttle, 0.0), 1.0), R_d=R_d,
                      omega_d=np.array((0.0, 0.0, -yaw_rate_ned)),
                      boost_cos_target=float(est.R[2, 2]) if self.params["ATC_ANGLE_BOOST"] else None)
