"""The controller node's systems: name -> adapter class, listed here explicitly (no rclpy).

``quadrotor`` (Section 2.3), ``slung_load`` (Section 2.4, with the thrust-disturbance
estimator), ``slung_load_saturated`` (Section 2.5), ``manipulator`` (Section 2.6: a rigid
manipulator on a ball joint) and ``two_quad_load`` (Section 2.7: one controller, two vehicles). The node picks one by its ``system``
parameter. A new system: write its adapter (tps_control.app.systems.base.SystemAdapter) in
a module of this package and add it to REGISTRY. An import error in an adapter module
surfaces as that error, not as an unknown system.
"""
from __future__ import annotations

from tps_shell.params import ConfigError
from tps_control.app.systems.base import COMMON_STATE_LABELS, Command, SystemAdapter, VehicleSetpoint
from tps_control.app.systems.load import SaturatedLoadAdapter, SlungLoadAdapter
from tps_control.app.systems.manipulator import ManipulatorAdapter
from tps_control.app.systems.quadrotor import QuadrotorAdapter
from tps_control.app.systems.two_quad import TwoQuadLoadAdapter

REGISTRY: dict[str, type] = {cls.name: cls for cls in
                             (QuadrotorAdapter, SlungLoadAdapter, SaturatedLoadAdapter, ManipulatorAdapter,
                              TwoQuadLoadAdapter)}


def adapter_class(name: str):
    """The adapter registered as ``name``, or ConfigError naming the parameter 'system'."""
    if name not in REGISTRY:
        raise ConfigError("system", f"{name!r} is not one of {sorted(REGISTRY)}")
    return REGISTRY[name]


__all__ = ["COMMON_STATE_LABELS", "Command", "REGISTRY", "SystemAdapter", "VehicleSetpoint", "adapter_class"]
