"""One rigid body's pipeline: checks -> frames -> filters -> tracking state.

States (``tracking_lost`` is True in every state but TRACKING):

* NEVER_SEEN: no valid frame since start;
* ACQUIRING: valid frames are arriving; after ``recovery_frames`` consecutive accepted
  frames (the filters have settled on real data) the body is TRACKING. A jump while
  acquiring restarts the acquisition from the new frame (nothing was published yet, and
  the frame before may have been the outlier);
* TRACKING: every accepted frame gives an :class:`Estimate` (published at once by the
  node). A jump is rejected and the last accepted frame stays the reference; the limit
  grows with the time since that frame (see :class:`~.checks.JumpLimits`);
* STALE: no accepted frame for ``stale_timeout_s`` (node clock minus the last accepted
  capture stamp). Output stops. The next valid frame starts ACQUIRING again, with the
  filters re-initialised and no jump reference.

Published pose = the measured pose transformed to world/base_link (mocap noise is far
below the filters' transient errors); velocities = the filters' estimates. The twist is
given in base_link (nav_msgs/Odometry's child frame) and also in world.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass
from enum import Enum
from typing import Optional, Tuple

import numpy as np

from tps_control import rot3

from tps_sim_bridge.mocap.checks import (JumpLimits, Reject, StampLimits, check_jump, check_stamp,
                     finite_position, orientation_from_matrix, orientation_from_quat)
from tps_sim_bridge.mocap.frames import BodyOffset, WorldTransform
from tps_sim_bridge.mocap.stats import LinkStats
from tps_sim_bridge.mocap.velocity_filter import AngularRateFilter, ConstantAccelerationFilter, FilterParams


class State(str, Enum):
    NEVER_SEEN = 'never_seen'
    ACQUIRING = 'acquiring'
    TRACKING = 'tracking'
    STALE = 'stale'


@dataclass(frozen=True)
class RawPose:
    """A frame as a source delivers it, in the mocap world frame, for the rigid body.

    stamp: capture time on the node clock (s), already corrected by the source (latency,
    clock offset); exactly one of quat_xyzw (x, y, z, w) or rotation (3x3, rb -> mocap);
    frame_number when the protocol has one; visible False when the source reports the body
    untracked in this frame (e.g. QTM's NaN bodies); source_time: the capture time on the
    source's own clock (s) when it has one. The velocity filters take their intervals from
    source_time: the stamp's clock-offset estimate moves whenever a frame arrives with less
    delay, and a 1 ms step in it is a 0.05 m/s velocity error at 0.5 m/s and 100 Hz."""

    stamp: float
    position: np.ndarray
    quat_xyzw: Optional[np.ndarray] = None
    rotation: Optional[np.ndarray] = None
    frame_number: Optional[int] = None
    visible: bool = True
    source_time: Optional[float] = None


@dataclass(frozen=True)
class TrackerConfig:
    world: WorldTransform
    offset: BodyOffset
    stamps: StampLimits
    jumps: JumpLimits
    position_filter: FilterParams
    attitude_filter: FilterParams
    stale_timeout_s: float
    recovery_frames: int
    quaternion_norm_tolerance: float = 0.01
    rotation_tolerance: float = 0.01


@dataclass(frozen=True)
class Estimate:
    """base_link in world ENU at ``stamp``. Variances are per axis (isotropic)."""

    stamp: float
    position: np.ndarray          # m, world
    rotation: np.ndarray          # base_link -> world
    quat_xyzw: np.ndarray         # of rotation, sign-continuous along the stream
    velocity_world: np.ndarray    # m/s
    velocity_body: np.ndarray     # m/s, base_link axes (Odometry twist.linear)
    omega_body: np.ndarray        # rad/s, base_link axes (Odometry twist.angular)
    position_var: float
    attitude_var: float
    velocity_var: float
    omega_var: float


class BodyTracker:
    def __init__(self, name: str, config: TrackerConfig, stats_window_s: float = 2.0):
        if config.recovery_frames < 1:
            raise ValueError('recovery_frames must be >= 1')
        self.name = name
        self.cfg = config
        self.state = State.NEVER_SEEN
        self.rejected = collections.Counter()
        self.accepted = 0
        self.stats = LinkStats(stats_window_s)
        self.last_stamp: Optional[float] = None        # last accepted capture stamp
        self._ref: Optional[Tuple[np.ndarray, np.ndarray, float]] = None
        self._good = 0
        self._q_prev: Optional[np.ndarray] = None
        self._pos = ConstantAccelerationFilter(config.position_filter)
        self._att = AngularRateFilter(config.attitude_filter)

    @property
    def tracking_lost(self) -> bool:
        return self.state is not State.TRACKING

    def _reject(self, reason: Reject):
        self.rejected[reason] += 1
        return None, reason

    def process(self, raw: RawPose, now: float) -> Tuple[Optional[Estimate], Optional[Reject]]:
        """Check and fuse one frame (``now``: node clock at receipt, s). Returns the
        estimate to publish (None unless TRACKING) and the rejection reason, if any."""
        cfg = self.cfg
        why = check_stamp(raw.stamp, now, self.last_stamp, cfg.stamps)
        if why is not None:
            return self._reject(why)
        self.stats.add(raw.stamp, now, raw.frame_number)   # delivered, so not a dropout
        if not raw.visible:
            return self._reject(Reject.NOT_VISIBLE)
        p_M = finite_position(raw.position)
        if isinstance(p_M, Reject):
            return self._reject(p_M)
        if raw.rotation is not None:
            R_M = orientation_from_matrix(raw.rotation, cfg.rotation_tolerance)
            if not isinstance(R_M, Reject):
                R_M = rot3.from_array(R_M)
        else:
            R_M = orientation_from_quat(raw.quat_xyzw, cfg.quaternion_norm_tolerance)
        if isinstance(R_M, Reject):
            return self._reject(R_M)
        # plain floats from here (rot3 / 3-tuples): this runs per frame per body
        p, R = cfg.offset.apply_floats(*cfg.world.apply_floats(p_M, R_M))

        fresh = self.state in (State.NEVER_SEEN, State.STALE)
        t_filter = raw.stamp if raw.source_time is None else raw.source_time
        if self._pos.t is not None and not t_filter > self._pos.t:
            fresh = True                    # the source's clock restarted (a new QTM capture)
        why = None if fresh else check_jump(p, R, raw.stamp, self._ref, cfg.jumps)
        if why is not None:
            self.rejected[why] += 1
            if self.state is State.TRACKING:
                return None, why
            fresh = True                    # ACQUIRING: restart from this frame
        if fresh:
            self._pos.clear()
            self._att.clear()
            self._good = 0
            self.state = State.ACQUIRING
        self._ref = (p, R, raw.stamp)
        self.last_stamp = raw.stamp
        self.accepted += 1
        _, v, _ = self._pos.update_floats(t_filter, p)
        _, w, _ = self._att.update_floats(t_filter, R)
        self._good += 1
        if self.state is State.ACQUIRING and self._good >= cfg.recovery_frames:
            self.state = State.TRACKING
        if self.state is not State.TRACKING:
            return None, why
        q = rot3.rot_to_quat(R)
        if self._q_prev is not None and sum(a * b for a, b in zip(q, self._q_prev)) < 0.0:
            q = (-q[0], -q[1], -q[2], -q[3])      # sign-continuous along the stream
        self._q_prev = q
        return Estimate(
            stamp=raw.stamp, position=np.array(p), rotation=np.array(R), quat_xyzw=np.array(q),
            velocity_world=np.array(v), velocity_body=np.array(rot3.apply_t(R, v)),
            omega_body=np.array(w), position_var=cfg.position_filter.measurement_std ** 2,
            attitude_var=cfg.attitude_filter.measurement_std ** 2,
            velocity_var=self._pos.velocity_variance, omega_var=self._att.rate_variance), why

    def check_stale(self, now: float) -> bool:
        """Mark the body STALE when its newest accepted frame is older than the timeout.
        Returns True when ``tracking_lost`` changed (TRACKING -> STALE)."""
        if self.state in (State.ACQUIRING, State.TRACKING) and \
                now - self.last_stamp > self.cfg.stale_timeout_s:
            was_tracking = self.state is State.TRACKING
            self.state = State.STALE
            self._ref = None
            return was_tracking
        return False
