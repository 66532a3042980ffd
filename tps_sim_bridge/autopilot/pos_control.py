"""The position / climb-rate controller of the emulated GUIDED, LAND and BRAKE modes.

A simplified AC_PosControl (libraries/AC_AttitudeControl/AC_PosControl.cpp), world ENU:
a kinematic target (p_t, v_t, a_t) moves with the demand -- position targets stay put,
velocity targets integrate position, acceleration targets integrate velocity and position
(ArduPilot's input_*_cm calls do the same) -- and is tracked by the cascade

    v_cmd = v_t + kp (p_t - p)   (limited to the configured speeds)
    a_cmd = a_t + kv (v_cmd - v) + (z only) integral of ki (v_cmd - v)

with GUID_OPTIONS bits 4/5 (do not stabilise position / velocity xy) removing the xy
position (and velocity) correction, as ModeGuided::stabilizing_pos_xy/vel_xy do. The
acceleration becomes a thrust vector (a_cmd + g e3, tilt limited to angle_max) and a
throttle hover * (g + a_z)/g that angle boost later scales by 1/cos(tilt). Gains are
ArduPilot's defaults in its units' SI equivalent (PSC_POSXY_P 1, PSC_VELXY_P 2, PSC_POSZ_P
1, PSC_VELZ_P 5); ArduPilot's sqrt controller, jerk limits and the acceleration PID are
left out.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_E3 = np.array((0.0, 0.0, 1.0))


@dataclass(frozen=True)
class PosControlParams:
    kp_xy: float = 1.0
    kv_xy: float = 2.0
    kp_z: float = 1.0
    kv_z: float = 5.0
    ki_z: float = 2.0
    imax_z: float = 3.0          # m/s^2
    speed_xy: float = 5.0        # WPNAV_SPEED 500 cm/s
    speed_up: float = 2.5        # WPNAV_SPEED_UP 250 cm/s
    speed_down: float = 1.5      # WPNAV_SPEED_DN 150 cm/s
    accel_xy: float = 5.0        # m/s^2
    accel_z: float = 2.5         # m/s^2
    angle_max: float = math.radians(30.0)  # ANGLE_MAX 3000 cdeg
    gravity: float = 9.81


def attitude_from_accel(a_cmd: np.ndarray, yaw: float, angle_max: float,
                        gravity: float) -> tuple[np.ndarray, float]:
    """Body-to-world R_d whose z axis points along a_cmd + g e3 (tilt <= angle_max) with
    heading yaw, and the tilt angle of that thrust vector. (Plain floats inside: this runs
    at the autopilot's 400 Hz in every position-controlled mode.)"""
    fx, fy, fz = (float(c) for c in a_cmd)
    fz = max(fz + gravity, 0.1 * gravity)
    h = math.hypot(fx, fy)
    lim = fz * math.tan(angle_max)
    if h > lim:
        fx, fy = fx * lim / h, fy * lim / h
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    zx, zy, zz = fx / n, fy / n, fz / n
    cx, cy = math.cos(yaw), math.sin(yaw)
    yx, yy, yz = -zz * cy, zz * cx, zx * cy - zy * cx        # z x (cos yaw, sin yaw, 0)
    k = 1.0 / math.sqrt(yx * yx + yy * yy + yz * yz)
    yx, yy, yz = k * yx, k * yy, k * yz
    xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx    # y x z
    return np.array(((xx, yx, zx), (xy, yy, zy), (xz, yz, zz))), math.acos(min(1.0, zz))


class PosControl:
    """Kinematic target + cascade; ``update`` returns the commanded acceleration (ENU)."""

    def __init__(self, params: PosControlParams | None = None):
        self.params = params if params is not None else PosControlParams()
        self.p_t = np.zeros(3)
        self.v_t = np.zeros(3)
        self.a_t = np.zeros(3)
        self.integral_z = 0.0
        self.active_xy = False
        self.active_z = False

    def init_z(self, p: np.ndarray, v: np.ndarray) -> None:
        self.p_t[2], self.v_t[2], self.a_t[2] = p[2], 0.0, 0.0
        self.integral_z = 0.0
        self.active_z = True

    def init_xy(self, p: np.ndarray, v: np.ndarray) -> None:
        self.p_t[:2], self.v_t[:2], self.a_t[:2] = p[:2], 0.0, 0.0
        self.active_xy = True

    def hold(self, p: np.ndarray, v: np.ndarray) -> None:
        """Stop and hold here (targets at the current position, zero velocity)."""
        self.p_t, self.v_t, self.a_t = np.array(p, dtype=float), np.zeros(3), np.zeros(3)
        self.active_xy = self.active_z = True

    def set_climb_rate(self, climb: float) -> None:
        prm = self.params
        self.v_t[2] = min(max(float(climb), -prm.speed_down), prm.speed_up)
        self.a_t[2] = 0.0

    def advance(self, dt: float) -> None:
        """Move the kinematic target by dt."""
        self.p_t = self.p_t + self.v_t * dt + 0.5 * self.a_t * dt * dt
        self.v_t = self.v_t + self.a_t * dt

    def update(self, dt: float, p: np.ndarray, v: np.ndarray, stab_pos_xy: bool = True,
               stab_vel_xy: bool = True, integrate: bool = True) -> np.ndarray:
        prm = self.params
        self.advance(dt)
        if not stab_vel_xy:
            self.p_t[:2], self.v_t[:2] = p[:2], v[:2]
        elif not stab_pos_xy:
            self.p_t[:2] = p[:2]
        e_p = self.p_t - p
        v_cmd = self.v_t.copy()
        v_cmd[:2] += prm.kp_xy * e_p[:2]
        v_cmd[2] += prm.kp_z * e_p[2]
        sp = math.hypot(v_cmd[0], v_cmd[1])
        if sp > prm.speed_xy:
            v_cmd[:2] *= prm.speed_xy / sp
        v_cmd[2] = min(max(v_cmd[2], -prm.speed_down), prm.speed_up)
        e_v = v_cmd - v
        if integrate:
            self.integral_z = min(max(self.integral_z + prm.ki_z * e_v[2] * dt, -prm.imax_z), prm.imax_z)
        a = self.a_t.copy()
        a[:2] += prm.kv_xy * e_v[:2]
        a[2] += prm.kv_z * e_v[2] + self.integral_z
        ah = math.hypot(a[0], a[1])
        if ah > prm.accel_xy:
            a[:2] *= prm.accel_xy / ah
        a[2] = min(max(a[2], -prm.accel_z), prm.accel_z)
        return a
