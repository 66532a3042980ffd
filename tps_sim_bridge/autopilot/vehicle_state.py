"""The emulated ArduCopter's state and what acts on the state alone.

Mode numbers, parameters (``PARAM_SPECS``), the ``VehicleTruth`` / ``Demand`` /
``CopterConfig`` dataclasses, and ``VehicleState``: the flags and targets every part of
the emulator shares, arming and its checks, the estimate, the land detector and
auto-disarm. MAVLink input is in ``handlers``, the mode runners in ``modes``; ``copter``
assembles them and its docstring cites the ArduPilot rules.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tps_control.geometry import heading, rot_z, wrap_angle

from tps_sim_bridge.autopilot.pos_control import PosControl, PosControlParams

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


class VehicleState:
    """One set of flags and targets for the handlers and the modes (they are mixins of one
    object, so a handler's target is what the next update runs), with the rules that
    read or change only that state: arming, the estimate, land detection, auto-disarm."""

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
        self._truth: VehicleTruth | None = None   # the last update's truth (external-nav samples)

    def _text(self, severity: int, text: str) -> None:
        self.outbox.append(("STATUSTEXT", {"severity": severity, "text": text[:50]}))
        self.events.append(text)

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

    def _rc_effective(self) -> list:
        """RC_CHANNELS_OVERRIDE values while fresh (RC_OVERRIDE_TIME), else sticks centred
        and throttle down."""
        if self._t - self._rc_t <= float(self.params["RC_OVERRIDE_TIME"]):
            return self._rc
        return [1500, 1500, 1000, 1500]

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
