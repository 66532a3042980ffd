"""In-process closed loops: a core controller sampled at a fixed rate (zero-order hold)
driving a core plant integrated at a finer fixed step. No rclpy, no wall clock."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tps_control.geometry import heading, wrap_angle
from tps_control.quadrotor import QuadrotorController

from .plant.quadrotor import QuadrotorPlant


@dataclass
class FlightLog:
    """Samples at the control instants: the state the controller saw and what it commanded."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    reference: np.ndarray
    yaw: np.ndarray
    yaw_reference: np.ndarray
    thrust: np.ndarray
    command: np.ndarray
    lyapunov: np.ndarray
    lyapunov_rate: np.ndarray

    @property
    def position_error(self) -> np.ndarray:
        return self.p - self.reference

    def window(self, t0: float, t1: float) -> np.ndarray:
        return (self.t >= t0) & (self.t <= t1)

    def rms_position_error(self, t0: float, t1: float) -> float:
        """RMS of |p - p_star| over [t0, t1] (m)."""
        e = self.position_error[self.window(t0, t1)]
        return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))

    def max_position_error(self, t0: float, t1: float) -> float:
        return float(np.max(np.linalg.norm(self.position_error[self.window(t0, t1)], axis=1)))

    def max_yaw_error(self, t0: float, t1: float) -> float:
        d = np.array([wrap_angle(a) for a in self.yaw - self.yaw_reference])
        return float(np.max(np.abs(d[self.window(t0, t1)])))


def fly_quadrotor(controller: QuadrotorController, plant: QuadrotorPlant, duration: float,
                  control_rate: float = 200.0, physics_step: float = 1e-3) -> FlightLog:
    """Run controller and plant together for ``duration`` s from the plant's state.

    The plant's inner_loop must match the controller's level: "torque" applies
    cmd.torque, "rate" applies cmd.body_rates. Each command is held for 1/control_rate s.
    """
    level = plant.params.inner_loop
    if level != controller.level:
        raise ValueError(f"plant inner_loop {level!r} does not match controller level {controller.level!r}")
    dt = 1.0 / control_rate
    steps = int(round(duration * control_rate))
    rows = []
    for _ in range(steps + 1):
        s, t = plant.state, plant.t
        cmd = controller.update(t, s.p, s.v, s.R, s.omega)
        u = cmd.torque if level == "torque" else cmd.body_rates
        rows.append((t, s.p, s.v, s.R, s.omega, cmd.reference, heading(s.R), cmd.yaw_reference,
                     cmd.thrust, u, cmd.lyapunov, cmd.lyapunov_rate))
        if len(rows) > steps:
            break
        plant.advance(dt, cmd.thrust, u, max_step=physics_step)
    cols = list(zip(*rows))
    return FlightLog(*(np.array(c) for c in cols))


def fig_2_8_start() -> dict:
    """z(0) = (0, 0, e3, 0) of Fig 2.8: at the origin, at rest, level (r = e3)."""
    return {"p": np.zeros(3), "v": np.zeros(3), "R": np.eye(3), "omega": np.zeros(3)}


def settle_time(log: FlightLog, tol: float) -> float:
    """First time after which |p - p_star| stays below tol (m); inf if never."""
    err = np.linalg.norm(log.position_error, axis=1)
    above = np.nonzero(err >= tol)[0]
    if above.size == 0:
        return float(log.t[0])
    if above[-1] == len(err) - 1:
        return math.inf
    return float(log.t[above[-1] + 1])
