"""Real-time factor of the whole SIL plant loop (physics + autopilot emulation + inner loops
+ simulated mocap, no ROS, no sockets) per backend and system at 1 kHz physics, taking off
and hovering in GUIDED. (bench_plant_rtf.py times the physics backends alone.)

Prints, per backend/system: the real-time factor (sim s per wall s) it could reach, and
the median / p99 wall time of one physics step. Then the world (tps_sim_bridge.plant.world)
of N = 1, 2, 6, 10 quadrotors on both engines, built as sil_plant builds it
(sil.world_build), every vehicle flying: the cost of physics + autopilot per vehicle. One function per backend: add a
``bench_<engine>_<system>`` next to ``bench_model_quadrotor`` and list it in BENCHES.
Run: make bench (or .venv/bin/python bench/bench_sil_plant_rtf.py). Printed, never asserted.
"""
from __future__ import annotations

import gc
import time

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from tps_sim_bridge.autopilot.copter import GUIDED, Copter, CopterConfig
from tps_sim_bridge.autopilot.inner_loops import AttitudeRateController, ThrustMap
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams
from tps_sim_bridge.sil.plant import SilPlant
from tps_sim_bridge.sil.simulated_mocap import MocapConfig, SimulatedMocap

PHYSICS_HZ, AUTOPILOT_HZ, SECONDS = 1000, 500, 5.0


def measure(plant: SilPlant, label: str, seconds: float = SECONDS) -> float:
    """Arm every vehicle in GUIDED, take off to 1 m, fly ``seconds``; returns the median step (s)."""
    for _ in range(10):
        plant.step()
    for v in plant.vehicles:
        cop, sysid = v.copter, v.copter.cfg.sysid
        cop.handle(mav.MAVLink_set_mode_message(sysid, 1, GUIDED), plant.t)
        cop.handle(mav.MAVLink_command_long_message(sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), plant.t)
        cop.handle(mav.MAVLink_command_long_message(sysid, 1, 22, 0, 0, 0, 0, 0, 0, 0, 1.0), plant.t)
    n = int(seconds * PHYSICS_HZ)
    steps = np.empty(n)
    gc.disable()
    try:
        t0 = time.perf_counter()
        for i in range(n):
            s = time.perf_counter_ns()
            plant.step()
            steps[i] = time.perf_counter_ns() - s
        wall = time.perf_counter() - t0
    finally:
        gc.enable()
    z = min(plant.world.vehicle(i).p[2] for i in range(len(plant.vehicles)))
    print(f"{label:24s} physics {PHYSICS_HZ} Hz, autopilot {AUTOPILOT_HZ} Hz: real-time factor "
          f"{seconds / wall:6.2f}  step median {np.median(steps) / 1e3:7.1f} us  p99 "
          f"{np.percentile(steps, 99) / 1e3:7.1f} us  (lowest z = {z:.2f} m)", flush=True)
    return float(np.median(steps)) / 1e9


def bench_model_quadrotor() -> None:
    prm = QuadrotorPlantParams()
    backend = make_backend("model", "quadrotor", params=prm)
    cop = Copter(CopterConfig(require_external_nav=False), {"MOT_THST_HOVER": prm.mass * prm.gravity / prm.thrust_max})
    plant = SilPlant.single(backend, cop, AttitudeRateController(), ThrustMap(prm.thrust_max, 0.65),
                     SimulatedMocap(MocapConfig(rate_hz=200, position_noise_m=5e-4, attitude_noise_rad=2e-3),
                                    list(backend.body_poses())),
                     physics_rate_hz=PHYSICS_HZ, autopilot_rate_hz=AUTOPILOT_HZ, weight_n=prm.mass * prm.gravity)
    measure(plant, "model/quadrotor")


def world_plant(engine: str, n: int) -> SilPlant:
    from tps_shell.params import collect
    from tps_sim_bridge.sil import plant_params
    from tps_sim_bridge.sil.world_build import build_plant
    p = plant_params.check(collect(plant_params.specs(), {
        'backend': engine, 'vehicle_names': [f'uav{i + 1}' for i in range(n)],
        'vehicle.initial_positions': [c for i in range(n) for c in (3.0 * i, 0.0, 0.0)],
        'mavlink.require_external_nav': False, 'physics_rate_hz': PHYSICS_HZ,
        'autopilot_rate_hz': AUTOPILOT_HZ, 'mocap.position_noise_m': 5e-4,
        'mocap.attitude_noise_rad': 2e-3, 'ardupilot.MOT_THST_HOVER': 1.442 * 9.81 / 28.3}))
    return build_plant(p, make_link=lambda i: None)


def bench_world() -> None:
    for engine in ("model", "mujoco"):
        one = None
        for n in (1, 2, 6, 10):
            step = measure(world_plant(engine, n), f"world {engine} N={n}", seconds=2.0)
            one = one or step
            print(f"    per vehicle {1e6 * step / n:7.1f} us/step  ({step / (n * one):.2f} x one vehicle's"
                  f" step; real-time factor of the plant alone {1.0 / (PHYSICS_HZ * step):.2f})", flush=True)


BENCHES = [bench_model_quadrotor, bench_world]

if __name__ == "__main__":
    for bench in BENCHES:
        bench()
