"""The rclpy side shared by bag_record and bag_replay (imported by those nodes only).

* message classes from type names ('nav_msgs/msg/Odometry');
* QoS between rclpy profiles, the rosbags records stored in the metadata, and the rule
  that picks a subscription QoS compatible with every publisher seen.

Signals and the spin loop come from tps_shell.runtime (the bag must be closed by
us, not by rclpy's default handler raising in the middle of a write).
"""
from __future__ import annotations

import importlib

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from tps_shell import qos

from tps_sim_bridge.bags.io import BagError, qos as bag_qos


def message_class(msgtype: str):
    """'pkg/msg/Name' -> the rclpy message class, or BagError naming the type."""
    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise BagError(f"message type {msgtype!r} is not of the form pkg/msg/Name")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise BagError(f"message type {msgtype!r} is not installed in this environment") from None


def subscription_qos(publishers, depth: int) -> QoSProfile:
    """A subscription QoS that matches every publisher in ``publishers`` (rclpy
    TopicEndpointInfo): reliable only if all are reliable (a reliable reader does not
    match a best-effort writer), transient_local only if all are (late-joining gets the
    latched message, e.g. tracking_lost and controller/status)."""
    pubs = list(publishers)
    reliable = bool(pubs) and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                                  for p in pubs)
    latched = bool(pubs) and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                 for p in pubs)
    return qos.profile(reliable, depth, latched)


def offered_qos(publishers) -> list:
    """The publishers' QoS as rosbags records (stored in metadata.yaml like rosbag2 does)."""
    out = []
    for p in publishers:
        q = p.qos_profile
        out.append(bag_qos(q.reliability == ReliabilityPolicy.RELIABLE,
                           q.durability == DurabilityPolicy.TRANSIENT_LOCAL, max(int(q.depth), 1)))
    return out


def publisher_qos(offered: list) -> QoSProfile:
    """Replay QoS from the stored offered profiles: reliable / transient_local if the first
    recorded publisher was (as `ros2 bag play` does); best-effort volatile when unknown."""
    from rosbags.interfaces import QosDurability, QosReliability
    reliable = bool(offered) and offered[0].reliability == QosReliability.RELIABLE
    latched = bool(offered) and offered[0].durability == QosDurability.TRANSIENT_LOCAL
    return qos.profile(reliable, max(offered[0].depth, 10) if offered else 10, latched)
