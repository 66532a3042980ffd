"""tps_controller over real DDS (loopback), controller node in the test's process and Context.

Time is driven with use_sim_time and a /clock publisher. The controller's t is the stamp of
the odometry it used minus the newest odometry stamp at controller/start (the law's state
and reference belong to one instant); the clock only ages the inputs. Expected setpoints come from the core
controller built here from the YAML values and called with the same state (world velocity
and rotation computed with scipy from the odometry message, not with the node's code).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from support.controller_ros import (BODY, QUAD_YAML, Harness, flight_state, from_time, world_state,
                            yaml_params)
from tps_control import (BoundedDoubleIntegrator, QuadrotorController, QuadrotorParams,
                         TPSController, trajectories)
from tps_control.node import make_node_class
from tps_control.app.config import ConfigError

pytestmark = pytest.mark.ros
ControllerNode, _ = make_node_class()
T0 = 100.0  # sim time when the tests start
DT = 0.005  # 200 Hz


def core_controller(level: str, params=None) -> QuadrotorController:
    """The core the node should be running, built from the YAML values (not by tps_control.app.config)."""
    P = params or yaml_params()
    tps = TPSController(di=BoundedDoubleIntegrator.scaled_to(P['di_u_inf'], k=P['di_k']),
                        v_theta=P['v_theta'], k_theta=P['k_theta'], v_omega=P['v_omega'],
                        k_omega=P['k_omega'])
    traj = trajectories.Circle(center=P['trajectory.center'], radius=P['trajectory.radius'],
                               period=P['trajectory.period'], phase=P['trajectory.phase'],
                               yaw=P['trajectory.yaw'], yaw_rate=P['trajectory.yaw_rate'])
    return QuadrotorController(QuadrotorParams(P['mass'], np.diag(P['inertia']), rotor_drag=P['rotor_drag'],
                                               gravity=P['gravity']), traj,
                               tps=tps, level='torque' if level == 'torque' else 'rate',
                               k_yaw=P['k_yaw'], k_yaw_rate=P['k_yaw_rate'])


def setpoint_values(level, msg):
    """(values, zeros that must be zero, frame) of a setpoint message."""
    if level == 'thrust_rates':
        tw = msg.twist
        return ((tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z), (tw.linear.x, tw.linear.y),
                msg.header.frame_id)
    f, tq = msg.wrench.force, msg.wrench.torque
    if level == 'force':
        return (f.x, f.y, f.z, tq.z), (tq.x, tq.y), msg.header.frame_id
    return (f.z, tq.x, tq.y, tq.z), (f.x, f.y), msg.header.frame_id


def expected_values(level, cmd):
    if level == 'thrust_rates':
        return (cmd.thrust, *cmd.body_rates)
    if level == 'force':
        return (*cmd.force_world, cmd.yaw_reference)
    return (cmd.thrust, *cmd.torque)


def stamp_key(t: float) -> int:
    return int(round(t * 1e9))


@pytest.fixture
def make(ros_env):
    made = []

    def _make(level='thrust_rates', params=()):
        args = ['--params-file', str(QUAD_YAML), '-r', '__ns:=/uav1', '-p', 'use_sim_time:=true',
                '-p', f'output_level:={level}']
        for p in params:
            args += ['-p', p]
        h = Harness(int(ros_env['ROS_DOMAIN_ID']), level, args)
        made.append(h)
        h.add_controller(ControllerNode(context=h.context))
        h.wait_for_discovery()
        h.set_clock(T0 - DT)  # a timer fires only when the clock advances
        h.spin(0.05)
        return h

    yield _make
    for h in made:
        h.close()


def fly(h, k0, k1, sent: dict, t_of=lambda k: T0 + DT * k):
    """Odometry flight_state(k) stamped t_of(k), then the clock to that time, for k0 <= k < k1."""
    for k in range(k0, k1):
        t = t_of(k)
        state = flight_state(k)
        sent[stamp_key(t)] = state
        h.step(t, state)


def started(h, sent):
    """First odometry (-> HOLD), then controller/start; returns t0, the newest odometry stamp
    at the start call (the controller's t = 0)."""
    fly(h, 0, 1, sent)
    assert h.spin_until(lambda: h.last_status().startswith('HOLD output=on')), h.statuses
    res = h.call('start')
    assert res.success, res.message
    assert h.last_status().startswith('TRACKING output=on')
    return T0   # the stamp fly(h, 0, 1) sent


def check_against_core(h, level, sent, t0, tol=1e-9):
    """Every setpoint equals the core's output for its odometry at a t the node reported,
    and that t is the odometry's stamp - t0 (the stamp at start). Returns the number checked."""
    core = core_controller(level)
    labels, rows = h.state_rows()
    col = {name: i for i, name in enumerate(labels)}
    rows = rows[rows[:, col['t']] + t0 > t0 + DT / 2]  # after start
    checked = 0
    for sp in h.setpoints:
        key = stamp_key(from_time(sp.header.stamp))
        if key not in sent or key <= stamp_key(t0):
            continue
        values, zeros, frame = setpoint_values(level, sp)
        assert frame == ('world' if level == 'force' else BODY)
        assert zeros == (0.0, 0.0)
        best = math.inf
        for row in rows[np.round(rows[:, col['stamp']] * 1e9).astype(np.int64) == key]:
            t = row[col['t']]
            cmd = core.update(t, *world_state(*sent[key]))
            err = np.max(np.abs(np.array(values) - expected_values(level, cmd)))
            if err < best:
                best, best_row, best_cmd, best_t = err, row, cmd, t
        assert best <= tol, f'setpoint {values} at stamp {key} differs from the core by {best}'
        # the state row carries the same evaluation, in its documented layout
        r, c = best_row, best_cmd
        np.testing.assert_allclose([r[col[f'e_{a}']] for a in 'xyz'], c.position_error, atol=tol)
        np.testing.assert_allclose((r[col['V']], r[col['W']], r[col['e_yaw']], r[col['yaw_ref']]),
                                   (c.lyapunov, c.lyapunov_rate, c.yaw_error, c.yaw_reference),
                                   atol=tol, rtol=1e-12)
        # thrust commanded: |force| at the force level, the collective thrust otherwise
        thrust = np.linalg.norm(c.force_world) if level == 'force' else c.thrust
        assert abs(r[col['thrust']] - thrust) <= tol
        assert r[col['sat_thrust']] == 0.0 and r[col['sat_tilt']] == 0.0
        assert abs(best_t + t0 - key * 1e-9) < 1e-9
        checked += 1
    return checked


@pytest.mark.parametrize('level', ['force', 'thrust_rates', 'torque'])
def test_setpoints_match_the_core(make, level):
    h = make(level)
    sent = {}
    t0 = started(h, sent)
    fly(h, 2, 40, sent)
    h.spin(0.1)
    assert check_against_core(h, level, sent, t0) >= 30


def test_odometry_trigger_computes_on_each_odometry(make):
    h = make(params=['trigger:=odometry'])
    sent = {}
    t0 = started(h, sent)
    fly(h, 2, 6, sent)
    n = len(h.setpoints)
    # the clock stands still (no timer tick can fire): every odometry still yields its setpoint
    for j in range(1, 11):
        t = h.now + 0.0015 * j  # within max_future_s = 0.02 of the clock
        state = flight_state(5 + j)
        sent[stamp_key(t)] = state
        h.send_odom(t, *state)
        h.spin(0.01)
    assert h.spin_until(lambda: len(h.setpoints) >= n + 10)
    stamps = {stamp_key(from_time(sp.header.stamp)) for sp in h.setpoints[n:]}
    assert stamps == {stamp_key(h.now + 0.0015 * j) for j in range(1, 11)}
    assert check_against_core(h, 'thrust_rates', sent, t0) >= 10


def test_stale_odometry_requests_hold_and_stops_setpoints(make):
    h = make()
    sent = {}
    h.t0 = started(h, sent)
    fly(h, 2, 10, sent)
    t_last = T0 + DT * 9
    for k in range(10, 40):  # clock runs on, no odometry: 150 ms > odom_timeout_s = 0.1
        h.step(T0 + DT * k)
    assert h.spin_until(lambda: h.last_request().startswith('HOLD: odometry stale'))
    req = h.last_request()  # first tick with age > 0.1 s: age 0.105 s (21 steps of 5 ms)
    assert req.startswith('HOLD: odometry stale 0.1') and req.endswith(' s on /uav1/odom'), req
    assert h.last_status().startswith('HOLD output=off: output withheld: odometry stale')
    # no setpoint was computed from odometry older than the timeout
    labels, rows = h.state_rows()
    age = rows[:, labels.index('age')]   # node clock at the evaluation - stamp used
    assert age.max() <= 0.1 + 1e-9
    n_states, n_sp = len(h.states), len(h.setpoints)
    h.spin(0.1)
    assert (len(h.states), len(h.setpoints)) == (n_states, n_sp)
    # odometry returns: hold where the vehicle now is, request cleared
    fly(h, 40, 45, sent)
    assert h.spin_until(lambda: h.last_request() == 'NONE')
    assert "HOLD output=on: recovered from 'odometry stale" in h.last_status()
    assert len(h.setpoints) > n_sp
    assert all(from_time(sp.header.stamp) > t_last for sp in h.setpoints[n_sp:])


@pytest.mark.parametrize('trigger', ['timer', 'odometry'])
def test_short_burst_of_dropped_frames_keeps_flying(make, trigger):
    h = make(params=[f'trigger:={trigger}'])
    sent = {}
    h.t0 = started(h, sent)
    fly(h, 2, 10, sent)
    n = len(h.setpoints)
    for k in range(10, 20):  # 10 frames dropped = 50 ms < odom_timeout_s
        h.step(T0 + DT * k)
    fly(h, 20, 25, sent)
    h.spin(0.05)
    assert h.requests == ['NONE'] and h.last_status().startswith('TRACKING output=on')
    stamps = [round(from_time(sp.header.stamp), 6) for sp in h.setpoints[n:]]
    if trigger == 'timer':   # the gap was flown on the last odometry, at the timer's rate
        assert stamps.count(round(T0 + DT * 9, 6)) >= 5
    else:                    # one evaluation per odometry: nothing new to compute in the gap
        assert stamps.count(round(T0 + DT * 9, 6)) <= 1
        assert [s for s in stamps if s > T0 + DT * 9] == [round(T0 + DT * k, 6) for k in range(20, 25)]
    # timer: the gap's repeats too; odometry: each frame after the start once (k = 2..9, 20..24)
    assert check_against_core(h, 'thrust_rates', sent, h.t0) >= (15 if trigger == 'timer' else 13)


def test_geofence_breach_requests_abort_and_latches(make):
    h = make(params=['geofence_max:=[1.5, 2.5, 2.5]'])
    sent = {}
    h.t0 = started(h, sent)
    p, q, vb, wb = flight_state(0)
    k = 2
    for x in np.arange(1.11, 1.8, 0.02):  # walks out through x = 1.5
        h.step(T0 + DT * k, ((x, p[1], p[2]), q, vb, wb))
        k += 1
    assert h.spin_until(lambda: h.last_request().startswith('ABORT'))
    assert h.last_request() == 'ABORT: outside geofence x=1.510 > 1.5 (/uav1/odom)'
    assert h.last_status().startswith('ABORT output=off')
    labels, rows = h.state_rows()
    assert np.all(rows[:, labels.index('e_x')] + rows[:, labels.index('ref_x')] <= 1.5)
    n = len(h.setpoints)
    for j in range(10):  # back inside: still latched
        h.step(T0 + DT * (k + j), ((1.45, p[1], p[2]), q, vb, wb))
    assert h.last_request().startswith('ABORT') and len(h.setpoints) == n
    h.step(T0 + DT * k + 1.0)  # a second of sim time: the diagnostics report the abort
    assert h.spin_until(lambda: h.diag_values().get('mode') == 'ABORT')
    assert h.diag_values()['_level'] == 2  # ERROR
    res = h.call('hold')
    assert (res.success, res.message) == (False, 'cannot hold: odometry stale 0.95 s on /uav1/odom')
    h.step(T0 + DT * k + 1.005, ((1.45, p[1], p[2]), q, vb, wb))
    res = h.call('hold')
    assert res.success and 'holding (1.45' in res.message
    assert h.spin_until(lambda: h.last_request() == 'NONE')
    h.step(T0 + DT * k + 1.01, ((1.45, p[1], p[2]), q, vb, wb))
    assert h.spin_until(lambda: len(h.setpoints) > n)


def test_tracking_lost_withholds_output(make):
    from std_msgs.msg import Bool
    h = make()
    sent = {}
    h.t0 = started(h, sent)
    h.lost_pub.publish(Bool(data=True))
    h.spin(0.05)
    fly(h, 2, 5, sent)
    assert h.spin_until(lambda: h.last_request() == 'HOLD: tracking lost (/uav1/tracking_lost)')
    n = len(h.setpoints)
    fly(h, 5, 8, sent)
    assert len(h.setpoints) == n
    h.lost_pub.publish(Bool(data=False))
    h.spin(0.05)
    fly(h, 8, 10, sent)
    assert h.spin_until(lambda: h.last_request() == 'NONE') and len(h.setpoints) > n


def test_force_estimator_runs_and_resets(make):
    """use_force_estimator (as config/controller_quadrotor.yaml ships it): b_hat in
    controller/state moves while tracking, controller/reset_estimator zeroes it."""
    h = make(params=('use_force_estimator:=true',))
    sent = {}
    t0 = started(h, sent)
    fly(h, 1, 40, sent)
    assert h.spin_until(lambda: len(h.state_rows()[1]) > 30)
    labels, rows = h.state_rows()
    cols = [labels.index(f'b_hat_{a}') for a in 'xyz']
    moved = np.abs(rows[-1, cols]).max()
    assert moved > 0.0 and np.all(np.isfinite(rows[:, cols]))
    res = h.call('reset_estimator')
    assert res.success and res.message.startswith('b_hat reset to 0 (was [')
    n = len(rows)
    fly(h, 40, 41, sent)
    assert h.spin_until(lambda: len(h.state_rows()[1]) > n)
    assert np.abs(h.state_rows()[1][-1, cols]).max() < moved
    assert t0 == T0


def test_services(make):
    h = make()
    res = h.call('start')
    assert not res.success and res.message == 'cannot start: no odometry yet on /uav1/odom'
    assert h.call('land').success is False
    sent = {}
    fly(h, 0, 2, sent)
    assert h.spin_until(lambda: h.last_status().startswith('HOLD output=on: first odometry'))
    res = h.call('hold')
    assert res.success and res.message.startswith('HOLD output=on: hold requested: holding (')
    res = h.call('reset_estimator')
    assert (res.success, res.message) == (False, "use_force_estimator is false: no estimator to reset")
    assert h.call('start').success and h.last_status().startswith('TRACKING')
    res = h.call('land')
    assert res.success and 'LANDING output=on: land requested: descending to z=0.00' in res.message
    # the vehicle follows the descent reference the node reports; 0.1 s steps of sim time
    labels, _ = h.state_rows()
    iz, it = labels.index('ref_z'), labels.index('t')
    p, q, vb, wb = flight_state(1)
    z, t = float(p[2]), h.now
    for _ in range(150):
        t += 0.1
        h.step(t, ((p[0], p[1], z), q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), settle=0.005)
        if h.last_status().startswith('IDLE'):
            break
        z = float(h.state_rows()[1][-1, iz])
    assert h.spin_until(lambda: h.last_status().startswith('IDLE output=off: landed at z=0.0'))
    rows = h.state_rows()[1]
    rows = rows[-40:]
    rate = np.diff(rows[:, iz]) / np.diff(rows[:, it])
    assert rate.min() >= -0.3 * (1 + 1e-6)  # land_speed_mps
    n = len(h.setpoints)
    h.step(t + 0.1, ((p[0], p[1], 0.0), q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    h.spin(0.05)
    assert len(h.setpoints) == n  # IDLE publishes nothing
    assert h.call('land').message == 'not flying (IDLE): nothing to land'


BAD = {  # name -> (how the bad message differs, the diagnostics reason key)
    'nan': (dict(p=(math.nan, 0.0, 1.0)), 'nan'),
    'non_unit_quaternion': (dict(q=(0.0, 0.0, 0.3, 1.1)), 'quaternion'),
    'future_stamp': (dict(dt=0.503), 'future'),
    'far_past_stamp': (dict(dt=-0.5), 'stale'),
    'frame_jump': (dict(p=(2.0, 0.0, 1.0)), 'jump'),
    'unknown_body_frame': (dict(child='uav7/base_link'), 'frame'),
}


@pytest.mark.parametrize('case', sorted(BAD))
def test_bad_odometry_is_dropped_with_a_diagnostic(make, case):
    change, reason = BAD[case]
    h = make()
    sent = {}
    h.t0 = started(h, sent)
    fly(h, 2, 10, sent)
    p, q, vb, wb = flight_state(10)
    t_bad = T0 + DT * 10 + change.get('dt', 0.0)
    h.send_odom(t_bad, change.get('p', p), change.get('q', q), vb, wb,
                **({'child': change['child']} if 'child' in change else {}))
    h.spin(0.01)
    h.set_clock(T0 + DT * 10)
    h.spin(0.01)
    # good odometry continues; run past the next whole second of sim time for diagnostics
    fly(h, 11, 11 + int(1.05 / DT) // 4, sent, t_of=lambda k: T0 + DT * 10 + 4 * DT * (k - 10))
    assert h.spin_until(lambda: h.diag_values().get(f'/uav1/odom rejected {reason}') == '1'), \
        h.diag_values()
    d = h.diag_values()
    assert d['_level'] == 1  # WARN
    assert all(not k.startswith('/uav1/odom rejected') or k.endswith(reason) for k in d)
    assert stamp_key(t_bad) not in sent  # (no good message shares the bad one's stamp)
    assert all(stamp_key(from_time(sp.header.stamp)) != stamp_key(t_bad) for sp in h.setpoints)
    assert h.requests == ['NONE'] and h.last_status().startswith('TRACKING output=on')
    # and every published setpoint still is the core's output for good odometry
    assert check_against_core(h, 'thrust_rates', sent, h.t0) >= 20


def test_core_error_withholds_instead_of_publishing(make):
    # a barrier V_theta (eps = 0.5) and an upside-down vehicle: xi = 1 - n^T n_cl > eps,
    # outside the law's domain (ControllerDomainError)
    h = make(params=['eps:=0.5'])
    sent = {}
    p, _, _, _ = flight_state(0)
    for k in range(0, 5):
        h.step(T0 + DT * k, (p, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    assert h.spin_until(lambda: h.last_request().startswith('HOLD: controller error:'))
    assert 'outside the barrier domain' in h.last_request()
    assert h.setpoints == [] and h.states == []


def test_parameters_cannot_change_after_start_up(make):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    h = make()
    client = h.node.create_client(SetParameters, '/uav1/tps_controller/set_parameters')
    assert h.spin_until(client.service_is_ready)
    req = SetParameters.Request(parameters=[Parameter(name='k_theta', value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=5.0))])
    fut = client.call_async(req)
    assert h.spin_until(fut.done)
    result = fut.result().results[0]
    assert not result.successful and 'read-only' in result.reason
    assert h.controller.get_parameter('k_theta').value == 1.0


@pytest.mark.parametrize('override, name', [
    ('mass:=-1.0', 'mass'),
    ('rate_hz:=200', 'rate_hz'),  # INTEGER where a DOUBLE is declared
    ('output_level:=attitude', 'output_level'),
    ('trajectory.type:=spiral', 'trajectory.type'),
    ('geofence_min:=[0.0, 0.0]', 'geofence_min'),
    ('system:=hexacopter', 'system'),
])
def test_bad_parameter_stops_start_up_naming_it(ros_env, override, name):
    args = ['--params-file', str(QUAD_YAML), '-r', '__ns:=/uav1', '-p', override]
    h = Harness(int(ros_env['ROS_DOMAIN_ID']), 'thrust_rates', args)
    try:
        with pytest.raises(ConfigError) as err:
            ControllerNode(context=h.context)
        assert err.value.name == name and f"parameter '{name}'" in str(err.value)
    finally:
        h.close()
