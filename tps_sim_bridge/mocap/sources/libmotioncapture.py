"""libmotioncapture source (PyPI ``motioncapture``): Vicon, OptiTrack, Qualisys, VRPN, NOKOV,
... and the ``mock`` backend (static rigid bodies at a fixed rate, used by the tests).

The Python binding gives positions (m) and quaternions per rigid body and no capture
timestamp, so the capture stamp is the receipt time minus the ``latency_s`` parameter
(measure it for your system: Vicon and OptiTrack report theirs in their own tools).
Bodies missing from a frame (occluded) are simply absent; the node's stale timeout sees
them go. Options are libmotioncapture's string key/values (``hostname``, ``port``,
``frequency``, ``rigid_bodies`` for mock, ...), passed through unchanged.
"""
from __future__ import annotations

from typing import Dict

import numpy as np

from tps_sim_bridge.mocap.tracker import RawPose
from tps_sim_bridge.mocap.sources.base import ERROR, OK, WARN, Clock, OnFrames, ThreadedSource


class LibmotioncaptureSource(ThreadedSource):
    def __init__(self, mocap_type: str, options: Dict[str, str], latency_s: float,
                 clock: Clock, on_frames: OnFrames, reconnect_period_s: float = 1.0):
        super().__init__(clock, on_frames, reconnect_period_s)
        self.mocap_type = mocap_type
        self.options = dict(options)
        self.latency_s = latency_s

    def _run(self):
        import motioncapture
        while not self._stopping.is_set():
            try:
                mc = motioncapture.connect(self.mocap_type, self.options)
            except Exception as e:   # the binding raises RuntimeError and friends
                self.status.set(ERROR, f'libmotioncapture connect({self.mocap_type!r}) '
                                f'failed: {e}')
                self._stopping.wait(self.reconnect_period_s)
                continue
            self.status.set(WARN, f'connected to {self.mocap_type}, waiting for frames')
            try:
                while not self._stopping.is_set():
                    mc.waitForNextFrame()
                    receipt = self.clock()
                    stamp = receipt - self.latency_s
                    frames = []
                    for name, rb in mc.rigidBodies.items():
                        q = rb.rotation
                        frames.append((name, RawPose(
                            stamp=stamp, position=np.array(rb.position, dtype=float),
                            quat_xyzw=np.array((q.x, q.y, q.z, q.w), dtype=float))))
                    self.status.set(OK, f'{self.mocap_type}: streaming')
                    self.on_frames(frames, receipt)
            except Exception as e:
                self.status.set(ERROR, f'libmotioncapture {self.mocap_type}: {e}')
                self._stopping.wait(self.reconnect_period_s)
