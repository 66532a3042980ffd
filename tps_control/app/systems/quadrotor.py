"""The ``quadrotor`` system: position and yaw tracking of one quadrotor (Section 2.3), with
the rotor-drag feedforward and the force-disturbance estimator (tps_control.quadrotor,
tps_control.disturbance): integrating only in TRACKING, kept in the other modes, reset by
controller/reset_estimator."""
from __future__ import annotations

import numpy as np

from tps_control.app.config import ControllerConfig, inertia_matrix
from tps_control.app.supervisor import TRACKING_MODE, Anchor
from tps_control.app.systems.base import Command, EstimatingAdapter
from tps_control.geometry import heading
from tps_control.disturbance import ForceDisturbanceEstimator
from tps_control.quadrotor import QuadrotorController, QuadrotorParams
from tps_shell.params import BOOL, DOUBLE, DOUBLE_ARRAY, REQUIRED, ConfigError, ParamSpec

QUADROTOR_PARAMS = (
    ParamSpec("rotor_drag", DOUBLE_ARRAY, "linear rotor drag per unit mass (d_x, d_y, d_z), body "
              "axes (1/s): the drag acceleration is -R diag(d) R^T v; [0, 0, 0] = the law of "
              "(2.3.20) without drag; IRIS about [0.14, 0.14, 0.05]", REQUIRED, length=3),
    ParamSpec("use_force_estimator", BOOL, "estimate a constant world force b (wind, mass or "
              "thrust-model error) and fly against it (ForceDisturbanceEstimator)", False),
    ParamSpec("force_estimator_k_b", DOUBLE, "estimator gain k_b, acceleration units (the same "
              "for any mass); at output_level torque keep it slower than k_omega's loop "
              "(1 works at the thesis gains, 2 does not)", 1.0, lo=0.0, hi=1e4, lo_open=True),
    ParamSpec("force_estimator_b_max", DOUBLE, "bound on |b| (N); 0 = 30 % of the vehicle's "
              "weight", 0.0, lo=0.0, hi=1e4),
)


class QuadrotorAdapter(EstimatingAdapter):
    """Position and yaw tracking of one quadrotor (QuadrotorController).

    force and thrust_rates use the core's rate level (thrust, T_cl and body rates: the
    first two backstepping steps); torque uses its torque level.
    """

    name = "quadrotor"
    estimator_switch = "use_force_estimator"
    # Only while flying the trajectory: before it, the autopilot may be flying its own
    # take-off while the bridge withholds this controller's setpoints, and an estimate
    # integrated then winds up against the ground and the climb (seen in SIL: b_hat_z at its
    # bound, the vehicle dropped when the setpoints began). A HOLD keeps the last estimate.
    estimator_modes = (TRACKING_MODE,)
    levels = ("force", "thrust_rates", "torque")
    params = QUADROTOR_PARAMS
    state_labels = ("e_x", "e_y", "e_z", "e_norm", "e_yaw", "V", "W", "xi",
                    "ref_x", "ref_y", "ref_z", "yaw_ref", "b_hat_x", "b_hat_y", "b_hat_z")

    def __init__(self, config: ControllerConfig):
        super().__init__(config)
        v = config.values
        if min(v["rotor_drag"]) < 0.0:
            raise ConfigError("rotor_drag", f"{v['rotor_drag']} must be >= 0 on every axis")
        params = QuadrotorParams(mass=v["mass"], inertia=inertia_matrix(v["inertia"]),
                                 rotor_drag=tuple(v["rotor_drag"]), gravity=v["gravity"])
        level = "torque" if config.output_level == "torque" else "rate"
        est = None
        if v["use_force_estimator"]:
            est = ForceDisturbanceEstimator(k_b=v["force_estimator_k_b"],
                                            b_max=v["force_estimator_b_max"] or None)
        self.core = QuadrotorController(params, config.trajectory(), tps=config.tps(), level=level,
                                        k_yaw=v["k_yaw"], k_yaw_rate=v["k_yaw_rate"], estimator=est)

    def set_trajectory(self, trajectory) -> None:
        self.core.trajectory = trajectory

    def anchor(self, samples: dict) -> Anchor:
        s = samples["vehicle"]
        return Anchor(s.p.copy(), heading(s.R))

    def compute(self, t: float, samples: dict) -> Command:
        s = samples["vehicle"]
        cmd = self.core.update(t, s.p, s.v, s.R, s.omega)
        e = cmd.position_error
        b_hat = cmd.b_hat if cmd.b_hat is not None else _NO_ESTIMATE
        monitor = (*e, float(np.linalg.norm(e)), cmd.yaw_error, cmd.lyapunov, cmd.lyapunov_rate,
                   cmd.tps.xi, *cmd.reference, cmd.yaw_reference, *b_hat)
        return Command(cmd.force_world, cmd.thrust, cmd.body_rates, cmd.torque, cmd.yaw_reference,
                       monitor)


_NO_ESTIMATE = (0.0, 0.0, 0.0)   # b_hat in controller/state without an estimator
