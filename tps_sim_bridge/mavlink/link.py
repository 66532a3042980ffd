"""The MAVLink link of the bridge: pymavlink connection, heartbeat, signing, source filter,
link statistics (no rclpy).

``url``: ``udpin:HOST:PORT`` (listen; replies go to the last sender), ``udpout:HOST:PORT``,
``tcp:HOST:PORT`` (client) or a serial device path with ``baud``. MAVLink 2 always
(``MAVLINK20`` is set before pymavlink is imported), ardupilotmega dialect.

Signing (MAVLink 2): the 32-byte secret key is read from ``key_file`` (64 hex digits, or 32
raw bytes) and never logged; outgoing messages are signed, and incoming ones without a valid
signature are rejected (pymavlink's parser turns them into BAD_DATA "Invalid signature",
counted here) -- except RADIO_STATUS, which radios send unsigned (ArduPilot accepts that one
unsigned too). Messages whose source system is not ``target_system`` are dropped and counted.

Statistics: message rate, sequence-gap loss from the target, and round-trip latency
from TIMESYNC (ts1 = our monotonic ns, answered with tc1 != 0).
"""
from __future__ import annotations

import os
import stat
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Optional

from tps_sim_bridge.mavlink.dialect import mavlink, mavutil

MSG_RADIO_STATUS = mavlink.MAVLINK_MSG_ID_RADIO_STATUS


class LinkError(ValueError):
    """Bad link configuration; the message names the parameter."""


def read_signing_key(path: str) -> bytes:
    """The 32-byte key from ``path`` (64 hex digits or 32 raw bytes); errors never show it."""
    try:
        raw = open(path, "rb").read()
    except OSError as err:
        raise LinkError(f"parameter 'signing.key_file': cannot read {path!r}: {err.strerror}") from None
    text = raw.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(raw) == 32:
        return raw
    raise LinkError(f"parameter 'signing.key_file': {path!r} holds {len(raw)} bytes; need 64 hex "
                    "digits or 32 raw bytes")


def key_file_is_private(path: str) -> bool:
    return not os.stat(path).st_mode & (stat.S_IRWXG | stat.S_IRWXO)


@dataclass
class LinkStats:
    received: int = 0
    accepted: int = 0
    foreign_sysid: int = 0
    bad_data: int = 0
    signature_rejected: int = 0
    lost: int = 0
    rtt_s: deque = field(default_factory=lambda: deque(maxlen=50))
    _times: deque = field(default_factory=lambda: deque(maxlen=2000))
    _last_seq: dict = field(default_factory=dict)

    def rate_hz(self, now: float, window: float = 2.0) -> float:
        n = sum(1 for t in self._times if now - t <= window)
        return n / window

    def loss_fraction(self) -> float:
        total = self.accepted + self.lost
        return self.lost / total if total else 0.0

    def observe_seq(self, key, seq: int) -> None:
        last = self._last_seq.get(key)
        if last is not None:
            gap = (seq - last - 1) % 256
            if gap < 128:          # larger "gaps" are reordering or a restart, not loss
                self.lost += gap
        self._last_seq[key] = seq


class Link:
    def __init__(self, url: str, baud: int, source_system: int, source_component: int,
                 target_system: int, target_component: int, key: Optional[bytes] = None,
                 clock: Callable[[], float] = time.monotonic):
        if not url:
            raise LinkError("parameter 'connection.url': empty")
        kind = url.split(":", 1)[0]
        if kind not in ("udpin", "udpout", "tcp", "tcpin") and not url.startswith("/dev/"):
            raise LinkError(f"parameter 'connection.url': {url!r}: use udpin:/udpout:/tcp:HOST:PORT "
                            "or a /dev/ serial device")
        self.clock = clock
        self.target_system, self.target_component = target_system, target_component
        self.stats = LinkStats()
        kwargs = dict(source_system=source_system, source_component=source_component,
                      dialect="ardupilotmega", autoreconnect=True)
        if url.startswith("/dev/"):
            kwargs["baud"] = baud
        try:
            self.conn = mavutil.mavlink_connection(url, **kwargs)
        except OSError as err:
            raise LinkError(f"parameter 'connection.url': {url!r}: {err}") from None
        self.mav = self.conn.mav
        self.signing = key is not None
        if key is not None:
            if len(key) != 32:
                raise LinkError("parameter 'signing.key_file': key must be 32 bytes")
            self.conn.setup_signing(key, sign_outgoing=True,
                                    allow_unsigned_callback=lambda mav, msg_id: msg_id == MSG_RADIO_STATUS)
        self.last_heartbeat_t: Optional[float] = None
        self.last_heartbeat = None
        self._timesync_sent: dict[int, float] = {}

    # -- sending --------------------------------------------------------------------------
    def send_heartbeat(self) -> None:
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                mavlink.MAV_STATE_ACTIVE)

    def send_timesync(self) -> None:
        ns = time.monotonic_ns()
        self._timesync_sent[ns] = self.clock()
        if len(self._timesync_sent) > 20:
            self._timesync_sent.pop(next(iter(self._timesync_sent)))
        self.mav.timesync_send(0, ns)

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass

    # -- receiving ------------------------------------------------------------------------
    def poll(self, max_messages: int = 500) -> list:
        """Accepted messages from the target system, oldest first (non-blocking)."""
        out = []
        for _ in range(max_messages):
            try:
                msg = self.conn.recv_msg()
            except (OSError, ConnectionError):
                break
            if msg is None:
                break
            now = self.clock()
            self.stats.received += 1
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                self.stats.bad_data += 1
                if "signature" in str(getattr(msg, "reason", "")).lower():
                    self.stats.signature_rejected += 1
                continue
            if msg.get_srcSystem() != self.target_system:
                self.stats.foreign_sysid += 1
                continue
            self.stats.accepted += 1
            self.stats._times.append(now)
            self.stats.observe_seq((msg.get_srcSystem(), msg.get_srcComponent()), msg.get_seq())
            if mtype == "HEARTBEAT" and msg.get_srcComponent() == self.target_component:
                self.last_heartbeat_t, self.last_heartbeat = now, msg
            elif mtype == "TIMESYNC":
                self._on_timesync(msg, now)
            out.append(msg)
        return out

    def _on_timesync(self, msg, now: float) -> None:
        if msg.tc1 == 0:     # a request from the autopilot: answer with our time
            self.mav.timesync_send(time.monotonic_ns(), msg.ts1)
            return
        sent = self._timesync_sent.pop(msg.ts1, None)
        if sent is not None:
            self.stats.rtt_s.append(now - sent)
