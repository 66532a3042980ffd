"""MuJoCo backends ("mujoco", "quadrotor") and ("mujoco", "slung_load"): an independent
physics peer of the model backends, with real contacts (take-off and landing) and a cable
that goes slack (a length-limited spatial tendon, ``mujoco_models``).

Same PhysicsBackend interface and constructor keywords as ``QuadrotorModel`` /
``QuadrotorLoadModel``. MuJoCo advances with its RK4 integrator (the model backends are
RKMK4 too) in steps of at most ``timestep`` (default 1 ms): ``step(dt, ...)`` takes
ceil(dt / timestep) equal substeps (so 1 kHz is 1 ms steps, and the 1200 Hz of ArduPilot's
SITL lock-step is 1/1200 s steps).

State mapping: qpos of a free joint is (position world, quaternion w x y z body-to-world),
qvel is (linear velocity world, angular velocity in the body frame) -- so
RigidBodyState(p, v, R, omega) reads straight off it; omega is body FLU like the models'.

Inertia: MuJoCo accepts only physical inertias (each principal moment at most the sum of
the other two). The RotorS "iris" figures the project uses (IRIS_INERTIA) violate that
(Jxx + Jyy < Jzz), so a diagonal J with Jzz > Jxx + Jyy is split: the body gets
Jzz' = Jxx + Jyy and the rest, dJ = Jzz - Jzz', goes on the free joint's body-z dof as
armature (mass-matrix only); the gyroscopic term armature leaves out, -omega x (dJ e3
e3^T omega), is added to the passive forces in MuJoCo's passive-force callback, so it is
evaluated at every RK4 stage. A non-diagonal non-physical J is refused. The callback is
process-wide (mjcb_passive): it is installed only during ``step`` and refuses to replace a
callback someone else installed. Not thread-safe: step MuJoCo backends from one thread.
"""
from __future__ import annotations

import math
import weakref

import mujoco
import numpy as np

from tps_control.errors import finite_scalar, finite_vector, positive
from tps_control.geometry import is_rotation, rot_to_quat

from tps_sim_bridge.plant.backends import RigidBodyState
from tps_sim_bridge.plant.mujoco_models import LOAD_RADIUS, model_xml
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.quadrotor_load import default_load_position

_E3 = np.array((0.0, 0.0, 1.0))
LOAD = "load"


def split_inertia(J: np.ndarray) -> tuple[np.ndarray, float]:
    """(physical body inertia, armature on the body-z dof) with body + armature = J."""
    J = np.asarray(J, dtype=float)
    d = np.diag(J)
    if all(d[i] <= d[(i + 1) % 3] + d[(i + 2) % 3] for i in range(3)):
        return J.copy(), 0.0
    if np.any(J != np.diag(d)) or d[2] <= d[0] + d[1] or d[0] > d[1] + d[2] or d[1] > d[0] + d[2]:
        raise ValueError(f"inertia {J.tolist()} is not physical and cannot be split onto the z dof")
    return np.diag((d[0], d[1], d[0] + d[1])), float(d[2] - d[0] - d[1])


_GYRO_TERMS: dict[int, tuple[int, float]] = {}  # MjData address -> (free-joint dof address, armature)


def _passive_callback(model, data) -> None:
    term = _GYRO_TERMS.get(data._address)
    if term is not None:
        b, a = term
        w = data.qvel[b + 3:b + 6]
        c = a * w[2]
        data.qfrc_passive[b + 3] -= w[1] * c
        data.qfrc_passive[b + 4] += w[0] * c


def _register_gyro_term(data, dof_adr: int, armature: float) -> None:
    key = data._address
    _GYRO_TERMS[key] = (int(dof_adr), float(armature))
    weakref.finalize(data, _GYRO_TERMS.pop, key, None)


class _GyroCallback:
    """Installs the passive callback for the duration of a step (MuJoCo's compiler calls
    mj_passive on data the bindings cannot wrap, so it must not be installed then)."""

    def __enter__(self):
        current = mujoco.get_mjcb_passive()
        if current is not None and current is not _passive_callback:
            raise RuntimeError("another mjcb_passive callback is installed; the armature "
                               "gyroscopic term needs that hook")
        mujoco.set_mjcb_passive(_passive_callback)

    def __exit__(self, *exc):
        mujoco.set_mjcb_passive(None)


def _wxyz(R: np.ndarray) -> np.ndarray:
    x, y, z, w = rot_to_quat(R)
    return np.array((w, x, y, z))


class MujocoQuadrotor:
    """A free-body quadrotor on a ground plane, in MuJoCo."""

    _has_load = False

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 vehicle_name: str = "uav1", ground_z: float = 0.0, timestep: float = 1e-3,
                 integrator: str = "RK4", gear_height: float = 0.1, **load_kw):
        self.params = params if params is not None else QuadrotorPlantParams()
        if self.params.inner_loop != "torque":
            raise ValueError(f"{type(self).__name__} takes thrust and torque: inner_loop must be 'torque'")
        self.ground_z = finite_scalar("ground_z", ground_z)
        self.timestep = positive("timestep", timestep)
        if integrator not in ("RK4", "implicitfast", "implicit", "Euler"):
            raise ValueError(f"integrator must be RK4, implicitfast, implicit or Euler, got {integrator!r}")
        s = state.copy() if state is not None else QuadrotorState(p=np.array((0.0, 0.0, self.ground_z)))
        if not is_rotation(s.R):
            raise ValueError("initial R is not a rotation matrix")
        self.vehicle_name = vehicle_name
        self._plane_z = self.ground_z - positive("gear_height", gear_height)
        load = self._load_spec(s, **load_kw)
        prm = self.params
        J_body, self._armature = split_inertia(prm.inertia)
        self.xml = model_xml(name=vehicle_name, mass=prm.mass, inertia=J_body, gravity=prm.gravity,
                             pos=s.p, quat_wxyz=_wxyz(s.R), ground_z=self.ground_z,
                             gear_height=positive("gear_height", gear_height), timestep=self.timestep,
                             integrator=integrator, load=load)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._bid = self.model.body(vehicle_name).id
        self._qadr = self.model.jnt_qposadr[self.model.joint(f"{vehicle_name}_free").id]
        self._vadr = self.model.jnt_dofadr[self.model.joint(f"{vehicle_name}_free").id]
        self.data.qvel[self._vadr:self._vadr + 3] = finite_vector("state.v", s.v)
        self.data.qvel[self._vadr + 3:self._vadr + 6] = finite_vector("state.omega", s.omega)
        if self._armature:
            self.model.dof_armature[self._vadr + 5] += self._armature
            _register_gyro_term(self.data, self._vadr, self._armature)
        self._init_load(load)
        self._ground = self.model.geom("ground").id
        self._vehicle_geoms = {g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == self._bid}
        mujoco.mj_forward(self.model, self.data)

    def _load_spec(self, s, **load_kw):
        if load_kw:
            raise TypeError(f"unexpected arguments {sorted(load_kw)} for the quadrotor backend")
        return None

    def _init_load(self, load) -> None:
        pass

    @property
    def t(self) -> float:
        return float(self.data.time)

    @t.setter
    def t(self, value: float) -> None:  # e.g. to start the sim clock elsewhere than 0
        self.data.time = finite_scalar("t", value)

    # -- PhysicsBackend -------------------------------------------------------------
    def step(self, dt: float, thrust: float, torque) -> None:
        prm = self.params
        n = max(1, math.ceil(positive("dt", dt) / self.timestep - 1e-9))
        h = dt / n
        if h != self.model.opt.timestep:
            self.model.opt.timestep = h
        T = min(max(finite_scalar("thrust", thrust), 0.0), prm.thrust_max)
        tau = np.clip(finite_vector("torque", torque), -prm.torque_max, prm.torque_max)
        self.data.ctrl[0] = T
        self.data.ctrl[1:4] = tau
        if self._armature:
            with _GyroCallback():
                self._substeps(n)
        else:
            self._substeps(n)

    def _substeps(self, n: int) -> None:
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)
            self._after_substep()

    def _after_substep(self) -> None:
        pass

    @property
    def on_ground(self) -> bool:
        d = self.data
        for i in range(d.ncon):
            g1, g2 = int(d.contact[i].geom1), int(d.contact[i].geom2)
            if self._ground in (g1, g2) and (g1 in self._vehicle_geoms or g2 in self._vehicle_geoms):
                return True
        return False

    def vehicle(self) -> RigidBodyState:
        q, v = self.data.qpos, self.data.qvel
        a, b = self._qadr, self._vadr
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, q[a + 3:a + 7])
        return RigidBodyState(q[a:a + 3].copy(), v[b:b + 3].copy(), R.reshape(3, 3), v[b + 3:b + 6].copy())

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        s = self.vehicle()
        return {self.vehicle_name: (s.p, s.R)}

    def body_velocities(self) -> dict[str, np.ndarray]:
        return {self.vehicle_name: self.vehicle().v}

    def apply_impulse(self, body: str, impulse) -> None:
        J = finite_vector("impulse", impulse)
        if body != self.vehicle_name:
            raise ValueError(f"unknown body {body!r}; this backend has {sorted(self.body_poses())}")
        self.data.qvel[self._vadr:self._vadr + 3] += J / self.params.mass
        mujoco.mj_forward(self.model, self.data)

    def energy(self) -> float:
        """Kinetic + potential energy (J) as MuJoCo computes it (mjENBL_ENERGY is off: done here)."""
        s = self.vehicle()
        prm = self.params
        return float(0.5 * prm.mass * s.v @ s.v + 0.5 * s.omega @ prm.inertia @ s.omega + prm.mass * prm.gravity * s.p[2])


class MujocoSlungLoad(MujocoQuadrotor):
    """The quadrotor with a point-like load on a tendon cable (slack below its length)."""

    _has_load = True

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 load_mass: float = 0.144, cable_length: float = 0.5, load_position=None,
                 load_velocity=(0.0, 0.0, 0.0), **kw):
        super().__init__(params, state, load_mass=load_mass, cable_length=cable_length,
                         load_position=load_position, load_velocity=load_velocity, **kw)

    def _load_spec(self, s, load_mass, cable_length, load_position, load_velocity):
        self.m = positive("load_mass", load_mass)
        self.L = positive("cable_length", cable_length)
        if load_position is None:
            load_position = default_load_position(s.p, self.L, self.ground_z)
        p = finite_vector("load_position", load_position).copy()
        if p[2] < self.ground_z:
            raise ValueError(f"load_position must be at or above ground_z = {self.ground_z}")
        if p[2] == self.ground_z:  # on the model backends' ground: resting on the plane
            p[2] = self._plane_z + LOAD_RADIUS
        if np.linalg.norm(s.p - p) > self.L * (1 + 1e-9):
            raise ValueError(f"load_position is {np.linalg.norm(s.p - p):.6g} m from the vehicle, "
                             f"beyond cable_length {self.L}")
        self._v0_load = finite_vector("load_velocity", load_velocity)
        return {"mass": self.m, "length": self.L, "pos": p}

    def _init_load(self, load) -> None:
        jid = self.model.joint("load_free").id
        self._lq, self._lv = self.model.jnt_qposadr[jid], self.model.jnt_dofadr[jid]
        self.data.qvel[self._lv:self._lv + 3] = self._v0_load
        self._tendon = self.model.tendon("cable").id
        self.max_tension = 0.0

    def _after_substep(self) -> None:  # constraint forces of the state at the step's start
        self.max_tension = max(self.max_tension, self._limit_force())

    def cable_tension(self, thrust: float = 0.0) -> float:
        """Tension (N) of the tendon's length-limit constraint in the current state (0 when
        slack). Runs mj_forward: after mj_step, MuJoCo's constraint forces belong to the
        state at the start of that step. (``thrust`` is for interface parity with the model:
        MuJoCo uses the actuator controls of the last step.)"""
        mujoco.mj_forward(self.model, self.data)
        return self._limit_force()

    def _limit_force(self) -> float:
        d = self.data
        total = 0.0
        for i in range(d.nefc):
            if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON and d.efc_id[i] == self._tendon:
                total += float(d.efc_force[i])
        return total

    @property
    def cable_length_now(self) -> float:
        return float(self.data.ten_length[self._tendon])

    def load_state(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = self.data.qpos, self.data.qvel
        return q[self._lq:self._lq + 3].copy(), v[self._lv:self._lv + 3].copy()

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        poses = super().body_poses()
        poses[LOAD] = (self.load_state()[0], np.eye(3))
        return poses

    def body_velocities(self) -> dict[str, np.ndarray]:
        vel = super().body_velocities()
        vel[LOAD] = self.load_state()[1]
        return vel

    def apply_impulse(self, body: str, impulse) -> None:
        if body == LOAD:
            self.data.qvel[self._lv:self._lv + 3] += finite_vector("impulse", impulse) / self.m
            mujoco.mj_forward(self.model, self.data)
        else:
            super().apply_impulse(body, impulse)

    def energy(self) -> float:
        p, v = self.load_state()
        return super().energy() + float(0.5 * self.m * v @ v + self.m * self.params.gravity * p[2])

    def momentum(self) -> np.ndarray:
        return self.params.mass * self.vehicle().v + self.m * self.load_state()[1]

