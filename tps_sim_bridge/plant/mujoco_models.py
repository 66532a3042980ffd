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
"""
from __future__ import annotations

import numpy as np

FOOT_RADIUS = 0.02
FOOT_SPAN = 0.15  # feet at (+-span, +-span) in the body xy plane (m)
LOAD_RADIUS = 0.02


def _inertia_attr(J: np.ndarray) -> str:
    J = np.asarray(J, dtype=float)
    return f'fullinertia="{_vec((J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]))}"'


def _vec(x) -> str:
    return " ".join(repr(float(c)) for c in x)


def vehicle_body(name: str, mass: float, inertia: np.ndarray, pos, quat_wxyz, gear_height: float) -> str:
    z = -(gear_height - FOOT_RADIUS)
    feet = "\n".join(
        f'      <geom name="{name}_foot{i}" type="sphere" size="{FOOT_RADIUS}" pos="{sx * FOOT_SPAN} {sy * FOOT_SPAN} {z!r}" '
        f'mass="0" condim="3" friction="1 0.005 0.0001"/>'
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))))
    return f"""    <body name="{name}" pos="{_vec(pos)}" quat="{_vec(quat_wxyz)}">
      <freejoint name="{name}_free"/>
      <inertial pos="0 0 0" mass="{mass!r}" {_inertia_attr(inertia)}/>
{feet}
      <site name="{name}_com" pos="0 0 0" size="0.01"/>
    </body>"""


def actuators(name: str) -> str:
    gears = (("thrust", "0 0 1 0 0 0"), ("torque_x", "0 0 0 1 0 0"), ("torque_y", "0 0 0 0 1 0"),
             ("torque_z", "0 0 0 0 0 1"))
    return "\n".join(f'    <motor name="{name}_{a}" site="{name}_com" gear="{g}" ctrllimited="false"/>'
                     for a, g in gears)


def model_xml(*, name: str, mass: float, inertia: np.ndarray, gravity: float, pos, quat_wxyz,
              ground_z: float, gear_height: float, timestep: float, integrator: str,
              load: dict | None = None, cable_timeconst: float = 0.002) -> str:
    """The MJCF string. ``load``: None (quadrotor) or {"mass", "length", "pos"} (slung load)."""
    plane_z = ground_z - gear_height
    bodies = [vehicle_body(name, mass, inertia, pos, quat_wxyz, gear_height)]
    tendon = contact = ""
    if load is not None:
        m, L = float(load["mass"]), float(load["length"])
        i_load = 0.4 * m * LOAD_RADIUS**2
        bodies.append(f"""    <body name="load" pos="{_vec(load['pos'])}">
      <freejoint name="load_free"/>
      <inertial pos="0 0 0" mass="{m!r}" diaginertia="{i_load!r} {i_load!r} {i_load!r}"/>
      <geom name="load_geom" type="sphere" size="{LOAD_RADIUS}" mass="0" condim="3" friction="1 0.005 0.0001"/>
      <site name="load_attach" pos="0 0 0" size="0.005"/>
    </body>""")
        tendon = f"""  <tendon>
    <spatial name="cable" limited="true" range="0 {L!r}" solreflimit="{cable_timeconst!r} 2" solimplimit="0.99 0.999 0.001" width="0.002">
      <site site="{name}_com"/>
      <site site="load_attach"/>
    </spatial>
  </tendon>"""
        contact = f"""  <contact>
    <exclude body1="{name}" body2="load"/>
  </contact>"""
    body_xml = "\n".join(bodies)
    return f"""<mujoco model="tps_lab_{'slung_load' if load else 'quadrotor'}">
  <option timestep="{timestep!r}" gravity="0 0 {-gravity!r}" integrator="{integrator}"/>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" pos="0 0 {plane_z!r}" condim="3" friction="1 0.005 0.0001"/>
{body_xml}
  </worldbody>
{tendon}
{contact}
  <actuator>
{actuators(name)}
  </actuator>
</mujoco>
"""
