"""MJCF (MuJoCo XML) of the SIL vehicles, generated from the plant parameters.

World ENU (MuJoCo's z is up, gravity -g z), body frames FLU, SI units, as in the model
backends. Each vehicle is a free body whose inertial is exactly QuadrotorPlantParams'
(mass, inertia about the centre of mass); its geoms serve only for contacts: four small
sphere feet whose lowest points are ``gear_height`` below the centre of mass, so the
vehicle rests with its centre of mass ``gear_height`` above the plane (the plane is put at
ground_z - gear_height, so a resting vehicle's centre of mass is at ground_z up to the
contact penetration, as in the model backends).

Inputs are four actuators on a site at the centre of mass: ``thrust`` with gear
(0 0 1 0 0 0) -- a force along the body z axis -- and ``torque_x/y/z`` with gear
(0 0 0 1 0 0) etc. -- body-frame moments. Site transmissions act in the site's (body)
frame, so within a step the thrust turns with the body, as in the RKMK4 model (inputs
held in the body frame); xfrc_applied would hold the force fixed in the world over
the step. Limits are applied by the caller, so the actuators are unlimited.

The slung load is a small sphere (mass m, isotropic inertia of a solid sphere) joined to
the vehicle's centre-of-mass site by a spatial tendon limited to length [0, L]: a cable
that carries tension only at its length and goes slack below it. Its limit is stiff
(solref time constant ``cable_timeconst`` = 2 ms, damping ratio 2, impedance 0.99..0.999),
so the static stretch is about a micron. A snap from a slack cable overshoots by about one
step of relative travel (4 mm at 4 m/s and 1 ms) and rebounds a little before settling
taut within ~50 ms: the soft limit is not the model's perfectly inelastic re-tension (a
damping ratio of 1 rebounds further; see test_plant_mujoco). Contacts between the load and
the vehicle are excluded (the cable may swing through the frame; a point load in the
thesis model does too).

A manipulator (thesis 2.6) is a child body of its vehicle on a ball joint at the vehicle's
centre of mass (the body's frame origin): its inertial is the end mass m at -L along the
body's z axis (a small sphere's isotropic inertia, as the slung load's), a massless capsule
shows the bar (no contacts) and a sphere geom at the end collides with the world (not with
its own vehicle: MuJoCo filters parent-child contacts). Its body z axis is the thesis's n
(end -> vehicle). A world with a manipulator gets feet ``gear_height`` > L + the sphere's
radius (``manipulator_gear_height``): the vehicle stands on a gear taller than the bar, so
the bar hangs free between the legs on the ground. The joint torque is applied by the
caller (xfrc_applied: +tau on the bar, -tau on the vehicle).
"""
from __future__ import annotations

import numpy as np

FOOT_RADIUS = 0.02
FOOT_SPAN = 0.15  # feet at (+-span, +-span) in the body xy plane (m)
LOAD_RADIUS = 0.02
BAR_RADIUS = 0.005
GEAR_CLEARANCE = 0.05  # m between the hanging end mass's sphere and the floor on the ground


def manipulator_gear_height(length: float) -> float:
    """The landing gear (centre of mass to the floor, m) under which a bar of this length hangs
    free: L + the end sphere's radius + GEAR_CLEARANCE."""
    return float(length) + LOAD_RADIUS + GEAR_CLEARANCE


def _inertia_attr(J: np.ndarray) -> str:
    J = np.asarray(J, dtype=float)
    return f'fullinertia="{_vec((J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]))}"'


def _vec(x) -> str:
    return " ".join(repr(float(c)) for c in x)


def vehicle_body(name: str, mass: float, inertia: np.ndarray, pos, quat_wxyz, gear_height: float,
                 joint: str = "free", children: str = "") -> str:
    """A vehicle body: a free body with four feet, or (joint "ball") a body on a ball joint at
    its centre of mass (an attitude stand: no contact geoms, it cannot reach the ground);
    ``children``: bodies inside it (a manipulator)."""
    if joint == "ball":
        geoms = f'      <joint name="{name}_ball" type="ball" pos="0 0 0"/>'
    else:
        z = -(gear_height - FOOT_RADIUS)
        geoms = f'      <freejoint name="{name}_free"/>\n' + "\n".join(
            f'      <geom name="{name}_foot{i}" type="sphere" size="{FOOT_RADIUS}" pos="{sx * FOOT_SPAN} {sy * FOOT_SPAN} {z!r}" '
            f'mass="0" condim="3" friction="1 0.005 0.0001"/>'
            for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))))
    return f"""    <body name="{name}" pos="{_vec(pos)}" quat="{_vec(quat_wxyz)}">
{geoms}
      <inertial pos="0 0 0" mass="{mass!r}" {_inertia_attr(inertia)}/>
      <site name="{name}_com" pos="0 0 0" size="0.01"/>
{children}    </body>"""


def manipulator_body(name: str, mass: float, length: float, quat_wxyz) -> str:
    """The manipulator of a vehicle: a child body on a ball joint at the vehicle's centre of
    mass, its end mass at -length along its z axis (site ``<name>_end``)."""
    i_end = 0.4 * mass * LOAD_RADIUS**2
    L = float(length)
    return f"""      <body name="{name}" pos="0 0 0" quat="{_vec(quat_wxyz)}">
        <joint name="{name}_ball" type="ball" pos="0 0 0"/>
        <inertial pos="0 0 {-L!r}" mass="{mass!r}" diaginertia="{i_end!r} {i_end!r} {i_end!r}"/>
        <geom name="{name}_bar" type="capsule" fromto="0 0 0 0 0 {-L!r}" size="{BAR_RADIUS}" mass="0" contype="0" conaffinity="0"/>
        <geom name="{name}_geom" type="sphere" pos="0 0 {-L!r}" size="{LOAD_RADIUS}" mass="0" condim="3" friction="1 0.005 0.0001"/>
        <site name="{name}_end" pos="0 0 {-L!r}" size="0.005"/>
      </body>
"""


def load_body(name: str, mass: float, pos) -> str:
    i_load = 0.4 * mass * LOAD_RADIUS**2
    return f"""    <body name="{name}" pos="{_vec(pos)}">
      <freejoint name="{name}_free"/>
      <inertial pos="0 0 0" mass="{mass!r}" diaginertia="{i_load!r} {i_load!r} {i_load!r}"/>
      <geom name="{name}_geom" type="sphere" size="{LOAD_RADIUS}" mass="0" condim="3" friction="1 0.005 0.0001"/>
      <site name="{name}_attach" pos="0 0 0" size="0.005"/>
    </body>"""


def cable_name(load: str, vehicle: str) -> str:
    return f"{load}_{vehicle}_cable"


def actuators(name: str) -> str:
    gears = (("thrust", "0 0 1 0 0 0"), ("torque_x", "0 0 0 1 0 0"), ("torque_y", "0 0 0 0 1 0"),
             ("torque_z", "0 0 0 0 0 1"))
    return "\n".join(f'    <motor name="{name}_{a}" site="{name}_com" gear="{g}" ctrllimited="false"/>'
                     for a, g in gears)


def world_xml(*, vehicles: list[dict], loads: list[dict] = (), gravity: float, ground_z: float,
              gear_height: float, timestep: float, integrator: str, cable_timeconst: float = 0.002,
              model: str = "tps_lab_world", manipulators: list[dict] = ()) -> str:
    """The MJCF of a world: ``vehicles`` {name, mass, inertia, pos, quat_wxyz, joint ("free" or
    "ball")}, ``loads`` {name, mass, pos, cables: [(vehicle name, length)]}, ``manipulators``
    {name, vehicle, mass, length, quat_wxyz (relative to the vehicle's body frame)}. Actuators
    in the order of ``vehicles``, four each (thrust, torque_x, torque_y, torque_z)."""
    plane_z = ground_z - gear_height
    children = {}
    for mp in manipulators:
        children[mp["vehicle"]] = children.get(mp["vehicle"], "") + manipulator_body(
            mp["name"], float(mp["mass"]), mp["length"], mp["quat_wxyz"])
    bodies = [vehicle_body(v["name"], v["mass"], v["inertia"], v["pos"], v["quat_wxyz"], gear_height,
                           v.get("joint", "free"), children.get(v["name"], "")) for v in vehicles]
    tendons, excludes = [], []
    for ld in loads:
        bodies.append(load_body(ld["name"], float(ld["mass"]), ld["pos"]))
        for veh, L in ld["cables"]:
            tendons.append(f"""    <spatial name="{cable_name(ld['name'], veh)}" limited="true" range="0 {float(L)!r}" solreflimit="{cable_timeconst!r} 2" solimplimit="0.99 0.999 0.001" width="0.002">
      <site site="{veh}_com"/>
      <site site="{ld['name']}_attach"/>
    </spatial>""")
            excludes.append(f'    <exclude body1="{veh}" body2="{ld["name"]}"/>')
    tendon = "  <tendon>\n" + "\n".join(tendons) + "\n  </tendon>" if tendons else ""
    contact = "  <contact>\n" + "\n".join(excludes) + "\n  </contact>" if excludes else ""
    body_xml = "\n".join(bodies)
    acts = "\n".join(actuators(v["name"]) for v in vehicles)
    return f"""<mujoco model="{model}">
  <option timestep="{timestep!r}" gravity="0 0 {-gravity!r}" integrator="{integrator}"/>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" pos="0 0 {plane_z!r}" condim="3" friction="1 0.005 0.0001"/>
{body_xml}
  </worldbody>
{tendon}
{contact}
  <actuator>
{acts}
  </actuator>
</mujoco>
"""
