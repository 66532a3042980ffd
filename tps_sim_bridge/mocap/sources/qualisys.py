"""Qualisys QTM real-time protocol source, through the official ``qtm-rt`` package.

Per frame QTM sends its capture timestamp (microseconds on the QTM computer's clock), the
frame number and, in the 6D component, per body the position (mm, QTM's Z-up global
frame) and a 3x3 rotation matrix (column-major, body -> global). A body QTM cannot track
in a frame has NaN values: it is passed on as not visible.

Capture time on the node clock (:class:`QtmClockOffset`)::

    stamp = t_qtm + min_{last window_s} (t_receipt - t_qtm) - latency_s

t_receipt - t_qtm = clock offset + transport delay, and the minimum over a window picks
the frame with the least delay, so the estimate is the offset plus the *minimum* delay,
which ``latency_s`` (QTM processing + network, at least) then removes. Jitter in the
delivery does not reach the stamps; a stamp is never later than receipt - latency_s. The
window (10 s) follows clock drift between the two machines. When QTM's timestamp runs
backwards (a new measurement started) the estimate restarts.

The 6D body names come from ``GetParameters 6D`` (the ``<The_6D><Body><Name>`` order is
the body index in the data). The connection is retried every ``reconnect_period_s``.
"""
from __future__ import annotations

import asyncio
import collections
import math
import xml.etree.ElementTree as ET
from typing import List, Optional

import numpy as np

from tps_sim_bridge.mocap.tracker import RawPose
from tps_sim_bridge.mocap.sources.base import ERROR, OK, WARN, Clock, OnFrames, ThreadedSource


def parse_6d_body_names(xml_text) -> List[str]:
    """Body names in index order from QTM's 6D parameters XML."""
    if isinstance(xml_text, bytes):
        xml_text = xml_text.decode('utf-8', errors='replace')
    root = ET.fromstring(xml_text)
    return [(e.text or '').strip() for e in root.findall('./The_6D/Body/Name')]


def qtm_rotation(matrix9) -> np.ndarray:
    """QTM's 9 rotation-matrix floats (column-major) -> 3x3 (body -> QTM global)."""
    return np.asarray(matrix9, dtype=float).reshape(3, 3).T


class QtmClockOffset:
    """Windowed-minimum estimate of (node clock - QTM clock); see the module docstring."""

    def __init__(self, latency_s: float, window_s: float = 10.0):
        self.latency_s = latency_s
        self.window_s = window_s
        self._d = collections.deque()      # (t_qtm, receipt - t_qtm), increasing offsets
        self._last_qtm: Optional[float] = None
        self.resets = 0

    def stamp(self, t_qtm: float, receipt: float) -> float:
        if self._last_qtm is not None and t_qtm < self._last_qtm:
            self._d.clear()
            self.resets += 1
        self._last_qtm = t_qtm
        off = receipt - t_qtm
        while self._d and self._d[-1][1] >= off:     # monotone deque: min at the front
            self._d.pop()
        self._d.append((t_qtm, off))
        while self._d[0][0] < t_qtm - self.window_s:
            self._d.popleft()
        return t_qtm + self._d[0][1] - self.latency_s


class QualisysSource(ThreadedSource):
    def __init__(self, host: str, port: int, version: str, frames: str, latency_s: float,
                 clock: Clock, on_frames: OnFrames, reconnect_period_s: float = 1.0,
                 timeout_s: float = 5.0):
        super().__init__(clock, on_frames, reconnect_period_s)
        self.host, self.port, self.version, self.frames = host, port, version, frames
        self.timeout_s = timeout_s
        self.offset = QtmClockOffset(latency_s)
        self.body_names: List[str] = []
        self._loop: Optional[asyncio.AbstractEventLoop] = None
        self._wake_event: Optional[asyncio.Event] = None

    def _run(self):
        asyncio.run(self._main())

    def _wake(self):
        loop, ev = self._loop, self._wake_event
        if loop is not None and ev is not None:
            try:
                loop.call_soon_threadsafe(ev.set)
            except RuntimeError:            # loop already closed
                pass

    async def _main(self):
        import qtm_rt
        self._loop = asyncio.get_running_loop()
        self._wake_event = asyncio.Event()
        where = f'QTM at {self.host}:{self.port}'
        while not self._stopping.is_set():
            self._wake_event.clear()
            conn = await qtm_rt.connect(self.host, port=self.port, version=self.version,
                                        on_disconnect=lambda exc: self._wake_event.set(),
                                        timeout=self.timeout_s)
            if conn is None:
                self.status.set(ERROR, f'cannot connect to {where} (RT protocol '
                                f'version {self.version})')
                await self._sleep(self.reconnect_period_s)
                continue
            try:
                self.body_names = parse_6d_body_names(await conn.get_parameters(['6d']))
                self.status.set(WARN, f'connected to {where}, 6D bodies '
                                f'{self.body_names}, waiting for frames')
                await conn.stream_frames(frames=self.frames, components=['6d'],
                                         on_packet=self._on_packet)
                await self._wake_event.wait()          # disconnect or stop
                if conn.has_transport():
                    await conn.stream_frames_stop()
                    conn.disconnect()
                    self.status.set(WARN, f'disconnected from {where}')
                else:
                    self.status.set(ERROR, f'{where} closed the connection')
            except (qtm_rt.QRTCommandException, asyncio.TimeoutError, ET.ParseError,
                    OSError) as e:
                self.status.set(ERROR, f'{where}: {type(e).__name__}: {e}')
                if conn.has_transport():
                    conn.disconnect()
            if not self._stopping.is_set():
                await self._sleep(self.reconnect_period_s)

    async def _sleep(self, seconds: float):
        try:
            await asyncio.wait_for(self._wake_event.wait(), seconds)
        except asyncio.TimeoutError:
            pass

    def _on_packet(self, packet):
        receipt = self.clock()
        six_d = packet.get_6d()
        if six_d is None:
            return
        info, bodies = six_d
        t_qtm = packet.timestamp * 1e-6
        stamp = self.offset.stamp(t_qtm, receipt)
        frames = []
        for i, (pos, rot) in enumerate(bodies):
            name = self.body_names[i] if i < len(self.body_names) else f'#{i}'
            p = np.array((pos.x, pos.y, pos.z), dtype=float) * 1e-3
            visible = not any(math.isnan(v) for v in (pos.x, pos.y, pos.z))
            frames.append((name, RawPose(stamp=stamp, position=p,
                                         rotation=qtm_rotation(rot.matrix),
                                         frame_number=packet.framenumber,
                                         visible=visible, source_time=t_qtm)))
        self.status.set(OK, f'streaming from QTM at {self.host}:{self.port}')
        self.on_frames(frames, receipt)
