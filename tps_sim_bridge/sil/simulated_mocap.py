"""Simulated motion capture: body poses in, timestamped noisy samples out (no rclpy).

A frame is captured at t_k = t0 + k / rate_hz (the caller passes the pose at that instant,
``capture``); each body's sample carries the capture time as its stamp and is delivered
(``due``) at stamp + latency, latency = latency_s + jitter (jitter ~ N(0, jitter_s),
latency never below 0, deliveries of one body kept in capture order). Position noise:
N(0, position_noise_m^2) per world axis; attitude noise: R exp(S(phi)), phi ~
N(0, attitude_noise_rad^2) per body axis. A body's sample is lost with probability
dropout_prob (independently per body and frame) and always inside one of its occlusion
windows [t_start, t_end). Deterministic given ``seed``. Frames: whatever the poses are
given in (the SIL plant: world ENU, body FLU). Quaternions (x, y, z, w).
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.geometry import exp_so3, rot_to_quat


@dataclass(frozen=True)
class Occlusion:
    body: str          # a body name, or "*" for every body
    t_start: float
    t_end: float


@dataclass(frozen=True)
class MocapConfig:
    rate_hz: float = 200.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    position_noise_m: float = 0.0
    attitude_noise_rad: float = 0.0
    dropout_prob: float = 0.0
    occlusions: tuple[Occlusion, ...] = ()
    seed: int = 0

    def __post_init__(self):
        checks = {"rate_hz": (self.rate_hz, 1.0, 10000.0), "latency_s": (self.latency_s, 0.0, 10.0),
                  "jitter_s": (self.jitter_s, 0.0, 10.0), "position_noise_m": (self.position_noise_m, 0.0, 10.0),
                  "attitude_noise_rad": (self.attitude_noise_rad, 0.0, 3.0),
                  "dropout_prob": (self.dropout_prob, 0.0, 1.0)}
        for name, (v, lo, hi) in checks.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"mocap {name} must be in [{lo}, {hi}], got {v!r}")
        for o in self.occlusions:
            if not (math.isfinite(o.t_start) and math.isfinite(o.t_end) and o.t_end > o.t_start):
                raise ValueError(f"occlusion window of {o.body!r} needs t_end > t_start, got {o}")


@dataclass(order=True)
class MocapSample:
    deliver_t: float
    seq: int
    body: str = field(compare=False)
    stamp: float = field(compare=False)
    p: np.ndarray = field(compare=False)
    q: np.ndarray = field(compare=False)   # (x, y, z, w)


def parse_occlusion(text: str) -> Occlusion:
    """'body t_start t_end' (body may be '*')."""
    parts = text.split()
    if len(parts) != 3:
        raise ValueError(f"occlusion {text!r} is not 'body t_start t_end'")
    try:
        return Occlusion(parts[0], float(parts[1]), float(parts[2]))
    except ValueError:
        raise ValueError(f"occlusion {text!r}: t_start and t_end must be numbers") from None


class SimulatedMocap:
    def __init__(self, config: MocapConfig, bodies, t0: float = 0.0):
        self.cfg = config
        self.bodies = list(bodies)
        self.rng = np.random.default_rng(config.seed)
        self.t0 = float(t0)
        self.k = 0
        self._queue: list[MocapSample] = []
        self._seq = 0
        self._last_deliver = {b: -math.inf for b in self.bodies}
        self.captured = 0
        self.dropped = 0
        self.occluded = 0

    def next_capture_time(self) -> float:
        return self.t0 + self.k / self.cfg.rate_hz

    def occluded_at(self, body: str, t: float) -> bool:
        return any(o.body in ("*", body) and o.t_start <= t < o.t_end for o in self.cfg.occlusions)

    def capture(self, t: float, poses: dict) -> None:
        """Capture a frame at t (the caller's time of ``poses``: body -> (p, R))."""
        cfg = self.cfg
        self.k += 1
        for body in self.bodies:
            p, R = poses[body]
            # draw every random number each frame, so one body's dropout does not shift
            # the noise sequence of the others (determinism per configuration)
            dp = self.rng.normal(0.0, 1.0, 3) * cfg.position_noise_m
            dphi = self.rng.normal(0.0, 1.0, 3) * cfg.attitude_noise_rad
            lat = cfg.latency_s + self.rng.normal() * cfg.jitter_s
            drop = self.rng.random() < cfg.dropout_prob
            self.captured += 1
            if self.occluded_at(body, t):
                self.occluded += 1
                continue
            if drop:
                self.dropped += 1
                continue
            deliver = max(t + max(lat, 0.0), self._last_deliver[body])
            self._last_deliver[body] = deliver
            R_n = R @ exp_so3(dphi) if cfg.attitude_noise_rad > 0 else R
            heapq.heappush(self._queue, MocapSample(deliver, self._seq, body, t,
                                                     np.asarray(p, float) + dp, rot_to_quat(R_n)))
            self._seq += 1

    def due(self, t: float) -> list[MocapSample]:
        """Samples whose delivery time has come (t >= deliver_t), in delivery order."""
        out = []
        while self._queue and self._queue[0].deliver_t <= t:
            out.append(heapq.heappop(self._queue))
        return out
