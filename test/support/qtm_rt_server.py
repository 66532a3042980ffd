"""A small QTM real-time protocol server for tests (the real QTM runs only on Windows with
cameras). It speaks the documented RT protocol over TCP to the real ``qtm_rt`` client:

* every packet: 4-byte little-endian size (header included) + 4-byte type
  (0 Error, 1 Command, 2 XML, 3 Data, 4 NoMoreData, 6 Event); strings NUL-terminated;
* on connect the server sends the Command "QTM RT Interface connected";
* "Version 1.x" -> "Version set to 1.x"; "GetParameters 6D" -> XML with
  <The_6D><Bodies>n</Bodies><Body><Name>..</Name>...</Body></The_6D>;
* "StreamFrames AllFrames 6D" -> Data packets at the frame rate: int64 QTM timestamp (us),
  uint32 frame number, uint32 component count, then the 6D component: uint32 size, uint32
  type 5, int32 body count, int16 2D drop rate, int16 out-of-sync rate, and per body
  3 float32 position (mm) + 9 float32 rotation matrix (column-major); a body not tracked
  in a frame is all NaN;
* "StreamFrames Stop" stops the stream (no reply); anything else -> Error packet.

Commands are case-insensitive, as in QTM. ``frames`` is a list of
(timestamp_us, frame_number, [(position_mm, R) or None per body]) sent in order at
``rate_hz``; the server stops after the last one.
"""
from __future__ import annotations

import math
import socket
import struct
import threading
import time
from typing import List, Optional, Sequence, Tuple

import numpy as np

ERROR, COMMAND, XML, DATA, NO_MORE_DATA, EVENT = 0, 1, 2, 3, 4, 6
COMPONENT_6D = 5
HEADER = struct.Struct('<II')

Body = Optional[Tuple[Sequence[float], np.ndarray]]
Frame = Tuple[int, int, List[Body]]


def packet(ptype: int, payload: bytes) -> bytes:
    return HEADER.pack(HEADER.size + len(payload), ptype) + payload


def text_packet(ptype: int, text: str) -> bytes:
    return packet(ptype, text.encode() + b'\0')


def data_packet(timestamp_us: int, frame_number: int, bodies: List[Body]) -> bytes:
    body_bytes = b''
    for b in bodies:
        if b is None:
            vals = [math.nan] * 12
        else:
            pos, R = b
            vals = list(pos) + list(np.asarray(R, dtype=float).flatten(order='F'))
        body_bytes += struct.pack('<12f', *vals)
    comp = struct.pack('<ihh', len(bodies), 0, 0) + body_bytes
    comp = struct.pack('<II', 8 + len(comp), COMPONENT_6D) + comp
    return packet(DATA, struct.pack('<qII', timestamp_us, frame_number, 1) + comp)


def six_d_xml(names: Sequence[str]) -> str:
    bodies = ''.join(f'<Body><Name>{n}</Name><Enabled>true</Enabled><Color R="255" G="0" '
                     f'B="0"/><MaximumResidual>10</MaximumResidual></Body>' for n in names)
    return (f'<QTM_Parameters_Ver_1.25><The_6D><Bodies>{len(names)}</Bodies>{bodies}'
            f'</The_6D></QTM_Parameters_Ver_1.25>')


class QtmRtTestServer:
    def __init__(self, body_names: Sequence[str], frames: List[Frame], rate_hz: float):
        self.body_names = list(body_names)
        self.frames = frames
        self.period = 1.0 / rate_hz
        self.commands: List[str] = []
        self.sent_frames = 0
        self.send_times: List[float] = []
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind(('127.0.0.1', 0))
        self._sock.listen(1)
        self._sock.settimeout(0.2)
        self.port = self._sock.getsockname()[1]
        self._stop = threading.Event()
        self._streaming = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def start(self):
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        self._thread.join(5.0)
        self._sock.close()

    def _serve(self):
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except socket.timeout:
                continue
            with conn:
                self._session(conn)

    def _session(self, conn: socket.socket):
        conn.sendall(text_packet(COMMAND, 'QTM RT Interface connected'))
        conn.settimeout(0.05)
        buf = b''
        streamer = None
        while not self._stop.is_set():
            try:
                chunk = conn.recv(4096)
                if not chunk:
                    break
                buf += chunk
            except socket.timeout:
                continue
            except OSError:
                break
            while len(buf) >= HEADER.size:
                size, ptype = HEADER.unpack_from(buf)
                if len(buf) < size:
                    break
                body, buf = buf[HEADER.size:size], buf[size:]
                cmd = body.rstrip(b'\0').decode()
                self.commands.append(cmd)
                words = cmd.lower().split()
                if ptype != COMMAND or not words:
                    conn.sendall(text_packet(ERROR, 'Parse error'))
                elif words[0] == 'version' and len(words) == 2:
                    conn.sendall(text_packet(COMMAND, f'Version set to {words[1]}'))
                elif words[:2] == ['getparameters', '6d']:
                    conn.sendall(text_packet(XML, six_d_xml(self.body_names)))
                elif words[:2] == ['streamframes', 'stop']:
                    self._streaming.clear()
                elif words[0] == 'streamframes' and '6d' in words[2:]:
                    self._streaming.set()
                    streamer = threading.Thread(target=self._stream, args=(conn,),
                                                daemon=True)
                    streamer.start()
                else:
                    conn.sendall(text_packet(ERROR, f'Parse error: {cmd}'))
        self._streaming.clear()
        if streamer is not None:
            streamer.join(2.0)

    def _stream(self, conn: socket.socket):
        next_t = time.monotonic()
        for ts, fn, bodies in self.frames:
            if not self._streaming.is_set() or self._stop.is_set():
                return
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            next_t += self.period
            try:
                conn.sendall(data_packet(ts, fn, bodies))
            except OSError:
                return
            self.sent_frames += 1
            self.send_times.append(time.monotonic())
