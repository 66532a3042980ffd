"""Physics backends for the SIL plant: one interface, several vehicles and engines.

A backend advances the vehicle under collective thrust (N, along body z) and body torque
(N m, FLU) -- what an autopilot's mixer asks of the motors -- and reports the vehicle's
rigid-body state and the pose of every tracked body (for simulated mocap). Adding a
system is one new class with this interface plus its parameters; ``make_backend`` maps
a name to it. The manipulator backends (thesis 2.6) also take ``set_joint_torque`` (world
N m, held) and ``set_load_mass`` (a grasp or a release). The two_quad_load backends hold two vehicles: they have the multi-vehicle
interface of tps_sim_bridge.plant.world (``step_vehicles``, ``vehicle_state(i)``), which
stepping several vehicles together (``world.World``) uses for every kind.

``QuadrotorModel`` is the thesis quadrotor (2.3.6) (``QuadrotorPlant``, RKMK4) with a
flat ground at z = ground_z: the vehicle rests on it (level, at rest) while the thrust
cannot lift it, and leaves it when it can -- enough for take-off and landing in SIL; the
MuJoCo backend has real contacts.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tps_control.geometry import heading, rot_z

from tps_sim_bridge.plant.quadrotor import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState


@dataclass
class RigidBodyState:
    """p, v: world ENU (m, m/s); R: body-to-world; omega: body FLU (rad/s)."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    omega: np.ndarray


class VehicleWithPointMass:
    """What the rigid-body vehicle models with one point mass hung on them share -- the slung
    load on its cable (``quadrotor_load``) and the manipulator's end mass on its bar
    (``quadrotor_manipulator``): the vehicle's state from the constructor's arguments, the
    views of both bodies, and a linear impulse on either. Subclasses set ``m`` (the point
    mass, kg), ``p``, ``v`` (its position and velocity), ``vehicle_name``, ``load_name`` and
    keep ``_on_ground``."""

    def _init_vehicle(self, params, state, ground_z: float, kind: str) -> None:
        from tps_control.errors import finite_scalar, finite_vector
        from tps_control.geometry import is_rotation
        from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
        self.params = params if params is not None else QuadrotorPlantParams()
        if self.params.inner_loop != "torque":
            raise ValueError(f"{kind} takes thrust and torque: inner_loop must be 'torque'")
        self.ground_z = finite_scalar("ground_z", ground_z)
        s = state.copy() if state is not None else QuadrotorState(p=np.array((0.0, 0.0, self.ground_z)))
        if not is_rotation(s.R):
            raise ValueError("initial R is not a rotation matrix")
        self.P, self.V, self.R, self.omega = (finite_vector("state.p", s.p), finite_vector("state.v", s.v),
                                              s.R.copy(), finite_vector("state.omega", s.omega))
        self._on_ground = False

    @property
    def on_ground(self) -> bool:
        return self._on_ground

    def _inputs(self, dt: float, thrust: float, torque) -> tuple:
        """(dt, thrust, torque) of a step, checked and clipped to the vehicle's limits."""
        from tps_control.errors import finite_scalar, finite_vector, positive
        prm = self.params
        return (positive("dt", dt), min(max(finite_scalar("thrust", thrust), 0.0), prm.thrust_max),
                np.clip(finite_vector("torque", torque), -prm.torque_max, prm.torque_max))

    def vehicle(self) -> RigidBodyState:
        return RigidBodyState(self.P.copy(), self.V.copy(), self.R.copy(), self.omega.copy())

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {self.vehicle_name: (self.P.copy(), self.R.copy()), self.load_name: (self.p.copy(), np.eye(3))}

    def body_velocities(self) -> dict[str, np.ndarray]:
        """World velocities (m/s) of the bodies, for drag models."""
        return {self.vehicle_name: self.V.copy(), self.load_name: self.v.copy()}

    def _project(self) -> None:
        """Back onto the tether's length, mass-weighted (cable.project: momentum kept)."""
        from tps_sim_bridge.plant import cable
        self.p, self.v, self.P, self.V = cable.project(self._inv_M(), 1.0 / self.m, self.L,
                                                       self.p, self.v, self.P, self.V)

    def _vehicle_touchdown(self) -> bool:
        """Touch-down (inelastic: the vehicle settles level on ground_z); True if it did."""
        from tps_control.geometry import heading, rot_z
        if self.P[2] > self.ground_z:
            return False
        self._on_ground = True
        self.P[2] = self.ground_z
        self.V = np.zeros(3)
        self.omega = np.zeros(3)
        self.R = rot_z(heading(self.R))
        return True

    def _impulse(self, body: str, impulse) -> None:
        """A linear impulse (N s, world) on ``body``; what the tether passes on is the subclass's."""
        from tps_control.errors import finite_vector
        J = finite_vector("impulse", impulse)
        if body == self.vehicle_name:
            self.V = self.V + J / self.params.mass
            self._on_ground = False
        elif body == self.load_name:
            self.v = self.v + J / self.m
        else:
            raise ValueError(f"unknown body {body!r}; this backend has {self.vehicle_name!r} and {self.load_name!r}")


class PhysicsBackend(Protocol):
    t: float

    def step(self, dt: float, thrust: float, torque: np.ndarray) -> None: ...

    def vehicle(self) -> RigidBodyState: ...

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]: ...

    def apply_impulse(self, body: str, impulse: np.ndarray) -> None: ...

    @property
    def on_ground(self) -> bool: ...


class QuadrotorModel:
    """The thesis quadrotor with a ground plane; bodies: {vehicle_name: pose}."""

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 vehicle_name: str = "uav1", ground_z: float = 0.0):
        params = params if params is not None else QuadrotorPlantParams()
        if params.inner_loop != "torque":
            raise ValueError("QuadrotorModel takes thrust and torque: inner_loop must be 'torque'")
        state = state if state is not None else QuadrotorState(p=np.array((0.0, 0.0, ground_z)))
        self.plant = QuadrotorPlant(params, state)
        self.vehicle_name = vehicle_name
        self.ground_z = float(ground_z)
        self._on_ground = False
        self._ground_contact(0.0)

    @property
    def t(self) -> float:
        return self.plant.t

    @t.setter
    def t(self, value: float) -> None:
        self.plant.t = float(value)

    @property
    def on_ground(self) -> bool:
        return self._on_ground

    def step(self, dt: float, thrust: float, torque) -> None:
        prm = self.plant.params
        lift = min(max(float(thrust), 0.0), prm.thrust_max) * self.plant.state.R[2, 2]
        if self._on_ground and lift <= prm.mass * prm.gravity:
            self.plant.t += dt  # resting: the ground carries the rest of the weight
            return
        self.plant.step(dt, thrust, torque)
        self._ground_contact(thrust)

    def _ground_contact(self, thrust: float) -> None:
        s = self.plant.state
        self._on_ground = s.p[2] <= self.ground_z
        if self._on_ground:  # touch-down: inelastic, the vehicle settles level
            s.p[2] = self.ground_z
            s.v = np.zeros(3)
            s.omega = np.zeros(3)
            s.R = rot_z(heading(s.R))

    def vehicle(self) -> RigidBodyState:
        s = self.plant.state
        return RigidBodyState(s.p.copy(), s.v.copy(), s.R.copy(), s.omega.copy())

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        s = self.plant.state
        return {self.vehicle_name: (s.p.copy(), s.R.copy())}

    def apply_impulse(self, body: str, impulse) -> None:
        if body != self.vehicle_name:
            raise ValueError(f"unknown body {body!r}; this backend has {self.vehicle_name!r}")
        self.plant.state.v = self.plant.state.v + np.asarray(impulse, dtype=float) / self.plant.params.mass
        self._on_ground = False


def _lazy(module: str, name: str):
    """Factory importing ``module`` on first use (MuJoCo loads only when asked for; and the
    backends that import RigidBodyState from here do not import-cycle)."""
    def make(**kwargs):
        return getattr(importlib.import_module(module, __package__), name)(**kwargs)
    make.__name__ = name
    return make


BACKENDS = {
    ("model", "quadrotor"): QuadrotorModel,
    ("model", "slung_load"): _lazy(".quadrotor_load", "QuadrotorLoadModel"),
    ("mujoco", "quadrotor"): _lazy(".mujoco_backend", "MujocoQuadrotor"),
    ("mujoco", "slung_load"): _lazy(".mujoco_backend", "MujocoSlungLoad"),
    ("model", "attitude_stand"): _lazy(".attitude_stand", "AttitudeStandModel"),
    ("mujoco", "attitude_stand"): _lazy(".mujoco_backend", "MujocoAttitudeStand"),
    ("model", "two_quad_load"): _lazy(".two_quad_load", "TwoQuadLoadModel"),
    ("mujoco", "two_quad_load"): _lazy(".mujoco_backend", "MujocoTwoQuadLoad"),
    ("model", "manipulator"): _lazy(".quadrotor_manipulator", "QuadrotorManipulatorModel"),
    ("mujoco", "manipulator"): _lazy(".mujoco_backend", "MujocoManipulator"),
}


def make_backend(engine: str, system: str, **kwargs) -> PhysicsBackend:
    """Backend for (engine, system), e.g. ("model", "quadrotor"); a clear error otherwise."""
    try:
        cls = BACKENDS[(engine, system)]
    except KeyError:
        known = ", ".join(f"{e}/{s}" for e, s in sorted(BACKENDS))
        raise ValueError(f"no physics backend {engine}/{system}; known: {known}") from None
    return cls(**kwargs)
