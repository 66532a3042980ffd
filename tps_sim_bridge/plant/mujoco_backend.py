"""MuJoCo backends: an independent physics peer of the model backends, with real contacts
(take-off and landing) and cables that go slack (length-limited spatial tendons,
``mujoco_models``).

One class, :class:`MujocoWorld`, holds any number of vehicles (free bodies, or on a ball
joint: attitude stands), loads on cables and manipulators (a child body of a vehicle on a
ball joint at its centre of mass, thesis 2.6), stepped together in one MjModel -- vehicles
of one world can touch each other. The kinds are configurations of it: ``MujocoQuadrotor``,
``MujocoSlungLoad``, ``MujocoAttitudeStand``, ``MujocoManipulator`` (the PhysicsBackend
interface, the constructor keywords of ``QuadrotorModel`` / ``QuadrotorLoadModel`` /
``AttitudeStandModel`` / ``QuadrotorManipulatorModel``) and ``MujocoTwoQuadLoad`` (the
multi-vehicle interface of ``TwoQuadLoadModel``). MuJoCo advances with its RK4 integrator (the model backends are
RKMK4 too) in steps of at most ``timestep`` (default 1 ms): ``step(dt, ...)`` takes
ceil(dt / timestep) equal substeps (so 1 kHz is 1 ms steps, and the 1200 Hz of ArduPilot's
SITL lock-step is 1/1200 s steps).

State mapping: qpos of a free joint is (position world, quaternion w x y z body-to-world),
qvel is (linear velocity world, angular velocity in the body frame) -- so
RigidBodyState(p, v, R, omega) reads straight off it; omega is body FLU like the models'.
A ball joint's qpos is the quaternion relative to the body's initial frame (the body is
created with identity orientation, so it is body-to-world) and qvel the body angular velocity.
A manipulator's ball joint: qvel is its angular velocity relative to the vehicle, in its own
frame; the end mass's position and velocity are read at its end site. Its joint torque
(world) is applied per substep as xfrc_applied, Pi(n) tau on the manipulator and -Pi(n) tau
on the vehicle (the part along the bar dropped, as in the model; with reaction "none" nothing
on the vehicle); an impulse on a vehicle
with a manipulator or on the end mass goes through the mechanism (dqvel = M^-1 J^T impulse),
so the bar passes its radial part on; a grasp / release changes the end body's mass
(``set_load_mass``: mj_setConst, the state kept) and, for a grasp, applies the impulse
-(m_new - m_old) v_end of the object at rest joining it.

Inertia: MuJoCo accepts only physical inertias (each principal moment at most the sum of
the other two). The RotorS "iris" figures the project uses (IRIS_INERTIA) violate that
(Jxx + Jyy < Jzz), so a diagonal J with Jzz > Jxx + Jyy is split: the body gets
Jzz' = Jxx + Jyy and the rest, dJ = Jzz - Jzz', goes on the free joint's body-z dof as
armature (mass-matrix only); the gyroscopic term armature leaves out, -omega x (dJ e3
e3^T omega), is added per vehicle to the passive forces in MuJoCo's passive-force callback, so it is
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
from tps_sim_bridge.plant.mujoco_models import LOAD_RADIUS, cable_name, manipulator_gear_height, world_xml
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.quadrotor_load import default_load_position
from tps_sim_bridge.plant.quadrotor_manipulator import (JOINT_TORQUE_MAX, REACTIONS, clip_norm, grasp_velocity,
                                                        initial_end_position, perpendicular)
from tps_sim_bridge.plant.two_quad_load import default_two_load_position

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


_GYRO_TERMS: dict[int, list[tuple[int, float]]] = {}  # MjData address -> [(angular dof address, armature)]


def _passive_callback(model, data) -> None:
    for b, a in _GYRO_TERMS.get(data._address, ()):
        w = data.qvel[b:b + 3]
        c = a * w[2]
        data.qfrc_passive[b] -= w[1] * c
        data.qfrc_passive[b + 1] += w[0] * c


def _register_gyro_terms(data, terms: list[tuple[int, float]]) -> None:
    key = data._address
    _GYRO_TERMS[key] = [(int(b), float(a)) for b, a in terms]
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


def _frame_with_z(n: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector n."""
    z = np.asarray(n, float) / np.linalg.norm(n)
    a = np.array((1.0, 0.0, 0.0)) if abs(z[0]) < 0.9 else np.array((0.0, 1.0, 0.0))
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


class MujocoWorld:
    """Vehicles and loads in one MjModel.

    vehicles: [(name, QuadrotorPlantParams, QuadrotorState, joint "free" | "ball")];
    loads: [(name, mass kg, position, velocity, [(vehicle name, cable length m), ...])];
    manipulators: [(name, vehicle name, end mass kg, length m, end position, end velocity,
    joint torque limit N m, reaction "vehicle" | "none")] -- the end at length m from its
    (free) vehicle (reaction: ``quadrotor_manipulator``); a world with one
    gets ``gear_height`` of at least ``manipulator_gear_height`` (the bar hangs free on the
    ground).
    """

    def __init__(self, vehicles, loads=(), ground_z: float = 0.0, timestep: float = 1e-3,
                 integrator: str = "RK4", gear_height: float = 0.1, manipulators=()):
        self.ground_z = finite_scalar("ground_z", ground_z)
        self.timestep = positive("timestep", timestep)
        if integrator not in ("RK4", "implicitfast", "implicit", "Euler"):
            raise ValueError(f"integrator must be RK4, implicitfast, implicit or Euler, got {integrator!r}")
        gear_height = max([positive("gear_height", gear_height)]
                          + [manipulator_gear_height(positive("length", mp[3])) for mp in manipulators])
        self.gear_height = gear_height
        self.plane_z = self.ground_z - gear_height
        self.vehicle_names = tuple(v[0] for v in vehicles)
        self.params = tuple(v[1] for v in vehicles)
        self.joints = tuple(v[3] for v in vehicles)
        self.load_names = tuple(ld[0] for ld in loads)
        self.manipulator_names = tuple(mp[0] for mp in manipulators)
        names = self.vehicle_names + self.load_names + self.manipulator_names
        if len(set(names)) != len(names):
            raise ValueError(f"body names must be unique, got {list(names)}")
        gravity = {prm.gravity for prm in self.params}
        if len(gravity) != 1:
            raise ValueError("all vehicles of one world must have the same gravity")
        specs, armatures = [], []
        for name, prm, s, joint in vehicles:
            if prm.inner_loop != "torque":
                raise ValueError(f"{name}: the MuJoCo world takes thrust and torque: inner_loop must be 'torque'")
            if joint not in ("free", "ball"):
                raise ValueError(f"{name}: joint must be 'free' or 'ball', got {joint!r}")
            if not is_rotation(s.R):
                raise ValueError(f"{name}: initial R is not a rotation matrix")
            J_body, arm = split_inertia(prm.inertia)
            armatures.append(arm)
            specs.append(dict(name=name, mass=prm.mass, inertia=J_body, pos=finite_vector("state.p", s.p),
                              quat_wxyz=_wxyz(s.R) if joint == "free" else np.array((1.0, 0.0, 0.0, 0.0)),
                              joint=joint))
        load_specs = [dict(name=n, mass=positive("load_mass", m), pos=finite_vector("load_position", p),
                           cables=[(veh, positive("cable_length", L)) for veh, L in cables])
                      for n, m, p, _, cables in loads]
        manip_specs = []
        by_name = {v[0]: v for v in vehicles}
        for name, veh, m, L, p, _, _, reaction in manipulators:
            if reaction not in REACTIONS:
                raise ValueError(f"manipulator {name!r}: reaction must be one of {REACTIONS}, got {reaction!r}")
            if veh not in by_name or by_name[veh][3] != "free":
                raise ValueError(f"manipulator {name!r}: its vehicle {veh!r} must be a free vehicle of this world")
            P0, R0 = finite_vector("state.p", by_name[veh][2].p), by_name[veh][2].R
            d = P0 - finite_vector("load_position", p)
            if abs(float(np.linalg.norm(d)) - L) > 1e-6 * L:
                raise ValueError(f"manipulator {name!r}: load_position is {np.linalg.norm(d):.6g} m from "
                                 f"{veh}, the manipulator is {L} m")
            manip_specs.append(dict(name=name, vehicle=veh, mass=positive("load_mass", m), length=L,
                                    quat_wxyz=_wxyz(R0.T @ _frame_with_z(d))))
        self.xml = world_xml(vehicles=specs, loads=load_specs, gravity=gravity.pop(), ground_z=self.ground_z,
                             gear_height=gear_height, timestep=self.timestep, integrator=integrator,
                             manipulators=manip_specs)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._q, self._v, terms = [], [], []
        for (name, prm, s, joint), arm in zip(vehicles, armatures):
            jid = self.model.joint(f"{name}_{joint}").id
            qa, va = self.model.jnt_qposadr[jid], self.model.jnt_dofadr[jid]
            self._q.append(qa)
            self._v.append(va)
            w = va + 3 if joint == "free" else va            # the angular dofs
            if joint == "free":
                self.data.qvel[va:va + 3] = finite_vector("state.v", s.v)
            else:
                if np.any(np.asarray(s.v) != 0.0):
                    raise ValueError(f"{name}: a vehicle on a stand does not translate: initial velocity must be zero")
                self.data.qpos[qa:qa + 4] = _wxyz(s.R)
            self.data.qvel[w:w + 3] = finite_vector("state.omega", s.omega)
            if arm:
                self.model.dof_armature[w + 2] += arm
                terms.append((w, arm))
        if terms:
            _register_gyro_terms(self.data, terms)
        self._has_gyro = bool(terms)
        self.masses = {n: prm.mass for n, prm in zip(self.vehicle_names, self.params)}
        self._load_adr, self._cables = {}, {}
        for name, m, p, v, cables in loads:
            jid = self.model.joint(f"{name}_free").id
            self._load_adr[name] = (self.model.jnt_qposadr[jid], self.model.jnt_dofadr[jid])
            self.data.qvel[self._load_adr[name][1]:self._load_adr[name][1] + 3] = finite_vector("load_velocity", v)
            self.masses[name] = m
            for veh, L in cables:
                if veh not in self.vehicle_names:
                    raise ValueError(f"load {name!r}: cable to unknown vehicle {veh!r}")
                d = float(np.linalg.norm(np.asarray(p, float) - dict(zip(self.vehicle_names, (sp["pos"] for sp in specs)))[veh]))
                if d > L * (1 + 1e-9):
                    raise ValueError(f"load_position is {d:.6g} m from {veh}, beyond its cable ({L} m)")
                self._cables[(name, veh)] = self.model.tendon(cable_name(name, veh)).id
        # manipulators: name -> (vehicle index, end body, end site, ball dof address, length)
        self._manip, self.joint_torques, self.joint_torque_max, self._reacts = {}, {}, {}, {}
        for name, veh, m, L, p, v, tmax, reaction in manipulators:
            jid = self.model.joint(f"{name}_ball").id
            self._manip[name] = (self.vehicle_names.index(veh), self.model.body(name).id,
                                 self.model.site(f"{name}_end").id, int(self.model.jnt_dofadr[jid]), float(L))
            self._reacts[name] = reaction == "vehicle"
            self.masses[name] = m
            self.joint_torques[name] = np.zeros(3)
            self.joint_torque_max[name] = positive("joint_torque_max", tmax)
        self._manip_of = {i: n for n, (i, *_rest) in self._manip.items()}
        self._ground = self.model.geom("ground").id
        self._vehicle_geoms = [{g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == self.model.body(n).id}
                               for n in self.vehicle_names]
        self.max_tension = {k: 0.0 for k in self._cables}
        mujoco.mj_forward(self.model, self.data)
        for name, veh, m, L, p, v, *_ in manipulators:
            self._set_end_velocity(name, finite_vector("load_velocity", v))

    @property
    def t(self) -> float:
        return float(self.data.time)

    @t.setter
    def t(self, value: float) -> None:  # e.g. to start the sim clock elsewhere than 0
        self.data.time = finite_scalar("t", value)

    # -- the multi-vehicle backend interface ------------------------------------------
    def step_vehicles(self, dt: float, thrusts, torques) -> None:
        n = max(1, math.ceil(positive("dt", dt) / self.timestep - 1e-9))
        h = dt / n
        if h != self.model.opt.timestep:
            self.model.opt.timestep = h
        for i, prm in enumerate(self.params):
            self.data.ctrl[4 * i] = min(max(finite_scalar(f"thrust[{i}]" if i else "thrust", thrusts[i]), 0.0),
                                        prm.thrust_max)
            self.data.ctrl[4 * i + 1:4 * i + 4] = np.clip(finite_vector("torque", torques[i]),
                                                          -prm.torque_max, prm.torque_max)
        if self._has_gyro:
            with _GyroCallback():
                self._substeps(n)
        else:
            self._substeps(n)

    def _substeps(self, n: int) -> None:
        for _ in range(n):
            if self._manip:
                self._apply_joint_torques()
            mujoco.mj_step(self.model, self.data)
            if self._cables:   # constraint forces of the state at the substep's start
                for k in self._cables:
                    self.max_tension[k] = max(self.max_tension[k], self._limit_force(k))

    def vehicle_state(self, i: int) -> RigidBodyState:
        q, v = self.data.qpos, self.data.qvel
        a, b = self._q[i], self._v[i]
        R = np.empty(9)
        if self.joints[i] == "free":
            mujoco.mju_quat2Mat(R, q[a + 3:a + 7])
            return RigidBodyState(q[a:a + 3].copy(), v[b:b + 3].copy(), R.reshape(3, 3), v[b + 3:b + 6].copy())
        mujoco.mju_quat2Mat(R, q[a:a + 4])
        return RigidBodyState(self.data.xpos[self.model.body(self.vehicle_names[i]).id].copy(), np.zeros(3),
                              R.reshape(3, 3), v[b:b + 3].copy())

    def vehicle_on_ground(self, i: int) -> bool:
        d, geoms = self.data, self._vehicle_geoms[i]
        for k in range(d.ncon):
            g1, g2 = int(d.contact[k].geom1), int(d.contact[k].geom2)
            if self._ground in (g1, g2) and (g1 in geoms or g2 in geoms):
                return True
        return False

    def load_state(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        if name in self._manip:
            return self.end_state(name)
        qa, va = self._load_adr[name]
        return self.data.qpos[qa:qa + 3].copy(), self.data.qvel[va:va + 3].copy()

    # -- manipulators ------------------------------------------------------------------
    def end_state(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) of a manipulator's end mass, world."""
        site = self._manip[name][2]
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, site, res, 0)
        return self.data.site_xpos[site].copy(), res[3:].copy()

    def manipulator_of(self, i: int) -> str | None:
        """The name of vehicle i's manipulator, or None."""
        return self._manip_of.get(i)

    def set_joint_torque(self, i: int, torque) -> None:
        """Vehicle i's joint torque on its manipulator (N m, world), held until changed; its
        norm clipped to the joint's limit."""
        name = self._manip_of[i]
        self.joint_torques[name] = clip_norm(torque, self.joint_torque_max[name])

    def set_load_mass(self, i: int, mass: float) -> None:
        """A grasp (heavier: an object at rest joins the end mass) or a release, on vehicle i's
        manipulator."""
        name = self._manip_of[i]
        bid = self._manip[name][1]
        m_old, m = self.masses[name], positive("load_mass", mass)
        _, v = self.end_state(name)
        d, mdl = self.data, self.model
        state = (d.qpos.copy(), d.qvel.copy(), d.time, d.ctrl.copy(), d.xfrc_applied.copy())
        mdl.body_mass[bid] = m
        mdl.body_inertia[bid] = 0.4 * m * LOAD_RADIUS**2
        mujoco.mj_setConst(mdl, d)           # derived masses (it moves qpos to qpos0: restored)
        d.qpos[:], d.qvel[:], d.time, d.ctrl[:], d.xfrc_applied[:] = state
        self.masses[name] = m
        mujoco.mj_forward(mdl, d)
        if m > m_old:
            self._impulse_at_site(self._manip[name][2], m * (grasp_velocity(v, m_old, m) - v))

    def _apply_joint_torques(self) -> None:
        d = self.data
        for name, (i, bid, site, _, _) in self._manip.items():
            veh = self.model.body(self.vehicle_names[i]).id
            dn = d.xpos[veh] - d.site_xpos[site]
            n = dn / math.sqrt(float(dn @ dn))
            tp = np.array(perpendicular(self.joint_torques[name], n))
            d.xfrc_applied[bid, 3:] = tp
            d.xfrc_applied[veh, 3:] = -tp if self._reacts[name] else 0.0

    def _set_end_velocity(self, name: str, v_end: np.ndarray) -> None:
        """The ball joint's rate for this end velocity (its part across the bar; the radial
        part of v_end - V is dropped)."""
        i, bid, site, dof, L = self._manip[name]
        s = self.vehicle_state(i)
        p, v_now = self.end_state(name)
        d = p - s.p
        u = v_end - v_now                              # change wanted, across the bar
        dw = np.cross(d, u) / float(d @ d)             # world, relative to the vehicle
        Rc = self.data.xmat[bid].reshape(3, 3)
        self.data.qvel[dof:dof + 3] += Rc.T @ dw
        mujoco.mj_forward(self.model, self.data)

    def _impulse_at_site(self, site: int, impulse: np.ndarray) -> None:
        """A linear impulse at a site, through the mechanism: dqvel = M^-1 J^T impulse."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, None, site)
        dq = np.zeros((1, self.model.nv))
        mujoco.mj_solveM(self.model, self.data, dq, (jacp.T @ impulse).reshape(1, -1))
        self.data.qvel[:] += dq[0]
        mujoco.mj_forward(self.model, self.data)

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        poses = {}
        for i, n in enumerate(self.vehicle_names):
            s = self.vehicle_state(i)
            poses[n] = (s.p, s.R)
        for n in self.load_names + self.manipulator_names:
            poses[n] = (self.load_state(n)[0], np.eye(3))
        return poses

    def body_velocities(self) -> dict[str, np.ndarray]:
        vel = {n: self.vehicle_state(i).v for i, n in enumerate(self.vehicle_names)}
        vel.update({n: self.load_state(n)[1] for n in self.load_names + self.manipulator_names})
        return vel

    def apply_impulse(self, body: str, impulse) -> None:
        """A linear impulse (N s) on a body; a vehicle on a stand passes it to the stand."""
        J = finite_vector("impulse", impulse)
        if body in self._manip:
            self._impulse_at_site(self._manip[body][2], J)
            return
        if body in self.load_names:
            va = self._load_adr[body][1]
        elif body in self.vehicle_names:
            i = self.vehicle_names.index(body)
            if self.joints[i] == "ball":
                return
            if i in self._manip_of:      # through the bar to the end mass
                self._impulse_at_site(self.model.site(f"{body}_com").id, J)
                return
            va = self._v[i]
        else:
            raise ValueError(f"unknown body {body!r}; this backend has {sorted(self.body_poses())}")
        self.data.qvel[va:va + 3] += J / self.masses[body]
        mujoco.mj_forward(self.model, self.data)

    # -- diagnostics ----------------------------------------------------------------
    def tension(self, load: str, vehicle: str) -> float:
        """Tension (N) of one cable's length-limit constraint in the current state (0 when
        slack). Runs mj_forward: after mj_step, MuJoCo's constraint forces belong to the
        state at the start of that step."""
        mujoco.mj_forward(self.model, self.data)
        return self._limit_force((load, vehicle))

    def _limit_force(self, key) -> float:
        d, tid = self.data, self._cables[key]
        total = 0.0
        for i in range(d.nefc):
            if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON and d.efc_id[i] == tid:
                total += float(d.efc_force[i])
        return total

    def cable_length(self, load: str, vehicle: str) -> float:
        return float(self.data.ten_length[self._cables[(load, vehicle)]])

    def energy(self) -> float:
        """Kinetic + potential energy (J) (mjENBL_ENERGY is off: done here)."""
        e = 0.0
        for i, prm in enumerate(self.params):
            s = self.vehicle_state(i)
            e += 0.5 * prm.mass * s.v @ s.v + 0.5 * s.omega @ prm.inertia @ s.omega + prm.mass * prm.gravity * s.p[2]
        g = self.params[0].gravity
        for n in self.load_names + self.manipulator_names:
            p, v = self.load_state(n)
            e += 0.5 * self.masses[n] * v @ v + self.masses[n] * g * p[2]
        return float(e)

    def momentum(self) -> np.ndarray:
        vel = self.body_velocities()
        return sum(self.masses[n] * vel[n] for n in vel)


def slung_load_spec(name: str, vehicle: str, state: QuadrotorState, ground_z: float, plane_z: float,
                    load_mass: float = 0.144, cable_length: float = 0.5, load_position=None,
                    load_velocity=(0.0, 0.0, 0.0)):
    """MujocoWorld's load tuple of a slung load (default position ``default_load_position``;
    a load on the model backends' ground, z = ground_z, rests on MuJoCo's plane)."""
    L = positive("cable_length", cable_length)
    if load_position is None:
        load_position = default_load_position(state.p, L, ground_z)
    p = finite_vector("load_position", load_position).copy()
    if p[2] < ground_z:
        raise ValueError(f"load_position must be at or above ground_z = {ground_z}")
    if p[2] == ground_z:
        p[2] = plane_z + LOAD_RADIUS
    return (name, positive("load_mass", load_mass), p, finite_vector("load_velocity", load_velocity), [(vehicle, L)])


class MujocoQuadrotor:
    """One free-body quadrotor on a ground plane (the PhysicsBackend interface)."""

    _joint = "free"

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 vehicle_name: str = "uav1", ground_z: float = 0.0, timestep: float = 1e-3,
                 integrator: str = "RK4", gear_height: float = 0.1, **load_kw):
        self.params = params if params is not None else QuadrotorPlantParams()
        s = state.copy() if state is not None else QuadrotorState(p=np.array((0.0, 0.0, ground_z)))
        self.vehicle_name = vehicle_name
        self.ground_z = ground_z
        loads = self._loads(s, finite_scalar("ground_z", ground_z) - positive("gear_height", gear_height), **load_kw)
        self.world = MujocoWorld([(vehicle_name, self.params, s, self._joint)], loads, ground_z=ground_z,
                                 timestep=timestep, integrator=integrator, gear_height=gear_height,
                                 manipulators=self._manipulators(s))
        self.model, self.data, self.xml = self.world.model, self.world.data, self.world.xml

    def _loads(self, s, plane_z, **load_kw):
        if load_kw:
            raise TypeError(f"unexpected arguments {sorted(load_kw)} for the {type(self).__name__} backend")
        return []

    def _manipulators(self, s):
        return []

    @property
    def t(self) -> float:
        return self.world.t

    @t.setter
    def t(self, value: float) -> None:
        self.world.t = value

    def step(self, dt: float, thrust: float, torque) -> None:
        self.world.step_vehicles(dt, (thrust,), (torque,))

    @property
    def on_ground(self) -> bool:
        return self.world.vehicle_on_ground(0)

    def vehicle(self) -> RigidBodyState:
        return self.world.vehicle_state(0)

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return self.world.body_poses()

    def body_velocities(self) -> dict[str, np.ndarray]:
        return self.world.body_velocities()

    def apply_impulse(self, body: str, impulse) -> None:
        self.world.apply_impulse(body, impulse)

    def energy(self) -> float:
        return self.world.energy()

    def momentum(self) -> np.ndarray:
        return self.world.momentum()


class MujocoAttitudeStand(MujocoQuadrotor):
    """A vehicle on a ball joint at its centre of mass (state.p), as ``AttitudeStandModel``."""

    _joint = "ball"

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None, **kw):
        super().__init__(params, state if state is not None else QuadrotorState(p=np.array((0.0, 0.0, 1.0))), **kw)

    def angular_momentum(self) -> np.ndarray:
        s = self.vehicle()
        return s.R @ self.params.inertia @ s.omega


class MujocoSlungLoad(MujocoQuadrotor):
    """The quadrotor with a point-like load on a tendon cable (slack below its length)."""

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 load_mass: float = 0.144, cable_length: float = 0.5, load_position=None,
                 load_velocity=(0.0, 0.0, 0.0), **kw):
        super().__init__(params, state, load_mass=load_mass, cable_length=cable_length,
                         load_position=load_position, load_velocity=load_velocity, **kw)

    def _loads(self, s, plane_z, load_mass, cable_length, load_position, load_velocity):
        self.m = positive("load_mass", load_mass)
        self.L = positive("cable_length", cable_length)
        return [slung_load_spec(LOAD, self.vehicle_name, s, self.ground_z, plane_z, load_mass, cable_length,
                                load_position, load_velocity)]

    @property
    def max_tension(self) -> float:
        return self.world.max_tension[(LOAD, self.vehicle_name)]

    def cable_tension(self, thrust: float = 0.0) -> float:
        """Tension (N) of the cable now (0 when slack); ``thrust`` is for interface parity with
        the model (MuJoCo uses the actuator controls of the last step)."""
        return self.world.tension(LOAD, self.vehicle_name)

    @property
    def cable_length_now(self) -> float:
        return self.world.cable_length(LOAD, self.vehicle_name)

    def load_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.world.load_state(LOAD)


def manipulator_spec(name: str, vehicle: str, state: QuadrotorState, load_mass: float = 0.35,
                     length: float = 0.35, direction=(0.0, 0.0, 1.0), load_position=None,
                     load_velocity=(0.0, 0.0, 0.0), joint_torque_max: float = JOINT_TORQUE_MAX,
                     reaction: str = "vehicle"):
    """MujocoWorld's manipulator tuple (``QuadrotorManipulatorModel``'s keywords)."""
    L = positive("length", length)
    p = initial_end_position(state.p, L, direction) if load_position is None else finite_vector("load_position", load_position)
    return (name, vehicle, positive("load_mass", load_mass), L, p, finite_vector("load_velocity", load_velocity),
            positive("joint_torque_max", joint_torque_max), reaction)


class MujocoManipulator(MujocoQuadrotor):
    """The quadrotor with a manipulator on a ball joint at its centre of mass, as
    ``QuadrotorManipulatorModel``; the landing gear at least ``manipulator_gear_height``."""

    def __init__(self, params: QuadrotorPlantParams | None = None, state: QuadrotorState | None = None,
                 load_mass: float = 0.35, length: float = 0.35, direction=(0.0, 0.0, 1.0), load_position=None,
                 load_velocity=(0.0, 0.0, 0.0), joint_torque_max: float = JOINT_TORQUE_MAX,
                 reaction: str = "vehicle", load_name: str = LOAD, **kw):
        self.load_name = load_name
        self._spec = dict(load_mass=load_mass, length=length, direction=direction, load_position=load_position,
                          load_velocity=load_velocity, joint_torque_max=joint_torque_max, reaction=reaction)
        self.m, self.L = positive("load_mass", load_mass), positive("length", length)
        super().__init__(params, state, **kw)

    def _manipulators(self, s):
        return [manipulator_spec(self.load_name, self.vehicle_name, s, **self._spec)]

    def set_joint_torque(self, torque) -> None:
        self.world.set_joint_torque(0, torque)

    @property
    def joint_torque(self) -> np.ndarray:
        return self.world.joint_torques[self.load_name].copy()

    def set_load_mass(self, mass: float) -> None:
        self.world.set_load_mass(0, mass)
        self.m = self.world.masses[self.load_name]

    def load_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.world.end_state(self.load_name)

    def direction(self) -> np.ndarray:
        d = self.vehicle().p - self.load_state()[0]
        return d / np.linalg.norm(d)

    def center_of_mass(self) -> tuple[np.ndarray, np.ndarray]:
        s, (p, v) = self.vehicle(), self.load_state()
        M, m = self.params.mass, self.m
        return (M * s.p + m * p) / (M + m), (M * s.v + m * v) / (M + m)

    def angular_momentum(self) -> np.ndarray:
        """About the pair's centre of mass, world: the vehicle's spin, the end body's own (its
        small sphere) and the two masses' orbit."""
        s, (p, v) = self.vehicle(), self.load_state()
        c, w = self.center_of_mass()
        M, m = self.params.mass, self.m
        d = self.world.data
        bid = self.world._manip[self.load_name][1]
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, bid, res, 0)
        I_end = 0.4 * m * LOAD_RADIUS**2
        return (s.R @ self.params.inertia @ s.omega + I_end * res[:3] + M * np.cross(s.p - c, s.v - w)
                + m * np.cross(p - c, v - w))


class MujocoTwoQuadLoad(MujocoWorld):
    """Two quadrotors and one load on two tendon cables; ``TwoQuadLoadModel``'s keywords."""

    def __init__(self, params=None, states=None, load_mass: float = 0.3, cable_lengths=(1.0, 1.0),
                 load_position=None, load_velocity=(0.0, 0.0, 0.0), vehicle_names=("uav1", "uav2"),
                 load_name: str = "load", **kw):
        params = tuple(params) if params is not None else (QuadrotorPlantParams(),) * 2
        if states is None:
            states = [QuadrotorState(p=np.array((-0.5, 0.0, 1.0))), QuadrotorState(p=np.array((0.5, 0.0, 1.0)))]
        if len(params) != 2 or len(states) != 2 or len(vehicle_names) != 2 or len(cable_lengths) != 2:
            raise ValueError("two_quad_load needs two params, two states, two vehicle names and two cable lengths")
        if load_position is None:
            load_position = default_two_load_position(states[0].p, states[1].p, *cable_lengths, kw.get("ground_z", 0.0))
        super().__init__([(n, prm, s, "free") for n, prm, s in zip(vehicle_names, params, states)],
                         [(load_name, load_mass, load_position, load_velocity,
                           list(zip(vehicle_names, cable_lengths)))], **kw)
        self.load_name = load_name

    def cable_tensions(self, thrusts=None) -> tuple[float, float]:
        return tuple(self.tension(self.load_name, n) for n in self.vehicle_names)
