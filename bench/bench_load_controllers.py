"""Compute time of one update of the 2.6 and 2.7 controllers (median, p99), beside the
quadrotor law of 2.3 as the yardstick measured in the same run (ratios, not absolutes: these
machines are small and noisy). Goals (issue 15): manipulator p99 <= 200 us, two-quad p99 <=
400 us on this machine kind.

States come from closed-loop flights (Fig 2.19 and Fig 2.26 set-ups, 200 Hz hold), so the
branches taken in flight are exercised. Printed, never asserted.
Run: make bench (or .venv/bin/python bench/bench_load_controllers.py).
"""
from __future__ import annotations

import gc
import math
import time

import numpy as np

from tps_control import (ManipulatorController, ManipulatorParams, QuadrotorController, QuadrotorParams,
                         TwoQuadLoadController, TwoQuadLoadParams, trajectories as tr)
from tps_control.geometry import exp_so3
from tps_sim_bridge.plant.manipulator import ManipulatorPlant, ManipulatorState
from tps_sim_bridge.plant.two_quad_point import TwoQuadPointModel
from tps_sim_bridge.sil.closed_loop import fly_manipulator, fly_two_quad_load

REPEATS = 3
E3 = np.array((0.0, 0.0, 1.0))


def timed(call, states) -> np.ndarray:
    samples = []
    gc.disable()      # a node's callback is not interrupted by our GC pauses either
    try:
        for _ in range(REPEATS):
            for s in states:
                t0 = time.perf_counter_ns()
                call(*s)
                samples.append(time.perf_counter_ns() - t0)
    finally:
        gc.enable()
    return np.array(samples) / 1e3


def manipulator():
    prm = ManipulatorParams(M=1.442, m=0.35, L=0.35)
    make = lambda: ManipulatorController(prm, tr.Circle(center=(0, 0, 0), radius=1.0, period=5.0),  # noqa: E731
                                         orientation_trajectory=tr.SwingDirection())
    plant = ManipulatorPlant(prm, ManipulatorState(-prm.L * E3, np.zeros(3), np.zeros(3), np.zeros(3)), 0.1)
    states = []

    def between(t, pl, _c):       # what the controller sees at each sample
        s = pl.state
        states.append((t, s.P.copy(), s.V.copy(), s.p.copy(), s.v.copy(), s.r.copy()))
    fly_manipulator(make(), plant, 10.0, control_rate=200.0, between=between)
    return timed(make().update, states), len(states)


def two_quad():
    prm = TwoQuadLoadParams(M1=1.442, M2=1.442, m=1.1, L1=1.2, L2=1.2, w1=0.5, w2=0.5)
    traj = tr.Circle(center=(0, 0, 1), radius=1.0, period=4 * math.pi)

    def q(th, ps):
        th, ps = math.radians(th), math.radians(ps)
        return np.array((math.sin(th) * math.cos(ps), math.sin(th) * math.sin(ps), math.cos(th)))
    y0 = np.concatenate((np.zeros(6), prm.L1 * q(40, 40), np.zeros(3), prm.L2 * q(-40, 40), np.zeros(3)))
    log = fly_two_quad_load(TwoQuadLoadController(prm, traj), TwoQuadPointModel(prm, y0), 10.0, control_rate=200.0)
    states = [(t, *(y[3 * k:3 * k + 3] for k in range(6))) for t, y in zip(log.t, log.y)]
    return timed(TwoQuadLoadController(prm, traj).update, states), len(states)


def quadrotor():
    traj = tr.Circle(center=(0, 0, 1), radius=1.0, period=10.0)
    rng = np.random.default_rng(0)
    states = [(0.005 * k, np.array((1.0, 0.0, 1.0)) + 0.1 * rng.normal(size=3), 0.1 * rng.normal(size=3),
               exp_so3(0.2 * rng.normal(size=3)), 0.2 * rng.normal(size=3)) for k in range(2000)]
    return timed(QuadrotorController(QuadrotorParams(), traj, level="rate").update, states), len(states)


def main() -> None:
    rows = {"quadrotor (2.3, rate level)": quadrotor(), "manipulator (2.6)": manipulator(),
            "two quadrotors + load (2.7)": two_quad()}
    base = np.median(rows["quadrotor (2.3, rate level)"][0])
    print(f"controller update, {REPEATS} passes over flight states:")
    for name, (us, n) in rows.items():
        print(f"  {name:30s} {n:5d} states  median {np.median(us):7.1f} us   p99 {np.percentile(us, 99):7.1f} us"
              f"   x{np.median(us) / base:4.1f} the quadrotor's median")


if __name__ == "__main__":
    main()
