"""Acceptance of odometry for the controller (no rclpy): frames, numbers, time, jumps.

nav_msgs/Odometry carries the pose in header.frame_id (world ENU here) and the twist in
child_frame_id (the body frame, FLU). The controller needs the world velocity
v = R v_body and the body rates omega = twist.angular, with R the body-to-world rotation
of the pose quaternion (x, y, z, w).

:class:`OdometryGate` accepts a message, or rejects it with :class:`Rejected` whose
``reason`` is one of :data:`REASONS`:

* ``frame``     header.frame_id or child_frame_id is not the configured one;
* ``nan``       a NaN or inf in the position, orientation or twist;
* ``quaternion`` | |q| - 1 | > quat_tolerance (within it q is normalised);
* ``future``    stamp more than max_future ahead of the node clock;
* ``stale``     stamp older than the timeout already on arrival;
* ``order``     stamp not newer than the last accepted one (duplicate or out of order);
* ``jump``      position or attitude moved faster than the jump limits since the last
  accepted message (only checked while that one is younger than the timeout, so that
  after a genuine outage the first good message re-anchors the gate).

If the node clock jumps back (a simulation restarts) the last accepted sample lies in the
future; the gate then re-anchors on the next good message instead of refusing every newer
one as out of order, and :func:`tps_control.app.safety.assess` withholds meanwhile.

A rejected message changes nothing: the latest accepted sample stays, and ages; the
controller's staleness check then withholds the output if no good message follows.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from tps_control.geometry import quat_to_rot
from tps_control.app.config import InputChecks

REASONS = ("frame", "nan", "quaternion", "future", "stale", "order", "jump")


class Rejected(ValueError):
    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class OdometrySample:
    """One accepted odometry: stamp (s, measurement time), world p and v, R body-to-world,
    omega body rates (rad/s). ``stamp_ns`` keeps the exact stamp for the setpoint header."""

    stamp: float
    stamp_ns: int
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    q: tuple = (0.0, 0.0, 0.0, 1.0)   # the unit quaternion (x, y, z, w) of R


class OdometryGate:
    """Checks one odometry stream; ``latest`` is the newest accepted sample (or None)."""

    def __init__(self, checks: InputChecks, child_frame: str, topic: str):
        self.checks = checks
        self.child_frame = child_frame
        self.topic = topic
        self.latest: OdometrySample | None = None
        self.accepted = 0
        self.rejected: Counter = Counter()
        self.last_rejection = ""

    def offer(self, now: float, stamp_ns: int, frame_id: str, child_frame_id: str,
              position, quaternion, linear_body, angular_body) -> OdometrySample:
        """Accept (and return) the sample, or raise Rejected; ``now`` is the node clock (s)."""
        try:
            sample = self._check(now, stamp_ns, frame_id, child_frame_id, position, quaternion,
                                 linear_body, angular_body)
        except Rejected as err:
            self.rejected[err.reason] += 1
            self.last_rejection = str(err)
            raise
        self.latest = sample
        self.accepted += 1
        return sample

    def age(self, now: float) -> float | None:
        """now - stamp of the latest accepted sample (s), None before the first."""
        return None if self.latest is None else now - self.latest.stamp

    def _check(self, now, stamp_ns, frame_id, child_frame_id, position, quaternion,
               linear_body, angular_body) -> OdometrySample:
        c, where = self.checks, self.topic
        if frame_id != c.world_frame or child_frame_id != self.child_frame:
            raise Rejected("frame", f"{where}: frames '{frame_id}' -> '{child_frame_id}', expected "
                           f"'{c.world_frame}' -> '{self.child_frame}'")
        nums = [float(x) for x in (*position, *quaternion, *linear_body, *angular_body)]
        if not all(map(math.isfinite, nums)):
            raise Rejected("nan", f"{where}: NaN or inf in the pose or twist: {nums}")
        qn = math.sqrt(sum(x * x for x in nums[3:7]))
        if abs(qn - 1.0) > c.quat_tolerance:
            raise Rejected("quaternion", f"{where}: quaternion norm {qn:.6g} is not 1 "
                           f"(tolerance {c.quat_tolerance:g})")
        stamp = stamp_ns * 1e-9
        if stamp > now + c.max_future:
            raise Rejected("future", f"{where}: stamp {stamp:.6f} s is {stamp - now:.3f} s ahead of "
                           f"the clock (max_future_s = {c.max_future:g})")
        if now - stamp > c.timeout:
            raise Rejected("stale", f"{where}: stamp {stamp:.6f} s is {now - stamp:.3f} s old on "
                           f"arrival (odom_timeout_s = {c.timeout:g})")
        last = self.latest
        if last is not None and last.stamp > now + c.max_future:
            last = None  # the clock jumped back (simulation restarted): re-anchor on this one
        if last is not None and stamp_ns <= last.stamp_ns:
            raise Rejected("order", f"{where}: stamp {stamp:.6f} s is not newer than the last "
                           f"accepted {last.stamp:.6f} s")
        q = tuple(x / qn for x in nums[3:7])
        R = quat_to_rot(q)
        px, py, pz = nums[0:3]
        if last is not None and now - last.stamp <= c.timeout:
            dt = stamp - last.stamp
            lp = last.p
            dp = math.sqrt((px - lp[0]) ** 2 + (py - lp[1]) ** 2 + (pz - lp[2]) ** 2)
            if dp > c.jump_speed * dt + c.jump_margin:
                raise Rejected("jump", f"{where}: position jumped {dp:.3f} m in {dt:.3f} s "
                               f"(limit {c.jump_speed:g} m/s + {c.jump_margin:g} m)")
            # angle between two unit quaternions' rotations: 2 acos |<q0, q>|
            da = 2.0 * math.acos(min(1.0, abs(sum(a * b for a, b in zip(last.q, q)))))
            if da > c.jump_rate * dt + c.jump_margin_rad:
                raise Rejected("jump", f"{where}: attitude jumped {da:.3f} rad in {dt:.3f} s "
                               f"(limit {c.jump_rate:g} rad/s + {c.jump_margin_rad:g} rad)")
        v_world = R @ np.array(nums[7:10])
        return OdometrySample(stamp, int(stamp_ns), np.array(nums[0:3]), v_world, R,
                              np.array(nums[10:13]), q)
