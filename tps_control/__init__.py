"""tps_control: the thrust-propelled-system controllers of thesis Chapter 2 (no rclpy here).

Stable public API:

    from tps_control import TPSController, BoundedDoubleIntegrator
    from tps_control import QuadrotorParams, QuadrotorController, trajectories
"""
from . import trajectories
from .double_integrator import BoundedDoubleIntegrator, DoubleIntegratorJet
from .errors import ControllerDomainError, ControllerInputError, TrajectoryError
from .quadrotor import QuadrotorCommand, QuadrotorController, QuadrotorParams
from .saturations import OmegaPolynomial, SigmoidSaturation
from .tps import BarrierVTheta, LinearVTheta, TPSController, TPSOutput

__all__ = [
    "BarrierVTheta", "BoundedDoubleIntegrator", "ControllerDomainError", "ControllerInputError",
    "DoubleIntegratorJet", "LinearVTheta", "OmegaPolynomial", "QuadrotorCommand",
    "QuadrotorController", "QuadrotorParams", "SigmoidSaturation", "TPSController", "TPSOutput",
    "TrajectoryError", "trajectories",
]
