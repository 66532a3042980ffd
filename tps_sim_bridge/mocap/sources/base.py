"""What a threaded source hands to the node, and the small shared machinery.

A source calls ``on_frames(frames, receipt)`` from its own thread, with ``frames`` a list
of ``(body_name, RawPose)`` of one mocap frame and ``receipt`` the node-clock time (s) read
through the ``clock`` callable the node gave it. The node queues the batch and wakes its
executor (thread-safe); all per-body state lives on the executor thread.
"""
from __future__ import annotations

import threading
from typing import Callable, List, Tuple

from tps_sim_bridge.mocap.tracker import RawPose

Frames = List[Tuple[str, RawPose]]
OnFrames = Callable[[Frames, float], None]
Clock = Callable[[], float]

OK, WARN, ERROR = 0, 1, 2   # the levels of diagnostic_msgs/DiagnosticStatus


class SourceStatus:
    """Connection status (level, message), written by the source thread, read by the node."""

    def __init__(self, message: str = 'starting'):
        self._lock = threading.Lock()
        self._value = (WARN, message)

    def set(self, level: int, message: str):
        with self._lock:
            self._value = (level, message)

    def get(self) -> Tuple[int, str]:
        with self._lock:
            return self._value


class ThreadedSource:
    """Base: a daemon thread running ``_run`` until :meth:`stop`."""

    def __init__(self, clock: Clock, on_frames: OnFrames, reconnect_period_s: float):
        self.clock = clock
        self.on_frames = on_frames
        self.reconnect_period_s = reconnect_period_s
        self.status = SourceStatus()
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__,
                                        daemon=True)

    def start(self):
        self._thread.start()

    def stop(self, timeout: float = 2.0):
        self._stopping.set()
        self._wake()
        self._thread.join(timeout)

    def _wake(self):
        """Interrupt a blocking wait in the thread (override where there is one)."""

    def _run(self):
        raise NotImplementedError
