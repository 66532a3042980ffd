"""Safety logic of the controller node (no rclpy): may it output, and the output limits.

:func:`assess` turns the inputs into a :class:`Verdict`:

* ``abort`` -- a tracked body (the latest accepted sample, fresh or not) is outside the
  geofence box. The node latches ABORT and publishes no setpoints until an operator calls
  a service with the vehicle back inside; the bridge is expected to land / terminate.
* ``hold``  -- an input is missing or stale (older than odom_timeout_s), or a
  tracking_lost topic says True. The node publishes no setpoints while it lasts; the bridge
  holds with its own estimator (its failsafe). When the inputs recover the node re-anchors
  at the position it then sees (see tps_control.app.supervisor).
* ``ok``.

Limits (what a flight engineer expects from an autopilot: keep flying, degrade, say so):

* thrust is clipped to [thrust_min, thrust_max] and flagged, at every output level;
* tilt: the desired thrust direction is limited to max_tilt from vertical at the force
  level (horizontal part scaled down, vertical part kept, then the magnitude clipped to
  the thrust range) and flagged. At the thrust_rates and torque levels the body rates and
  torques come from the backstepping law for the unmodified direction, so there the tilt
  is only flagged (the DI bound u_inf and the autopilot's own angle limit bound it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tps_control.app.config import Limits

OK, HOLD, ABORT = "ok", "hold", "abort"


@dataclass(frozen=True)
class Verdict:
    """``action`` ok | hold | abort; ``key`` identifies the cause (changes are reported when it
    changes, not when a number in ``reason`` does)."""

    action: str
    key: str
    reason: str


VERDICT_OK = Verdict(OK, "", "")


def fence_violation(p: np.ndarray, limits: Limits) -> str:
    """'' inside the box, else which bound is crossed, e.g. 'x=3.200 > 2.5'."""
    for i, axis in enumerate("xyz"):
        if p[i] < limits.fence_min[i]:
            return f"{axis}={p[i]:.3f} < {limits.fence_min[i]:g}"
        if p[i] > limits.fence_max[i]:
            return f"{axis}={p[i]:.3f} > {limits.fence_max[i]:g}"
    return ""


def assess(now: float, samples: dict, timeout: float, tracking_lost: dict, limits: Limits,
           max_future: float = 0.0) -> Verdict:
    """Verdict for ``samples`` (topic -> latest OdometrySample or None) and ``tracking_lost``
    (topic -> True/False, or None before the first message: not counted as lost). A sample
    stamped more than ``max_future`` ahead of ``now`` (the clock jumped back) is not fresh."""
    for topic, s in samples.items():
        if s is not None:
            where = fence_violation(s.p, limits)
            if where:
                return Verdict(ABORT, f"fence:{topic}", f"outside geofence {where} ({topic})")
    for topic, s in samples.items():
        if s is None:
            return Verdict(HOLD, f"none:{topic}", f"no odometry yet on {topic}")
        age = now - s.stamp
        if age > timeout:
            return Verdict(HOLD, f"stale:{topic}", f"odometry stale {age:.2f} s on {topic}")
        if age < -max_future:
            return Verdict(HOLD, f"ahead:{topic}", f"odometry stamped {-age:.2f} s ahead of the "
                           f"clock on {topic} (clock jumped back?)")
    for topic, lost in tracking_lost.items():
        if lost:
            return Verdict(HOLD, f"lost:{topic}", f"tracking lost ({topic})")
    return VERDICT_OK


def tilt_of(f: np.ndarray) -> float:
    """Angle (rad) between the vector f and the world vertical e3; pi/2 for f = 0."""
    h = math.hypot(float(f[0]), float(f[1]))
    return math.atan2(h, float(f[2])) if (h > 0.0 or f[2] != 0.0) else math.pi / 2


@dataclass(frozen=True)
class Limited:
    """Outputs after the limits, with the flags."""

    force_world: np.ndarray  # N, world (force level: tilt-limited and clipped)
    thrust: float  # N (clipped)
    tilt: float  # desired tilt before limiting (rad)
    tilt_saturated: bool
    thrust_saturated: bool


def clip_thrust(thrust: float, limits: Limits) -> tuple[float, bool]:
    t = min(max(thrust, limits.thrust_min), limits.thrust_max)
    return t, t != thrust


def limit(force_world: np.ndarray, thrust: float, limits: Limits, shape_force: bool) -> Limited:
    """Apply the limits of the module docstring; ``shape_force`` at the force level."""
    f = np.asarray(force_world, dtype=float)
    tilt = tilt_of(f)
    tilt_sat = tilt > limits.max_tilt
    if not shape_force:
        t, t_sat = clip_thrust(thrust, limits)
        return Limited(f, t, tilt, tilt_sat, t_sat)
    if tilt_sat:
        h = math.hypot(f[0], f[1])
        fz = max(float(f[2]), 0.0)  # a downward demand keeps no vertical part: thrust_min below
        scale = fz * math.tan(limits.max_tilt) / h if h > 0.0 else 0.0
        f = np.array((f[0] * scale, f[1] * scale, fz))
    mag = float(np.linalg.norm(f))
    t, t_sat = clip_thrust(mag, limits)
    if t_sat:
        f = f * (t / mag) if mag > 0.0 else np.array((0.0, 0.0, t))
    return Limited(f, t, tilt, tilt_sat, t_sat)
