"""Newtons <-> ArduPilot's normalized thrust in [0, 1] (no rclpy).

What ArduPilot does with the ``thrust`` of SET_ATTITUDE_TARGET (verified in
libraries/AP_Motors/AP_Motors_Thrust_Linearization.cpp and ArduCopter/mode_guided.cpp,
ArduPilot master 2025): with GUID_OPTIONS bit 3 set, ``angle_control_run`` calls
``attitude_control->set_throttle_out(thrust, true, ...)``; the motor mixer works in a
thrust-linear domain and ``apply_thrust_curve_and_volt_scaling`` maps a motor's thrust
share ``t`` to the actuator as

    throttle_ratio = ((e - 1) + sqrt((1 - e)^2 + 4 e lift_max t)) / (2 e)
    actuator       = throttle_ratio * battery_scale,   battery_scale = 1 / v_filt

with e = MOT_THST_EXPO, v_filt = V / MOT_BAT_VOLT_MAX (low-passed, clamped to
[MOT_BAT_VOLT_MIN, MOT_BAT_VOLT_MAX] / MAX) and lift_max = v (1 - e) + e v^2; with
MOT_BAT_VOLT_MAX = 0 both are 1.

Physical model used here: a motor at actuator a on a battery at voltage fraction v gives
thrust F_max ((1 - e) x + e x^2) with x = a v (the curve MOT_THST_EXPO is meant to match).
So, when the autopilot's MOT_THST_EXPO equals the motors' e:

* ArduPilot compensates the battery (MOT_BAT_VOLT_MAX > 0): u = F / F_max exactly;
* the bridge compensates (``battery_compensation``, MOT_BAT_VOLT_MAX = 0 on the autopilot):
  u = c(c^-1(F / F_max) / v), c(x) = (1 - e) x + e x^2, from the last SYS_STATUS /
  BATTERY_STATUS voltage;
* neither: u = F / F_max, exact only at full battery.

Angle boost (ATC_ANGLE_BOOST = 1) divides the thrust by cos(tilt) inside ArduPilot; the
TPS laws command the thrust along the body axis, so the preflight check requires it off.

The RC path (STABILIZE) passes the throttle stick through ``Mode::get_pilot_desired_throttle``
(ArduCopter/mode.cpp): stick s in [0, 1] -> s_in (0.5 at mid stick) ->
u = s_in (1 - k) + k s_in^3, k = clamp(-(MOT_THST_HOVER - 0.5) / 0.375, -0.5, 1);
:func:`stick_from_throttle` inverts it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

G = 9.80665


class ThrustModelError(ValueError):
    """A thrust model parameter or input out of its domain; the message names it."""


def curve(x: float, expo: float) -> float:
    """Thrust fraction of an effective actuator x in [0, 1]: (1 - e) x + e x^2."""
    return (1.0 - expo) * x + expo * x * x


def curve_inverse(f: float, expo: float) -> float:
    """x with curve(x, expo) = f: ArduPilot's throttle_ratio with lift_max = 1,
    ((e - 1) + sqrt((1 - e)^2 + 4 e f)) / (2 e), written in the rationalized form
    2 f / ((1 - e) + sqrt(...)), which is exact for e -> 0 too."""
    disc = math.sqrt(max(0.0, (1.0 - expo) ** 2 + 4.0 * expo * f))
    return 2.0 * f / ((1.0 - expo) + disc) if f > 0 else 0.0


@dataclass(frozen=True)
class ThrustModel:
    """max_thrust_n: total thrust at full actuator and full battery (N); expo: motor curve
    (= MOT_THST_EXPO, -1..1); hover_throttle: MOT_THST_HOVER (0.125..0.6875, used by the RC
    path); battery_compensation with batt_volt_max/min (V, as MOT_BAT_VOLT_MAX/MIN)."""

    max_thrust_n: float
    expo: float = 0.65
    hover_throttle: float = 0.35
    battery_compensation: bool = False
    batt_volt_max: float = 0.0
    batt_volt_min: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.max_thrust_n) and self.max_thrust_n > 0):
            raise ThrustModelError(f"max_thrust_n = {self.max_thrust_n!r}: must be > 0")
        if not -1.0 <= self.expo <= 1.0:
            raise ThrustModelError(f"expo = {self.expo!r}: must be in [-1, 1]")
        if not 0.125 <= self.hover_throttle <= 0.6875:
            raise ThrustModelError(f"hover_throttle = {self.hover_throttle!r}: must be in "
                                   "[0.125, 0.6875] (ArduPilot's MOT_THST_HOVER range)")
        if self.battery_compensation and not 0 < self.batt_volt_min < self.batt_volt_max:
            raise ThrustModelError(f"batt_volt_min = {self.batt_volt_min!r}, batt_volt_max = "
                                   f"{self.batt_volt_max!r}: need 0 < min < max for battery "
                                   "compensation")

    def voltage_fraction(self, voltage: Optional[float]) -> float:
        """v = V / V_max clamped as ArduPilot does (min raised to 0.6 V_max); 1 without
        compensation or without a valid reading (below 0.25 V_min counts as none)."""
        if not self.battery_compensation or voltage is None or not math.isfinite(voltage):
            return 1.0
        vmin = max(self.batt_volt_min, 0.6 * self.batt_volt_max)
        if voltage < 0.25 * self.batt_volt_min:
            return 1.0
        return min(max(voltage, vmin), self.batt_volt_max) / self.batt_volt_max

    def to_normalized(self, thrust_n: float, voltage: Optional[float] = None) -> tuple[float, bool]:
        """(u, saturated): the normalized thrust for thrust_n newtons, clipped to [0, 1]."""
        if not math.isfinite(thrust_n):
            raise ThrustModelError(f"thrust = {thrust_n!r} N: not finite")
        if thrust_n < 0:
            raise ThrustModelError(f"thrust = {thrust_n!r} N: negative (a quadrotor cannot pull)")
        f = thrust_n / self.max_thrust_n
        v = self.voltage_fraction(voltage)
        if v < 1.0:
            saturated = curve_inverse(f, self.expo) / v > 1.0
            # saturated: exactly full throttle (curve(1) rounds to 1 - 1 ulp for some expo)
            u = 1.0 if saturated else curve(curve_inverse(min(f, 1.0), self.expo) / v, self.expo)
        else:
            u, saturated = f, f > 1.0
        return min(max(u, 0.0), 1.0), saturated

    def to_newtons(self, u: float, voltage: Optional[float] = None) -> float:
        """Inverse of :meth:`to_normalized` on [0, 1]."""
        v = self.voltage_fraction(voltage)
        if v < 1.0:
            return self.max_thrust_n * curve(curve_inverse(u, self.expo) * v, self.expo)
        return self.max_thrust_n * u


# -- RC throttle (STABILIZE) ------------------------------------------------------------------
def _rc_expo(hover_throttle: float) -> float:
    return min(max(-(hover_throttle - 0.5) / 0.375, -0.5), 1.0)


def throttle_from_stick(stick: float, hover_throttle: float, mid_stick: float = 0.5) -> float:
    """ArduCopter's Mode::get_pilot_desired_throttle, stick and mid stick in [0, 1]."""
    s = min(max(stick, 0.0), 1.0)
    s_in = 0.5 * s / mid_stick if s < mid_stick else 0.5 + 0.5 * (s - mid_stick) / (1.0 - mid_stick)
    k = _rc_expo(hover_throttle)
    return s_in * (1.0 - k) + k * s_in ** 3


def stick_from_throttle(u: float, hover_throttle: float, mid_stick: float = 0.5) -> float:
    """Inverse of :func:`throttle_from_stick` (monotone on [0, 1]: bisection to 1e-9)."""
    u = min(max(u, 0.0), 1.0)
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if throttle_from_stick(mid, hover_throttle, mid_stick) < u:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# -- hover calibration ------------------------------------------------------------------------
@dataclass(frozen=True)
class HoverCalibration:
    max_thrust_n: float      # fitted F_max (N)
    hover_throttle: float    # u at which the fitted model hovers the given mass level
    residual_rms_n: float    # RMS of m (a_up + g) / cos(tilt) - F_max u over the samples
    samples: int


def calibrate_hover(u: Sequence[float], accel_up: Sequence[float], cos_tilt: Sequence[float],
                    mass_kg: float, min_samples: int = 50) -> HoverCalibration:
    """Fit F_max from a stretch of near-hover flight: thrust along the body axis is
    m (a_up + g) / cos(tilt) (a_up: world vertical acceleration, from mocap) and the model
    says F = F_max u (u: the normalized thrust actually sent, battery-compensated if
    enabled), so F_max is the least-squares slope through the origin. Raises if the
    samples are too few, non-finite or do not excite u."""
    u = np.asarray(u, dtype=float)
    a = np.asarray(accel_up, dtype=float)
    c = np.asarray(cos_tilt, dtype=float)
    if not (u.shape == a.shape == c.shape and u.ndim == 1):
        raise ThrustModelError("hover calibration: u, accel_up and cos_tilt must be 1-D and "
                               "of equal length")
    if len(u) < min_samples:
        raise ThrustModelError(f"hover calibration: {len(u)} samples, need {min_samples}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(a)) and np.all(np.isfinite(c))):
        raise ThrustModelError("hover calibration: non-finite sample")
    if np.any(c < 0.5):
        raise ThrustModelError("hover calibration: tilt above 60 deg in the samples")
    if not (math.isfinite(mass_kg) and mass_kg > 0):
        raise ThrustModelError(f"hover calibration: mass = {mass_kg!r} kg")
    force = mass_kg * (a + G) / c
    den = float(u @ u)
    if den <= 0:
        raise ThrustModelError("hover calibration: u is zero throughout")
    fmax = float(u @ force) / den
    if fmax <= 0:
        raise ThrustModelError(f"hover calibration: fitted max thrust {fmax:.3f} N is not positive")
    resid = float(np.sqrt(np.mean((force - fmax * u) ** 2)))
    return HoverCalibration(fmax, mass_kg * G / fmax, resid, len(u))
