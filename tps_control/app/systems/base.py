"""The system-adapter interface of the controller node (no rclpy).

An adapter names the odometry inputs it needs (``inputs``: 'vehicle', 'load' for load
systems, any other name ``x`` read from its parameters ``x_odom_topic`` and ``x_frame``), the
output levels it supports, its own parameters, builds its core controller from a
ControllerConfig, and maps (t, samples) to a :class:`Command` that the node turns into
setpoint messages. ``outputs`` names further vehicles it commands (force level): the node
publishes each on the adapter's parameter ``x_setpoint_topic``, with the same limits and
stamp as the first; when the output is withheld, it is withheld for all. ``joint_torque`` (a
manipulator's torque) the node publishes on the adapter's ``joint_torque_topic`` for the
plant; an adapter with ``set_load_mass`` follows a grasp or a release on its
``load_mass_topic``. The adapters are listed in tps_control.app.systems.REGISTRY.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tps_control.app.config import ControllerConfig
from tps_shell.params import ConfigError
from tps_control.app.supervisor import LANDING_MODE, MODES, Anchor

# controller/state layout: these first, then the adapter's own labels
COMMON_STATE_LABELS = ("t", "stamp", "age", "thrust", "tilt", "sat_thrust", "sat_tilt")


@dataclass(frozen=True)
class VehicleSetpoint:
    """A force-level command for one more vehicle (an adapter's ``outputs``). N, rad, world."""

    force_world: np.ndarray
    thrust: float
    yaw_reference: float


@dataclass(frozen=True)
class Command:
    """A system's command in node terms. N, N m, rad/s, world ENU / body FLU."""

    force_world: np.ndarray  # desired thrust force on the vehicle, world (N)
    thrust: float  # collective thrust (N)
    body_rates: np.ndarray | None  # body FLU (rad/s), or None when the level lacks it
    torque: np.ndarray | None  # body FLU (N m), or None
    yaw_reference: float  # psi_star (rad)
    monitor: tuple = field(default=())  # the adapter's state values, in its state_labels order
    others: tuple = field(default=())  # VehicleSetpoint per name in the adapter's ``outputs``
    joint_torque: np.ndarray | None = None  # a manipulator's torque, world (N m): for the plant's input


class SystemAdapter:
    """Base class; subclasses set the class attributes and implement the methods."""

    name = ""
    inputs: tuple[str, ...] = ("vehicle",)
    outputs: tuple[str, ...] = ()  # further vehicles commanded (Command.others, in this order)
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


class EstimatingAdapter(SystemAdapter):
    """An adapter whose ``core.estimator`` (or None) is a disturbance estimator
    (tps_control.disturbance): it integrates only in the modes ``estimator_modes`` and is
    frozen (kept) in the others, reset by controller/reset_estimator. ``estimator_switch``
    names the parameter that turns it on."""

    estimator_switch = ""
    # default: frozen while LANDING only -- touch-down puts the ground's push into the model's
    # mismatch
    estimator_modes = tuple(m for m in MODES if m != LANDING_MODE)

    def set_mode(self, mode: str) -> None:
        est = self.core.estimator
        if est is not None:
            est.resume() if mode in self.estimator_modes else est.freeze()

    def reset_estimator(self) -> tuple[bool, str]:
        est = self.core.estimator
        if est is None:
            return False, f"{self.estimator_switch} is false: no estimator to reset"
        old = np.round(est.b_hat, 4).tolist()
        est.reset()
        return True, f"b_hat reset to 0 (was {old} N)"
