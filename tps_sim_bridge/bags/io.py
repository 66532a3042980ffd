"""Reading and writing rosbag2 bags with rosbags (no rclpy): MCAP by default, SQLite3 (.db3)
on request, metadata version 9 (what ROS 2 Jazzy's rosbag2 writes and reads).

Messages are stored as CDR bytes, exactly as the rmw serializes them (rclpy's
``serialize_message`` or a raw subscription) or as rosbags' ``serialize_cdr`` writes them;
both read back with either library. Each record's timestamp (``log_ns``) is when the
recorder received it, on the recorder's clock; the message's own header stamp is
separate and never substituted.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Iterator

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
BAG_VERSION = 9  # rosbag2 metadata version of ROS 2 Jazzy
# rosbag2 writes "infinite" durations this way (RMW_DURATION_INFINITE as sec/nsec)
INFINITE = QosTime(2147483647, 4294967295)
ZERO = QosTime(0, 0)


class BagError(ValueError):
    """A bag that cannot be read or written as asked; the message names the bag / topic."""


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy type store (common_interfaces and friends)."""
    return get_typestore(Stores.ROS2_JAZZY)


def qos(reliable: bool, transient_local: bool = False, depth: int = 10) -> Qos:
    """A rosbags Qos record (the offered QoS stored per topic in the metadata)."""
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               INFINITE, INFINITE, QosLiveliness.AUTOMATIC, INFINITE, False)


def storage_of(name: str) -> StoragePlugin:
    try:
        return STORAGES[name]
    except KeyError:
        raise BagError(f"storage {name!r} is not one of {sorted(STORAGES)}") from None


class BagWriter:
    """A rosbag2 writer that adds a topic on first use. ``write`` takes CDR bytes."""

    def __init__(self, path: str | Path, storage: str = "mcap"):
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists already: not overwriting a bag")
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=storage_of(storage))
        self._writer.open()
        self._conns: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, offered_qos: Iterable[Qos] = ()) -> None:
        """Register ``topic`` (``msgtype`` like 'nav_msgs/msg/Odometry'); once per topic."""
        if topic in self._conns:
            return
        store = typestore()
        if msgtype not in store.types:
            raise BagError(f"{topic}: message type {msgtype!r} is not in the Jazzy type store")
        self._conns[topic] = self._writer.add_connection(topic, msgtype, typestore=store,
                                                         offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        return topic in self._conns

    def write(self, topic: str, log_ns: int, data: bytes | memoryview) -> None:
        if topic not in self._conns:
            raise BagError(f"{topic}: not added to the bag (add_topic first)")
        self._writer.write(self._conns[topic], int(log_ns), bytes(data))
        self.counts[topic] += 1

    def write_msg(self, topic: str, log_ns: int, msg) -> None:
        """Serialize a rosbags message object of the topic's type and write it."""
        conn = self._conns[topic]
        self.write(topic, log_ns, typestore().serialize_cdr(msg, conn.msgtype))

    def set_custom_data(self, key: str, value: str) -> None:
        self._writer.set_custom_data(key, value)

    def close(self) -> None:
        """Finish the storage file and write metadata.yaml (idempotent)."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass(frozen=True)
class Record:
    """One stored message: topic, type, receive time (ns, recorder clock), CDR bytes."""

    topic: str
    msgtype: str
    log_ns: int
    data: bytes

    def decode(self):
        """The rosbags message object (attribute access like the ROS message)."""
        return typestore().deserialize_cdr(self.data, self.msgtype)


def open_reader(path: str | Path) -> Reader:
    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        raise BagError(f"{path}: not a rosbag2 directory (no metadata.yaml; was the recorder "
                       "stopped cleanly?)")
    reader = Reader(path)
    reader.open()
    return reader


def topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """topic -> (message type, message count) from the bag's index."""
    reader = open_reader(path)
    try:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    finally:
        reader.close()


def read(path: str | Path, only: Iterable[str] | None = None) -> Iterator[Record]:
    """The bag's records in receive-time order, optionally only the topics in ``only``."""
    reader = open_reader(path)
    try:
        wanted = None if only is None else set(only)
        if wanted is not None:
            missing = wanted - {c.topic for c in reader.connections}
            if missing:
                raise BagError(f"{path}: no topic {sorted(missing)} in the bag (it has "
                               f"{sorted(c.topic for c in reader.connections)})")
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for conn, log_ns, data in reader.messages(connections=conns):
            yield Record(conn.topic, conn.msgtype, log_ns, bytes(data))
    finally:
        reader.close()
