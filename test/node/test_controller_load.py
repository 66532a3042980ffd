"""tps_controller with system slung_load over real DDS (in-process): vehicle and load odometry
in, setpoint/force out equal to SlungLoadController's output for the same states and time."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from support.controller_ros import REPO, Harness, from_time, load_system_harness, odom_msg, world_state, yaml_params
from tps_control import BoundedDoubleIntegrator, TPSController, trajectories
from tps_control.node import make_node_class
from tps_control.app.config import ConfigError
from tps_control.saturated_load import SaturatedGains, SaturatedLoadController
from tps_control.slung_load import SlungLoadController, SlungLoadParams

pytestmark = pytest.mark.ros
LOAD_YAML = REPO / 'config' / 'controller_slung_load.yaml'
SAT_YAML = REPO / 'config' / 'controller_slung_load_saturated.yaml'
ControllerNode, _ = make_node_class()
T0, DT = 100.0, 0.005


def core(P) -> SlungLoadController:
    tps = TPSController(di=BoundedDoubleIntegrator.scaled_to(P['di_u_inf'], k=P['di_k']),
                        v_theta=P['v_theta'], k_theta=P['k_theta'], v_omega=P['v_omega'],
                        k_omega=P['k_omega'])
    traj = trajectories.Circle(center=P['trajectory.center'], radius=P['trajectory.radius'],
                               period=P['trajectory.period'])
    return SlungLoadController(SlungLoadParams(P['mass'], P['load_mass'], P['cable_length']), traj,
                               tps=tps, estimator=None, cable_tolerance=P['cable_tolerance_m'])


def saturated_core(P) -> SaturatedLoadController:
    gains = SaturatedGains(k_p=np.array(P['sat_k_p']), k_v=np.array(P['sat_k_v']),
                           sigma_p=np.array(P['sat_sigma_p']), sigma_v=np.array(P['sat_sigma_v']),
                           k_theta=P['sat_k_theta'], k_i_z=0.0, sigma_i_z=P['sat_sigma_i_z'])
    traj = trajectories.Circle(center=P['trajectory.center'], radius=P['trajectory.radius'],
                               period=P['trajectory.period'])
    return SaturatedLoadController(SlungLoadParams(P['mass'], P['load_mass'], P['cable_length']),
                                   traj, gains=gains, cable_tolerance=P['cable_tolerance_m'])


def states(k, L=0.5, center=(1.0, 0.0, 1.0)):
    """(vehicle odom args, load odom args) with the cable taut: |P - p| = L."""
    s = 0.01 * k
    load_p = np.array((center[0] + 0.05 * math.sin(s), center[1] + 0.1 * s, center[2]))
    n = np.array((0.1 * math.cos(s), 0.05, 0.0))
    n[2] = math.sqrt(1.0 - n[0] ** 2 - n[1] ** 2)
    veh_p = load_p + L * n
    q = Rotation.from_euler('ZYX', (0.2, 0.05, -0.1)).as_quat()
    veh = (veh_p, q, np.array((0.2, 0.1, 0.0)), np.array((0.0, 0.1, 0.05)))
    load = (load_p, (0.0, 0.0, 0.0, 1.0), np.array((0.15, 0.12, 0.01)), np.zeros(3))
    return veh, load


@pytest.fixture
def make(ros_env):
    made = []

    def _make(params=(), yaml=LOAD_YAML):
        h = load_system_harness(int(ros_env['ROS_DOMAIN_ID']), yaml, 'force', params, ControllerNode, clock=T0 - DT)
        made.append(h)
        return h

    yield _make
    for h in made:
        h.close()


def step(h, k, sent, **geometry):
    t = T0 + DT * k
    veh, load = states(k, **geometry)
    sent[int(round(t * 1e9))] = (veh, load)
    h.load_pub.publish(odom_msg(t, *load, child='load/base_link'))
    h.step(t, veh)


def test_slung_load_force_matches_the_core(make):
    h = make(['use_estimator:=false'])
    sent = {}
    step(h, 0, sent)
    assert h.spin_until(lambda: h.last_status().startswith('HOLD output=on')), h.statuses
    assert 'holding (1.00, 0.00, 1.00)' in h.last_status()  # the LOAD position is held
    assert h.call('start').success
    t0 = h.now
    for k in range(1, 30):
        step(h, k, sent)
    h.spin(0.1)
    c = core(yaml_params(LOAD_YAML))
    labels, rows = h.state_rows()
    col = {n: i for i, n in enumerate(labels)}
    checked = 0
    for sp in h.setpoints:
        key = int(round(from_time(sp.header.stamp) * 1e9))
        if key <= int(round(t0 * 1e9)):
            continue
        veh, load = sent[key]
        P, V, _, _ = world_state(*veh)
        p, v, _, _ = world_state(*load)
        f, tq = sp.wrench.force, sp.wrench.torque
        got = np.array((f.x, f.y, f.z, tq.z))
        assert sp.header.frame_id == 'world' and (tq.x, tq.y) == (0.0, 0.0)
        errs = []
        for row in rows[np.round(rows[:, col['stamp']] * 1e9).astype(np.int64) == key]:
            cmd = c.update(row[col['t']], P, V, p, v)
            errs.append(np.max(np.abs(got - (*cmd.force_world, cmd.yaw_reference))))
            if errs[-1] <= 1e-9:
                assert abs(row[col['tension']] - cmd.tension) <= 1e-9 and row[col['b_hat']] == 0.0
        assert min(errs) <= 1e-9, errs
        checked += 1
    assert checked >= 20


def test_saturated_load_force_matches_the_core(make):
    h = make(['sat_k_i_z:=0.0'], yaml=SAT_YAML)  # no integral: the core is then stateless
    geometry = dict(L=0.9, center=(1.04, 0.0, 0.5))
    sent = {}
    step(h, 0, sent, **geometry)
    assert h.spin_until(lambda: h.last_status().startswith('HOLD output=on'))
    assert h.call('start').success
    t0 = h.now
    for k in range(1, 30):
        step(h, k, sent, **geometry)
    h.spin(0.1)
    c = saturated_core(yaml_params(SAT_YAML))
    labels, rows = h.state_rows()
    assert labels[-4:] == ['tension', 'sat_e_x', 'sat_e_y', 'sat_e_z']
    col = {n: i for i, n in enumerate(labels)}
    checked = 0
    for sp in h.setpoints:
        key = int(round(from_time(sp.header.stamp) * 1e9))
        if key <= int(round(t0 * 1e9)):
            continue
        P, V, _, _ = world_state(*sent[key][0])
        p, v, _, _ = world_state(*sent[key][1])
        f = sp.wrench.force
        got = np.array((f.x, f.y, f.z, sp.wrench.torque.z))
        errs = [np.max(np.abs(got - (*cmd.force_world, cmd.yaw_reference)))
                for cmd in (c.update(row[col['t']], P, V, p, v)
                            for row in rows[np.round(rows[:, col['stamp']] * 1e9).astype(np.int64) == key])]
        assert min(errs) <= 1e-9, errs
        checked += 1
    assert checked >= 20
    res = h.call('reset_estimator')
    assert res.success and res.message.startswith('integral I_z reset to 0 (was ')


def test_slack_cable_withholds_and_estimator_resets(make):
    h = make()
    sent = {}
    step(h, 0, sent)
    assert h.call('start').success
    for k in range(1, 30):
        step(h, k, sent)
    h.spin(0.05)
    labels, rows = h.state_rows()
    assert abs(rows[-1, labels.index('b_hat')]) > 0.0  # the estimator has moved
    res = h.call('reset_estimator')
    assert res.success and res.message.startswith('b_hat reset to 0 (was ')
    # the vehicle sinks towards the load, 2 cm per frame: once |P - p| < L - 5 cm the cable
    # model does not hold (slack) and the core refuses the state
    for j in range(1, 11):
        veh, load = states(29 + j)
        t = T0 + DT * (29 + j)
        h.load_pub.publish(odom_msg(t, *load, child='load/base_link'))
        h.step(t, (veh[0] - np.array((0.0, 0.0, 0.02 * j)), *veh[1:]))
    assert h.spin_until(lambda: h.last_request().startswith('HOLD: controller error: cable '
                                                            'constraint violated'))


def test_slung_load_rejects_rate_levels(ros_env):
    args = ['--params-file', str(LOAD_YAML), '-p', 'output_level:=thrust_rates']
    h = Harness(int(ros_env['ROS_DOMAIN_ID']), 'force', args)
    try:
        with pytest.raises(ConfigError, match="'output_level'.*supports \\['force'\\]"):
            ControllerNode(context=h.context)
    finally:
        h.close()
