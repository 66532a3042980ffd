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
  ``timeout_s``), only additions wait for the dwell;
* time schedule (optional, the switching signal sigma(t) of 3.3.2 as agent i lives it):
  ``schedule`` = ((t_start, names), ...), right-continuous, the first at t <= 0, over the
  clock's t - ``schedule_start_s`` (repeating with ``schedule_period_s`` when > 0). Only the
  scheduled neighbours are candidates; a scheduled switch takes effect at once (it is the
  designed signal, its dwell is reported by :meth:`SyncAgent.schedule_dwell`), freshness
  and dwell still apply within it.

Weights and distances are per edge: ``edge_weights`` / ``edge_gains`` (kinematic laws, the
g_ij of 3.3.9) and ``edge_distances`` / ``edge_distance_gammas`` (torque laws, f_ij of
Definition 3.4.8) are aligned with ``neighbours``; empty = the agent-wide ``weight`` /
``gain`` / ``distance`` / ``distance_gamma`` on every edge.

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
from tps_sync.graphs import DwellReport, dwell_time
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
    edge_weights: tuple = ()
    edge_gains: tuple = ()
    edge_distances: tuple = ()
    edge_distance_gammas: tuple = ()
    schedule: tuple = ()
    schedule_period_s: float = 0.0
    schedule_start_s: float = 0.0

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
        self._check_edges()
        self._check_schedule()
        for name in ("dwell_s", "max_future_s", "unit_tol", "heading_lead_s", "schedule_period_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} = {v!r} must be >= 0")
        if not math.isfinite(self.schedule_start_s):
            raise ValueError(f"schedule_start_s = {self.schedule_start_s!r} must be finite")

    def _check_edges(self):
        n = len(self.neighbours)
        for name, choices in (("edge_weights", WEIGHTS), ("edge_distances", DISTANCES)):
            v = getattr(self, name)
            if v and (len(v) != n or any(x not in choices for x in v)):
                raise ValueError(f"{name} {list(v)}: one of {', '.join(choices)} per neighbour "
                                 f"({n}: {list(self.neighbours)}), or empty")
        for name in ("edge_gains", "edge_distance_gammas"):
            v = getattr(self, name)
            if v and (len(v) != n or not all(math.isfinite(x) and x > 0 for x in v)):
                raise ValueError(f"{name} {list(v)}: one value > 0 per neighbour ({n}: "
                                 f"{list(self.neighbours)}), or empty")

    def _check_schedule(self):
        if not self.schedule:
            return
        entries = sorted(((float(t), tuple(names)) for t, names in self.schedule), key=lambda e: e[0])
        if not math.isfinite(entries[0][0]) or entries[0][0] > 0.0 or not all(math.isfinite(t) for t, _ in entries):
            raise ValueError(f"schedule {entries}: finite start times, the first at t <= 0")
        if len({t for t, _ in entries}) != len(entries):
            raise ValueError(f"schedule {entries}: two entries start at the same time")
        if self.schedule_period_s > 0 and entries[-1][0] >= self.schedule_period_s:
            raise ValueError(f"schedule {entries}: every start time must be < schedule_period_s = "
                             f"{self.schedule_period_s}")
        bad = sorted({x for _, names in entries for x in names if x not in self.neighbours})
        if bad:
            raise ValueError(f"schedule names {bad}, not in neighbours {list(self.neighbours)} "
                             "(the agents it subscribes to)")
        object.__setattr__(self, "schedule", tuple(entries))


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
        nb = cfg.neighbours
        self._w = dict(zip(nb, (WEIGHTS[w](g) for w, g in zip(cfg.edge_weights or (cfg.weight,) * len(nb),
                                                                cfg.edge_gains or (cfg.gain,) * len(nb)))))
        self._f = dict(zip(nb, ((linear if d == "linear" else tan_squared)(g) for d, g in
                               zip(cfg.edge_distances or (cfg.distance,) * len(nb),
                                   cfg.edge_distance_gammas or (cfg.distance_gamma,) * len(nb)))))
        self._sched_t = np.array([t for t, _ in cfg.schedule])
        self._sched = None                 # the scheduled set last seen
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
    def scheduled(self, now: float) -> tuple:
        """The neighbours the time schedule allows at ``now`` (all of them without one)."""
        c = self.cfg
        if not c.schedule:
            return c.neighbours
        t = now - c.schedule_start_s
        if c.schedule_period_s > 0:
            t %= c.schedule_period_s
        k = max(int(np.searchsorted(self._sched_t, t, side="right")) - 1, 0)
        allowed = c.schedule[k][1]
        return tuple(n for n in c.neighbours if n in allowed)

    def schedule_dwell(self, t_end: float, chatter: int = 1) -> DwellReport:
        """Assumption 3.3.3 for this agent's schedule over [0, t_end] (s of schedule time)."""
        c = self.cfg
        period = c.schedule_period_s
        reps = int(t_end // period) + 1 if period > 0 else 1
        events = [(max(t, 0.0) + r * period, set(names)) for r in range(reps) for t, names in c.schedule]
        return dwell_time([t for (t, s), (_, prev) in zip(events[1:], events[:-1])
                           if 0.0 < t <= t_end and s != prev], chatter)

    def active(self, now: float) -> tuple:
        """The neighbours in use at ``now`` (schedule, freshness and dwell, module docstring)."""
        allowed = self.scheduled(now)
        fresh = tuple(n for n in allowed
                      if n in self._samples and now - self._samples[n].t <= self.cfg.timeout_s)
        if allowed != self._sched:         # a scheduled switch: at once
            self._sched = allowed
            self._in_use, self._changed_t = fresh, now
            return fresh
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
        rate = sum(self._w[n](abs(x)) * math.sin(x) for n, x in zip(use, rel))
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
        T = s2_torque(self.n_bar, h, w, [self._f[n] for n in use], self.cfg.k_omega, self.cfg.sigma_x,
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
            omega = so3_rates(h, [self._w[n] for n in use]) if h else np.zeros(3)
        else:
            h = [Ri.T @ self._samples[n].direction for n in use]
            angles = [vector_angle(self.n_bar, x) for x in h]
            omega = s2_rates(self.n_bar, h, [self._w[n] for n in use]) if h else np.zeros(3)
        lim = self.cfg.rate_max
        sat = bool(np.any(np.abs(omega) > lim))
        self.diag.neighbours = use
        self.diag.angles_deg = {n: math.degrees(a) for n, a in zip(use, angles)}
        self.diag.saturated = sat
        return np.clip(omega, -lim, lim)


class CommandRate:
    """At most ``rate_hz`` commands per second of sample time (0: one per sample), on the
    sample at or after each period's due time, phase-locked so that 200 Hz samples give 50 Hz
    commands, not 40; after a gap it restarts from the sample."""

    def __init__(self, rate_hz: float):
        if not (math.isfinite(rate_hz) and rate_hz >= 0):
            raise ValueError(f"command_rate_hz = {rate_hz!r} must be >= 0")
        self.period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self.due = -math.inf

    def __call__(self, t: float) -> bool:
        """Whether the sample stamped ``t`` (s) gets a command."""
        if self.period == 0.0:
            return True
        if t < self.due - 1e-6:
            return False
        self.due = self.due + self.period if t < self.due + self.period else t + self.period
        return True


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
        ParamSpec('edge_weights', STRING_ARRAY, 'per edge, aligned with neighbours: the weight of '
                  "each (the g_ij of Fig 3.9); empty = 'weight' on every edge", [], choices=tuple(WEIGHTS)),
        ParamSpec('edge_gains', DOUBLE_ARRAY, "per edge, aligned with neighbours: each weight's gain "
                  "(1/s); empty = 'gain' on every edge", []),
        ParamSpec('schedule_times', DOUBLE_ARRAY, 'time schedule of the neighbour set (3.3.2): the start '
                  'times (s of the node clock minus schedule_start_s) of its entries, the first <= 0; '
                  'empty = the static list (all neighbours, by freshness)', []),
        ParamSpec('schedule_neighbours', STRING_ARRAY, "per schedule entry, the neighbours allowed from its "
                  "start time, comma-separated ('' = none); a scheduled switch applies at once, "
                  'freshness and dwell within it', []),
        ParamSpec('schedule_period_s', DOUBLE, 'the schedule repeats with this period (s; 0 = once, the '
                  'last entry then holds)', 0.0, 0.0, 1e6),
        ParamSpec('schedule_start_s', DOUBLE, 'node clock time (s) of schedule time 0 (sim time in SIL: '
                  'the plant clock)', 0.0),
        ParamSpec('command_rate_hz', DOUBLE, 'commands per second: 0 = one per own odometry sample '
                  '(trigger on data); else at most this rate, on the sample after each period (a lock-step '
                  'scenario needs 0: it waits for the answer to every frame)', 0.0, 0.0, 1000.0),
        ParamSpec('distance', STRING, "torque laws: every edge's distance f (Definition 3.4.8): "
                  "'linear' gamma s or 'tan_squared' gamma s / (2 - s)", 'linear', choices=DISTANCES),
        ParamSpec('distance_gamma', DOUBLE, "torque laws: the distance's gamma (N m)", 1.0, 1e-6, 1000.0),
        ParamSpec('edge_distances', STRING_ARRAY, "torque laws, per edge aligned with neighbours: each "
                  "edge's distance; empty = 'distance' on every edge", [], choices=DISTANCES),
        ParamSpec('edge_distance_gammas', DOUBLE_ARRAY, "torque laws, per edge: each distance's gamma "
                  "(N m); empty = 'distance_gamma' on every edge", []),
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
    times, sets = p['schedule_times'], p['schedule_neighbours']
    if len(times) != len(sets):
        raise ConfigError('schedule_neighbours', f'{len(sets)} entries for {len(times)} schedule_times')
    schedule = tuple((t, tuple(x.strip() for x in names.split(',') if x.strip())) for t, names in zip(times, sets))
    try:
        return AgentConfig(p['agent'], tuple(p['neighbours']), p['law'], tuple(p['n_bar']), p['weight'],
                           p['gain'], p['rate_max'], p['timeout_s'], p['dwell_s'], p['max_future_s'],
                           p['unit_tol'], p['heading_lead_s'], p['distance'], p['distance_gamma'],
                           p['k_omega'], p['sigma_x'], tuple(p['inertia']), tuple(p['edge_weights']),
                           tuple(p['edge_gains']), tuple(p['edge_distances']),
                           tuple(p['edge_distance_gammas']), schedule, p['schedule_period_s'],
                           p['schedule_start_s'])
    except ValueError as e:
        text = str(e)
        name = 'schedule_neighbours' if text.startswith('schedule names') else \
            'schedule_times' if text.startswith('schedule ') else \
            next((k for k in sorted(p, key=len, reverse=True) if text.startswith(k)), 'agent')
        raise ConfigError(name, text) from None
