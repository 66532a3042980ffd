"""Real-time factor of the whole SIL plant loop (physics + autopilot emulation + inner loops
+ simulated mocap, no ROS, no sockets) per backend and system at 1 kHz physics, taking off
and hovering in GUIDED. (bench_plant_rtf.py times the physics backends alone.)

Prints, per backend/system: the real-time factor (sim s per wall s) it could reach, and
the median / p99 wall time of one physics step. One function per backend: add a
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


def measure(plant: SilPlant, label: str) -> None:
    cop = plant.copter
    for _ in range(10):
        plant.step()
    cop.handle(mav.MAVLink_set_mode_message(1, 1, GUIDED), plant.t)
    cop.handle(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), plant.t)
    cop.handle(mav.MAVLink_command_long_message(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 1.0), plant.t)
    n = int(SECONDS * PHYSICS_HZ)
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
    print(f"{label:24s} physics {PHYSICS_HZ} Hz, autopilot {AUTOPILOT_HZ} Hz: real-time factor "
          f"{SECONDS / wall:6.2f}  step median {np.median(steps) / 1e3:7.1f} us  p99 "
          f"{np.percentile(steps, 99) / 1e3:7.1f} us  (z = {plant.backend.vehicle().p[2]:.2f} m)")


def bench_model_quadrotor() -> None:
    prm = QuadrotorPlantParams()
    backend = make_backend("model", "quadrotor", params=prm)
    cop = Copter(CopterConfig(require_external_nav=False), {"MOT_THST_HOVER": prm.mass * prm.gravity / prm.thrust_max})
    plant = SilPlant(backend, cop, AttitudeRateController(), ThrustMap(prm.thrust_max, 0.65),
                     SimulatedMocap(MocapConfig(rate_hz=200, position_noise_m=5e-4, attitude_noise_rad=2e-3),
                                    list(backend.body_poses())),
                     physics_rate_hz=PHYSICS_HZ, autopilot_rate_hz=AUTOPILOT_HZ, weight_n=prm.mass * prm.gravity)
    measure(plant, "model/quadrotor")


BENCHES = [bench_model_quadrotor]

if __name__ == "__main__":
    for bench in BENCHES:
        bench()
