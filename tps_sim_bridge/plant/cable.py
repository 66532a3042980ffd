"""A massless inextensible cable between two point masses that can go slack.

Shared by the hybrid plants (``slung_load.SlungLoadPlant``, ``quadrotor_load``): the
tension of the taut cable solved from the constraint, and the projection back onto it.

Notation of thesis (2.4.6): the load at p (mass m), the vehicle at P (mass M), the unit
vector n = (P - p)/|P - p| from the load to the vehicle; the cable pulls the load along +n
and the vehicle along -n with the tension T >= 0.

Tension: with a_q, a_l the accelerations the two ends would have without the cable, the
constraint d^2/dt^2 |P - p|^2 = 0 gives (d = P - p, |d| = L)

    T = mu [n^T (a_q - a_l) + |V - v|^2 / L],    mu = M m / (M + m).

With a_q = f/M - g e3 and a_l = -g e3 this is (2.4.9) with its fraction restored:
T = m/(M+m) (n^T f + (M/L) |V - v|^2). T <= 0 means the cable goes slack.

Masses enter through their inverses, so an end that cannot move (a vehicle resting on
the ground) is an inverse mass of zero.
"""
from __future__ import annotations

import math

import numpy as np


def direction(p: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, float]:
    """(n, |P - p|): the unit vector from the load p to the vehicle P, and the distance."""
    d = P - p
    length = math.sqrt(float(d @ d))
    return d / length, length


def tension(inv_M: float, inv_m: float, L: float, p, v, P, V, a_q, a_l) -> float:
    """Cable tension (N) the constraint needs; a_q, a_l: cable-free accelerations of the
    vehicle and the load (m/s^2); inv_M, inv_m: inverse masses (1/kg). Any 3-sequences
    (plain float arithmetic: the SIL plant calls this four times per physics step)."""
    dx, dy, dz = P[0] - p[0], P[1] - p[1], P[2] - p[2]
    k = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    na = k * (dx * (a_q[0] - a_l[0]) + dy * (a_q[1] - a_l[1]) + dz * (a_q[2] - a_l[2]))
    ux, uy, uz = V[0] - v[0], V[1] - v[1], V[2] - v[2]
    return (na + (ux * ux + uy * uy + uz * uz) / L) / (inv_M + inv_m)


def project(inv_M: float, inv_m: float, L: float, p, v, P, V):
    """Mass-weighted projection onto |P - p| = L and (P - p)^T (V - v) = 0.

    Keeps the centre of mass and the total momentum: the position part moves both ends
    along n in inverse proportion to their masses, the velocity part is the inelastic
    impulse along n that removes the relative radial velocity. Returns (p, v, P, V).
    """
    n, length = direction(p, P)
    w_q, w_l = inv_M / (inv_M + inv_m), inv_m / (inv_M + inv_m)
    err = length - L
    P = P - w_q * err * n
    p = p + w_l * err * n
    vr = float(n @ (V - v))
    return p, v + w_l * vr * n, P, V - w_q * vr * n
