"""A world of several vehicles stepped together: the SIL plant's physics, N >= 1.

``build_world(engine, entries)`` makes one from a list of :class:`Entry` (a kind and the
vehicles it holds). Kinds (``KINDS``): ``quadrotor``, ``slung_load`` (the vehicle with its own
load), ``attitude_stand`` (on a ball joint at its centre of mass), ``two_quad_load`` (two
vehicles on one load) and ``manipulator`` (a rigid bar on a ball joint at the vehicle's
centre of mass with an end mass, thesis 2.6: the plant's joint-torque input and a grasp /
release of the end mass, ``VehicleSlot.set_joint_torque`` / ``set_load_mass``). Engines:

* ``model``: one member backend per entry (``QuadrotorModel``, ``QuadrotorLoadModel``,
  ``AttitudeStandModel``, ``TwoQuadLoadModel``, ``QuadrotorManipulatorModel``); members do
  not interact (the thesis models have no vehicle-vehicle contact), so stepping them in turn
  is stepping the world;
* ``mujoco``: all entries in one ``MujocoWorld`` (one MjModel: vehicles can touch).

Each vehicle has a :class:`VehicleSlot`, a view with the single-vehicle PhysicsBackend
interface (``t``, ``step``, ``vehicle``, ``on_ground``, ``body_poses``, ``apply_impulse``),
so the per-vehicle realism chain (``realism.VehicleRealism``) wraps a slot unchanged.
``slot.step(dt, thrust, torque)`` only stages the vehicle's inputs (and whatever impulses
its realism applies go in at once); :meth:`World.advance` then steps every member with the
staged inputs. A world with one entry is the single-vehicle plant of earlier: the same
member backend, stepped with the same inputs (test/sim/test_plant_world.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tps_sim_bridge.plant.backends import RigidBodyState
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState

KINDS = ("quadrotor", "slung_load", "attitude_stand", "two_quad_load", "manipulator")
VEHICLES_PER_KIND = {"quadrotor": 1, "slung_load": 1, "attitude_stand": 1, "two_quad_load": 2, "manipulator": 1}


@dataclass
class Entry:
    """One kind in the world. names/states: one per vehicle of the kind (two for
    two_quad_load); load: the kind's load keywords (slung_load: load_mass, cable_length,
    load_position, ...; two_quad_load: load_mass, cable_lengths, load_position, ...;
    manipulator: load_mass, length, direction or load_position, joint_torque_max), load_name:
    the load's (the manipulator's end mass's) body name (default "load" for a lone entry,
    else "<first vehicle>_load")."""

    kind: str
    names: tuple
    params: QuadrotorPlantParams = field(default_factory=QuadrotorPlantParams)
    states: tuple = ()
    load: dict = field(default_factory=dict)
    load_name: str | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown vehicle kind {self.kind!r}; known: {', '.join(KINDS)}")
        self.names = tuple(self.names)
        n = VEHICLES_PER_KIND[self.kind]
        if len(self.names) != n:
            raise ValueError(f"a {self.kind} has {n} vehicle(s), got names {self.names}")
        if not self.states:
            self.states = tuple(QuadrotorState() for _ in self.names)
        if len(self.states) != n:
            raise ValueError(f"a {self.kind} has {n} vehicle(s), got {len(self.states)} states")


class _Single:
    """A single-vehicle backend as a member (the multi-vehicle interface, one vehicle)."""

    def __init__(self, backend):
        self.backend = backend
        self.vehicle_names = (backend.vehicle_name,)

    @property
    def t(self):
        return self.backend.t

    @t.setter
    def t(self, value):
        self.backend.t = value

    def step_vehicles(self, dt, thrusts, torques):
        self.backend.step(dt, thrusts[0], torques[0])

    def vehicle_state(self, i):
        return self.backend.vehicle()

    def vehicle_on_ground(self, i):
        return bool(self.backend.on_ground)

    def body_poses(self):
        return self.backend.body_poses()

    def body_velocities(self):
        vel = getattr(self.backend, "body_velocities", None)
        return vel() if vel is not None else {self.backend.vehicle_name: self.backend.vehicle().v}

    def apply_impulse(self, body, impulse):
        self.backend.apply_impulse(body, impulse)

    def manipulator_of(self, i):
        return self.backend.load_name if hasattr(self.backend, "set_joint_torque") else None

    def set_joint_torque(self, i, torque):
        self.backend.set_joint_torque(torque)

    def set_load_mass(self, i, mass):
        self.backend.set_load_mass(mass)


class VehicleSlot:
    """One vehicle of a world, with the single-vehicle PhysicsBackend interface."""

    def __init__(self, world: "World", index: int, member, local: int):
        self.world, self.index, self.member, self.local = world, index, member, local
        self.vehicle_name = member.vehicle_names[local]

    @property
    def t(self) -> float:
        return self.world.t

    @t.setter
    def t(self, value: float) -> None:
        self.world.t = value

    def step(self, dt: float, thrust: float, torque) -> None:
        """Stage this vehicle's inputs for the next :meth:`World.advance` (over dt)."""
        self.world.stage(self.index, dt, thrust, torque)

    def vehicle(self) -> RigidBodyState:
        return self.member.vehicle_state(self.local)

    @property
    def on_ground(self) -> bool:
        return self.member.vehicle_on_ground(self.local)

    def body_poses(self):
        return self.world.body_poses()

    def body_velocities(self):
        return self.world.body_velocities()

    def apply_impulse(self, body: str, impulse) -> None:
        self.world.apply_impulse(body, impulse)

    # -- a manipulator's inputs (kind "manipulator") --------------------------------------
    @property
    def manipulator(self) -> str | None:
        """The body name of this vehicle's manipulator end mass, or None (no joint input)."""
        of = getattr(self.member, "manipulator_of", None)
        return of(self.local) if of is not None else None

    def set_joint_torque(self, torque) -> None:
        """The joint torque on the manipulator (N m, world), held until changed."""
        self.member.set_joint_torque(self.local, torque)

    def set_load_mass(self, mass: float) -> None:
        """The manipulator's end mass (kg): a grasp (heavier) or a release (lighter)."""
        self.member.set_load_mass(self.local, mass)


class World:
    """Members (backends) stepped together; one :class:`VehicleSlot` per vehicle."""

    def __init__(self, members):
        self.members = [m if hasattr(m, "step_vehicles") else _Single(m) for m in members]
        self.slots: list[VehicleSlot] = []
        self._body_member: dict = {}
        for m in self.members:
            for j in range(len(m.vehicle_names)):
                self.slots.append(VehicleSlot(self, len(self.slots), m, j))
            for body in m.body_poses():
                if body in self._body_member:
                    raise ValueError(f"body name {body!r} appears twice in the world")
                self._body_member[body] = m
        self.vehicle_names = tuple(s.vehicle_name for s in self.slots)
        self._inputs = [(0.0, np.zeros(3)) for _ in self.slots]
        self._dt = None

    @property
    def t(self) -> float:
        return self.members[0].t

    @t.setter
    def t(self, value: float) -> None:
        for m in self.members:
            m.t = value

    def stage(self, index: int, dt: float, thrust: float, torque) -> None:
        if self._dt is not None and dt != self._dt:
            raise ValueError(f"vehicle {self.vehicle_names[index]} staged dt {dt} in a step of {self._dt}")
        self._dt = dt
        self._inputs[index] = (thrust, torque)

    def advance(self, dt: float | None = None) -> None:
        """Step every member over dt (default: the staged dt) with the staged inputs."""
        dt = self._dt if dt is None else dt
        if dt is None:
            raise ValueError("advance: no dt given and no inputs staged")
        k = 0
        for m in self.members:
            n = len(m.vehicle_names)
            ins = self._inputs[k:k + n]
            m.step_vehicles(dt, [u[0] for u in ins], [u[1] for u in ins])
            k += n
        self._dt = None

    def step(self, dt: float, thrusts, torques) -> None:
        """Stage and advance at once (no realism chain)."""
        for i, (T, tau) in enumerate(zip(thrusts, torques)):
            self.stage(i, dt, T, tau)
        self.advance(dt)

    def vehicle(self, i: int) -> RigidBodyState:
        return self.slots[i].vehicle()

    def bodies_of(self, i: int) -> list[str]:
        """Vehicle i's bodies: itself and its member's loads (a shared load is in both)."""
        m = self.slots[i].member
        return [b for b in m.body_poses() if b == self.vehicle_names[i] or b not in m.vehicle_names]

    def body_poses(self) -> dict:
        poses = {}
        for m in self.members:
            poses.update(m.body_poses())
        return poses

    def body_velocities(self) -> dict:
        vel = {}
        for m in self.members:
            vel.update(m.body_velocities())
        return vel

    def apply_impulse(self, body: str, impulse) -> None:
        m = self._body_member.get(body)
        if m is None:
            raise ValueError(f"unknown body {body!r}; the world has {sorted(self._body_member)}")
        m.apply_impulse(body, impulse)


def _load_name(entry: Entry, lone: bool) -> str:
    return entry.load_name or ("load" if lone else f"{entry.names[0]}_load")


def build_world(engine: str, entries, ground_z: float = 0.0, **engine_kw) -> World:
    """The world of these entries on ``engine`` ("model" or "mujoco")."""
    entries = list(entries)
    lone = len(entries) == 1
    if engine == "model":
        return World([_model_member(e, lone, ground_z) for e in entries])
    if engine == "mujoco":
        return World([_mujoco_world(entries, lone, ground_z, **engine_kw)])
    raise ValueError(f"unknown physics engine {engine!r}; known: model, mujoco")


def _model_member(e: Entry, lone: bool, ground_z: float):
    from tps_sim_bridge.plant.attitude_stand import AttitudeStandModel
    from tps_sim_bridge.plant.backends import QuadrotorModel
    from tps_sim_bridge.plant.quadrotor_load import QuadrotorLoadModel
    from tps_sim_bridge.plant.quadrotor_manipulator import QuadrotorManipulatorModel
    from tps_sim_bridge.plant.two_quad_load import TwoQuadLoadModel
    if e.kind == "quadrotor":
        return QuadrotorModel(e.params, e.states[0], vehicle_name=e.names[0], ground_z=ground_z)
    if e.kind == "attitude_stand":
        return AttitudeStandModel(e.params, e.states[0], vehicle_name=e.names[0], ground_z=ground_z)
    if e.kind == "slung_load":
        return QuadrotorLoadModel(e.params, e.states[0], vehicle_name=e.names[0], ground_z=ground_z,
                                  load_name=_load_name(e, lone), **e.load)
    if e.kind == "manipulator":
        return QuadrotorManipulatorModel(e.params, e.states[0], vehicle_name=e.names[0], ground_z=ground_z,
                                         load_name=_load_name(e, lone), **e.load)
    return TwoQuadLoadModel((e.params, e.params), e.states, vehicle_names=e.names,
                            load_name=_load_name(e, lone), ground_z=ground_z, **e.load)


def _mujoco_world(entries, lone: bool, ground_z: float, **kw):
    from tps_sim_bridge.plant.mujoco_backend import LOAD_RADIUS, MujocoWorld, manipulator_spec, slung_load_spec
    from tps_sim_bridge.plant.mujoco_models import manipulator_gear_height
    from tps_sim_bridge.plant.two_quad_load import default_two_load_position
    vehicles, loads, manipulators = [], [], []
    # one floor for the world: under a manipulator the gear is taller than its bar (all feet reach it)
    kw["gear_height"] = max([kw.get("gear_height", 0.1)] + [manipulator_gear_height(e.load.get("length", 0.35))
                                                             for e in entries if e.kind == "manipulator"])
    plane_z = ground_z - kw["gear_height"]
    for e in entries:
        joint = "ball" if e.kind == "attitude_stand" else "free"
        vehicles += [(n, e.params, s, joint) for n, s in zip(e.names, e.states)]
        if e.kind == "slung_load":
            loads.append(slung_load_spec(_load_name(e, lone), e.names[0], e.states[0], ground_z, plane_z, **e.load))
        elif e.kind == "two_quad_load":
            ld = dict(load_mass=0.3, cable_lengths=(1.0, 1.0), load_position=None, load_velocity=(0.0, 0.0, 0.0)) | e.load
            p = ld["load_position"]
            if p is None:
                p = default_two_load_position(e.states[0].p, e.states[1].p, *ld["cable_lengths"], ground_z)
            p = np.array(p, float)
            if p[2] == ground_z:      # on the model's ground: resting on MuJoCo's plane
                p[2] = plane_z + LOAD_RADIUS
            loads.append((_load_name(e, lone), ld["load_mass"], p, ld["load_velocity"],
                          list(zip(e.names, ld["cable_lengths"]))))
        elif e.kind == "manipulator":
            manipulators.append(manipulator_spec(_load_name(e, lone), e.names[0], e.states[0], **e.load))
    return MujocoWorld(vehicles, loads, ground_z=ground_z, manipulators=manipulators, **kw)
