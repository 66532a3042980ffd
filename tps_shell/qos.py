"""The QoS profiles of tps_lab's topics: every node and tool takes them from here.

* :func:`sensor`: best effort, keep last -- streams where only the newest sample matters
  (mocap poses, odometry, setpoints, controller state, /clock). A lost sample is replaced
  by the next one; a reliable writer would queue and resend stale ones.
* :func:`latched`: reliable, transient local -- state that a late joiner must see
  (controller/mode, tracking_lost, the bridge's events and status).
* :func:`reliable`: reliable, volatile -- request/response-like traffic (tps_ping) and
  /diagnostics.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def sensor(depth: int = 5) -> QoSProfile:
    return QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST,
                      depth=depth, durability=DurabilityPolicy.VOLATILE)


def latched(depth: int = 1) -> QoSProfile:
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=depth, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def reliable(depth: int = 10) -> QoSProfile:
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=depth, durability=DurabilityPolicy.VOLATILE)


def profile(reliable_: bool, depth: int, transient_local: bool = False) -> QoSProfile:
    """A keep-last profile of the given kind (bags: a recorded or offered profile)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable_ else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                      else DurabilityPolicy.VOLATILE)


# /clock: best effort keep last 1 -- every node reads it (rclpy's TimeSource subscribes best
# effort) and only the newest value matters
CLOCK_DEPTH = 1


def clock() -> QoSProfile:
    return sensor(CLOCK_DEPTH)
