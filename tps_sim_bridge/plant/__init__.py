"""Plant models for closed-loop simulation and the SIL plant (no rclpy here)."""
from .quadrotor import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState
from .so3_integrator import rkmk4_step

__all__ = ["QuadrotorPlant", "QuadrotorPlantParams", "QuadrotorState", "rkmk4_step"]
