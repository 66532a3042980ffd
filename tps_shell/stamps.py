"""Header stamps and node time: the one spelling of each conversion (no rclpy import).

ROS stamps are builtin_interfaces/Time (sec, nanosec); inside tps_lab a stamp is an int of
nanoseconds (exact, what rosbags and CDR carry) or a float of seconds (the math).
"""
from __future__ import annotations

NS_PER_S = 1_000_000_000


def to_ns(stamp) -> int:
    """builtin_interfaces/Time -> int nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def to_s(stamp) -> float:
    """builtin_interfaces/Time -> float seconds."""
    return int(stamp.sec) + 1e-9 * int(stamp.nanosec)


def split_ns(ns: int) -> tuple[int, int]:
    """int nanoseconds -> (sec, nanosec) of a builtin_interfaces/Time."""
    return divmod(int(ns), NS_PER_S)


def fill(stamp, ns: int) -> None:
    """Set a builtin_interfaces/Time in place from int nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def now_ns(node) -> int:
    """The node clock (sim time under use_sim_time) in int nanoseconds."""
    return node.get_clock().now().nanoseconds


def now_s(node) -> float:
    """The node clock in float seconds."""
    return node.get_clock().now().nanoseconds * 1e-9
