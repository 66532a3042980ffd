"""Errors of the control core and the input checks that raise them.

All are ValueErrors so that a caller that only knows "bad input" can catch one type;
the node layer maps them to its documented safe behaviour (hold / abort).
"""
from __future__ import annotations

import math

import numpy as np


class ControllerInputError(ValueError):
    """An input is malformed: NaN/inf, wrong shape, non-orthonormal rotation, non-unit vector."""


class ControllerDomainError(ValueError):
    """The state is outside the set where the control law is defined (e.g. xi >= eps)."""


class TrajectoryError(ValueError):
    """A reference-trajectory specification is invalid."""


def finite_vector(name: str, x, size: int = 3) -> np.ndarray:
    """x as a float array of shape (size,), or ControllerInputError naming it."""
    a = np.asarray(x, dtype=float)
    if a.shape != (size,):
        raise ControllerInputError(f"{name} must have shape ({size},), got {a.shape}")
    if not all(map(math.isfinite, a.tolist())):  # 5x faster than np.isfinite on 3 entries
        raise ControllerInputError(f"{name} contains NaN or inf: {a}")
    return a


def finite_scalar(name: str, x) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise ControllerInputError(f"{name} must be a number, got {x!r}") from None
    if not np.isfinite(value):
        raise ControllerInputError(f"{name} is not finite: {value}")
    return value


def positive(name: str, x) -> float:
    """A finite, strictly positive parameter, or ValueError naming it."""
    value = float(x)
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite positive number, got {x!r}")
    return value


def non_negative(name: str, x) -> float:
    value = float(x)
    if not np.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be a finite non-negative number, got {x!r}")
    return value


def non_negative_vector(name: str, x) -> tuple[float, float, float]:
    """Three finite non-negative numbers (a per-axis coefficient), or ValueError naming it."""
    a = np.asarray(x, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ValueError(f"{name} must be three finite numbers >= 0, got {x!r}")
    return tuple(a.tolist())
