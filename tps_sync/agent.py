"""One agent of a synchronizing group, without ROS: what the ``sync_agent`` node computes.

The agent knows its own attitude R_i (its odometry) and receives its neighbours' messages:
each neighbour j publishes its attitude R_j and its direction R_j n_bar_j in the common world
frame (the mocap's), stamped with its odometry time. The agent forms the relative
measurements of its law itself -- h_ij = R_i^T R_j (SO(3), (3.3.16)) or h_ij = R_i^T R_j
n_bar_j (S2, (3.3.30)) -- and the law sees nothing else: rotating the world frame changes no
command (test/unit/test_sync_agent.py).

Neighbour policy (the graph of 3.2.3 as the agent lives it):

* ``neighbours``: the agents it may listen to (its row of the graph); a message from anyone
  else is dropped and counted;
* freshness: an edge exists while the neighbour's newest sample is younger than
  ``timeout_s`` (a neighbour gone silent is dropped);
* dwell: the neighbour set in use changes at most once per ``dwell_s`` (Assumption 3.3.3's
  dwell time: the set does not chatter with a neighbour on the edge of its timeout); a
  neighbour that went stale is still dropped at once (an old attitude is never used beyond
  ``timeout_s``), only additions wait for the dwell.

Bad input is dropped with a diagnostic, never turned into a command: a non-finite or
non-unit quaternion or direction (tolerance ``unit_tol``), a sample from the future (beyond
``max_future_s``), own odometry that is stale or invalid (then there is no command: the
node publishes nothing and the bridge's stale-setpoint hold takes over). The command is
saturated to ``rate_max`` per axis (flagged in the diagnostics).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.geometry import heading, quat_to_rot, wrap_angle
from tps_sync.kinematic import (constant_weight, s2_rates, so3_rates, unit, vector_angle, rotation_angle,
                                weight_1_minus_cos, weight_2_minus_cos)
from tps_sync.torque import is_principal_axis, linear, s2_torque, tan_squared

LAWS = ("kinematic_so3", "kinematic_s2", "heading", "torque_s2", "torque_s2_constrained")
TORQUE_LAWS = ("torque_s2", "torque_s2_constrained")
DISTANCES = ("linear", "tan_squared")
WEIGHTS = {"constant": constant_weight, "2_minus_cos": weight_2_minus_cos, "1_minus_cos": weight_1_minus_cos}


@dataclass(frozen=True)
class AgentConfig:
    """name: this agent; neighbours: the names it listens to; law: one of LAWS; n_bar: its
    body direction (unit, S2 law); weight: a WEIGHTS key, gain its c (1/s); rate_max (rad/s);
    timeout_s, dwell_s, max_future_s (s); unit_tol: allowed | |q| - 1 |; heading_lead_s (s):
    law heading's psi_star = psi_i + heading_lead_s u_i; torque laws (3.4.34) / (3.4.39): every
    edge's distance (DISTANCES) with its gamma, k_omega and sigma_x of the saturated damping,
    rate_max then the torque bound per axis (N m); inertia (principal moments, body axes): the
    constrained law needs n_bar on a principal axis (3.4.40)."""

    name: str
    neighbours: tuple
    law: str = "kinematic_s2"
    n_bar: tuple = (0.0, 0.0, 1.0)
    weight: str = "constant"
    gain: float = 1.0
    rate_max: float = 1.0
    timeout_s: float = 0.2
    dwell_s: float = 0.5
    max_future_s: float = 0.05
    unit_tol: float = 1e-3
    heading_lead_s: float = 0.5
    distance: str = "linear"
    distance_gamma: float = 1.0
    k_omega: float = 1.0
    sigma_x: float = 1.0
    inertia: tuple = ()

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"law {self.law!r}: one of {', '.join(LAWS)}")
        if self.weight not in WEIGHTS:
            raise ValueError(f"weight {self.weight!r}: one of {', '.join(WEIGHTS)}")
        if self.name in self.neighbours or len(set(self.neighbours)) != len(self.neighbours):
            raise ValueError(f"neighbours {list(self.neighbours)}: distinct agents other than {self.name!r}")
        object.__setattr__(self, "n_bar", tuple(unit("n_bar", self.n_bar).tolist()))
        if self.distance not in DISTANCES:
            raise ValueError(f"distance {self.distance!r}: one of {', '.join(DISTANCES)}")
        if self.law == "torque_s2_constrained":
            if len(self.inertia) != 3 or not all(math.isfinite(x) and x > 0 for x in self.inertia):
                raise ValueError(f"inertia {list(self.inertia)}: the constrained law needs the three principal "
                                 "moments (kg m^2) to check n_bar")
            if not is_principal_axis(np.diag(self.inertia), self.n_bar, 1e-6):
                raise ValueError(f"n_bar {list(self.n_bar)} is not a principal axis of inertia "
                                 f"{list(self.inertia)}: the constrained law (3.4.39) needs J n_bar = lambda n_bar")
        for name in ("gain", "rate_max", "timeout_s", "distance_gamma", "k_omega", "sigma_x"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} = {v!r} must be > 0")
        for name in ("dwell_s", "max_future_s", "unit_tol", "heading_lead_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} = {v!r} must be >= 0")


@dataclass
class Sample:
    t: float
    R: np.ndarray           # body-to-world
    direction: np.ndarray   # R n_bar of the sender (world)


@dataclass
class Diagnostics:
    neighbours: tuple = ()                       # in use
    angles_deg: dict = field(default_factory=dict)   # to each one in use (law's angle)
    saturated: bool = False
    dropped: dict = field(default_factory=lambda: {"unknown": 0, "invalid": 0, "future": 0, "stale": 0})


def _rotation_of(q, tol: float) -> np.ndarray | None:
    q = np.asarray(q, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(float(np.linalg.norm(q)) - 1.0) > tol:
        return None
    return quat_to_rot(q / np.linalg.norm(q))


class SyncAgent:
    def __init__(self, cfg: AgentConfig):
        self.cfg = cfg
        self.n_bar = np.array(cfg.n_bar)
        self._w = WEIGHTS[cfg.weight](cfg.gain)
        self._samples: dict[str, Sample] = {}
        self._own: Sample | None = None
        self._in_use: tuple = ()
        self._changed_t = -math.inf
        self.diag = Diagnostics()

    # -- inputs ---------------------------------------------------------------------------
    def own(self, t: float, q_xyzw) -> bool:
        """This agent's attitude at t (its odometry); False (dropped) if invalid."""
        R = _rotation_of(q_xyzw, self.cfg.unit_tol)
        if R is None or not math.isfinite(t):
            self.diag.dropped["invalid"] += 1
            return False
        self._own = Sample(float(t), R, R @ self.n_bar)
        return True

    def neighbour(self, name: str, t: float, q_xyzw, direction, now: float) -> bool:
        """Neighbour ``name``'s attitude and direction at t, received at ``now``."""
        if name not in self.cfg.neighbours:
            self.diag.dropped["unknown"] += 1
            return False
        R = _rotation_of(q_xyzw, self.cfg.unit_tol)
        d = np.asarray(direction, dtype=float)
        if (R is None or d.shape != (3,) or not np.all(np.isfinite(d))
                or abs(float(np.linalg.norm(d)) - 1.0) > self.cfg.unit_tol or not math.isfinite(t)):
            self.diag.dropped["invalid"] += 1
            return False
        if t > now + self.cfg.max_future_s:
            self.diag.dropped["future"] += 1
            return False
        self._samples[name] = Sample(float(t), R, d / np.linalg.norm(d))
        return True

    def own_message(self) -> tuple | None:
        """(t, R, R n_bar) to publish for the neighbours, or None before a valid odometry."""
        s = self._own
        return None if s is None else (s.t, s.R, s.direction)

    # -- the law ------------------------------------------------------------------------------
    def active(self, now: float) -> tuple:
        """The neighbours in use at ``now`` (freshness and dwell, module docstring)."""
        fresh = tuple(n for n in self.cfg.neighbours
                      if n in self._samples and now - self._samples[n].t <= self.cfg.timeout_s)
        kept = tuple(n for n in self._in_use if n in fresh)
        if kept != self._in_use:                     # a stale one goes at once
            self.diag.dropped["stale"] += len(self._in_use) - len(kept)
            self._in_use, self._changed_t = kept, now
        if fresh != self._in_use and now - self._changed_t >= self.cfg.dwell_s:
            self._in_use, self._changed_t = fresh, now
        return self._in_use

    def heading_command(self, now: float) -> tuple | None:
        """Heading law: (psi_star, psi_star') (rad, rad/s), or None without a fresh own attitude.
        (3.3.16) on rotations about the vertical, from the measured headings: u_i = sum_j
        w(|psi_ij|) sin(psi_ij), psi_ij = psi_j - psi_i (wrapped) -- invariant to a common turn
        about e3, which gravity fixes for all. The agent's tps_controller flies yaw references
        (the free input of 2.3), so the rate goes out as psi_star = psi_i + heading_lead_s u_i
        with psi_star' = u_i: anchored to the measured heading, the reference cannot wind up
        while the vehicle does not turn (on the ground, before the controller flies)."""
        own = self._own
        if own is None or now - own.t > self.cfg.timeout_s:
            return None
        use = self.active(now)
        psi_i = heading(own.R)
        rel = [wrap_angle(heading(self._samples[n].R) - psi_i) for n in use]
        rate = sum(self._w(abs(x)) * math.sin(x) for x in rel)
        lim = self.cfg.rate_max
        self.diag.saturated = abs(rate) > lim
        rate = min(max(rate, -lim), lim)
        self.diag.neighbours = use
        self.diag.angles_deg = {n: math.degrees(abs(x)) for n, x in zip(use, rel)}
        return wrap_angle(psi_i + self.cfg.heading_lead_s * rate), rate

    def torque_command(self, now: float, omega_body) -> np.ndarray | None:
        """Torque laws: T_i (N m, body) of (3.4.34) (or (3.4.39), ``torque_s2_constrained``) from
        h_ij = R_i^T R_j n_bar_j and the body rate omega_i (the odometry's), clipped to rate_max
        per axis; None without a fresh own attitude."""
        own = self._own
        w = np.asarray(omega_body, dtype=float)
        if own is None or now - own.t > self.cfg.timeout_s or w.shape != (3,) or not np.all(np.isfinite(w)):
            return None
        use = self.active(now)
        h = [own.R.T @ self._samples[n].direction for n in use]
        f = (linear if self.cfg.distance == "linear" else tan_squared)(self.cfg.distance_gamma)
        T = s2_torque(self.n_bar, h, w, [f] * len(h), self.cfg.k_omega, self.cfg.sigma_x,
                      constrained=self.cfg.law == "torque_s2_constrained")
        lim = self.cfg.rate_max
        self.diag.neighbours = use
        self.diag.angles_deg = {n: math.degrees(vector_angle(self.n_bar, x)) for n, x in zip(use, h)}
        self.diag.saturated = bool(np.any(np.abs(T) > lim))
        return np.clip(T, -lim, lim)

    def command(self, now: float) -> np.ndarray | None:
        """omega_i (rad/s, body) at ``now``, or None without a fresh own attitude."""
        own = self._own
        if own is None or now - own.t > self.cfg.timeout_s:
            return None
        use = self.active(now)
        Ri = own.R
        if self.cfg.law == "kinematic_so3":
            h = [Ri.T @ self._samples[n].R for n in use]
            angles = [rotation_angle(x) for x in h]
            omega = so3_rates(h, [self._w] * len(h)) if h else np.zeros(3)
        else:
            h = [Ri.T @ self._samples[n].direction for n in use]
            angles = [vector_angle(self.n_bar, x) for x in h]
            omega = s2_rates(self.n_bar, h, [self._w] * len(h)) if h else np.zeros(3)
        lim = self.cfg.rate_max
        sat = bool(np.any(np.abs(omega) > lim))
        self.diag.neighbours = use
        self.diag.angles_deg = {n: math.degrees(a) for n, a in zip(use, angles)}
        self.diag.saturated = sat
        return np.clip(omega, -lim, lim)


# -- the sync_agent node's parameters (tps_sync.node declares them) ---------------------------
def _specs():
    from tps_shell.params import DOUBLE, DOUBLE_ARRAY, REQUIRED, STRING, STRING_ARRAY, ParamSpec
    return (
        ParamSpec('agent', STRING, "this agent's name (its namespace; the name its neighbours listen "
                  'for)', REQUIRED),
        ParamSpec('neighbours', STRING_ARRAY, 'the agents it listens to: its row of the graph '
                  '(3.2.3); edges exist while their data is fresh', REQUIRED),
        ParamSpec('law', STRING, 'kinematic_so3 ((3.3.16): complete synchronization from R_i^T R_j), '
                  'kinematic_s2 ((3.3.30): n_bar directions from R_i^T R_j n_bar_j), both as body rates '
                  'to the bridge; heading ((3.3.16) about the vertical): a yaw reference for the '
                  "agent's tps_controller on yaw_reference", 'kinematic_s2', choices=LAWS),
        ParamSpec('n_bar', DOUBLE_ARRAY, 'the body direction to synchronize (unit, body FLU; '
                  'kinematic_s2); [0, 0, 1] = the thrust axis', [0.0, 0.0, 1.0], length=3),
        ParamSpec('weight', STRING, "per-edge weight w(theta) = gain * 1 ('constant'), gain (2 - cos "
                  "theta) ('2_minus_cos') or gain (1 - cos theta) ('1_minus_cos') (Fig 3.9)",
                  'constant', choices=tuple(WEIGHTS)),
        ParamSpec('gain', DOUBLE, 'the weights\' gain c (1/s)', 1.0, 1e-6, 100.0),
        ParamSpec('rate_max', DOUBLE, 'command saturation per axis: body rate (rad/s), or torque '
                  '(N m) for the torque laws', 1.0, 1e-3, 20.0),
        ParamSpec('thrust_n', DOUBLE, 'collective thrust sent with the rates (N; a stand carries the '
                  'weight, a flying vehicle needs its hover thrust; unused by law heading)', REQUIRED,
                  0.0, 1000.0),
        ParamSpec('timeout_s', DOUBLE, 'an edge (and the own odometry) counts while its newest '
                  'sample is younger than this (s)', 0.2, 1e-3, 10.0),
        ParamSpec('dwell_s', DOUBLE, 'the neighbour set changes at most once per dwell_s (s; '
                  'Assumption 3.3.3); a stale neighbour is dropped at once', 0.5, 0.0, 60.0),
        ParamSpec('max_future_s', DOUBLE, 'samples stamped further ahead of the node clock are '
                  'dropped (s)', 0.05, 0.0, 10.0),
        ParamSpec('unit_tol', DOUBLE, 'allowed | |q| - 1 | of a quaternion, | |d| - 1 | of a '
                  'direction', 1e-3, 1e-9, 0.1),
        ParamSpec('heading_lead_s', DOUBLE, "law heading: the yaw reference leads the measured heading "
                  'by heading_lead_s times the law\'s rate (s)', 0.5, 0.0, 10.0),
        ParamSpec('distance', STRING, "torque laws: every edge's distance f (Definition 3.4.8): "
                  "'linear' gamma s or 'tan_squared' gamma s / (2 - s)", 'linear', choices=DISTANCES),
        ParamSpec('distance_gamma', DOUBLE, "torque laws: the distance's gamma (N m)", 1.0, 1e-6, 1000.0),
        ParamSpec('k_omega', DOUBLE, 'torque laws: k of the damping sigma(omega) (3.4.34) (N m s / rad '
                  'per unit of sigma_x)', 1.0, 1e-6, 1000.0),
        ParamSpec('sigma_x', DOUBLE, 'torque laws: sigma_x of the saturation (rad/s)', 1.0, 1e-6, 1000.0),
        ParamSpec('inertia', DOUBLE_ARRAY, 'principal moments of inertia (kg m^2, body axes); needed by '
                  'torque_s2_constrained to check that n_bar is a principal axis (3.4.40)',
                  [1.0, 1.0, 1.0], length=3),
        ParamSpec('odom_topic', STRING, "this agent's odometry (relative: in its namespace)", 'odom'),
        ParamSpec('neighbour_topic_format', STRING, 'where agent {agent} publishes its sync message '
                  '(absolute, the same on every machine)', '/{agent}/sync/attitude'),
        ParamSpec('world_frame_id', STRING, 'frame of the published attitude', 'world'),
        ParamSpec('body_frame', STRING, "frame of the rate setpoint ('' = <namespace>/base_link)", ''),
        ParamSpec('diagnostics_period_s', DOUBLE, '/diagnostics period (s)', 1.0, 0.05, 60.0),
    )


SPECS = _specs()


def config_from(p: dict) -> AgentConfig:
    """AgentConfig of the node's checked parameters; ConfigError names a bad one."""
    from tps_shell.params import ConfigError
    if '{agent}' not in p['neighbour_topic_format'] or not p['neighbour_topic_format'].startswith('/'):
        raise ConfigError('neighbour_topic_format', "must be absolute and contain '{agent}'")
    try:
        return AgentConfig(p['agent'], tuple(p['neighbours']), p['law'], tuple(p['n_bar']), p['weight'],
                           p['gain'], p['rate_max'], p['timeout_s'], p['dwell_s'], p['max_future_s'],
                           p['unit_tol'], p['heading_lead_s'], p['distance'], p['distance_gamma'],
                           p['k_omega'], p['sigma_x'], tuple(p['inertia']))
    except ValueError as e:
        text = str(e)
        name = next((k for k in ('n_bar', 'neighbours', 'law', 'weight', 'distance', 'inertia')
                     if text.startswith(k)), 'agent')
        raise ConfigError(name, text) from None
