"""Parameters of the ``tps_controller`` node: their specification and validation (no rclpy).

The node declares every spec of :data:`COMMON_PARAMS`, the system adapter's own specs and
:data:`TRAJECTORY_PARAMS` (tps_shell.ros_params.declare: name -> value, None where unset)
and calls :func:`load_config`. Every problem raises tps_shell.params.ConfigError, whose
message starts with the parameter's name, so the node stops at start-up naming it.

A spec with ``default=REQUIRED`` has no default: the physical parameters, the limits, the
system, the output level and the trajectory must be given (in config/controller_*.yaml),
never silently assumed. Gains default to the thesis values of Section 2.4.6.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control import trajectories
from tps_control.double_integrator import BoundedDoubleIntegrator
from tps_control.errors import TrajectoryError
from tps_control.tps import TPSController
from tps_shell.params import (BOOL, DOUBLE, DOUBLE_ARRAY, DOUBLE_OR_ARRAY, INT,  # noqa: F401
                              REQUIRED, STRING, STRING_ARRAY, ConfigError, ParamSpec, collect)

OUTPUT_LEVELS = ("force", "thrust_rates", "torque")
TRIGGERS = ("timer", "odometry")
EXAMPLE_221_U_INF = BoundedDoubleIntegrator().u_inf  # 1.3798 m/s^2 (Example 2.2.1)


def _p(name, kind, description, default=REQUIRED, lo=None, hi=None, lo_open=False, hi_open=False):
    return ParamSpec(name, kind, description, default, lo, hi, lo_open, hi_open)


COMMON_PARAMS: tuple[ParamSpec, ...] = (
    _p("system", STRING, "controlled system: a name registered in tps_control.app.systems "
       "(quadrotor, slung_load, slung_load_saturated, manipulator, two_quad_load)"),
    _p("output_level", STRING, "setpoint kind: force (world force + yaw), thrust_rates "
       "(thrust + body rates) or torque (thrust + body torque)"),
    _p("rate_hz", DOUBLE, "control loop rate (Hz), timer-driven on the node clock", lo=0.0, hi=1000.0,
       lo_open=True),
    _p("trigger", STRING, "'odometry': evaluate once a frame is complete (every input has an "
       "accepted odometry with the vehicle's newest stamp: lowest latency; a frame missing a body "
       "is skipped); a timer at min(rate_hz, 50 Hz) keeps the stale check and the hold "
       "request going; 'timer': evaluate on a rate_hz timer only", "odometry"),
    _p("odom_topic", STRING, "vehicle odometry (nav_msgs/Odometry, pose world ENU, twist in the "
       "body frame)", "odom"),
    _p("load_odom_topic", STRING, "load odometry, used by load systems only (the manipulator's: "
       "its end mass)", "/load/odom"),
    _p("yaw_reference_topic", STRING, "'' = the trajectory's yaw; else a geometry_msgs/Vector3Stamped "
       "topic whose x is the yaw reference psi_star (rad, ENU) and y its rate (rad/s), e.g. a "
       "sync_agent's (law heading): while fresh it replaces the trajectory's yaw in every mode", ""),
    _p("yaw_reference_timeout_s", DOUBLE, "an external yaw reference counts this long after its "
       "stamp (then the trajectory's yaw again) (s)", 0.5, 1e-3, 10.0),
    _p("tracking_lost_topics", STRING_ARRAY, "std_msgs/Bool topics (reliable, transient_local); "
       "any True withholds the output", ["tracking_lost"]),
    _p("world_frame", STRING, "expected header.frame_id of every odometry", "world"),
    _p("body_frame", STRING, "expected child_frame_id of the vehicle odometry; '' = "
       "'<namespace>/base_link'", ""),
    _p("odom_timeout_s", DOUBLE, "an input older than this (node clock - header.stamp, s) is stale",
       0.1, lo=0.0, hi=10.0, lo_open=True),
    _p("max_future_s", DOUBLE, "odometry stamped further than this ahead of the node clock (s) is "
       "rejected", 0.02, lo=0.0, hi=1.0),
    _p("quat_tolerance", DOUBLE, "accepted | |q| - 1 |; within it q is normalised, beyond it the "
       "message is rejected", 1e-3, lo=0.0, hi=0.1),
    _p("jump_speed_mps", DOUBLE, "a position change faster than this between accepted odometry "
       "messages (plus jump_margin_m) is a frame jump and rejected (m/s)", 10.0, lo=0.0, hi=1000.0,
       lo_open=True),
    _p("jump_margin_m", DOUBLE, "position jump allowance added to jump_speed_mps * dt (m)", 0.05,
       lo=0.0, hi=10.0),
    _p("jump_rate_radps", DOUBLE, "a rotation faster than this between accepted odometry messages "
       "(plus jump_margin_rad) is a frame jump (rad/s)", 20.0, lo=0.0, hi=1000.0, lo_open=True),
    _p("jump_margin_rad", DOUBLE, "rotation jump allowance added to jump_rate_radps * dt (rad)", 0.1,
       lo=0.0, hi=math.pi),
    _p("mass", DOUBLE, "vehicle mass (kg)", lo=0.0, hi=1000.0, lo_open=True),
    _p("inertia", DOUBLE_ARRAY, "vehicle inertia, body FLU (kg m^2): 3 diagonal entries or 9 "
       "row-major"),
    _p("gravity", DOUBLE, "gravity (m/s^2)", 9.81, lo=0.0, hi=100.0, lo_open=True),
    _p("di_u_inf", DOUBLE, "bound of the double-integrator law per axis (m/s^2); Example 2.2.1's "
       "sigma and rho are scaled to it", EXAMPLE_221_U_INF, lo=0.0, hi=100.0, lo_open=True),
    _p("di_k", DOUBLE, "gain k of the double-integrator law (2.2.53)", 1.0, lo=0.0, hi=1000.0,
       lo_open=True),
    _p("v_theta", DOUBLE, "gain v_theta of V_theta (2.2.29)", 50.0, lo=0.0, hi=1e6, lo_open=True),
    _p("k_theta", DOUBLE, "gain k_theta of (2.2.35) (1/s)", 1.0, lo=0.0, hi=1e6, lo_open=True),
    _p("v_omega", DOUBLE, "gain v_omega of (2.2.43)", 50.0, lo=0.0, hi=1e6, lo_open=True),
    _p("k_omega", DOUBLE, "gain k_omega of (2.2.45) (1/s)", 1.0, lo=0.0, hi=1e6),
    _p("eps", DOUBLE, "barrier width of V_theta (2.2.29); 0 = linear V_theta (no barrier)", 0.0,
       lo=0.0, hi=2.0),
    _p("alpha", DOUBLE, "exponent alpha of the barrier V_theta (2.2.29)", 1.0, lo=1.0, hi=100.0),
    _p("k_yaw", DOUBLE, "yaw-loop gain (1/s)", 2.0, lo=0.0, hi=1000.0, lo_open=True),
    _p("k_yaw_rate", DOUBLE, "yaw-rate-loop gain (1/s), torque level", 10.0, lo=0.0, hi=1000.0,
       lo_open=True),
    _p("max_tilt_rad", DOUBLE, "tilt limit of the commanded thrust direction from vertical (rad)",
       lo=0.0, hi=math.pi / 2, lo_open=True, hi_open=True),
    _p("thrust_min", DOUBLE, "lowest collective thrust commanded (N)", lo=0.0, hi=1e4),
    _p("thrust_max", DOUBLE, "highest collective thrust commanded (N)", lo=0.0, hi=1e4, lo_open=True),
    _p("geofence_min", DOUBLE_ARRAY, "geofence box lower corner, world ENU (m)"),
    _p("geofence_max", DOUBLE_ARRAY, "geofence box upper corner, world ENU (m)"),
    _p("land_speed_mps", DOUBLE, "peak descent speed of controller/land (m/s)", 0.3, lo=0.0, hi=2.0,
       lo_open=True),
    _p("land_z", DOUBLE, "ground height in the world frame (m): the landing target", 0.0,
       lo=-100.0, hi=100.0),
    _p("land_tolerance_m", DOUBLE, "landed when within this height of land_z after the descent (m)",
       0.05, lo=0.0, hi=1.0, lo_open=True),
)

# Trajectory fields: trajectory.<field>; which type takes which, and which are required.
TRAJECTORY_PARAMS: tuple[ParamSpec, ...] = (
    _p("trajectory.type", STRING, "reference trajectory: hover, circle, lemniscate or waypoints"),
    _p("trajectory.position", DOUBLE_ARRAY, "hover: the point (m, world ENU)", None),
    _p("trajectory.center", DOUBLE_ARRAY, "circle, lemniscate: centre (m, world ENU)", None),
    _p("trajectory.radius", DOUBLE_OR_ARRAY, "circle: radius (m), or [r_x, r_y] for an ellipse", None),
    _p("trajectory.period", DOUBLE, "circle, lemniscate: period (s); circle: negative = clockwise",
       None),
    _p("trajectory.phase", DOUBLE, "circle: phase (rad)", None),
    _p("trajectory.ramp_time", DOUBLE, "circle: radius ramp time constant (s), 0 = none", None),
    _p("trajectory.size", DOUBLE, "lemniscate: half width (m)", None),
    _p("trajectory.points", DOUBLE_ARRAY, "waypoints: x0, y0, z0, x1, y1, z1, ... (m, world ENU)",
       None),
    _p("trajectory.durations", DOUBLE_ARRAY, "waypoints: seconds per segment (one, or one each)",
       None),
    _p("trajectory.loop", BOOL, "waypoints: repeat, closing back to the first point", None),
    _p("trajectory.yaws", DOUBLE_ARRAY, "waypoints: yaw per point (rad)", None),
    _p("trajectory.yaw", DOUBLE, "initial yaw reference (rad)", None),
    _p("trajectory.yaw_rate", DOUBLE, "yaw reference rate (rad/s)", None),
)
TRAJECTORY_FIELDS = {  # type -> (required fields, optional fields)
    "hover": (("position",), ("yaw", "yaw_rate")),
    "circle": (("center", "radius", "period"), ("phase", "ramp_time", "yaw", "yaw_rate")),
    "lemniscate": (("center", "size", "period"), ("yaw", "yaw_rate")),
    "waypoints": (("points", "durations"), ("loop", "yaws", "yaw", "yaw_rate")),
}


@dataclass(frozen=True)
class Limits:
    """Output limits and the geofence box (world ENU)."""

    max_tilt: float  # rad
    thrust_min: float  # N
    thrust_max: float  # N
    fence_min: np.ndarray
    fence_max: np.ndarray


@dataclass(frozen=True)
class InputChecks:
    """Acceptance rules for odometry (see tps_control.app.odom_gate)."""

    timeout: float
    max_future: float
    quat_tolerance: float
    jump_speed: float
    jump_margin: float
    jump_rate: float
    jump_margin_rad: float
    world_frame: str


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the node needs, validated. ``values`` keeps the raw parameter dict."""

    system: str
    output_level: str
    rate_hz: float
    trigger: str
    odom_topic: str
    load_odom_topic: str
    tracking_lost_topics: tuple[str, ...]
    body_frame: str
    checks: InputChecks
    limits: Limits
    trajectory_spec: dict
    land_speed: float
    land_z: float
    land_tolerance: float
    values: dict = field(repr=False)

    def tps(self) -> TPSController:
        """A fresh TPSController with the configured double-integrator law and gains."""
        return build_tps(self.values)

    def trajectory(self) -> trajectories.Trajectory:
        return trajectories.from_spec(self.trajectory_spec)


def build_tps(v: dict) -> TPSController:
    """TPSController of the gain parameters in v (eps = 0: linear V_theta)."""
    di = BoundedDoubleIntegrator.scaled_to(v["di_u_inf"], k=v["di_k"])
    eps = v["eps"] if v["eps"] > 0.0 else None
    return TPSController(di=di, v_theta=v["v_theta"], k_theta=v["k_theta"], v_omega=v["v_omega"],
                         k_omega=v["k_omega"], eps=eps, alpha=v["alpha"])


def trajectory_spec(values: dict) -> dict:
    """The from_spec dict of the trajectory.* parameters (None = not set), validated."""
    kind = values.get("trajectory.type")
    if kind is None:
        raise ConfigError("trajectory.type", f"missing: one of {sorted(TRAJECTORY_FIELDS)}")
    if kind not in TRAJECTORY_FIELDS:
        raise ConfigError("trajectory.type", f"{kind!r} is not one of {sorted(TRAJECTORY_FIELDS)}")
    required, optional = TRAJECTORY_FIELDS[kind]
    spec = {"type": kind}
    for f in required + optional:
        value = values.get(f"trajectory.{f}")
        if value is None:
            if f in required:
                raise ConfigError(f"trajectory.{f}", f"missing: trajectory type {kind!r} needs "
                                  f"{', '.join(required)}")
            continue
        spec[f] = value
    for p in TRAJECTORY_PARAMS:
        f = p.name.split(".", 1)[1]
        if f != "type" and values.get(p.name) is not None and f not in required + optional:
            raise ConfigError(p.name, f"is not a field of trajectory type {kind!r} (it takes "
                              f"{', '.join(required + optional)})")
    if kind == "waypoints":
        flat = spec["points"]
        if len(flat) < 6 or len(flat) % 3:
            raise ConfigError("trajectory.points", f"needs 3 numbers per point and at least 2 points, "
                              f"got {len(flat)} numbers")
        spec["points"] = [flat[i:i + 3] for i in range(0, len(flat), 3)]
    if kind == "circle" and isinstance(spec["radius"], list) and len(spec["radius"]) not in (1, 2):
        raise ConfigError("trajectory.radius", f"one or two numbers, got {spec['radius']!r}")
    try:
        trajectories.from_spec(spec)
    except TrajectoryError as err:
        raise ConfigError(_trajectory_field(str(err), spec), str(err)) from None
    return spec


def _trajectory_field(message: str, spec: dict) -> str:
    """Best guess of the trajectory parameter a TrajectoryError message is about."""
    for f in sorted(spec, key=len, reverse=True):
        if f != "type" and message.startswith(f):
            return f"trajectory.{f}"
    return "trajectory"


def _vec3(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,):
        raise ConfigError(name, f"needs 3 numbers (x, y, z), got {len(value)}")
    return a


def inertia_matrix(value) -> np.ndarray:
    """3 diagonal entries or 9 row-major -> symmetric positive definite 3x3, or ConfigError."""
    a = np.asarray(value, dtype=float)
    if a.size == 3:
        J = np.diag(a)
    elif a.size == 9:
        J = a.reshape(3, 3)
    else:
        raise ConfigError("inertia", f"needs 3 (diagonal) or 9 (row-major) numbers, got {a.size}")
    if not np.allclose(J, J.T) or np.min(np.linalg.eigvalsh(J)) <= 0.0:
        raise ConfigError("inertia", f"must be symmetric positive definite, got {J.tolist()}")
    return J


def default_body_frame(namespace: str) -> str:
    """'<namespace>/base_link' without the leading slash; 'base_link' in the root namespace."""
    ns = namespace.strip("/")
    return f"{ns}/base_link" if ns else "base_link"


def load_config(raw: dict, system_specs=(), namespace: str = "/") -> ControllerConfig:
    """Validate the raw parameter dict (name -> value or None) into a ControllerConfig.

    ``system_specs`` are the adapter's own ParamSpecs (validated into ``values`` too).
    """
    v = collect(COMMON_PARAMS, raw)
    v.update(collect(system_specs, raw))
    v.update(collect(TRAJECTORY_PARAMS, raw))
    if v["output_level"] not in OUTPUT_LEVELS:
        raise ConfigError("output_level", f"{v['output_level']!r} is not one of {list(OUTPUT_LEVELS)}")
    if v["trigger"] not in TRIGGERS:
        raise ConfigError("trigger", f"{v['trigger']!r} is not one of {list(TRIGGERS)}")
    inertia_matrix(v["inertia"])
    if v["thrust_max"] <= v["thrust_min"]:
        raise ConfigError("thrust_max", f"{v['thrust_max']} must exceed thrust_min = {v['thrust_min']}")
    hover = v["mass"] * v["gravity"]
    if not v["thrust_min"] < hover < v["thrust_max"]:
        raise ConfigError("thrust_max" if hover >= v["thrust_max"] else "thrust_min",
                          f"hover thrust mass * gravity = {hover:.4g} N must lie strictly inside "
                          f"[thrust_min, thrust_max] = [{v['thrust_min']}, {v['thrust_max']}]")
    lo, hi = _vec3("geofence_min", v["geofence_min"]), _vec3("geofence_max", v["geofence_max"])
    for i, axis in enumerate("xyz"):
        if not lo[i] < hi[i]:
            raise ConfigError("geofence_max", f"{axis}: {hi[i]} must exceed geofence_min {lo[i]}")
    if not lo[2] <= v["land_z"] < hi[2]:
        raise ConfigError("land_z", f"{v['land_z']} must lie in the geofence's z range "
                          f"[{lo[2]}, {hi[2]})")
    if v["di_u_inf"] >= v["gravity"]:
        raise ConfigError("di_u_inf", f"{v['di_u_inf']} must be below gravity {v['gravity']} "
                          "(Definition 2.2.4)")
    if not v["tracking_lost_topics"] or not all(v["tracking_lost_topics"]):
        raise ConfigError("tracking_lost_topics", f"needs at least one non-empty topic name, got "
                          f"{v['tracking_lost_topics']!r}")
    try:
        build_tps(v)
    except ValueError as err:
        raise ConfigError(_gain_name(str(err)), str(err)) from None
    spec = trajectory_spec(v)
    _check_inside_fence(trajectories.from_spec(spec), lo, hi)
    checks = InputChecks(v["odom_timeout_s"], v["max_future_s"], v["quat_tolerance"],
                         v["jump_speed_mps"], v["jump_margin_m"], v["jump_rate_radps"],
                         v["jump_margin_rad"], v["world_frame"])
    limits = Limits(v["max_tilt_rad"], v["thrust_min"], v["thrust_max"], lo, hi)
    return ControllerConfig(
        system=v["system"], output_level=v["output_level"], rate_hz=v["rate_hz"], trigger=v["trigger"],
        odom_topic=v["odom_topic"], load_odom_topic=v["load_odom_topic"],
        tracking_lost_topics=tuple(v["tracking_lost_topics"]),
        body_frame=v["body_frame"] or default_body_frame(namespace),
        checks=checks, limits=limits, trajectory_spec=spec, land_speed=v["land_speed_mps"],
        land_z=v["land_z"], land_tolerance=v["land_tolerance_m"], values=v,
    )


def _check_inside_fence(traj, lo, hi, horizon: float = 60.0, step: float = 0.05) -> None:
    """The reference must stay inside the geofence over the first ``horizon`` seconds."""
    for t in np.arange(0.0, horizon + step / 2, step):
        ref = traj.sample(float(t)).pos
        if np.any(ref < lo) or np.any(ref > hi):
            raise ConfigError("trajectory", f"leaves the geofence {lo.tolist()} .. {hi.tolist()} "
                              f"at t = {t:.2f} s: p_star = {np.round(ref, 3).tolist()}")


def _gain_name(message: str) -> str:
    for name in ("v_theta", "k_theta", "v_omega", "k_omega", "eps", "alpha"):
        if message.startswith(name):
            return name
    return "di_u_inf"
