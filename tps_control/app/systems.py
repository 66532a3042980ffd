"""System adapters of the controller node (no rclpy): one small class per controlled system.

An adapter names the odometry inputs it needs (``inputs``: 'vehicle', and 'load' for load
systems), the output levels it supports, its own parameters, builds its core controller
from a ControllerConfig, and maps (t, samples) to a :class:`Command` that the node turns
into setpoint messages. Register one with ``@register``; the node picks it by the
``system`` parameter.

Registered: ``quadrotor`` (QuadrotorController, Section 2.3). The slung-load systems
(``slung_load``, ``slung_load_saturated``) register themselves from
tps_control.app.systems_load when tps_control.slung_load is available.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tps_control.geometry import heading
from tps_control.app.config import ConfigError, ControllerConfig, inertia_matrix
from tps_control.quadrotor import QuadrotorController, QuadrotorParams
from tps_control.app.supervisor import Anchor

REGISTRY: dict[str, type] = {}

# controller/state layout: these first, then the adapter's own labels
COMMON_STATE_LABELS = ("t", "stamp", "age", "thrust", "tilt", "sat_thrust", "sat_tilt")


def register(cls):
    REGISTRY[cls.name] = cls
    return cls


def adapter_class(name: str):
    """The adapter registered as ``name``, or ConfigError naming the parameter 'system'."""
    _load_optional_adapters()
    if name not in REGISTRY:
        raise ConfigError("system", f"{name!r} is not one of {sorted(REGISTRY)}")
    return REGISTRY[name]


def _load_optional_adapters() -> None:
    try:
        from tps_control.app import systems_load  # noqa: F401  (registers the load systems when present)
    except ImportError:
        pass


@dataclass(frozen=True)
class Command:
    """A system's command in node terms. N, N m, rad/s, world ENU / body FLU."""

    force_world: np.ndarray  # desired thrust force on the vehicle, world (N)
    thrust: float  # collective thrust (N)
    body_rates: np.ndarray | None  # body FLU (rad/s), or None when the level lacks it
    torque: np.ndarray | None  # body FLU (N m), or None
    yaw_reference: float  # psi_star (rad)
    monitor: tuple = field(default=())  # the adapter's state values, in its state_labels order


class SystemAdapter:
    """Base class; subclasses set the class attributes and implement the methods."""

    name = ""
    inputs: tuple[str, ...] = ("vehicle",)
    levels: tuple[str, ...] = ()
    params: tuple = ()  # extra ParamSpecs
    state_labels: tuple[str, ...] = ()

    def __init__(self, config: ControllerConfig):
        if config.output_level not in self.levels:
            raise ConfigError("output_level", f"system {self.name!r} supports "
                              f"{list(self.levels)}, not {config.output_level!r}")
        self.config = config

    def set_trajectory(self, trajectory) -> None:
        raise NotImplementedError

    def anchor(self, samples: dict) -> Anchor:
        """The hold point for the current samples (input name -> OdometrySample)."""
        raise NotImplementedError

    def compute(self, t: float, samples: dict) -> Command:
        raise NotImplementedError

    def reset_estimator(self) -> tuple[bool, str]:
        return False, f"system {self.name!r} has no estimator"

    def set_mode(self, mode: str) -> None:
        """The supervisor mode of the coming compute() (tps_control.app.supervisor.MODES)."""


@register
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
