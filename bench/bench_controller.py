"""Compute time of one QuadrotorController.update, per output level (median, p99).

States come from a recorded closed-loop circle flight, so every branch the law takes
in flight is exercised. Printed, never asserted: these machines are small and noisy.
Run: make bench (or .venv/bin/python bench/bench_controller.py).
"""
from __future__ import annotations

import gc
import time

import numpy as np

from tps_control import QuadrotorController, QuadrotorParams, trajectories
from tps_sim_bridge.sil.closed_loop import fly_quadrotor
from tps_sim_bridge.plant import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState

REPEATS = 3


def recorded_states(seconds: float = 10.0):
    traj = trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0, yaw_rate=0.1)
    ctrl = QuadrotorController(QuadrotorParams(), traj)
    plant = QuadrotorPlant(QuadrotorPlantParams(), QuadrotorState(p=np.array((0.0, 0.0, 1.0))))
    log = fly_quadrotor(ctrl, plant, seconds)
    return traj, list(zip(log.t, log.p, log.v, log.R, log.omega))


def time_level(level: str, traj, states) -> np.ndarray:
    ctrl = QuadrotorController(QuadrotorParams(), traj, level=level)
    samples = []
    gc.disable()  # the node's timer callback is not interrupted by GC pauses of ours either
    try:
        for _ in range(REPEATS):
            for t, p, v, R, w in states:
                t0 = time.perf_counter_ns()
                ctrl.update(t, p, v, R, w)
                samples.append(time.perf_counter_ns() - t0)
    finally:
        gc.enable()
    return np.array(samples) / 1e3  # us


def main() -> None:
    traj, states = recorded_states()
    print(f"QuadrotorController.update over {len(states)} recorded states x {REPEATS}:")
    results = {level: time_level(level, traj, states) for level in ("torque", "rate")}
    for level, us in results.items():
        print(f"  level={level:6s}  median {np.median(us):7.1f} us   p99 {np.percentile(us, 99):7.1f} us"
              f"   max {us.max():8.1f} us")
    ratio = np.median(results["rate"]) / np.median(results["torque"])
    print(f"  rate/torque median ratio: {ratio:.2f}")


if __name__ == "__main__":
    main()
