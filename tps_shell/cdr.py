"""Serialized (CDR) form of the few messages every node handles at the mocap rate (no rclpy).

Profiles at 200 Hz (docs/benchmarks.md) put a node's cost in rclpy's message conversion,
not in the control law: an Odometry costs ~50 us to deserialize into Python objects (two
36-element covariances become numpy arrays) and about as much to build and serialize. The
hot topics are therefore subscribed ``raw=True`` and published as bytes: this module packs
and unpacks exactly the fields of nav_msgs/Odometry, geometry_msgs/PoseStamped,
TwistStamped and WrenchStamped, rosgraph_msgs/Clock and std_msgs/Float64MultiArray with
precompiled ``struct`` layouts. Everything else keeps rclpy's classes.

The format is what rmw_fastrtps puts on the wire (and rosbags reads): a 4-byte
encapsulation header (0x00 0x01 0x00 0x00, little-endian CDR), then each field aligned to
its size relative to the end of that header; a string is a uint32 length that counts its
NUL, the characters, the NUL; a sequence is a uint32 count, then the elements. Padding is
written as zeros (Fast CDR leaves whatever was in memory; readers ignore it).
test/test_cdr.py checks both directions against rclpy's own serialize/deserialize_message.
"""
from __future__ import annotations

import struct
from typing import NamedTuple

HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")


def _pad(n: int, align: int) -> int:
    return (-n) % align


def _string(s: str) -> bytes:
    """A CDR string (at a 4-aligned offset): length with the NUL, the characters, NUL."""
    raw = s.encode()
    return _U32.pack(len(raw) + 1) + raw + b"\x00"


class _Layout:
    """A header (stamp + fixed strings) followed by doubles at 8-alignment."""

    def __init__(self, strings: tuple, n_doubles: int):
        body = b""
        for s in strings:
            body += b"\x00" * _pad(8 + len(body), 4)   # 8: int32 sec, uint32 nanosec
            body += _string(s)
        self.strings = body
        self.fmt = struct.Struct(f"<iI{len(body)}s{_pad(8 + len(body), 8)}x{n_doubles}d")

    def pack(self, sec: int, nanosec: int, values) -> bytes:
        return HEADER + self.fmt.pack(sec, nanosec, self.strings, *values)


def _read_string(buf: bytes, offset: int) -> tuple[str, int]:
    """(string, offset after it); ``offset`` relative to the start of the CDR body."""
    offset += _pad(offset, 4)
    (n,) = _U32.unpack_from(buf, 4 + offset)
    start = 4 + offset + 4
    return buf[start:start + n - 1].decode(), offset + 4 + n


# -- encoders: one per publisher (its frame ids are fixed), values refilled per message ------
class OdometryEncoder:
    """nav_msgs/Odometry: pose (position, quaternion x y z w), its covariance (36), twist
    (linear, angular), its covariance (36)."""

    def __init__(self, frame_id: str, child_frame_id: str):
        self._layout = _Layout((frame_id, child_frame_id), 3 + 4 + 36 + 6 + 36)

    def encode(self, sec: int, nanosec: int, position, quaternion, pose_cov, linear, angular,
               twist_cov) -> bytes:
        return self._layout.pack(sec, nanosec, (*position, *quaternion, *pose_cov, *linear,
                                                *angular, *twist_cov))


class PoseStampedEncoder:
    def __init__(self, frame_id: str):
        self._layout = _Layout((frame_id,), 7)

    def encode(self, sec: int, nanosec: int, position, quaternion) -> bytes:
        return self._layout.pack(sec, nanosec, (*position, *quaternion))


class Vector6StampedEncoder:
    """geometry_msgs/TwistStamped (linear, angular) or WrenchStamped (force, torque): a
    header and six doubles, the same layout."""

    def __init__(self, frame_id: str):
        self._layout = _Layout((frame_id,), 6)

    def encode(self, sec: int, nanosec: int, first, second) -> bytes:
        return self._layout.pack(sec, nanosec, (*first, *second))


_CLOCK = struct.Struct("<iI")


def encode_clock(sec: int, nanosec: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return HEADER + _CLOCK.pack(sec, nanosec)


class Float64MultiArrayEncoder:
    """std_msgs/Float64MultiArray with one layout dimension (label, size, stride) and
    data_offset 0, the shape of tps_controller's state rows."""

    def __init__(self, label: str, size: int):
        self.size = size
        prefix = _U32.pack(1) + _string(label)               # dim: a sequence of one
        prefix += b"\x00" * _pad(len(prefix), 4)
        prefix += struct.pack("<III", size, size, 0)          # size, stride, data_offset
        prefix += _U32.pack(size)                              # data: sequence length
        self._prefix = prefix
        self._pad = b"\x00" * _pad(len(prefix), 8)
        self._data = struct.Struct(f"<{size}d")

    def encode(self, values) -> bytes:
        return HEADER + self._prefix + self._pad + self._data.pack(*values)


# -- decoders ---------------------------------------------------------------------------------
class Stamp(NamedTuple):
    sec: int
    nanosec: int

    @property
    def ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nanosec


class Odometry(NamedTuple):
    stamp: Stamp
    frame_id: str
    child_frame_id: str
    position: tuple
    orientation: tuple          # x, y, z, w
    pose_covariance: tuple      # 36, row-major
    linear: tuple               # twist, in the child frame
    angular: tuple
    twist_covariance: tuple


class PoseStamped(NamedTuple):
    stamp: Stamp
    frame_id: str
    position: tuple
    orientation: tuple


class Vector6Stamped(NamedTuple):
    """TwistStamped (linear, angular) or WrenchStamped (force, torque)."""
    stamp: Stamp
    frame_id: str
    first: tuple
    second: tuple


_ODOM_DOUBLES = struct.Struct("<85d")
_SEVEN = struct.Struct("<7d")
_SIX = struct.Struct("<6d")


def _stamp_and_frame(buf: bytes) -> tuple[Stamp, str, int]:
    sec, nanosec = _CLOCK.unpack_from(buf, 4)
    frame, offset = _read_string(buf, 8)
    return Stamp(sec, nanosec), frame, offset


def decode_odometry(buf: bytes) -> Odometry:
    stamp, frame, offset = _stamp_and_frame(buf)
    child, offset = _read_string(buf, offset)
    offset += _pad(offset, 8)
    d = _ODOM_DOUBLES.unpack_from(buf, 4 + offset)
    return Odometry(stamp, frame, child, d[0:3], d[3:7], d[7:43], d[43:46], d[46:49], d[49:85])


def decode_pose_stamped(buf: bytes) -> PoseStamped:
    stamp, frame, offset = _stamp_and_frame(buf)
    offset += _pad(offset, 8)
    d = _SEVEN.unpack_from(buf, 4 + offset)
    return PoseStamped(stamp, frame, d[0:3], d[3:7])


def decode_vector6_stamped(buf: bytes) -> Vector6Stamped:
    stamp, frame, offset = _stamp_and_frame(buf)
    offset += _pad(offset, 8)
    d = _SIX.unpack_from(buf, 4 + offset)
    return Vector6Stamped(stamp, frame, d[0:3], d[3:6])


def decode_clock(buf: bytes) -> Stamp:
    return Stamp(*_CLOCK.unpack_from(buf, 4))
