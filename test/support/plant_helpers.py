"""Shared helpers of the plant tests (no ROS)."""
import math

import numpy as np

from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState

PRM = QuadrotorPlantParams()  # IRIS+ mass and inertia
M, G = PRM.mass, PRM.gravity
m_LOAD, L_CABLE = 0.144, 0.5
E3 = np.array((0.0, 0.0, 1.0))


def swinging(make, angle: float, height: float = 2.0, **kw):
    """A backend from ``make`` with the vehicle at rest at (0, 0, height) and the load at rest
    on a taut cable, ``angle`` (rad) from the vertical in the x-z plane."""
    P0 = np.array((0.0, 0.0, height))
    load = P0 - L_CABLE * np.array((math.sin(angle), 0.0, math.cos(angle)))
    return make(params=PRM, state=QuadrotorState(p=P0), load_mass=m_LOAD, cable_length=L_CABLE,
                load_position=load, **kw)


def zero_crossing_period(ts, xs) -> float:
    """Mean period of a signal from its linearly interpolated upward zero crossings."""
    ts, xs = np.asarray(ts), np.asarray(xs)
    up = np.nonzero((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    tz = ts[up] - xs[up] * (ts[up + 1] - ts[up]) / (xs[up + 1] - xs[up])
    assert len(tz) >= 3, "too few oscillations to measure a period"
    return float(np.mean(np.diff(tz)))


def pendulum_period_formula() -> float:
    """2 pi / omega with omega^2 = (g/L)(1 + m/M): the hanging load swinging under a
    vehicle that is free horizontally and held up by (M + m) g."""
    return 2 * math.pi / math.sqrt(G / L_CABLE * (1 + m_LOAD / M))


def measure_pendulum_period(backend, load_xy, steps: int = 8000, dt: float = 1e-3) -> float:
    """Step under (M + m) g, no torque; period of the load's x offset from the vehicle."""
    xs, ts = [], []
    for _ in range(steps):
        backend.step(dt, (M + m_LOAD) * G, np.zeros(3))
        xs.append(load_xy(backend)[0] - backend.vehicle().p[0])
        ts.append(backend.t)
    return zero_crossing_period(ts, xs)
