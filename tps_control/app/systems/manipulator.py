"""The ``manipulator`` system: a quadrotor with a rigid manipulator on a ball joint (thesis 2.6),
ManipulatorController (tps_control.manipulator) in the controller node (no rclpy).

Inputs: the vehicle odometry (P, V, R) and the end mass's ('load', p, v). The law's outputs are
the quadrotor's thrust and angular velocity -- sent as thrust + body rates (output level
``thrust_rates`` only: the bridge's SET_ATTITUDE_TARGET with body rates, the quadrotor
thrust+rates path) -- and the torque on the manipulator (N m, world), which the node publishes
on ``joint_torque_topic`` (geometry_msgs/WrenchStamped) for the plant: the autopilot has no
such output. The trajectory is the quadrotor's reference P_star; the manipulator's direction
reference n_star (n points from the end mass to the quadrotor, (0, 0, 1) = hanging straight
down) is ``orientation.*`` while TRACKING (constant, or Fig 2.19's swing
n_star = (0, sin gamma, cos gamma), gamma = amplitude cos(2 pi t / period), t the
trajectory's time) and ``hold_direction`` in HOLD and LANDING. The thrust-disturbance
estimator (2.6.26)-(2.6.31) integrates in every mode but LANDING (frozen there, as the load
systems' do), controller/reset_estimator restarts it. A grasp or a release: a new end mass
on ``load_mass_topic`` (std_msgs/Float64, kg) -- the plant's end-mass input takes the same
message -- sets the law's m (the centre of mass and its reference follow). Gains default to
2.6.6: x1 (the centre of mass) takes the common v_theta / k_theta and the double-integrator
law of Example 2.2.1; x2 (the orientation) orientation_*; k_b1 = 1, k_b2 = 0.05, b_max 0.3,
eps 0.1.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control import trajectories
from tps_control.app.supervisor import TRACKING_MODE, Anchor
from tps_control.app.systems.base import Command, EstimatingAdapter
from tps_control.disturbance import ThrustDisturbanceEstimator
from tps_control.errors import TrajectoryError
from tps_control.geometry import heading
from tps_control.manipulator import ManipulatorController, ManipulatorParams, NoTranslation
from tps_control.tps import TPSController
from tps_shell.params import BOOL, DOUBLE, DOUBLE_ARRAY, REQUIRED, STRING, ConfigError, ParamSpec

ORIENTATION_TYPES = ("fixed", "swing")

MANIPULATOR_PARAMS = (
    ParamSpec("load_mass", DOUBLE, "the manipulator's end mass m (kg, load and bar lumped), at "
              "start", REQUIRED, lo=0.0, hi=100.0, lo_open=True),
    ParamSpec("manipulator_length", DOUBLE, "manipulator length L, joint at the quadrotor's "
              "centre of mass to the end mass (m)", REQUIRED, lo=0.0, hi=20.0, lo_open=True),
    ParamSpec("load_frame", STRING, "expected child_frame_id of the end mass's odometry",
              "load/base_link"),
    ParamSpec("length_tolerance_m", DOUBLE, "a measured |P - p| further than this from L is "
              "refused as a bad state (mocap glitch, wrong bodies) (m)", 0.05, lo=0.0, hi=1.0,
              lo_open=True),
    ParamSpec("joint_torque_topic", STRING, "where the torque on the manipulator goes "
              "(geometry_msgs/WrenchStamped, torque N m world ENU, stamp = the vehicle odometry's; "
              "the plant's joint-torque input: the autopilot has none)", "joint_torque"),
    ParamSpec("load_mass_topic", STRING, "'' = m fixed; else a std_msgs/Float64 topic whose value "
              "(kg) replaces m at once: a grasp or a release (the plant's end-mass input listens "
              "to the same)", "load_mass"),
    ParamSpec("orientation.type", STRING, "the direction reference n_star while TRACKING: "
              "'fixed' (orientation.direction) or 'swing' (Fig 2.19: (0, sin gamma, cos gamma), "
              "gamma = orientation.amplitude cos(2 pi t / orientation.period))", "fixed"),
    ParamSpec("orientation.direction", DOUBLE_ARRAY, "fixed: n_star, end mass -> quadrotor "
              "(world ENU, normalised; [0, 0, 1] = hanging straight down)", [0.0, 0.0, 1.0], length=3),
    ParamSpec("orientation.amplitude", DOUBLE, "swing: amplitude of gamma (rad)", math.pi / 4,
              lo=-math.pi / 2, hi=math.pi / 2),
    ParamSpec("orientation.period", DOUBLE, "swing: period of gamma (s)", 10.0, lo=0.0, hi=1e4,
              lo_open=True),
    ParamSpec("hold_direction", DOUBLE_ARRAY, "n_star in HOLD and LANDING (world ENU, "
              "normalised)", [0.0, 0.0, 1.0], length=3),
    ParamSpec("orientation_v_theta", DOUBLE, "x2 (orientation) TPS gain v_theta (2.6.6)", 20.0,
              lo=0.0, hi=1e6, lo_open=True),
    ParamSpec("orientation_k_theta", DOUBLE, "x2 TPS gain k_theta (1/s)", 1.0, lo=0.0, hi=1e6,
              lo_open=True),
    ParamSpec("orientation_v_omega", DOUBLE, "x2 TPS gain v_omega", 20.0, lo=0.0, hi=1e6,
              lo_open=True),
    ParamSpec("orientation_k_omega", DOUBLE, "x2 TPS gain k_omega (1/s)", 1.0, lo=0.0, hi=1e6),
    ParamSpec("use_estimator", BOOL, "estimate the thrust disturbance b (2.6.26)-(2.6.31)", True),
    ParamSpec("estimator_k_b1", DOUBLE, "weight k_b1 of V_x1 in (2.6.26)", 1.0, lo=0.0, hi=1e4,
              lo_open=True),
    ParamSpec("estimator_k_b2", DOUBLE, "weight k_b2 of V_x2 in (2.6.26)", 0.05, lo=0.0, hi=1e4,
              lo_open=True),
    ParamSpec("estimator_eps", DOUBLE, "projection margin eps (N)", 0.1, lo=0.0, hi=100.0,
              lo_open=True),
    ParamSpec("estimator_b_max", DOUBLE, "bound on |b| (N)", 0.3, lo=0.0, hi=100.0),
)


def _unit(name: str, value) -> np.ndarray:
    n = np.asarray(value, dtype=float)
    k = float(np.linalg.norm(n))
    if n.shape != (3,) or not (math.isfinite(k) and k > 1e-9):
        raise ConfigError(name, f"needs a non-zero direction (x, y, z), got {value!r}")
    return n / k


def orientation_reference(v: dict) -> trajectories.Direction:
    """The TRACKING direction reference of the orientation.* parameters."""
    kind = v["orientation.type"]
    if kind not in ORIENTATION_TYPES:
        raise ConfigError("orientation.type", f"{kind!r} is not one of {list(ORIENTATION_TYPES)}")
    if kind == "fixed":
        return trajectories.FixedDirection(_unit("orientation.direction", v["orientation.direction"]))
    try:
        return trajectories.SwingDirection(v["orientation.amplitude"], v["orientation.period"])
    except TrajectoryError as err:
        raise ConfigError("orientation.period", str(err)) from None


class ManipulatorAdapter(EstimatingAdapter):
    """Quadrotor position and manipulator direction tracking (ManipulatorController)."""

    name = "manipulator"
    inputs = ("vehicle", "load")
    levels = ("thrust_rates",)
    params = MANIPULATOR_PARAMS
    estimator_switch = "use_estimator"
    state_labels = ("e_x", "e_y", "e_z", "e_norm", "n_err", "n_x", "n_y", "n_z", "nref_x", "nref_y",
                    "nref_z", "V", "W", "ref_x", "ref_y", "ref_z", "yaw_ref", "b_hat",
                    "joint_x", "joint_y", "joint_z", "load_mass")

    def __init__(self, config):
        super().__init__(config)
        v = config.values
        hover = (v["mass"] + v["load_mass"]) * v["gravity"]
        if not hover < v["thrust_max"]:
            raise ConfigError("thrust_max", f"{v['thrust_max']} N must exceed the hover thrust "
                              f"(mass + load_mass) * gravity = {hover:.4g} N")
        params = ManipulatorParams(M=v["mass"], m=v["load_mass"], L=v["manipulator_length"],
                                   gravity=v["gravity"])
        self.tracking_direction = orientation_reference(v)
        self.hold_direction = trajectories.FixedDirection(_unit("hold_direction", v["hold_direction"]))
        try:
            x2 = TPSController(NoTranslation(), v_theta=v["orientation_v_theta"], k_theta=v["orientation_k_theta"],
                               v_omega=v["orientation_v_omega"], k_omega=v["orientation_k_omega"])
        except ValueError as err:
            name = next((f"orientation_{g}" for g in ("v_theta", "k_theta", "v_omega", "k_omega")
                         if str(err).startswith(g)), "orientation_v_theta")
            raise ConfigError(name, str(err)) from None
        est = (ThrustDisturbanceEstimator(k_b=2.0, eps=v["estimator_eps"], b_max=v["estimator_b_max"])
               if v["use_estimator"] else None)
        self.core = ManipulatorController(params, config.trajectory(), orientation_trajectory=self.hold_direction,
                                          com_tps=config.tps(), orientation_tps=x2, estimator=est,
                                          k_b=(v["estimator_k_b1"], v["estimator_k_b2"]),
                                          length_tolerance=v["length_tolerance_m"], k_yaw=v["k_yaw"])

    def set_trajectory(self, trajectory) -> None:
        self.core.trajectory = trajectory

    def set_mode(self, mode: str) -> None:
        super().set_mode(mode)
        self.core.orientation = self.tracking_direction if mode == TRACKING_MODE else self.hold_direction

    def set_load_mass(self, mass: float) -> str:
        """A grasp or a release: the law's end mass m (kg). Returns what changed."""
        m = float(mass)
        if not (math.isfinite(m) and 0.0 < m <= 100.0):
            raise ValueError(f"end mass {mass!r}: a number of kg in (0, 100]")
        v = self.config.values
        hover = (v["mass"] + m) * v["gravity"]
        if not hover < v["thrust_max"]:
            raise ValueError(f"end mass {m} kg: the hover thrust {hover:.4g} N is not below "
                             f"thrust_max {v['thrust_max']} N")
        old = self.core.params.m
        self.core.set_params(self.core.params.with_end_mass(m))
        return f"end mass {old:g} -> {m:g} kg"

    def anchor(self, samples: dict) -> Anchor:
        veh = samples["vehicle"]
        return Anchor(veh.p.copy(), heading(veh.R))

    def compute(self, t: float, samples: dict) -> Command:
        veh, load = samples["vehicle"], samples["load"]
        cmd = self.core.update(t, veh.p, veh.v, load.p, load.v, veh.R)
        e = cmd.position_error
        n = cmd.orientation_error + cmd.direction_reference
        monitor = (*e, float(np.linalg.norm(e)), float(np.linalg.norm(cmd.orientation_error)), *n,
                   *cmd.direction_reference, cmd.lyapunov, cmd.lyapunov_rate, *cmd.reference,
                   cmd.yaw_reference, cmd.b_hat, *cmd.joint_torque, self.core.params.m)
        return Command(cmd.force_world, cmd.thrust, cmd.body_rates, None, cmd.yaw_reference, monitor,
                       joint_torque=cmd.joint_torque)
