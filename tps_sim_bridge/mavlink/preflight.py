"""Pre-arm configuration checks: the autopilot parameters the setpoint path relies on (no rclpy).

The bridge reads each name in :func:`required_parameters` with PARAM_REQUEST_READ before
arming and refuses to arm while :func:`check` returns any :class:`Refusal`; each names the
parameter, the value read and the value needed. What each requirement rests on (ArduPilot
source, master 2025):

* GUID_OPTIONS bit 3 (8, "SetAttitudeTarget interpreted as Thrust"): ``ModeGuided::
  set_attitude_target_provides_thrust``; clear, SET_ATTITUDE_TARGET thrust is a climb-rate
  demand (0.5 = hold altitude) -- paths ``rates`` and ``attitude``.
* ATC_ANGLE_BOOST = 0: with thrust in use ``angle_control_run`` calls
  ``set_throttle_out(thrust, apply_angle_boost=true, ...)`` and the boost divides by
  cos(tilt); the TPS laws already command thrust along the body axis -- ``rates``,
  ``attitude``.
* GUID_TIMEOUT (s, default 3): after it without setpoints ``angle_control_run`` levels the
  vehicle and holds altitude; it must be longer than the bridge's own setpoint timeout (else
  ArduPilot times out first on every gap) and at most ``guid_timeout_max_s`` -- GUIDED paths.
* External navigation (mocap): EK3_SRC1_POSXY = 6, EK3_SRC1_POSZ = 6, EK3_SRC1_YAW = 6 (6 = ExternalNav); EK3_SRC1_VELXY
  and EK3_SRC1_VELZ = 6 only when ODOMETRY (which carries velocity) is sent, else 0 (none):
  VISION_POSITION_ESTIMATE carries no velocity. VISO_TYPE (must be 1, MAVLink) is not read:
  with it 0 the EKF gets no position and ArduPilot's own pre-arm ("Need Position Estimate")
  refuses, and the SIL emulation has no such parameter.
* Battery compensation in the bridge: MOT_BAT_VOLT_MAX = 0 (else ArduPilot compensates too)
  and MOT_THST_EXPO equal to the bridge's ``thrust_expo`` (the curve it inverts).
* RC path (STABILIZE): ANGLE_MAX (centidegrees) and PILOT_Y_RATE (deg/s, PILOT_Y_EXPO = 0)
  equal the bridge's stick scaling.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Optional

PATHS = ("rates", "attitude", "accel", "rc")
GUIDED_PATHS = ("rates", "attitude", "accel")
EXTERNAL_NAV = 6
GUID_OPTIONS_USE_THRUST = 8


@dataclass(frozen=True)
class Refusal:
    parameter: str
    value: object
    needed: str
    reason: str

    def __str__(self) -> str:
        return f"{self.parameter} = {self.value}: needs {self.needed} ({self.reason})"


@dataclass(frozen=True)
class PreflightConfig:
    path: str
    setpoint_timeout_s: float
    guid_timeout_max_s: float = 3.0
    extnav: bool = True
    extnav_odometry: bool = False          # ODOMETRY (with velocity) rather than VISION_POSITION_ESTIMATE only
    battery_compensation: bool = False
    thrust_expo: float = 0.65
    rc_angle_max_deg: float = 30.0
    rc_yaw_rate_max_deg: float = 90.0


def required_parameters(cfg: PreflightConfig) -> list[str]:
    names = []
    if cfg.path in ("rates", "attitude"):
        names += ["GUID_OPTIONS", "ATC_ANGLE_BOOST"]
    if cfg.path in GUIDED_PATHS:
        names.append("GUID_TIMEOUT")
    if cfg.path == "rc":
        names += ["ANGLE_MAX", "PILOT_Y_RATE", "PILOT_Y_EXPO"]
    if cfg.extnav:
        names += ["EK3_SRC1_POSXY", "EK3_SRC1_POSZ", "EK3_SRC1_YAW",
                  "EK3_SRC1_VELXY", "EK3_SRC1_VELZ"]
    if cfg.battery_compensation:
        names += ["MOT_BAT_VOLT_MAX", "MOT_THST_EXPO"]
    return names


def _equal(params, name, needed, reason, out, tol=1e-6):
    v = params[name]
    if not abs(v - needed) <= tol:
        out.append(Refusal(name, _fmt(v), _fmt(needed), reason))


def _fmt(v):
    return int(v) if float(v).is_integer() else round(float(v), 6)


def check(params: Mapping[str, float], cfg: PreflightConfig,
          extnav_age_s: Optional[float] = None, extnav_timeout_s: float = 0.5) -> list[Refusal]:
    """Every reason not to arm; empty when the configuration fits the setpoint path.

    ``params``: values read from the autopilot (a missing name is a refusal of its own);
    ``extnav_age_s``: age of the last external-nav message sent (None: none yet)."""
    if cfg.path not in PATHS:
        raise ValueError(f"path {cfg.path!r}: one of {PATHS}")
    out: list[Refusal] = []
    missing = [n for n in required_parameters(cfg) if n not in params or not math.isfinite(params[n])]
    for n in missing:
        out.append(Refusal(n, "unread", "a value", "no PARAM_VALUE from the autopilot"))
    p = {k: v for k, v in params.items() if k not in missing}
    have = lambda n: n in p  # noqa: E731
    if cfg.path in ("rates", "attitude"):
        if have("GUID_OPTIONS") and not int(p["GUID_OPTIONS"]) & GUID_OPTIONS_USE_THRUST:
            out.append(Refusal("GUID_OPTIONS", _fmt(p["GUID_OPTIONS"]),
                               f"bit 3 set (value {int(p['GUID_OPTIONS']) | 8})",
                               "clear, SET_ATTITUDE_TARGET thrust is a climb rate, not thrust"))
        if have("ATC_ANGLE_BOOST"):
            _equal(p, "ATC_ANGLE_BOOST", 0, "angle boost would divide the thrust by cos(tilt)", out)
    if cfg.path in GUIDED_PATHS and have("GUID_TIMEOUT"):
        gt = p["GUID_TIMEOUT"]
        if not cfg.setpoint_timeout_s < gt <= cfg.guid_timeout_max_s:
            out.append(Refusal("GUID_TIMEOUT", _fmt(gt),
                               f"{cfg.setpoint_timeout_s} < value <= {cfg.guid_timeout_max_s} s",
                               "ArduPilot's own hold must follow the bridge's setpoint timeout"))
    if cfg.path == "rc":
        if have("ANGLE_MAX"):
            _equal(p, "ANGLE_MAX", round(cfg.rc_angle_max_deg * 100), "stick scaling", out, tol=0.5)
        if have("PILOT_Y_RATE"):
            _equal(p, "PILOT_Y_RATE", cfg.rc_yaw_rate_max_deg, "yaw stick scaling", out, tol=1e-3)
        if have("PILOT_Y_EXPO"):
            _equal(p, "PILOT_Y_EXPO", 0, "the bridge maps yaw rate to the stick linearly", out)
    if cfg.extnav:
        for n in ("EK3_SRC1_POSXY", "EK3_SRC1_POSZ", "EK3_SRC1_YAW"):
            if have(n):
                _equal(p, n, EXTERNAL_NAV, "6 = ExternalNav: the mocap is the position/yaw source", out)
        vel = EXTERNAL_NAV if cfg.extnav_odometry else 0
        why = ("ODOMETRY carries the mocap velocity" if cfg.extnav_odometry
               else "VISION_POSITION_ESTIMATE carries no velocity: 0 = none")
        for n in ("EK3_SRC1_VELXY", "EK3_SRC1_VELZ"):
            if have(n):
                _equal(p, n, vel, why, out)
        if extnav_age_s is None or not extnav_age_s <= extnav_timeout_s:
            age = "never sent" if extnav_age_s is None else f"{extnav_age_s:.2f} s old"
            out.append(Refusal("external navigation", age, f"a message within {extnav_timeout_s} s",
                               "no mocap odometry forwarded to the EKF"))
    if cfg.battery_compensation:
        if have("MOT_BAT_VOLT_MAX"):
            _equal(p, "MOT_BAT_VOLT_MAX", 0, "the bridge compensates the battery itself", out)
        if have("MOT_THST_EXPO"):
            _equal(p, "MOT_THST_EXPO", cfg.thrust_expo, "the bridge inverts the same motor curve",
                   out, tol=1e-3)
    return out
