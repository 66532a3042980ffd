"""Plant models for closed-loop simulation and the SIL plant (no rclpy here)."""
from tps_sim_bridge.plant.quadrotor import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.so3_integrator import rkmk4_step

__all__ = ["QuadrotorPlant", "QuadrotorPlantParams", "QuadrotorState", "rkmk4_step"]
