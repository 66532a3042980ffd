"""3-vectors as tuples of floats, for the 200 Hz inner loops.

On 3-element operands, numpy's per-call overhead dominates (about 1 us per operation,
3 us for a cross product on the lab's 2-core machines); plain float arithmetic on
tuples is 5-10x faster. The control laws use these inside, numpy at their interfaces.
"""
from __future__ import annotations

import math

Vec = tuple  # (x, y, z) floats; lists of 3 floats work too


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(c: float, a: Vec) -> Vec:
    return (c * a[0], c * a[1], c * a[2])


def lin(*terms) -> Vec:
    """sum of c_i a_i for terms (c_1, a_1, c_2, a_2, ...)."""
    if len(terms) == 4:  # the common case, unrolled
        c, a, d, b = terms
        return (c * a[0] + d * b[0], c * a[1] + d * b[1], c * a[2] + d * b[2])
    x = y = z = 0.0
    for i in range(0, len(terms), 2):
        c, a = terms[i], terms[i + 1]
        x += c * a[0]
        y += c * a[1]
        z += c * a[2]
    return (x, y, z)


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a: Vec) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def mul(a: Vec, b: Vec) -> Vec:
    """Elementwise product (diagonal matrix times vector)."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])
