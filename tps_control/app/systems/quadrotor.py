"""The ``quadrotor`` system: position and yaw tracking of one quadrotor (Section 2.3)."""
from __future__ import annotations

import numpy as np

from tps_control.app.config import ControllerConfig, inertia_matrix
from tps_control.app.supervisor import Anchor
from tps_control.app.systems.base import Command, SystemAdapter
from tps_control.geometry import heading
from tps_control.quadrotor import QuadrotorController, QuadrotorParams


class QuadrotorAdapter(SystemAdapter):
    """Position and yaw tracking of one quadrotor (QuadrotorController).

    force and thrust_rates use the core's rate level (thrust, T_cl and body rates: the
    first two backstepping steps); torque uses its torque level.
    """

    name = "quadrotor"
    levels = ("force", "thrust_rates", "torque")
    state_labels = ("e_x", "e_y", "e_z", "e_norm", "e_yaw", "V", "W", "xi",
                    "ref_x", "ref_y", "ref_z", "yaw_ref")

    def __init__(self, config: ControllerConfig):
        super().__init__(config)
        v = config.values
        params = QuadrotorParams(mass=v["mass"], inertia=inertia_matrix(v["inertia"]),
                                 gravity=v["gravity"])
        level = "torque" if config.output_level == "torque" else "rate"
        self.core = QuadrotorController(params, config.trajectory(), tps=config.tps(), level=level,
                                        k_yaw=v["k_yaw"], k_yaw_rate=v["k_yaw_rate"])

    def set_trajectory(self, trajectory) -> None:
        self.core.trajectory = trajectory

    def anchor(self, samples: dict) -> Anchor:
        s = samples["vehicle"]
        return Anchor(s.p.copy(), heading(s.R))

    def compute(self, t: float, samples: dict) -> Command:
        s = samples["vehicle"]
        cmd = self.core.update(t, s.p, s.v, s.R, s.omega)
        e = cmd.position_error
        monitor = (*e, float(np.linalg.norm(e)), cmd.yaw_error, cmd.lyapunov, cmd.lyapunov_rate,
                   cmd.tps.xi, *cmd.reference, cmd.yaw_reference)
        return Command(cmd.force_world, cmd.thrust, cmd.body_rates, cmd.torque, cmd.yaw_reference,
                       monitor)
