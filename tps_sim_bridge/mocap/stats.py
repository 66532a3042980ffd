"""Per-body link statistics for the diagnostics: rate, latency, jitter, dropped frames.

Fed with the capture stamp and the receipt time (both node-clock seconds) of every frame
that arrived with a valid stamp. Figures are over a sliding window of the last
``window_s`` seconds of stamps; dropouts are a running count since start.

* rate_hz: frames in the window / their stamp span;
* latency_s: receipt - capture stamp (mean and max over the window); it includes the
  source's ``latency_s`` parameter when the source only gives receipt times;
* jitter_s: standard deviation of the intervals between consecutive capture stamps;
* dropouts: frames missing, from frame numbers when the source has them (Qualisys), else
  estimated as round(interval / nominal) - 1 per interval, nominal = the window's median
  interval (needs 10 intervals before counting; re-estimated every 20 frames).
"""
from __future__ import annotations

import collections
import math
import statistics
from dataclasses import dataclass
from typing import Optional

NOMINAL_EVERY = 20     # frames between re-estimates of the nominal interval

@dataclass(frozen=True)
class LinkFigures:
    frames: int
    rate_hz: float
    latency_mean_s: float
    latency_max_s: float
    jitter_s: float
    dropouts: int


class LinkStats:
    def __init__(self, window_s: float = 2.0):
        if not window_s > 0.0:
            raise ValueError(f'window_s must be > 0, got {window_s}')
        self.window_s = window_s
        self._w = collections.deque()            # (stamp, latency, interval or None)
        self._last_stamp: Optional[float] = None
        self._last_frame_number: Optional[int] = None
        self.frames = 0
        self.dropouts = 0
        self._nominal: Optional[float] = None
        self._since_nominal = 0

    def add(self, stamp: float, receipt: float, frame_number: Optional[int] = None):
        interval = None
        if self._last_stamp is not None and stamp > self._last_stamp:
            interval = stamp - self._last_stamp
        if frame_number is not None and self._last_frame_number is not None:
            gap = frame_number - self._last_frame_number - 1
            if gap > 0:
                self.dropouts += gap
        elif interval is not None:
            nominal = self._nominal_interval()
            if nominal is not None:
                self.dropouts += max(0, round(interval / nominal) - 1)
        if frame_number is not None:
            self._last_frame_number = frame_number
        if self._last_stamp is None or stamp > self._last_stamp:
            self._last_stamp = stamp
        self._w.append((stamp, receipt - stamp, interval))
        self.frames += 1
        self._trim(stamp)

    def _nominal_interval(self) -> Optional[float]:
        """The window's median interval (needs 10), recomputed every ``NOMINAL_EVERY``
        frames: a median per frame over a 2 s window was this module's whole cost."""
        self._since_nominal += 1
        if self._nominal is None or self._since_nominal >= NOMINAL_EVERY:
            intervals = [iv for _, _, iv in self._w if iv is not None]
            if len(intervals) >= 10:
                self._nominal, self._since_nominal = statistics.median(intervals), 0
        return self._nominal

    def _trim(self, now_stamp: float):
        while self._w and self._w[0][0] < now_stamp - self.window_s:
            self._w.popleft()

    def figures(self, now: Optional[float] = None) -> LinkFigures:
        """Figures over the window; ``now`` (node clock) also drops frames older than the
        window, so a silent link shows rate 0."""
        if now is not None:
            self._trim(now)
        n = len(self._w)
        nan = math.nan
        if n == 0:
            return LinkFigures(self.frames, 0.0, nan, nan, nan, self.dropouts)
        lat = [x[1] for x in self._w]
        intervals = [x[2] for x in list(self._w)[1:] if x[2] is not None]
        span = self._w[-1][0] - self._w[0][0]
        rate = (n - 1) / span if span > 0 else 0.0
        jitter = statistics.pstdev(intervals) if len(intervals) >= 2 else nan
        return LinkFigures(self.frames, rate, sum(lat) / n, max(lat), jitter, self.dropouts)
