"""The MAVLink endpoint of the emulated autopilot: a TCP server (ArduPilot SITL's serial0 is
TCP 127.0.0.1:5760) taking one client at a time, and an optional UDP link to a ground
station (sends to host:port and reads what comes back, like ArduPilot's --out udp).

MAVLink 2 (MAVLINK20=1 before pymavlink is imported; the ardupilotmega dialect). Polled:
``poll()`` reads what has arrived without blocking and returns the decoded messages;
``send(name, fields)`` encodes ``name`` (e.g. "COMMAND_ACK") and writes it to every link.
``setup_signing(key)`` is the hook for MAVLink 2 signing (pymavlink's MAVLinkSigning).
No rclpy here.
"""
from __future__ import annotations

import os
import select
import socket

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402,F401  (after MAVLINK20: selects MAVLink 2)
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402


ACCEPT_EVERY = 40   # polls between tries to accept a TCP client (a failing accept() costs a raise)


def wait_any(links, timeout_s: float) -> None:
    """Block until any of the links has something to read, at most timeout_s."""
    select.select([s for link in links for s in link.sockets()], [], [], max(0.0, timeout_s))


class MavlinkLink:
    def __init__(self, tcp_host: str = "127.0.0.1", tcp_port: int = 5760, udp_out: str = "",
                 sysid: int = 1, compid: int = mavlink2.MAV_COMP_ID_AUTOPILOT1):
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._server.bind((tcp_host, int(tcp_port)))
        self._server.listen(1)
        self._server.setblocking(False)
        self.tcp_port = self._server.getsockname()[1]
        self._client: socket.socket | None = None
        self._polls = -1
        self._udp = None
        self._udp_addr = None
        self.bad_messages = 0
        if udp_out:
            host, _, port = udp_out.rpartition(":")
            if not host or not port.isdigit():
                raise ValueError(f"udp_out must be 'host:port', got {udp_out!r}")
            self._udp_addr = (host, int(port))
            self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._udp.setblocking(False)

    @property
    def connected(self) -> bool:
        return self._client is not None

    def setup_signing(self, secret_key: bytes, sign_outgoing: bool = True, link_id: int = 0,
                      allow_unsigned=None) -> None:
        """Sign outgoing messages with the 32-byte key and accept only signed ones unless
        ``allow_unsigned(mav, msg_id)`` says otherwise."""
        if len(secret_key) != 32:
            raise ValueError("MAVLink 2 signing key must have 32 bytes")
        self.mav.signing.secret_key = secret_key
        self.mav.signing.sign_outgoing = sign_outgoing
        self.mav.signing.link_id = link_id
        self.mav.signing.allow_unsigned_callback = allow_unsigned

    def poll(self) -> list:
        self._polls += 1
        if self._client is None and self._polls % ACCEPT_EVERY == 0:
            try:
                c, _ = self._server.accept()
                c.setblocking(False)
                c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._client = c
            except BlockingIOError:
                pass
        data = b""
        if self._client is not None:
            try:
                while True:
                    chunk = self._client.recv(65536)
                    if not chunk:   # peer closed: wait for the next client
                        self._client.close()
                        self._client = None
                        break
                    data += chunk
            except BlockingIOError:
                pass
            except OSError:
                self._client = None
        if self._udp is not None:
            try:
                while True:
                    data += self._udp.recvfrom(65536)[0]
            except (BlockingIOError, OSError):
                pass
        if not data:
            return []
        msgs = self.mav.parse_buffer(data) or []
        good = [m for m in msgs if m.get_type() != "BAD_DATA"]
        self.bad_messages += len(msgs) - len(good)
        return good

    def wait(self, timeout_s: float) -> None:
        """Block until something can be read (or a client connects), at most timeout_s."""
        wait_any([self], timeout_s)

    def sockets(self) -> list:
        """What :meth:`poll` reads: the client (or the server, to accept one) and the UDP link."""
        return [s for s in (self._client if self._client is not None else self._server, self._udp)
                if s is not None]

    def send(self, name: str, fields: dict) -> None:
        fields = {k: (v.encode() if isinstance(v, str) else v) for k, v in fields.items()}
        msg = getattr(mavlink2, "MAVLink_" + name.lower() + "_message")(**fields)
        buf = msg.pack(self.mav)
        if self._client is not None:
            try:
                self._client.sendall(buf)
            except OSError:
                self._client.close()
                self._client = None
        if self._udp is not None:
            try:
                self._udp.sendto(buf, self._udp_addr)
            except OSError:
                pass

    def close(self) -> None:
        for s in (self._client, self._server, self._udp):
            if s is not None:
                s.close()
        self._client = None
