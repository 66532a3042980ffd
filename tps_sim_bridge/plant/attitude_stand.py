"""Model backend ("model", "attitude_stand"): a quadrotor on a ball joint at its centre of mass.

Labs test attitude laws (Chapter 3's synchronization) on such stands: the vehicle turns
freely about its centre of mass, which the stand holds at a fixed point p0; the stand
carries the weight and whatever thrust the motors make (a force through the pivot has no
moment about it). What remains of (2.3.6) is the rotation,

    J omega' = tau - omega x J omega,    R' = R S(omega),

stepped by RKMK4 (``so3_integrator``) with the torque held; with tau = 0 the world angular
momentum R J omega is a first integral (checked in test/sim/test_plant_world.py). The
thrust is accepted and clipped (the motors spin) but moves nothing. Bodies:
{vehicle_name: (p0, R)}; ``on_ground`` is False -- the vehicle is off the ground, so the
emulated autopilot's land detector does not fire and a GUIDED attitude or rate target is
flown at once (there is no take-off on a stand).
"""
from __future__ import annotations

import numpy as np

from tps_control import rot3
from tps_control.errors import finite_scalar, finite_vector, positive
from tps_control.geometry import is_rotation

from tps_sim_bridge.plant.backends import RigidBodyState
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.so3_integrator import euler_omega_dot, rkmk4_step_floats


class AttitudeStandModel:
    """A vehicle that rotates about a fixed pivot at its centre of mass (state.p)."""

    on_ground = False

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 vehicle_name: str = "uav1", ground_z: float = 0.0):
        self.params = params if params is not None else QuadrotorPlantParams()
        if self.params.inner_loop != "torque":
            raise ValueError("AttitudeStandModel takes thrust and torque: inner_loop must be 'torque'")
        s = state if state is not None else QuadrotorState(p=np.array((0.0, 0.0, 1.0)))
        if not is_rotation(s.R):
            raise ValueError("initial R is not a rotation matrix")
        if np.any(s.v != 0.0):
            raise ValueError("an attitude stand does not translate: initial velocity must be zero")
        self.p0 = finite_vector("state.p", s.p).copy()
        if self.p0[2] < finite_scalar("ground_z", ground_z):
            raise ValueError(f"the pivot must be at or above ground_z = {ground_z}")
        self.R = rot3.from_array(s.R)
        self.omega = tuple(finite_vector("state.omega", s.omega).tolist())
        self.vehicle_name = vehicle_name
        self.t = 0.0
        self._J = rot3.from_array(self.params.inertia)
        self._Jinv = rot3.from_array(np.linalg.inv(self.params.inertia))
        self._lim = tuple(self.params.torque_max.tolist())

    def step(self, dt: float, thrust: float, torque) -> None:
        positive("dt", dt)
        finite_scalar("thrust", thrust)
        tau = tuple(min(max(float(u), -m), m) for u, m in zip(finite_vector("torque", torque), self._lim))
        J, Jinv = self._J, self._Jinv

        def f(t, x, R):
            return euler_omega_dot(J, Jinv, tau, x), x

        self.omega, self.R = rkmk4_step_floats(f, self.t, self.omega, self.R, float(dt))
        self.t += float(dt)

    def vehicle(self) -> RigidBodyState:
        return RigidBodyState(self.p0.copy(), np.zeros(3), np.array(self.R), np.array(self.omega))

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {self.vehicle_name: (self.p0.copy(), np.array(self.R))}

    def body_velocities(self) -> dict[str, np.ndarray]:
        return {self.vehicle_name: np.zeros(3)}

    def apply_impulse(self, body: str, impulse) -> None:
        """A linear impulse acts through the pivot: the stand takes it (no motion)."""
        if body != self.vehicle_name:
            raise ValueError(f"unknown body {body!r}; this backend has {self.vehicle_name!r}")
        finite_vector("impulse", impulse)

    def angular_momentum(self) -> np.ndarray:
        """World angular momentum R J omega (N m s)."""
        return np.array(self.R) @ self.params.inertia @ np.array(self.omega)

    def energy(self) -> float:
        w = np.array(self.omega)
        return float(0.5 * w @ self.params.inertia @ w)
