"""The ``two_quad_load`` system: two quadrotors carrying one load (Section 2.7), one controller
for both vehicles (no rclpy).

Inputs: vehicle 1's odometry (``odom_topic``, the node's own vehicle), vehicle 2's
(``vehicle2_odom_topic``) and the load's (``load_odom_topic``); a frame is complete when all
three carry one capture stamp. Output: force level, the law's U_1 on ``setpoint/force`` (the
node's namespace) and U_2 on ``vehicle2_setpoint_topic``, both stamped with that frame.

A hold with a shared load: the supervisor's hold is the same law tracking a hover of the load
at the anchor (its position when the hold began), so the pair keeps the cables apart and the
load still. If the law cannot run -- a vehicle or the load lost (stale or rejected
odometry), a slack cable, the singular set of (2.7.17) -- the output is withheld for BOTH
vehicles (one never flies the law alone against the other's stale command) and each
vehicle's bridge falls back to its own position hold at its stale-setpoint timeout: the load
then hangs between two fixed points, which is at rest only where the law left it. Keep the
bridges' timeouts equal so that the two holds begin together.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control.app.supervisor import Anchor
from tps_control.app.systems.base import Command, SystemAdapter, VehicleSetpoint
from tps_control.geometry import heading
from tps_control.two_quad_load import TwoQuadLoadController, TwoQuadLoadParams
from tps_shell.params import DOUBLE, STRING, ConfigError, ParamSpec

TWO_QUAD_PARAMS = (
    ParamSpec("vehicle2_mass", DOUBLE, "vehicle 2's mass M2 (kg); vehicle 1's is 'mass'", lo=0.0, hi=100.0,
              lo_open=True),
    ParamSpec("load_mass", DOUBLE, "load mass m (kg)", lo=0.0, hi=100.0, lo_open=True),
    ParamSpec("cable_length", DOUBLE, "vehicle 1's cable L1 (m)", lo=0.0, hi=20.0, lo_open=True),
    ParamSpec("cable2_length", DOUBLE, "vehicle 2's cable L2 (m)", lo=0.0, hi=20.0, lo_open=True),
    ParamSpec("load_share", DOUBLE, "w1 of (2.7.16), vehicle 1's share of the load (w2 = 1 - w1; "
              "T1/T2 = w1/w2 (2.7.25))", 0.5, lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    ParamSpec("cable_angle_deg", DOUBLE, "theta_star: the angle between the cables (deg)", 30.0, lo=0.0,
              hi=180.0, lo_open=True, hi_open=True),
    ParamSpec("rotation_rate", DOUBLE, "omega_psi_star: the cables' plane turns about n at this "
              "rate (rad/s)", 0.0, lo=-10.0, hi=10.0),
    ParamSpec("angle_k_omega", DOUBLE, "k_omega_theta of (2.7.54) (1/s)", 6.0, lo=0.0, hi=1e3, lo_open=True),
    ParamSpec("angle_k_theta", DOUBLE, "k_theta of (2.7.54) (1/s^2)", 4.0, lo=0.0, hi=1e3, lo_open=True),
    ParamSpec("rotation_k_omega", DOUBLE, "k_omega_psi of (2.7.55) (1/s)", 1.0, lo=0.0, hi=1e3, lo_open=True),
    ParamSpec("singular_margin", DOUBLE, "the law refuses states this close to the singular set "
              "(2.7.17): min(sin theta, |n1^T n|, |n2^T n|)", 0.05, lo=0.0, hi=1.0, lo_open=True),
    ParamSpec("cable_tolerance_m", DOUBLE, "a measured |P_i - p| further than this from L_i is "
              "refused (slack cable or mocap glitch) (m)", 0.05, lo=0.0, hi=1.0, lo_open=True),
    ParamSpec("load_frame", STRING, "expected child_frame_id of the load odometry", "load/base_link"),
    ParamSpec("vehicle2_odom_topic", STRING, "vehicle 2's odometry", "/uav2/odom"),
    ParamSpec("vehicle2_frame", STRING, "expected child_frame_id of vehicle 2's odometry", "uav2/base_link"),
    ParamSpec("vehicle2_setpoint_topic", STRING, "where vehicle 2's force setpoint goes (its "
              "bridge's setpoint/force)", "/uav2/setpoint/force"),
)

STATE_LABELS = ("e_x", "e_y", "e_z", "e_norm", "V", "W", "theta_deg", "theta_ref_deg", "omega_psi",
                "tension_1", "tension_2", "singular_margin", "ref_x", "ref_y", "ref_z", "yaw_ref")


class TwoQuadLoadAdapter(SystemAdapter):
    name = "two_quad_load"
    inputs = ("vehicle", "vehicle2", "load")
    outputs = ("vehicle2",)
    levels = ("force",)
    params = TWO_QUAD_PARAMS
    state_labels = STATE_LABELS

    def __init__(self, config):
        super().__init__(config)
        v = config.values
        w1 = v["load_share"]
        prm = TwoQuadLoadParams(M1=v["mass"], M2=v["vehicle2_mass"], m=v["load_mass"], L1=v["cable_length"],
                                L2=v["cable2_length"], w1=w1, w2=1.0 - w1, gravity=v["gravity"])
        for i, (M, w) in enumerate(((prm.M1, prm.w1), (prm.M2, prm.w2)), start=1):
            hover = (M + w * prm.m) * prm.gravity     # at rest vehicle i lifts itself and its share
            if not hover < v["thrust_max"]:
                raise ConfigError("thrust_max", f"{v['thrust_max']} N must exceed vehicle {i}'s hover thrust "
                                  f"with its share of the load, {hover:.4g} N")
        self.core = TwoQuadLoadController(
            prm, config.trajectory(), cable_angle=math.radians(v["cable_angle_deg"]),
            rotation_rate=v["rotation_rate"], tps=config.tps(), k_omega_theta=v["angle_k_omega"],
            k_theta=v["angle_k_theta"], k_omega_psi=v["rotation_k_omega"],
            cable_tolerance=v["cable_tolerance_m"], singular_margin=v["singular_margin"])

    def set_trajectory(self, trajectory) -> None:
        self.core.trajectory = trajectory

    def anchor(self, samples: dict) -> Anchor:
        return Anchor(samples["load"].p.copy(), heading(samples["vehicle"].R))

    def compute(self, t: float, samples: dict) -> Command:
        v1, v2, load = samples["vehicle"], samples["vehicle2"], samples["load"]
        cmd = self.core.update(t, load.p, load.v, v1.p, v1.v, v2.p, v2.v)
        e = cmd.position_error
        monitor = (*e, float(np.linalg.norm(e)), cmd.lyapunov, cmd.lyapunov_rate, math.degrees(cmd.cable_angle),
                   math.degrees(cmd.cable_angle_reference), cmd.rotation_rate, *cmd.tensions,
                   cmd.singular_margin, *cmd.reference, cmd.yaw_reference)
        f1, f2 = cmd.force1_world, cmd.force2_world
        return Command(f1, float(np.linalg.norm(f1)), None, None, cmd.yaw_reference, monitor,
                       others=(VehicleSetpoint(f2, float(np.linalg.norm(f2)), cmd.yaw_reference),))
