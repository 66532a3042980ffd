"""Load-system adapters of the controller node (no rclpy).

``slung_load``: SlungLoadController (Section 2.4) steering the load along the trajectory,
with the projected thrust-disturbance estimator (frozen while LANDING: the load touches down,
the cable goes slack). Inputs: the vehicle odometry (P, V) and the
load odometry (p, v). Output level: ``force`` only (the law's output is the world force
U r on the vehicle; turning it into rates or torques needs an attitude loop the thesis
leaves to the autopilot). ``mass`` is the vehicle mass M.

``slung_load_saturated``: SaturatedLoadController (Section 2.5, (2.5.10)-(2.5.11)) with
integral action on the load height; force level only. controller/reset_estimator resets the
integral I_z. Its gains (sat_* parameters) are not yet checked against the attitude-loop
delay bound of Theorem 2.5.3 at start-up.
"""
from __future__ import annotations

import numpy as np

from tps_control.disturbance import ThrustDisturbanceEstimator
from tps_control.geometry import heading
from tps_shell.params import BOOL, DOUBLE, DOUBLE_ARRAY, STRING, ConfigError, ParamSpec
from tps_control.saturated_load import SaturatedGains, SaturatedLoadController
from tps_control.slung_load import SlungLoadController, SlungLoadParams
from tps_control.app.supervisor import Anchor
from tps_control.app.systems.base import Command, EstimatingAdapter, SystemAdapter

CABLE_PARAMS = (
    ParamSpec("load_mass", DOUBLE, "load mass m (kg)", lo=0.0, hi=100.0, lo_open=True),
    ParamSpec("cable_length", DOUBLE, "cable length L (m)", lo=0.0, hi=20.0, lo_open=True),
    ParamSpec("load_frame", STRING, "expected child_frame_id of the load odometry",
              "load/base_link"),
    ParamSpec("cable_tolerance_m", DOUBLE, "a measured |P - p| further than this from L is "
              "refused as a bad state (slack cable or mocap glitch) (m)", 0.05, lo=0.0, hi=1.0,
              lo_open=True),
)
LOAD_PARAMS = CABLE_PARAMS + (
    ParamSpec("use_estimator", BOOL, "estimate the thrust disturbance b (2.4.24)-(2.4.28)", True),
    ParamSpec("estimator_k_b", DOUBLE, "estimator gain k_b (2.4.26)", 5.0, lo=0.0, hi=1e4,
              lo_open=True),
    ParamSpec("estimator_eps", DOUBLE, "projection margin eps (N)", 0.3, lo=0.0, hi=100.0,
              lo_open=True),
    ParamSpec("estimator_b_max", DOUBLE, "bound on |b| (N)", 0.5, lo=0.0, hi=100.0),
    ParamSpec("estimator_regressor", STRING, "'full': (2.4.26) as printed; 'translational': "
              "only Phi's velocity block, robust to cable-rate noise (tps_control.disturbance)",
              "full"),
)


def _load_params(v: dict) -> SlungLoadParams:
    hover = (v["mass"] + v["load_mass"]) * v["gravity"]
    if not hover < v["thrust_max"]:
        raise ConfigError("thrust_max", f"{v['thrust_max']} N must exceed the hover thrust "
                          f"(mass + load_mass) * gravity = {hover:.4g} N")
    return SlungLoadParams(M=v["mass"], m=v["load_mass"], L=v["cable_length"], gravity=v["gravity"])


class _LoadAdapter(SystemAdapter):
    """What both load laws share: inputs, level, hold anchor and the core call."""

    inputs = ("vehicle", "load")
    levels = ("force",)

    def set_trajectory(self, trajectory) -> None:
        self.core.trajectory = trajectory

    def anchor(self, samples: dict) -> Anchor:
        return Anchor(samples["load"].p.copy(), heading(samples["vehicle"].R))

    def _update(self, t: float, samples: dict):
        veh, load = samples["vehicle"], samples["load"]
        cmd = self.core.update(t, veh.p, veh.v, load.p, load.v)
        e = cmd.position_error
        return cmd, (*e, float(np.linalg.norm(e)))


class SlungLoadAdapter(_LoadAdapter, EstimatingAdapter):
    name = "slung_load"
    estimator_switch = "use_estimator"
    params = LOAD_PARAMS
    state_labels = ("e_x", "e_y", "e_z", "e_norm", "V", "W", "xi", "ref_x", "ref_y", "ref_z",
                    "yaw_ref", "b_hat", "tension")

    def __init__(self, config):
        super().__init__(config)
        v = config.values
        params = _load_params(v)
        if v["estimator_regressor"] not in ThrustDisturbanceEstimator.REGRESSORS:
            raise ConfigError("estimator_regressor", f"{v['estimator_regressor']!r} is not one of "
                              f"{list(ThrustDisturbanceEstimator.REGRESSORS)}")
        est = (ThrustDisturbanceEstimator(v["estimator_k_b"], v["estimator_eps"], v["estimator_b_max"],
                                          regressor=v["estimator_regressor"])
               if v["use_estimator"] else None)
        self.core = SlungLoadController(params, config.trajectory(), tps=config.tps(), estimator=est,
                                        cable_tolerance=v["cable_tolerance_m"])

    def compute(self, t: float, samples: dict) -> Command:
        cmd, err = self._update(t, samples)
        monitor = (*err, cmd.lyapunov, cmd.lyapunov_rate, cmd.tps.xi,
                   *cmd.reference, cmd.yaw_reference, cmd.b_hat, cmd.tension)
        return Command(cmd.force_world, cmd.thrust, None, None, cmd.yaw_reference, monitor)



SATURATED_PARAMS = CABLE_PARAMS + (
    ParamSpec("sat_k_p", DOUBLE_ARRAY, "k_p per axis x, y, z of (2.5.10) (1/s^2)", [3.5, 3.5, 1.0]),
    ParamSpec("sat_k_v", DOUBLE_ARRAY, "k_v per axis of (2.5.10) (1/s)", [5.5, 5.5, 1.2]),
    ParamSpec("sat_sigma_p", DOUBLE_ARRAY, "position saturation levels (m)", [0.5, 0.5, 0.5]),
    ParamSpec("sat_sigma_v", DOUBLE_ARRAY, "velocity saturation levels (m/s)", [0.5, 0.5, 0.5]),
    ParamSpec("sat_k_theta", DOUBLE, "cable-angle gain k_theta of (2.5.11) (1/s^2)", -2.0,
              lo=-1000.0, hi=1000.0),
    ParamSpec("sat_k_i_z", DOUBLE, "integral gain on the load height (1/s^3)", 0.25, lo=0.0,
              hi=1000.0),
    ParamSpec("sat_sigma_i_z", DOUBLE, "integral saturation level (m/s^2)", 0.5, lo=0.0, hi=100.0,
              lo_open=True),
)


class SaturatedLoadAdapter(_LoadAdapter):
    name = "slung_load_saturated"
    params = SATURATED_PARAMS
    state_labels = ("e_x", "e_y", "e_z", "e_norm", "ref_x", "ref_y", "ref_z", "yaw_ref",
                    "integral", "tension", "sat_e_x", "sat_e_y", "sat_e_z")

    def __init__(self, config):
        super().__init__(config)
        v = config.values
        params = _load_params(v)
        for name in ("sat_k_p", "sat_k_v", "sat_sigma_p", "sat_sigma_v"):
            if len(v[name]) != 3:
                raise ConfigError(name, f"needs 3 numbers (x, y, z), got {v[name]!r}")
        try:
            gains = SaturatedGains(k_p=np.array(v["sat_k_p"]), k_v=np.array(v["sat_k_v"]),
                                   sigma_p=np.array(v["sat_sigma_p"]),
                                   sigma_v=np.array(v["sat_sigma_v"]), k_theta=v["sat_k_theta"],
                                   k_i_z=v["sat_k_i_z"], sigma_i_z=v["sat_sigma_i_z"])
        except ValueError as err:
            name = next((p.name for p in SATURATED_PARAMS
                         if p.name.startswith("sat_") and str(err).startswith(p.name[4:])), "sat_k_p")
            raise ConfigError(name, str(err)) from None
        self.core = SaturatedLoadController(params, config.trajectory(), gains=gains,
                                            cable_tolerance=v["cable_tolerance_m"])

    def compute(self, t: float, samples: dict) -> Command:
        cmd, err = self._update(t, samples)
        monitor = (*err, *cmd.reference, cmd.yaw_reference, cmd.integral,
                   cmd.tension, *(float(x) for x in cmd.saturated))
        return Command(cmd.force_world, cmd.thrust, None, None, cmd.yaw_reference, monitor)

    def reset_estimator(self) -> tuple[bool, str]:
        old = self.core.integral
        self.core.reset_integral()
        return True, f"integral I_z reset to 0 (was {old:.4g} m s)"
