"""Tracking under rotor drag, in process: the TPS law with and without drag compensation
beside the SE(3) baseline (bench/se3_baseline.py), one table (issue: drag and wind).

Plant: tps_sim_bridge.plant.QuadrotorPlant at rate level (first-order rate loop, 50 ms)
with rotor drag (plant.aero: H-force scaling with thrust), controllers at 200 Hz on the
true state. Reference: the 1 m circle at 0.2 rev/s (1.26 m/s) at 1 m, radius ramped in
over 1 s. Every controller uses the same small-error gains k_p = 6.5 /s^2, k_d = 4 /s
(BoundedDoubleIntegrator.with_linear_gains for the TPS law), and the same attitude gain
(k_theta = k_R = 6 /s; the thesis's k_theta = 1 is slower). RMS over the last 10 s.
Run: .venv/bin/python bench/bench_drag_tracking.py [seconds]
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from se3_baseline import SE3RateController  # noqa: E402

from tps_control import (BoundedDoubleIntegrator, ForceDisturbanceEstimator,  # noqa: E402
                         QuadrotorController, QuadrotorParams, TPSController, trajectories)
from tps_control.quadrotor import IRIS_INERTIA, IRIS_MASS  # noqa: E402
from tps_sim_bridge.plant import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState  # noqa: E402
from tps_sim_bridge.plant.aero import IRIS_ROTOR_DRAG, SMALL_ROTOR_DRAG  # noqa: E402
from tps_sim_bridge.sil.closed_loop import fly_quadrotor  # noqa: E402

K_P, K_D, K_R = 6.5, 4.0, 6.0   # translational (1/s^2, 1/s) and attitude (1/s) gains, both laws
CIRCLE = trajectories.Circle(center=(0.0, 0.0, 1.0), radius=1.0, period=5.0, ramp_time=1.0)


@dataclass(frozen=True)
class Vehicle:
    name: str
    mass: float
    inertia: tuple
    rotor_drag: tuple


VEHICLES = (
    Vehicle("IRIS 1.442 kg", IRIS_MASS, tuple(np.diag(IRIS_INERTIA)), IRIS_ROTOR_DRAG),
    Vehicle("small 30 g", 0.030, (1.4e-5, 1.4e-5, 2.17e-5), SMALL_ROTOR_DRAG),
)
# label -> (drag feedforward, force estimator); "SE(3)" is the baseline
CONTROLLERS = ("TPS uncompensated", "TPS drag feedforward", "TPS estimator", "TPS compensated", "SE(3)")


def controller(label: str, veh: Vehicle, trajectory=CIRCLE):
    if label == "SE(3)":
        return SE3RateController(veh.mass, trajectory, K_P, K_D, K_R)
    feedforward = label in ("TPS drag feedforward", "TPS compensated")
    # k_b = 4: the shipped rate-level gain (config/controller_quadrotor.yaml)
    estimator = ForceDisturbanceEstimator(k_b=4.0) if label in ("TPS estimator", "TPS compensated") else None
    params = QuadrotorParams(veh.mass, np.diag(veh.inertia),
                             rotor_drag=veh.rotor_drag if feedforward else (0.0, 0.0, 0.0))
    tps = TPSController(BoundedDoubleIntegrator.with_linear_gains(K_P, K_D), k_theta=K_R)
    return QuadrotorController(params, trajectory, tps=tps, level="rate", estimator=estimator)


def plant(veh: Vehicle, F_ext=(0.0, 0.0, 0.0), drag: bool = True) -> QuadrotorPlant:
    prm = QuadrotorPlantParams(mass=veh.mass, inertia=np.diag(veh.inertia), thrust_max=2.5 * veh.mass * 9.81,
                               inner_loop="rate", rate_time_constant=0.05, F_ext=np.array(F_ext, float),
                               rotor_drag=veh.rotor_drag if drag else (0.0, 0.0, 0.0))
    return QuadrotorPlant(prm, QuadrotorState(p=CIRCLE.sample(0.0).pos.copy()))


def rms_mm(label: str, veh: Vehicle, seconds: float = 30.0, drag: bool = True) -> float:
    log = fly_quadrotor(controller(label, veh), plant(veh, drag=drag), seconds)
    return 1e3 * log.rms_position_error(seconds - 10.0, seconds)


def table(seconds: float = 30.0) -> dict:
    """{vehicle name: {controller label: RMS mm}}, plus 'no drag' rows for the ideal vehicle."""
    out = {}
    for veh in VEHICLES:
        out[veh.name] = {label: rms_mm(label, veh, seconds) for label in CONTROLLERS}
        out[veh.name + ", no drag"] = {label: rms_mm(label, veh, seconds, drag=False)
                                       for label in ("TPS uncompensated", "SE(3)")}
    return out


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    rows = table(seconds)
    print(f"RMS position error (mm) over the last 10 s of {seconds:.0f} s, circle 1 m at 0.2 rev/s, "
          f"k_p = {K_P}, k_d = {K_D}, k_theta = k_R = {K_R}")
    print("| vehicle | " + " | ".join(CONTROLLERS) + " |")
    print("|---" * (len(CONTROLLERS) + 1) + "|")
    for name, row in rows.items():
        print(f"| {name} | " + " | ".join(f"{row[c]:.1f}" if c in row else "" for c in CONTROLLERS) + " |")


if __name__ == "__main__":
    main()
