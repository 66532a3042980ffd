"""SIL plant physics: real-time factor (sim seconds per wall second) at 1 kHz physics for
each backend and system, and the per-step time (median, p99).

The vehicle climbs off the ground and flies with small varying torques for 4 s (4000 steps
of 1 ms); the slung load starts on the ground, so the run includes the snap that lifts it.
One function per backend/system; printed, never asserted.
Run: make bench (or .venv/bin/python bench/bench_plant_rtf.py).
"""
from __future__ import annotations

import gc
import math
import time

import numpy as np

from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams

DT, STEPS = 1e-3, 4000
PRM = QuadrotorPlantParams()


def _inputs(k: int, hover: float) -> tuple[float, np.ndarray]:
    t = k * DT
    thrust = 1.3 * hover if t < 1.0 else hover
    return thrust, np.array((0.02 * math.sin(3 * t), 0.02 * math.cos(2 * t), 0.005))


def _run(engine: str, system: str, load_mass: float = 0.0) -> None:
    kw = {"load_mass": load_mass} if system == "slung_load" else {}
    backend = make_backend(engine, system, params=PRM, **kw)
    hover = (PRM.mass + load_mass) * PRM.gravity
    times = np.empty(STEPS)
    gc.disable()
    try:
        wall0 = time.perf_counter()
        for k in range(STEPS):
            thrust, torque = _inputs(k, hover)
            t0 = time.perf_counter()
            backend.step(DT, thrust, torque)
            times[k] = time.perf_counter() - t0
        wall = time.perf_counter() - wall0
    finally:
        gc.enable()
    med, p99 = np.median(times), np.percentile(times, 99)
    print(f"{engine + '/' + system:22s} step_median_us={med * 1e6:8.1f} step_p99_us={p99 * 1e6:8.1f} "
          f"rtf_median_step={DT / med:7.1f} rtf_overall={STEPS * DT / wall:7.1f} "
          f"final_z={backend.vehicle().p[2]:.2f} m")


def bench_model_quadrotor():
    _run("model", "quadrotor")


def bench_model_slung_load():
    _run("model", "slung_load", load_mass=0.144)


def bench_mujoco_quadrotor():
    _run("mujoco", "quadrotor")


def bench_mujoco_slung_load():
    _run("mujoco", "slung_load", load_mass=0.144)


if __name__ == "__main__":
    print(f"physics at {1 / DT:.0f} Hz, {STEPS} steps; rtf = simulated s per wall s (1 = real time)")
    bench_model_quadrotor()
    bench_model_slung_load()
    bench_mujoco_quadrotor()
    bench_mujoco_slung_load()
