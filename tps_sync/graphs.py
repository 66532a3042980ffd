"""Network graphs of Chapter 3 (thesis 3.2.3, 3.3.2-3.3.4, 3.4.4). No rclpy.

Agents are 0-based here (the thesis numbers them from 1). ``Graph(n_agents, edges)`` is an
undirected static graph; edges are unordered pairs, numbered k = 0..M-1 in the order given
(the thesis's kappa-bar: edge k joins tail i and head j, i < j). Its incidence matrix B
(N x M) has B[i, k] = 1, B[j, k] = -1 (3.2.3). ``Digraph`` holds per-agent neighbour sets
N_i (agent i measures j); the kinematic laws of 3.3 run on those, switched in time by a
``SwitchingSchedule`` (Assumption 3.3.3, Proposition 3.3.4).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def _check_agents(n_agents) -> int:
    if not isinstance(n_agents, (int, np.integer)) or n_agents < 1:
        raise ValueError(f"n_agents must be a positive integer, got {n_agents!r}")
    return int(n_agents)


def _components(n: int, pairs) -> int:
    parent = list(range(n))

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    count = n
    for i, j in pairs:
        ri, rj = root(i), root(j)
        if ri != rj:
            parent[ri] = rj
            count -= 1
    return count


class Graph:
    """Undirected graph on agents 0..n_agents-1 with ``edges`` as 0-based pairs (i, j), i != j.

    ``incidence`` is B of 3.2.3 (tail = the smaller index), ``edge_index(i, j)`` is kappa
    (the same for (i, j) and (j, i)), ``neighbors(i)`` is N_i in increasing order.
    """

    def __init__(self, n_agents: int, edges):
        self.n = _check_agents(n_agents)
        seen, out = set(), []
        for e in edges:
            try:
                i, j = (int(x) for x in e)
            except (TypeError, ValueError):
                raise ValueError(f"edge {e!r}: expected a pair of agent indices") from None
            if not (0 <= i < self.n and 0 <= j < self.n):
                raise ValueError(f"edge {e!r}: agents are 0..{self.n - 1}")
            if i == j:
                raise ValueError(f"edge {e!r}: a self-loop")
            key = (min(i, j), max(i, j))
            if key in seen:
                raise ValueError(f"edge {e!r} is listed twice")
            seen.add(key)
            out.append(key)
        self.edges: tuple[tuple[int, int], ...] = tuple(out)
        self._index = {e: k for k, e in enumerate(self.edges)}
        self._nbrs = tuple(tuple(sorted({j for e in self.edges for j in e if i in e and j != i}))
                           for i in range(self.n))

    @property
    def m(self) -> int:
        return len(self.edges)

    def neighbors(self, i: int) -> tuple[int, ...]:
        return self._nbrs[i]

    def edge_index(self, i: int, j: int) -> int:
        """kappa(i, j) = kappa(j, i); KeyError if i and j are not neighbours."""
        return self._index[(min(i, j), max(i, j))]

    @property
    def incidence(self) -> np.ndarray:
        B = np.zeros((self.n, self.m))
        for k, (i, j) in enumerate(self.edges):
            B[i, k], B[j, k] = 1.0, -1.0
        return B

    def is_connected(self) -> bool:
        return _components(self.n, self.edges) == 1

    def cycle_rank(self) -> int:
        """dim N(B) = M - N + (number of components): the cycle space (Proposition 3.2.2)."""
        return self.m - self.n + _components(self.n, self.edges)

    def is_tree(self) -> bool:
        """Connected without cycles; then B^T B is positive definite (Proposition 3.2.1)."""
        return self.is_connected() and self.cycle_rank() == 0

    def cycles(self) -> list[frozenset]:
        """A cycle basis as sets of edge indices (one per independent cycle of the space):
        for each edge outside a spanning forest, the path it closes."""
        parent, depth, tree_edges = {}, {}, set()
        for start in range(self.n):
            if start in parent:
                continue
            parent[start], depth[start] = None, 0
            stack = [start]
            while stack:
                a = stack.pop()
                for b in self._nbrs[a]:
                    if b not in parent:
                        parent[b], depth[b] = a, depth[a] + 1
                        tree_edges.add(self.edge_index(a, b))
                        stack.append(b)
        basis = []
        for k, (i, j) in enumerate(self.edges):
            if k in tree_edges:
                continue
            cyc, a, b = {k}, i, j
            while a != b:
                if depth[a] >= depth[b]:
                    cyc.add(self.edge_index(a, parent[a]))
                    a = parent[a]
                else:
                    cyc.add(self.edge_index(b, parent[b]))
                    b = parent[b]
            basis.append(frozenset(cyc))
        return basis

    def has_only_independent_cycles(self) -> bool:
        """Every pair of basis cycles shares no edge (Proposition 3.4.3, Theorem 3.4.18).
        With disjoint basis cycles the basis is the set of all cycles."""
        c = self.cycles()
        return all(not (a & b) for x, a in enumerate(c) for b in c[x + 1:])

    def without(self, *edges) -> "Graph":
        drop = {(min(i, j), max(i, j)) for i, j in edges}
        missing = drop - set(self.edges)
        if missing:
            raise ValueError(f"edges {sorted(missing)} are not in the graph")
        return Graph(self.n, [e for e in self.edges if e not in drop])

    def digraph(self) -> "Digraph":
        """Both directions of every edge: each agent measures each neighbour."""
        return Digraph(self.n, [self._nbrs[i] for i in range(self.n)])


class Digraph:
    """Per-agent neighbour sets: ``neighbor_sets[i]`` = N_i, the agents i measures."""

    def __init__(self, n_agents: int, neighbor_sets):
        self.n = _check_agents(n_agents)
        sets = [tuple(sorted({int(j) for j in s})) for s in neighbor_sets]
        if len(sets) != self.n:
            raise ValueError(f"{len(sets)} neighbour sets for {self.n} agents")
        for i, s in enumerate(sets):
            bad = [j for j in s if j == i or not 0 <= j < self.n]
            if bad:
                raise ValueError(f"agent {i}: neighbours {bad} are itself or not agents 0..{self.n - 1}")
        self.neighbor_sets = tuple(sets)

    def neighbors(self, i: int) -> tuple[int, ...]:
        return self.neighbor_sets[i]

    def is_connected(self) -> bool:
        """Weakly connected: the thesis's "connected" for the digraphs of 3.3 (Fig 3.10)."""
        return _components(self.n, [(i, j) for i, s in enumerate(self.neighbor_sets) for j in s]) == 1


@dataclass(frozen=True)
class DwellReport:
    """Assumption 3.3.3 for one agent, or Proposition 3.3.4 for the network."""

    switches: int
    tau_d: float       # average dwell time (s) the switches satisfy with this chatter bound
    chatter: int       # N_0
    min_gap: float     # shortest time between two switches (s)


def dwell_time(times, chatter: int = 1) -> DwellReport:
    """The largest average dwell time tau_D such that every open interval (t1, t2) holds at most
    chatter + (t2 - t1)/tau_D switches (Definition 2.3 of [106], Assumption 3.3.3).

    For sorted switch times s_0 < s_1 < ..., a window holding s_a..s_b (b - a + 1 switches)
    needs (b - a + 1 - chatter) tau_D <= s_b - s_a (the open interval can be that short and
    still hold them); tau_D is the minimum of those ratios."""
    s = np.sort(np.asarray(times, float))
    if chatter < 1:
        raise ValueError(f"chatter bound must be >= 1, got {chatter}")
    tau = math.inf
    for a in range(len(s)):
        for b in range(a + chatter, len(s)):
            tau = min(tau, (s[b] - s[a]) / (b - a + 1 - chatter))
    gap = float(np.min(np.diff(s))) if len(s) > 1 else math.inf
    return DwellReport(len(s), tau, chatter, gap)


class SwitchingSchedule:
    """Per-agent neighbour sets in time: ``schedules[i]`` is a list of (t_start, neighbours)
    sorted by t_start (the first at t <= 0), right-continuous. ``digraph(t)`` is G(sigma(t))."""

    def __init__(self, n_agents: int, schedules):
        self.n = _check_agents(n_agents)
        if len(schedules) != self.n:
            raise ValueError(f"{len(schedules)} schedules for {self.n} agents")
        self.schedules = []
        for i, sched in enumerate(schedules):
            entries = sorted(((float(t), tuple(sorted(set(s)))) for t, s in sched), key=lambda x: x[0])
            if not entries or entries[0][0] > 0.0:
                raise ValueError(f"agent {i}: the schedule must start at t <= 0")
            self.schedules.append(entries)
        self._starts = [np.array([t for t, _ in e]) for e in self.schedules]

    def neighbors(self, i: int, t: float) -> tuple[int, ...]:
        k = int(np.searchsorted(self._starts[i], t, side="right")) - 1
        return self.schedules[i][k][1]

    def digraph(self, t: float) -> Digraph:
        return Digraph(self.n, [self.neighbors(i, t) for i in range(self.n)])

    def switch_times(self, i: int, t_end: float) -> list[float]:
        """Times in (0, t_end] at which agent i's neighbour set changes."""
        e = self.schedules[i]
        return [t for (t, s), (_, prev) in zip(e[1:], e[:-1]) if 0.0 < t <= t_end and s != prev]

    def dwell_report(self, t_end: float, chatter: int = 1) -> dict:
        """Per agent (Assumption 3.3.3) and for the network (switch times of all agents
        merged; Proposition 3.3.4 bounds it by min_i tau_D^i / N with chatter N max_i N_0^i)."""
        per = {i: dwell_time(self.switch_times(i, t_end), chatter) for i in range(self.n)}
        merged = sorted({t for i in range(self.n) for t in self.switch_times(i, t_end)})
        network = dwell_time(merged, self.n * chatter)
        bound = min(r.tau_d for r in per.values()) / self.n
        return {"agents": per, "network": network, "proposition_3_3_4_tau_d": bound}

    def connected_until(self, t_end: float) -> bool:
        """Every graph the schedule takes on [0, t_end] is (weakly) connected."""
        times = sorted({0.0} | {t for i in range(self.n) for t in self.switch_times(i, t_end)})
        return all(self.digraph(t).is_connected() for t in times)
