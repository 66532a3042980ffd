"""Reference trajectories p_star(t) with exact derivatives to 4th order, and a yaw reference.

The TPS law needs p_star'' (in g(t) = g e3 + p_star''), and its first two derivatives
(g', g''), so each trajectory returns derivatives 0..4 of position (Problem 2.3.1 asks
p_star in C4) and 0..2 of yaw. World frame ENU, metres, seconds, radians.

``from_spec`` builds one from a plain dict (as a YAML file holds it) and raises
TrajectoryError naming the bad field.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from math import comb

import numpy as np

from tps_control.errors import TrajectoryError


@dataclass(frozen=True)
class TrajectorySample:
    """Position derivatives (5, 3): rows p, p', p'', p''', p'''' ; yaw (3,): psi, psi', psi''."""

    derivs: np.ndarray
    yaw: np.ndarray

    @property
    def pos(self) -> np.ndarray:
        return self.derivs[0]

    @property
    def vel(self) -> np.ndarray:
        return self.derivs[1]

    @property
    def acc(self) -> np.ndarray:
        return self.derivs[2]

    @property
    def jerk(self) -> np.ndarray:
        return self.derivs[3]

    @property
    def snap(self) -> np.ndarray:
        return self.derivs[4]


def _vec3(name: str, x) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(f"{name} must be 3 numbers, got {x!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise TrajectoryError(f"{name} must be 3 finite numbers, got {x!r}")
    return a


def _number(name: str, x, positive: bool = False, allow_zero: bool = True) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise TrajectoryError(f"{name} must be a number, got {x!r}") from None
    if not math.isfinite(value):
        raise TrajectoryError(f"{name} must be finite, got {x!r}")
    if positive and not (value > 0.0 or (allow_zero and value == 0.0)):
        raise TrajectoryError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {x!r}")
    return value


class Trajectory:
    """Base: position derivatives from ``_position(t)``, linear yaw psi0 + yaw_rate t."""

    def __init__(self, yaw: float = 0.0, yaw_rate: float = 0.0):
        self.yaw0 = _number("yaw", yaw)
        self.yaw_rate = _number("yaw_rate", yaw_rate)

    def sample(self, t: float) -> TrajectorySample:
        t = float(t)
        if not math.isfinite(t):
            raise TrajectoryError(f"time must be finite, got {t}")
        return TrajectorySample(self._position(t), self._yaw(t))

    def _yaw(self, t: float) -> np.ndarray:
        return np.array((self.yaw0 + self.yaw_rate * t, self.yaw_rate, 0.0))

    def _position(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class Hover(Trajectory):
    """A fixed point."""

    def __init__(self, position=(0.0, 0.0, 1.0), yaw: float = 0.0, yaw_rate: float = 0.0):
        super().__init__(yaw, yaw_rate)
        self.position = _vec3("position", position)

    def _position(self, t: float) -> np.ndarray:
        d = np.zeros((5, 3))
        d[0] = self.position
        return d


class Circle(Trajectory):
    """Horizontal circle (or ellipse) c + A(t) (r_x cos(w t + phi), r_y sin(w t + phi), 0).

    ``radius`` is a number or (r_x, r_y); w = 2 pi / period (negative period: clockwise).
    ``ramp_time`` tau > 0 grows the radius as A(t) = 1 - exp(-t / tau) (ECC'16's test
    reference); 0 means A = 1.
    """

    def __init__(self, center=(0.0, 0.0, 1.0), radius=1.0, period: float = 10.0,
                 phase: float = 0.0, ramp_time: float = 0.0, yaw: float = 0.0, yaw_rate: float = 0.0):
        super().__init__(yaw, yaw_rate)
        self.center = _vec3("center", center)
        r = np.atleast_1d(np.asarray(radius, dtype=float)) if _is_numeric(radius) else None
        if r is None or r.shape not in ((1,), (2,)) or not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise TrajectoryError(f"radius must be a positive number or two of them, got {radius!r}")
        self.radius = np.resize(r, 2)
        period = _number("period", period)
        if period == 0.0:
            raise TrajectoryError("period must be non-zero")
        self.omega = 2.0 * math.pi / period
        self.phase = _number("phase", phase)
        self.ramp_time = _number("ramp_time", ramp_time, positive=True)

    def _position(self, t: float) -> np.ndarray:
        w, th = self.omega, self.omega * t + self.phase
        c, s = math.cos(th), math.sin(th)
        rx, ry = self.radius
        # k-th derivative of (cos, sin)(w t + phi) is w^k (cos, sin)(th + k pi/2)
        turns = ((c, s), (-s, c), (-c, -s), (s, -c), (c, s))
        xy = [(rx * w**k * ck, ry * w**k * sk) for k, (ck, sk) in enumerate(turns)]
        if self.ramp_time > 0.0:  # Leibniz rule for A(t) (cos, sin)
            e = math.exp(-t / self.ramp_time)
            ramp = [1.0 - e] + [-((-1.0 / self.ramp_time) ** j) * e for j in range(1, 5)]
            xy = [
                tuple(sum(comb(k, j) * ramp[j] * xy[k - j][i] for j in range(k + 1)) for i in (0, 1))
                for k in range(5)
            ]
        d = np.array([(x, y, 0.0) for x, y in xy])
        d[0] += self.center
        return d


class Lemniscate(Trajectory):
    """Figure eight of Gerono: c + (a sin(w t), (a/2) sin(2 w t), 0), w = 2 pi / period."""

    def __init__(self, center=(0.0, 0.0, 1.0), size: float = 1.0, period: float = 20.0,
                 yaw: float = 0.0, yaw_rate: float = 0.0):
        super().__init__(yaw, yaw_rate)
        self.center = _vec3("center", center)
        self.size = _number("size", size, positive=True, allow_zero=False)
        self.omega = 2.0 * math.pi / _number("period", period, positive=True, allow_zero=False)

    def _position(self, t: float) -> np.ndarray:
        d = np.zeros((5, 3))
        for k in range(5):
            for col, (amp, freq) in enumerate(((self.size, self.omega), (0.5 * self.size, 2 * self.omega))):
                d[k, col] = amp * freq**k * math.sin(freq * t + k * math.pi / 2)
        d[0] += self.center
        return d


# C4 "smoothstep": s(0) = 0, s(1) = 1, s^(k)(0) = s^(k)(1) = 0 for k = 1..4 (degree 9).
_SMOOTHSTEP = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
_SMOOTHSTEP_DERIVS = [_SMOOTHSTEP.deriv(k) for k in range(5)]


class Waypoints(Trajectory):
    """Rest-to-rest moves through waypoints, each a degree-9 C4 smoothstep in time.

    Segment i goes from point i to point i+1 in durations[i] seconds; velocity to snap
    vanish at every waypoint, so the whole reference is C4. Before t = 0 it rests at the
    first point, after the last segment at the last; ``loop`` repeats the sequence
    (closing back to the first point). ``yaws`` (optional, one per point) blend the
    same way; otherwise yaw is yaw + yaw_rate t. Fig 2.16's square: four corners of a
    1.2 m square, 10 s per side, loop=True.
    """

    def __init__(self, points, durations, loop: bool = False, yaws=None,
                 yaw: float = 0.0, yaw_rate: float = 0.0):
        super().__init__(yaw, yaw_rate)
        try:
            pts = [_vec3(f"points[{i}]", p) for i, p in enumerate(points)]
        except TypeError:
            raise TrajectoryError(f"points must be a list of 3-vectors, got {points!r}") from None
        if len(pts) < 2:
            raise TrajectoryError(f"need at least 2 points, got {len(pts)}")
        if loop:
            pts.append(pts[0])
        nseg = len(pts) - 1
        if _is_numeric(durations) and np.ndim(durations) == 0:
            durations = [durations] * nseg
        elif isinstance(durations, (list, tuple, np.ndarray)) and len(durations) == 1:
            durations = list(durations) * nseg      # one for all (the node's parameter doc)
        durs = [_number(f"durations[{i}]", d, positive=True, allow_zero=False) for i, d in enumerate(durations)]
        if len(durs) != nseg:
            raise TrajectoryError(f"need {nseg} durations for {nseg} segments, got {len(durs)}")
        self.points = np.array(pts)
        self.durations = np.array(durs)
        self.starts = np.concatenate(([0.0], np.cumsum(self.durations)))
        self.loop = bool(loop)
        if yaws is not None:
            yaws = [_number(f"yaws[{i}]", y) for i, y in enumerate(yaws)]
            if len(yaws) != len(points):
                raise TrajectoryError(f"need one yaw per point ({len(points)}), got {len(yaws)}")
            if loop:
                yaws.append(yaws[0])
        self.yaws = None if yaws is None else np.array(yaws)

    @property
    def period(self) -> float:
        return float(self.starts[-1])

    def _segment(self, t: float) -> tuple[int, float]:
        """Segment index and local time; clamped to the ends (or wrapped when looping)."""
        if self.loop:
            t = t % self.period
        if t <= 0.0:
            return 0, 0.0
        if t >= self.period:
            return len(self.durations) - 1, float(self.durations[-1])
        i = int(np.searchsorted(self.starts, t, side="right")) - 1
        return i, t - self.starts[i]

    def _blend(self, i: int, tau: float, a, b, order: int) -> np.ndarray:
        d = self.durations[i]
        s = tau / d
        return np.array([
            (b - a) * float(_SMOOTHSTEP_DERIVS[k](s)) / d**k + (a if k == 0 else 0.0)
            for k in range(order + 1)
        ])

    def _position(self, t: float) -> np.ndarray:
        i, tau = self._segment(t)
        return self._blend(i, tau, self.points[i], self.points[i + 1], 4)

    def _yaw(self, t: float) -> np.ndarray:
        if self.yaws is None:
            return super()._yaw(t)
        i, tau = self._segment(t)
        return self._blend(i, tau, self.yaws[i], self.yaws[i + 1], 2)


def _is_numeric(x) -> bool:
    try:
        np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


_TYPES = {"hover": Hover, "circle": Circle, "lemniscate": Lemniscate, "waypoints": Waypoints}


def from_spec(spec: dict) -> Trajectory:
    """Build a trajectory from {'type': 'circle', 'radius': 1.0, ...} (YAML-shaped)."""
    if not isinstance(spec, dict) or "type" not in spec:
        raise TrajectoryError(f"trajectory spec must be a mapping with a 'type', got {spec!r}")
    kind = spec["type"]
    if kind not in _TYPES:
        raise TrajectoryError(f"unknown trajectory type {kind!r}; known: {sorted(_TYPES)}")
    args = {k: v for k, v in spec.items() if k != "type"}
    cls = _TYPES[kind]
    try:
        return cls(**args)
    except TypeError as err:  # unknown or missing keyword
        raise TrajectoryError(f"bad fields for trajectory {kind!r}: {err}") from None


class ExternalYaw(Trajectory):
    """``base``'s position with an external yaw reference while it is fresh (the free input of
    2.3 driven from outside, e.g. a heading synchronization): ``reference(stamp, psi, rate)``
    gives psi_star at an absolute time, ``now(t_abs)`` the absolute time of the next samples;
    yaw = (psi + rate (t_abs - stamp), rate, 0) while t_abs - stamp <= timeout_s (and not
    before the stamp by more than timeout_s), else the base's yaw."""

    def __init__(self, base: Trajectory, timeout_s: float = 0.5):
        super().__init__(base.yaw0, base.yaw_rate)
        self.base = base
        self.timeout_s = _number("timeout_s", timeout_s, positive=True)
        self._ref = None
        self._now = None

    def reference(self, stamp_s: float, psi: float, rate: float) -> None:
        self._ref = (_number("stamp", stamp_s), _number("psi", psi), _number("rate", rate))

    def now(self, t_abs: float) -> None:
        self._now = float(t_abs)

    @property
    def active(self) -> bool:
        return (self._ref is not None and self._now is not None
                and abs(self._now - self._ref[0]) <= self.timeout_s)

    def _position(self, t: float) -> np.ndarray:
        return self.base._position(t)

    def _yaw(self, t: float) -> np.ndarray:
        if not self.active:
            return self.base._yaw(t)
        stamp, psi, rate = self._ref
        return np.array((psi + rate * (self._now - stamp), rate, 0.0))


class Direction:
    """A unit-vector reference n_star(t) in S2 with derivatives 0..4, ``sample(t) -> (5, 3)``
    (the manipulator's orientation of 2.6: its TPS needs n_star, n_star', n_star'' and the
    centre of mass reference p_star - L m/(M+m) n_star to the fourth derivative)."""

    def sample(self, t: float) -> np.ndarray:
        t = float(t)
        if not math.isfinite(t):
            raise TrajectoryError(f"time must be finite, got {t}")
        return self._direction(t)

    def _direction(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class FixedDirection(Direction):
    """A constant unit vector (normalised; zero or non-finite refused)."""

    def __init__(self, n=(0.0, 0.0, 1.0)):
        n = _vec3("direction", n)
        k = float(np.linalg.norm(n))
        if not k > 1e-9:
            raise TrajectoryError(f"direction must be non-zero, got {n.tolist()}")
        self.n = n / k

    def _direction(self, t: float) -> np.ndarray:
        d = np.zeros((5, 3))
        d[0] = self.n
        return d


class SwingDirection(Direction):
    """n_star = (0, sin gamma, cos gamma), gamma(t) = amplitude cos(2 pi t / period) (Fig 2.19:
    amplitude pi/4, period 10 s, i.e. gamma = pi/4 cos(pi t/5)). The derivatives of
    E = e^{i gamma} = cos gamma + i sin gamma by Faa di Bruno:
    E' = i g1 E, E'' = (i g2 - g1^2) E, E''' = (i g3 - 3 g1 g2 - i g1^3) E,
    E'''' = (i g4 - 4 g1 g3 - 3 g2^2 - 6 i g1^2 g2 + g1^4) E (g_k the k-th derivative of gamma)."""

    def __init__(self, amplitude: float = math.pi / 4, period: float = 10.0):
        self.amplitude = _number("amplitude", amplitude)
        period = _number("period", period)
        if period == 0.0:
            raise TrajectoryError("period must be non-zero")
        self.w = 2.0 * math.pi / period

    def angle(self, t: float) -> tuple:
        """(gamma, gamma', ..., gamma'''') at t."""
        a, w = self.amplitude, self.w
        c, s = math.cos(w * t), math.sin(w * t)
        return a * c, -a * w * s, -a * w**2 * c, a * w**3 * s, a * w**4 * c

    def _direction(self, t: float) -> np.ndarray:
        g0, g1, g2, g3, g4 = self.angle(t)
        E = complex(math.cos(g0), math.sin(g0))
        factors = (1.0, 1j * g1, 1j * g2 - g1 * g1, 1j * g3 - 3 * g1 * g2 - 1j * g1**3,
                   1j * g4 - 4 * g1 * g3 - 3 * g2 * g2 - 6j * g1 * g1 * g2 + g1**4)
        return np.array([(0.0, (f * E).imag, (f * E).real) for f in factors])


def direction_from(x) -> Direction:
    """A Direction as given, or a constant one from 3 numbers."""
    return x if isinstance(x, Direction) else FixedDirection(x)
