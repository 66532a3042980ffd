"""The ``sil_plant`` node's world from its parameters (no rclpy): entries, physics, and per
vehicle the realism chain, the emulated ArduCopter with its inner loops, MAVLink link and
lock-step; then one simulated mocap of every body. Problems raise ConfigError naming the
parameter.

Several vehicles (``vehicle_names``) share the airframe, autopilot, realism and mocap
parameters -- a fleet of one type, as a lab flies; each has its own position, MAVLink port
(``mavlink.tcp_port`` + 10 i, ArduPilot SITL's ``-I i`` spacing) and system id
(``mavlink.sysid`` + i). Pushes go to the vehicle owning the pushed body; wind drag to each
vehicle's own body. A manipulator's end mass is that vehicle's load (body ``load`` alone,
else ``<vehicle>_load``), hanging along ``manipulator.initial_direction``.
"""
from __future__ import annotations

import math

import numpy as np

from tps_control.geometry import rot_from_rpy
from tps_shell.params import ConfigError
from tps_sim_bridge.autopilot.copter import PARAM_SPECS, Copter, CopterConfig
from tps_sim_bridge.autopilot.inner_loops import AttitudeRateController, InnerLoopParams, ThrustMap
from tps_sim_bridge.autopilot.pos_control import PosControlParams
from tps_sim_bridge.autopilot.telemetry import DEFAULT_RATES_HZ, Telemetry
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams, QuadrotorState
from tps_sim_bridge.plant.realism import BatteryParams, RealismParams, RotorDragParams, Wind
from tps_sim_bridge.plant.world import VEHICLES_PER_KIND, Entry, build_world
from tps_sim_bridge.sil.plant import BatteryModel, SilPlant, vehicle_of
from tps_sim_bridge.sil.simulated_mocap import MocapConfig, SimulatedMocap

PORT_SPACING = 10


def entries(p: dict) -> list[Entry]:
    """The world's entries: vehicles grouped by the kind's size (two for two_quad_load)."""
    prm = QuadrotorPlantParams(mass=p['vehicle.mass'], inertia=np.array(p['vehicle.inertia']),
                               thrust_max=p['vehicle.thrust_max'], torque_max=np.array(p['vehicle.torque_max']))
    names, pos = p['vehicle_names'], p['vehicle.initial_positions']
    kind, k = p['system'], VEHICLES_PER_KIND[p['system']]
    out = []
    for i in range(0, len(names), k):
        states = tuple(QuadrotorState(p=np.array(pos[j], float), R=rot_from_rpy(*p['vehicle.initial_attitudes'][j]))
                       for j in range(i, i + k))
        load = {}
        if kind == 'slung_load':
            load = dict(load_mass=p['load.mass'], cable_length=p['load.cable_length'],
                        load_position=states[0].p + np.array(p['load.initial_offset'], float))
        elif kind == 'two_quad_load':
            load = dict(load_mass=p['load.mass'], cable_lengths=(p['load.cable_length'],) * 2)
        elif kind == 'manipulator':
            load = dict(load_mass=p['manipulator.load_mass'], length=p['manipulator.length'],
                        direction=tuple(p['manipulator.initial_direction']),
                        joint_torque_max=p['manipulator.joint_torque_max'], reaction=p['manipulator.reaction'])
        out.append(Entry(kind, tuple(names[i:i + k]), prm, states, load))
    return out


def build_plant(p: dict, make_link=None) -> SilPlant:
    """The SilPlant of checked parameters ``p`` (plant_params.check); make_link(i) -> the
    MAVLink link of vehicle i (default: a MavlinkLink on its port)."""
    try:
        world = build_world(p['backend'], entries(p))
    except (ValueError, TypeError) as e:
        raise ConfigError('backend', str(e)) from None
    world.t = p['initial_time_s']  # start the sim clock there
    bodies = list(world.body_poses())
    for q in p['realism.pushes']:
        if q.body not in bodies:
            raise ConfigError('realism.pushes', f'push body {q.body!r} is not a body of the world: {bodies}')
    make_link = make_link or (lambda i: _link(p, i))
    vehicles = []
    for i, name in enumerate(world.vehicle_names):
        # pushes on a shared load are the first vehicle's to apply (once)
        own = set(world.bodies_of(i)) if world.slots[i].local == 0 else {name}
        vehicles.append(vehicle_of(world, i, _copter(p, i), _inner(p), ThrustMap(p['vehicle.thrust_max'],
                                                                                p['vehicle.thrust_expo']),
                                   Telemetry({k: p[f'telemetry.{k}_hz'] for k in DEFAULT_RATES_HZ}),
                                   make_link(i), p['vehicle.mass'] * 9.81,
                                   BatteryModel(p['battery.voltage_v'], p['battery.capacity_mah'],
                                                p['battery.hover_current_a']),
                                   _lockstep(p), _realism(p, name, own)))
    mocap = SimulatedMocap(MocapConfig(
        rate_hz=p['mocap.rate_hz'], latency_s=p['mocap.latency_s'], jitter_s=p['mocap.jitter_s'],
        position_noise_m=p['mocap.position_noise_m'], attitude_noise_rad=p['mocap.attitude_noise_rad'],
        dropout_prob=p['mocap.dropout_prob'], occlusions=p['mocap.occlusions'], seed=p['seed']),
        bodies, t0=world.t)
    for v in vehicles:
        v.torque_timeout_s = p['torque_timeout_s']
        v.joint_timeout_s = p['joint_torque_timeout_s']
    return SilPlant(world, vehicles, mocap, p['physics_rate_hz'], p['autopilot_rate_hz'])


def _realism(p: dict, name: str, own: set) -> RealismParams:
    wind = drag = None
    if p['realism.wind_drag'] > 0.0 or any(p['realism.wind_mean']):
        wind = Wind(mean=tuple(p['realism.wind_mean']),
                    drag={name: p['realism.wind_drag']} if p['realism.wind_drag'] > 0.0 else {})
    if any(p['realism.rotor_drag']):
        drag = RotorDragParams(tuple(p['realism.rotor_drag']), p['vehicle.mass'])
    try:
        pack = BatteryParams(capacity_ah=p['battery.capacity_mah'] / 1000.0) if p['realism.battery_sag'] else None
        return RealismParams(motor_time_constant=p['realism.motor_time_constant'], battery=pack,
                             thrust_disturbance=p['realism.thrust_disturbance'], wind=wind, rotor_drag=drag,
                             pushes=tuple(q for q in p['realism.pushes'] if q.body in own))
    except ValueError as e:
        raise ConfigError('realism', str(e)) from None


def _copter(p: dict, i: int) -> Copter:
    ap = {k: p[f'ardupilot.{k}'] for k in PARAM_SPECS}
    return Copter(CopterConfig(sysid=p['mavlink.sysid'] + i, compid=p['mavlink.compid'],
                               require_external_nav=p['mavlink.require_external_nav'],
                               ext_nav_timeout_s=p['mavlink.ext_nav_timeout_s']),
                  ap, PosControlParams(angle_max=math.radians(ap['ANGLE_MAX'] / 100.0),
                                       speed_up=ap['WPNAV_SPEED_UP'] / 100.0,
                                       speed_down=ap['WPNAV_SPEED_DN'] / 100.0))


def _inner(p: dict) -> AttitudeRateController:
    try:
        return AttitudeRateController(InnerLoopParams(
            inertia=np.array(p['vehicle.inertia']), torque_max=np.array(p['vehicle.torque_max']),
            ang_p=np.array(p['inner.ang_p']), rate_p=np.array(p['inner.rate_p']),
            rate_i=np.array(p['inner.rate_i']), rate_d=np.array(p['inner.rate_d']),
            rate_imax=p['inner.rate_imax'], rate_max=np.array(p['inner.rate_max']),
            attitude_model=p['inner.attitude_model'], k_theta_bar=p['inner.k_theta_bar']))
    except ValueError as e:
        raise ConfigError('inner', str(e)) from None


def _link(p: dict, i: int):
    from tps_sim_bridge.autopilot.mavlink_link import MavlinkLink
    port = p['mavlink.tcp_port'] + PORT_SPACING * i if p['mavlink.tcp_port'] else 0
    try:
        return MavlinkLink(p['mavlink.tcp_host'], port, p['mavlink.udp_outs'][i], p['mavlink.sysid'] + i,
                           p['mavlink.compid'])
    except ValueError as e:
        raise ConfigError('mavlink.udp_outs' if len(p['mavlink.udp_outs']) > 1 else 'mavlink.udp_out', str(e)) from None


def _lockstep(p: dict):
    if not p['lock_step.enabled']:
        return None
    from tps_sim_bridge.sil.lockstep import LockStep, LockStepConfig
    if p['lock_step.delay_s'] < p['mocap.latency_s'] + 3 * p['mocap.jitter_s']:
        raise ConfigError('lock_step.delay_s', f"{p['lock_step.delay_s']} s is shorter "
                          f"than the mocap latency (mocap.latency_s {p['mocap.latency_s']} s "
                          f"+ 3 x mocap.jitter_s): no setpoint could be on time")
    return LockStep(LockStepConfig(p['lock_step.delay_s'], p['lock_step.lead_s'], p['lock_step.timeout_s']))
