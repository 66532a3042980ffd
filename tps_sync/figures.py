"""The set-ups of the thesis's Chapter 3 figures, shared by the tests and the benchmark.

Fig 3.9 / 3.10 (3.3.9): six agents, per-agent neighbour sets alternating between two
(agent 1 (0-based 0): {2} / {2, 4}, ...), agent i switching at t = 1/i + k, k = 0, 1, ...
(1-based i; the extraction prints "1/i + ki": read as 1/i + k, the issue's reading),
first set at t = 0; weights g_ij = j for even i, j (2 - cos theta) (simulation 1) or
j (1 - cos theta) (simulation 2) for odd i (1-based i, j).

Fig 3.19 (3.4.7): ten agents; edge 1 joins agents 1 and 6. The picture (agent 1 above the
row 2 3 4 5, agent 6 above the row 10 9 8 7) is read as two 5-cycles 1-2-3-4-5-1 and
6-7-8-9-10-6 joined by edge (1, 6): eleven edges, two independent cycles, and removing
(1, 2) and (6, 7) leaves a tree, as the text says.
"""
from __future__ import annotations

import math

import numpy as np

from tps_sync.graphs import Graph, SwitchingSchedule
from tps_sync.kinematic import constant_weight, weight_1_minus_cos, weight_2_minus_cos
from tps_sync.torque import linear, tan_squared

FIG_3_10_SETS = (((1,), (1, 3)), ((2,), (2, 5)), ((3,), (3, 4)), ((4,), (4, 0)), ((5,), (5, 2)),
                 ((0,), (0, 1)))


def fig_3_10_schedule(t_end: float) -> SwitchingSchedule:
    scheds = []
    for i, (a, b) in enumerate(FIG_3_10_SETS):
        entries, k = [(0.0, a)], 0
        while 1.0 / (i + 1) + k <= t_end:
            entries.append((1.0 / (i + 1) + k, (a, b)[(k + 1) % 2]))
            k += 1
        scheds.append(entries)
    return SwitchingSchedule(6, scheds)


def fig_3_9_weight(i: int, j: int, simulation: int):
    """g_ij of 3.3.9 for 0-based agents i, j (the thesis's are 1-based)."""
    c = float(j + 1)
    if (i + 1) % 2 == 0:
        return constant_weight(c)
    return weight_2_minus_cos(c) if simulation == 1 else weight_1_minus_cos(c)


def fig_3_19_graph() -> Graph:
    ring = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 0)]
    return Graph(10, [(0, 5)] + ring + [(a + 5, b + 5) for a, b in ring])


def fig_3_20_distances(graph: Graph) -> list:
    """f_1 = 10 tan^2(arccos(1 - s)/2) on edge 1 = (1, 6), f_k = 5 s elsewhere."""
    return [tan_squared(10.0) if e == (0, 5) else linear(5.0) for e in graph.edges]


def random_inertias(n: int, rng) -> list:
    """I + a random symmetric matrix with entries in [-1, 1] (3.4.7), redrawn until positive
    definite with eigenvalues >= 0.1 (the thesis does not say what it did with the others)."""
    out = []
    while len(out) < n:
        A = rng.uniform(-1.0, 1.0, (3, 3))
        J = np.eye(3) + 0.5 * (A + A.T)
        if np.min(np.linalg.eigvalsh(J)) >= 0.1:
            out.append(J)
    return out


def rotation_in_cone(rng, axis, half_angle: float, n_bar=(1.0, 0.0, 0.0)) -> np.ndarray:
    """A random rotation R with R n_bar within ``half_angle`` (rad, open) of ``axis``."""
    from tps_control.geometry import exp_so3
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    ang = half_angle * math.sqrt(rng.uniform(0.0, 0.98))
    perp = np.cross(axis, rng.normal(size=3))
    perp /= np.linalg.norm(perp)
    target = exp_so3(ang * perp) @ axis
    nb = np.asarray(n_bar, float)
    v = np.cross(nb, target)
    s, c = np.linalg.norm(v), float(nb @ target)
    align = exp_so3(v / s * math.atan2(s, c)) if s > 1e-12 else np.eye(3)
    return exp_so3(rng.uniform(-math.pi, math.pi) * target) @ align
