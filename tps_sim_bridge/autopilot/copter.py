"""ArduCopter's mode / arming / parameter / GUIDED state machine, as the bridge sees it.

``Copter`` is assembled here from ``vehicle_state`` (state, parameters, arming, estimate,
land detector), ``handlers`` (MAVLink messages) and ``modes`` (mode changes and runners);
this module re-exports the names other code imports from it.

Pure logic: ``Copter.handle(msg, t)`` takes decoded pymavlink messages (any object with
``get_type()`` and the message's fields) and the sim time; ``Copter.update(t, truth)``
returns the ``Demand`` for the inner loops; outgoing messages collect in ``outbox`` as
(MESSAGE_NAME, fields) pairs for ``telemetry``/``mavlink_link`` to encode. World ENU, body
FLU inside; MAVLink's NED/FRD only through ``tps_sim_bridge.mavlink.frames_ned``.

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

from pymavlink.dialects.v20.ardupilotmega import (MAV_CMD_REQUEST_MESSAGE, MAV_CMD_SET_MESSAGE_INTERVAL,
                                                  MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED)

from tps_control.geometry import heading

from tps_sim_bridge.autopilot.handlers import MavlinkHandlers
from tps_sim_bridge.autopilot.modes import FlightModes
from tps_sim_bridge.autopilot.vehicle_state import BRAKE, GUIDED, LAND, PARAM_SPECS, STABILIZE, CopterConfig, Demand, VehicleTruth

__all__ = ["Copter", "CopterConfig", "Demand", "VehicleTruth", "PARAM_SPECS",
           "STABILIZE", "GUIDED", "LAND", "BRAKE",
           # sil_plant's COMMAND_ACKs for the stream commands the copter hands it
           "MAV_CMD_REQUEST_MESSAGE", "MAV_CMD_SET_MESSAGE_INTERVAL", "MAV_RESULT_ACCEPTED", "MAV_RESULT_DENIED"]


class Copter(MavlinkHandlers, FlightModes):
    """The emulator to instantiate: ``handle(msg, t)`` takes MAVLink, ``update(t, dt,
    truth)`` returns the inner loops' ``Demand``; replies collect in ``outbox``, rejections
    in ``events``."""

    def update(self, t: float, dt: float, truth: VehicleTruth) -> Demand:
        """The 400 Hz step: estimate, land detector, the mode's demand, auto-disarm."""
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
        d = self._run_mode(t, dt, est)
        self._last_throttle = d.throttle
        self._last_R_d = d.R_d
        self._auto_disarm(t, d)
        return d if self.armed else Demand("off")
