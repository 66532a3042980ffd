"""tps_control: the thrust-propelled-system controllers of thesis Chapter 2 (no rclpy here).

Stable public API:

    from tps_control import TPSController, BoundedDoubleIntegrator
    from tps_control import QuadrotorParams, QuadrotorController, trajectories
    from tps_control import ForceDisturbanceEstimator
    from tps_control import ManipulatorParams, ManipulatorController          (Section 2.6)
    from tps_control import TwoQuadLoadParams, TwoQuadLoadController          (Section 2.7)
"""
from tps_control import trajectories
from tps_control.disturbance import ForceDisturbanceEstimator, ThrustDisturbanceEstimator
from tps_control.double_integrator import BoundedDoubleIntegrator, DoubleIntegratorJet
from tps_control.errors import ControllerDomainError, ControllerInputError, TrajectoryError
from tps_control.manipulator import ManipulatorCommand, ManipulatorController, ManipulatorParams
from tps_control.quadrotor import QuadrotorCommand, QuadrotorController, QuadrotorParams
from tps_control.saturations import OmegaPolynomial, SigmoidSaturation
from tps_control.tps import BarrierVTheta, LinearVTheta, TPSController, TPSOutput
from tps_control.two_quad_load import TwoQuadLoadCommand, TwoQuadLoadController, TwoQuadLoadParams

__all__ = [
    "BarrierVTheta", "BoundedDoubleIntegrator", "ControllerDomainError", "ControllerInputError",
    "DoubleIntegratorJet", "ForceDisturbanceEstimator", "LinearVTheta", "ManipulatorCommand",
    "ManipulatorController", "ManipulatorParams", "OmegaPolynomial", "QuadrotorCommand",
    "QuadrotorController", "QuadrotorParams", "SigmoidSaturation", "TPSController", "TPSOutput",
    "ThrustDisturbanceEstimator", "TrajectoryError", "TwoQuadLoadCommand", "TwoQuadLoadController",
    "TwoQuadLoadParams", "trajectories",
]
