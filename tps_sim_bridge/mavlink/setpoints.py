"""ROS setpoints (ENU/FLU, N) -> the fields of the MAVLink setpoint messages (no rclpy).

Verified in ArduPilot's ArduCopter/GCS_MAVLink_Copter.cpp (master, 2025):

* ``handle_message_set_attitude_target``: ignored unless in a guided mode; the throttle
  bit (64) set, a non-unit quaternion (with the attitude used) or *some but not all* of the
  three rate bits (1, 2, 4) make it call ``mode_guided.init(true)`` (stop). The rates are
  used only when all three bits are clear. So the bridge sends exactly two masks:
  ``MASK_RATES`` = 128 (attitude ignored, all rates and thrust used) and
  ``MASK_ATTITUDE`` = 7 (all rates ignored, attitude and thrust used).
* ``handle_message_set_position_target_local_ned``: the FORCE bit (512) with acceleration
  used is rejected; acceleration-only is type_mask 3135 = position (7) + velocity (56) +
  yaw (1024) + yaw rate (2048) ignored, in MAV_FRAME_LOCAL_NED; it becomes
  ``set_accel`` (kinematic acceleration, gravity excluded), components must be finite and
  below 1000 m/s^2 (``sane_vel_or_acc_vector``). Position with yaw is type_mask 2552 =
  velocity (56) + acceleration (448) + yaw rate (2048) ignored: ``set_destination``, held
  by the position controller without a timeout (the stale-stream hold).
* STABILIZE, RC override: roll/pitch sticks scale to ANGLE_MAX (``ROLL_PITCH_YAW_INPUT_MAX``
  = 4500 at full stick), circular limit, then "lateral tilt to euler roll":
  roll_euler = atan(cos(pitch) tan(roll_stick)), which :func:`rc_override` inverts; the
  throttle stick goes through ``get_pilot_desired_throttle`` (see thrust_model).

Desired attitude from a world force F (ENU) and yaw psi* (ENU, from east, CCW): body z
(FLU up) = F / |F|, body x = y_c x z_b / |y_c x z_b| with y_c = (-sin psi*, cos psi*, 0),
so the Z-Y-X yaw atan2(R[1,0], R[0,0]) (tps_control.geometry.heading, and ArduPilot's
Euler yaw after conversion: psi_ned = pi/2 - psi_enu) is exactly psi*; thrust = |F|. Frames through tps_sim_bridge.mavlink.frames_ned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from tps_control.geometry import rot_to_quat

from tps_sim_bridge.mavlink import frames_ned
from tps_sim_bridge.mavlink.dialect import mavlink
from tps_sim_bridge.mavlink.thrust_model import G, ThrustModel, stick_from_throttle

# ATTITUDE_TARGET_TYPEMASK and POSITION_TARGET_TYPEMASK bits (pymavlink, MAVLink common.xml)
ROLL_RATE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
PITCH_RATE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
YAW_RATE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
THROTTLE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
RATE_BITS = ROLL_RATE_IGNORE | PITCH_RATE_IGNORE | YAW_RATE_IGNORE
MASK_RATES = ATTITUDE_IGNORE                    # 128
MASK_ATTITUDE = RATE_BITS                       # 7
_P = mavlink
POSITION_IGNORE = (_P.POSITION_TARGET_TYPEMASK_X_IGNORE | _P.POSITION_TARGET_TYPEMASK_Y_IGNORE
                   | _P.POSITION_TARGET_TYPEMASK_Z_IGNORE)                       # 7
VELOCITY_IGNORE = (_P.POSITION_TARGET_TYPEMASK_VX_IGNORE | _P.POSITION_TARGET_TYPEMASK_VY_IGNORE
                   | _P.POSITION_TARGET_TYPEMASK_VZ_IGNORE)                      # 56
ACCEL_IGNORE = (_P.POSITION_TARGET_TYPEMASK_AX_IGNORE | _P.POSITION_TARGET_TYPEMASK_AY_IGNORE
                | _P.POSITION_TARGET_TYPEMASK_AZ_IGNORE)                         # 448
MASK_ACCEL_ONLY = (POSITION_IGNORE | VELOCITY_IGNORE | _P.POSITION_TARGET_TYPEMASK_YAW_IGNORE
                   | _P.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)                # 3135
MASK_POSITION_YAW = VELOCITY_IGNORE | ACCEL_IGNORE | _P.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE  # 2552
POSITION_TARGET_FORCE_SET = _P.POSITION_TARGET_TYPEMASK_FORCE_SET   # 512
MAV_FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
MIN_THRUST_N = 1e-3


def time_boot_ms(stamp_ns: int) -> int:
    """A header stamp in whole ms, mod 2^32: the time_boot_ms of the targets the bridge sends
    (the measurement a setpoint was computed from; the SIL plant's lock-step reads it)."""
    return ((stamp_ns + 500_000) // 1_000_000) & 0xFFFFFFFF


class SetpointError(ValueError):
    """A setpoint that cannot be encoded; the message names the field and the value."""


@dataclass(frozen=True)
class AttitudeTarget:
    """SET_ATTITUDE_TARGET fields: q (w, x, y, z) of R_ned_frd, body rates FRD (rad/s)."""
    type_mask: int
    q_wxyz: tuple
    body_rates_frd: tuple
    thrust: float
    saturated: bool = False


@dataclass(frozen=True)
class AccelTarget:
    """SET_POSITION_TARGET_LOCAL_NED, acceleration only (m/s^2, NED, gravity excluded)."""
    accel_ned: tuple
    type_mask: int = MASK_ACCEL_ONLY
    coordinate_frame: int = MAV_FRAME_LOCAL_NED


@dataclass(frozen=True)
class PositionTarget:
    """SET_POSITION_TARGET_LOCAL_NED, position (m, NED) and yaw (rad, NED) only."""
    position_ned: tuple
    yaw_ned: float
    type_mask: int = MASK_POSITION_YAW
    coordinate_frame: int = MAV_FRAME_LOCAL_NED


@dataclass(frozen=True)
class RcOverride:
    """RC_CHANNELS_OVERRIDE channels 1-4 (roll, pitch, throttle, yaw), microseconds."""
    roll: int
    pitch: int
    throttle: int
    yaw: int
    saturated: bool = False


def check_attitude_mask(type_mask: int) -> None:
    """Raise unless ArduPilot would act on ``type_mask`` (see module docstring)."""
    rate_bits = type_mask & RATE_BITS
    if rate_bits not in (0, RATE_BITS):
        raise SetpointError(f"type_mask {type_mask}: rate bits {rate_bits:#05b} partially set; "
                            "ArduPilot stops on a partial rate mask (use all three or none)")
    if type_mask & THROTTLE_IGNORE:
        raise SetpointError(f"type_mask {type_mask}: throttle ignored (bit 64); ArduPilot stops")


def _finite(name: str, values) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise SetpointError(f"{name} = {a.tolist()}: not finite")
    return a


def rates_target(thrust_n: float, rates_flu, model: ThrustModel,
                 voltage: Optional[float] = None) -> AttitudeTarget:
    """Thrust (N) + body rates FLU (rad/s) -> SET_ATTITUDE_TARGET with type_mask 128.
    Plain floats: this runs on every setpoint (200 Hz)."""
    if len(rates_flu) != 3:
        raise SetpointError(f"body rates: {len(rates_flu)} values, need 3")
    p, q, r = (float(x) for x in rates_flu)
    if not math.isfinite(thrust_n):
        raise SetpointError(f"thrust = {thrust_n}: not finite")
    if not math.isfinite(p + q + r):
        raise SetpointError(f"body rates = {[p, q, r]}: not finite")
    if thrust_n < 0:
        raise SetpointError(f"thrust = {thrust_n} N: negative")
    u, sat = model.to_normalized(thrust_n, voltage)
    return AttitudeTarget(MASK_RATES, (1.0, 0.0, 0.0, 0.0), (p, -q, -r), u, sat)   # FLU -> FRD


def attitude_from_force(force_enu, yaw_enu: float) -> tuple[np.ndarray, float]:
    """(R_enu_flu, |F|) for a world force and desired heading; raises if |F| is ~0 or F
    does not point above the horizon (no attitude can produce it)."""
    f = _finite("force", force_enu)
    _finite("yaw", [yaw_enu])
    if f.shape != (3,):
        raise SetpointError(f"force: shape {f.shape}, need (3,)")
    t = float(np.linalg.norm(f))
    if t < MIN_THRUST_N:
        raise SetpointError(f"force = {f.tolist()} N: magnitude {t:.2e} below {MIN_THRUST_N} N, "
                            "no attitude defined")
    if f[2] <= 0:
        raise SetpointError(f"force = {f.tolist()} N: points at or below the horizon (z <= 0)")
    z = f / t
    yc = np.array((-math.sin(yaw_enu), math.cos(yaw_enu), 0.0))
    x = np.cross(yc, z)
    x /= np.linalg.norm(x)          # |yc x z| > 0: z has a positive vertical part, yc none
    y = np.cross(z, x)
    return np.column_stack((x, y, z)), t


def force_attitude_target(force_enu, yaw_enu: float, model: ThrustModel,
                          voltage: Optional[float] = None) -> AttitudeTarget:
    """World force (N, ENU) + yaw (rad, ENU) -> SET_ATTITUDE_TARGET with type_mask 7."""
    R, t = attitude_from_force(force_enu, yaw_enu)
    q = rot_to_quat(frames_ned.rot_enu_flu_to_ned_frd(R))
    u, sat = model.to_normalized(t, voltage)
    return AttitudeTarget(MASK_ATTITUDE, tuple(frames_ned.to_wxyz(q)), (0.0, 0.0, 0.0), u, sat)


def hold_position_target(position_enu, yaw_enu: float) -> PositionTarget:
    """The setpoint the bridge sends (and repeats) when the controller's stream goes stale: hold
    ``position_enu`` (m, ENU, the last mocap position) at heading ``yaw_enu`` (rad, ENU).

    Position only (velocity, acceleration and yaw rate ignored): ArduPilot's GUIDED switches
    to its position controller at once (ModeGuided::set_destination, no timeout), on the EKF's
    external-nav estimate. Stopping the stream alone would leave the last thrust+rate target
    acting open loop until GUID_TIMEOUT (3 s: a 0.6 % thrust error is a 0.3 m sink, a residual
    0.01 rad/s a 1.7 deg tilt), after which ArduPilot levels and holds altitude but not
    position. If every hold is lost, that GUID_TIMEOUT behaviour is the fallback."""
    p = _finite("hold position", position_enu)
    _finite("hold yaw", [yaw_enu])
    if p.shape != (3,):
        raise SetpointError(f"hold position: shape {p.shape}, need (3,)")
    yaw_ned = math.remainder(math.pi / 2 - yaw_enu, 2 * math.pi)
    return PositionTarget(tuple(frames_ned.enu_to_ned(p).tolist()), yaw_ned)


def accel_target(force_enu, mass_kg: float) -> AccelTarget:
    """World force (N, ENU) -> acceleration-only target: a = F/m - g e3, in NED."""
    f = _finite("force", force_enu)
    if not (math.isfinite(mass_kg) and mass_kg > 0):
        raise SetpointError(f"mass = {mass_kg!r} kg: must be > 0")
    a = frames_ned.enu_to_ned(f / mass_kg - np.array((0.0, 0.0, G)))
    if np.any(np.abs(a) >= 1000.0):
        raise SetpointError(f"acceleration {a.tolist()} m/s^2: ArduPilot rejects >= 1000")
    return AccelTarget(tuple(a.tolist()))


@dataclass(frozen=True)
class RcMapping:
    """STABILIZE stick scaling: angle_max_rad = ANGLE_MAX, yaw_rate_max = PILOT_Y_RATE
    (rad/s, PILOT_Y_EXPO = 0), PWM min/trim/max of channels 1-4 (RCn_MIN/TRIM/MAX), yaw gain
    k_yaw (1/s) turning the heading error into a yaw-rate stick."""
    angle_max_rad: float = math.radians(30.0)
    yaw_rate_max: float = math.radians(90.0)
    k_yaw: float = 1.0
    pwm_min: int = 1100
    pwm_trim: int = 1500
    pwm_max: int = 1900
    mid_stick: float = 0.5


def _pwm_centered(stick: float, m: RcMapping) -> int:
    s = min(max(stick, -1.0), 1.0)
    return int(round(m.pwm_trim + s * ((m.pwm_max - m.pwm_trim) if s >= 0 else (m.pwm_trim - m.pwm_min))))


def rc_override(force_enu, yaw_enu: float, current_yaw_enu: float, model: ThrustModel,
                mapping: RcMapping, voltage: Optional[float] = None) -> RcOverride:
    """World force + desired yaw -> RC_CHANNELS_OVERRIDE for STABILIZE (sticks as ArduPilot
    reads them: roll right / pitch up / yaw right positive, FRD/NED)."""
    _finite("current yaw", [current_yaw_enu])
    R, t = attitude_from_force(force_enu, yaw_enu)
    roll, pitch, _ = frames_ned.euler_zyx(frames_ned.rot_enu_flu_to_ned_frd(R))
    roll_stick_angle = math.atan(math.tan(roll) / math.cos(pitch))   # inverse lateral tilt
    rs, ps = roll_stick_angle / mapping.angle_max_rad, pitch / mapping.angle_max_rad
    sat = math.hypot(rs, ps) > 1.0 + 1e-9
    # heading error, NED yaw = pi/2 - ENU yaw: a positive ENU error is a negative NED rate
    err_enu = math.remainder(yaw_enu - current_yaw_enu, 2.0 * math.pi)
    ys = -mapping.k_yaw * err_enu / mapping.yaw_rate_max
    sat |= abs(ys) > 1.0
    u, tsat = model.to_normalized(t, voltage)
    s = stick_from_throttle(u, model.hover_throttle, mapping.mid_stick)
    thr = int(round(mapping.pwm_min + s * (mapping.pwm_max - mapping.pwm_min)))
    return RcOverride(_pwm_centered(rs, mapping), _pwm_centered(ps, mapping), thr,
                      _pwm_centered(ys, mapping), sat or tsat)
