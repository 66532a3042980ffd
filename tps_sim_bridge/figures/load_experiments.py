"""The three load-lifting experiments of thesis 2.5.7, flown in process with the saturated law.

IRIS+ M = 1.442 kg, wood block m = 0.145 kg, cable L = 0.9 m; gains of 2.5.7 (SaturatedGains
defaults). The autopilot's attitude loop is the first-order model (2.5.26) with
k_theta_bar (default 5 s^-1, a 0.2 s time constant: the thesis does not give the IRIS+'s;
Theorem 2.5.3 needs more than min_k_theta_bar = 1.98 s^-1 for these gains).

* hover: load at 0.5 e3 m, pushes on the load in x (t = 8 s) and y (18 s), on the vehicle in
  x (28 s), as in Fig 2.15 (impulse sizes are not given; 0.05 N s on the load, 0.3 N s on the
  vehicle, about 0.35 m/s and 0.2 m/s velocity kicks).
* square: the corners of Fig 2.16 visited 10 s apart (rest-to-rest C4 moves of 10 s each).
* circle: load circle of radius 1.04 m at 0.1 rev/s around 0.5 e3 (Fig 2.17).
"""
from __future__ import annotations

from tps_control import trajectories
from tps_control.saturated_load import SaturatedGains, SaturatedLoadController
from tps_control.slung_load import SlungLoadParams

from tps_sim_bridge.sil.closed_loop import SlungLoadLog, fly_slung_load
from tps_sim_bridge.plant.slung_load import Push, SlungLoadPlant, SlungLoadState

PARAMS = SlungLoadParams(M=1.442, m=0.145, L=0.9)
HOVER_POINT = (0.0, 0.0, 0.5)
SQUARE = [(0, 0, 0.5), (1.2, 1.2, 0.5), (1.2, -1.2, 0.5), (-1.2, -1.2, 0.5), (-1.2, 1.2, 0.5), (0, 0, 0.5)]
PUSHES = (Push(8.0, "load", (0.05, 0.0, 0.0)), Push(18.0, "load", (0.0, 0.05, 0.0)),
          Push(28.0, "vehicle", (0.3, 0.0, 0.0)))


def experiment(name: str, k_theta_bar: float = 5.0, gains: SaturatedGains | None = None) -> SlungLoadLog:
    """Fly one of "hover", "square", "circle"; the flight starts with the load at rest under the vehicle."""
    if name == "hover":
        traj, duration, pushes = trajectories.Hover(HOVER_POINT), 40.0, PUSHES
    elif name == "square":
        traj, duration, pushes = trajectories.Waypoints(SQUARE, durations=10.0), 55.0, ()
    elif name == "circle":
        traj, duration, pushes = trajectories.Circle(center=HOVER_POINT, radius=1.04, period=10.0), 60.0, ()
    else:
        raise ValueError(f"unknown experiment {name!r}: hover, square or circle")
    start = SlungLoadState.hanging(traj.sample(0.0).pos, PARAMS.L)
    plant = SlungLoadPlant(PARAMS, start, k_theta_bar=k_theta_bar, pushes=pushes)
    ctrl = SaturatedLoadController(PARAMS, traj, gains)
    return fly_slung_load(ctrl, plant, duration)
