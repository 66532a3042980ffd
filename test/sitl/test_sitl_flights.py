"""SITL flights: every node a separate process (sil_plant, mocap_ingest, tps_controller,
mavlink_bridge, bag_record), real DDS on loopback, real MAVLink over UDP, run by tps_sitl
from the shipped scenario files; the metrics come from flight_report on the recorded bag.

Each test flies a derived scenario (``base:`` the shipped file) with a shorter circle so a
test stays near a minute of wall time: 25 s of trajectory, metrics after 15 s (the
in-process figures are over [30, 40] s; these laws settle within ~5 s, see
test_core_quadrotor / test_core_slung_load).

The shipped scenarios fly lock-step (tps_sim_bridge/sil/lockstep.py): the plant applies the
setpoint of each mocap frame at capture + lock_step_delay_s (10 ms) and waits for it, so the
transport is that fixed delay whatever the machine does. One flight of each kind (the
quadrotor circle at both levels, the slung load of Fig 2.10, the mocap dropout) runs beside a
busy loop that takes one of the two cores for the whole flight (``cpu_hog``): pass/fail must
not depend on how busy the machine is, and those show it; the others (the multi-vehicle and
saturated-law flights) run without it, which halves their wall time.

Tolerances against the in-process simulation (docs/thesis.md, results): the SITL loop adds what the
in-process one leaves out -- ArduCopter's attitude and rate loops between the force/rate
command and the motors (the thesis assumes the attitude follows instantly at the force
level), the 10 ms capture-to-setpoint delay, the 0.5 mm / 2 mrad mocap noise and the velocity
filter; see ``_tolerance``.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from support.ros_helpers import REPO, Proc
from tps_sim_bridge.bags import io as bag_io
from tps_sim_bridge.bags import metrics

pytestmark = pytest.mark.ros
SCENARIOS = REPO / 'config' / 'scenarios'
SPEED = os.environ.get('TPS_SITL_TEST_SPEED')   # real-time factor override; default: the scenario's

# the capture -> setpoint delay of the lock-step scenarios (their lock_step_delay_s, default)
LOCK_STEP_DELAY_S = 0.010
# in-process figures on the IRIS-like drag plant with the shipped compensation (docs/thesis.md,
# tested in test/sim/test_core_quadrotor_drag.py): torque level with the drag feedforward /
# rate level with feedforward and force estimator
INPROCESS_RMS_M = {'force': 0.23e-3, 'thrust_rates': 3.70e-3}
B_TRUE = 0.2


def _short(tmp_path, name, fly_s=25.0, settle_s=15.0, extra=None):
    """A scenario file deriving from the shipped one with a shorter fly step."""
    base = yaml.safe_load((SCENARIOS / f'{name}.yaml').read_text())
    mission = []
    for step in base.get('mission') or yaml.safe_load((SCENARIOS / base['base']).read_text())['mission']:
        if step['step'] == 'fly':
            step = {**step, 'duration_s': fly_s}
        mission.append(step)
    raw = {'base': str(SCENARIOS / f'{name}.yaml'), 'mission': mission,
           'report': {'settle_time_s': settle_s}, **(extra or {})}
    p = tmp_path / f'{name}.yaml'
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


@pytest.fixture
def cpu_hog():
    """A busy loop taking one core for the whole test (ended with the test)."""
    hog = subprocess.Popen([sys.executable, '-c', 'while True: pass'], stdin=subprocess.DEVNULL)
    yield hog
    hog.kill()
    hog.wait()


def _fly(tmp_path, ros_env, console_script, scenario, timeout=300, vehicles=1):
    out = tmp_path / 'out'
    speed = ['--speed', SPEED] if SPEED else []
    p = Proc([console_script('tps_sitl'), 'run', str(scenario), '--out', str(out), *speed,
              '--domain-id', ros_env['ROS_DOMAIN_ID']], ros_env, cwd=REPO)
    r = p.wait(timeout)
    print(r.stdout)
    result = json.loads((out / 'result.json').read_text())
    summary_path = out / 'report' / 'summary.json'
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    # it flew lock-step: the setpoints were in step, a wait gave up only where the stream ends
    # (landing, disarm) -- the plant never ran on without the chain mid-flight (the counts are
    # summed over the vehicles of a world)
    ls = result['run']['lock_step']
    assert ls and ls['setpoints'] > 0.4 * ls['frames'] and ls['timeouts'] <= 3 * vehicles \
        and ls['late'] <= 20 * vehicles, ls
    return r, result, summary, out


def _explain(r, result):
    return f"exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}\nmission log: {result['mission']['log'][-15:]}"


def _tolerance(level):
    """How far the SITL RMS may be from the in-process one (m), from the loop it adds.

    force: the thrust direction follows ArduCopter's attitude loop, a first-order lag of
    1/ATC_ANG_P (inner.ang_p of the plant YAML, 4.5 -> 0.22 s); on a circle of radius R and
    rate w the vehicle then trails by about R w / ATC_ANG_P (0.14 m) -- plus 1 cm.
    thrust_rates: no attitude loop; the lock-step's capture-to-setpoint delay (10 ms) and the
    emulated autopilot's 2.5 ms tick at the circle's speed R w: R w 0.0125 s (8 mm).
    """
    plant = yaml.safe_load((REPO / 'config' / 'sil_plant_quadrotor.yaml').read_text())['/**']['ros__parameters']
    traj = yaml.safe_load((REPO / 'config' / 'controller_quadrotor.yaml').read_text())['/**']['ros__parameters']['trajectory']
    speed = traj['radius'] * 2 * np.pi / traj['period']
    if level == 'force':
        return speed / plant['inner.ang_p'][0] + 0.01
    return speed * (LOCK_STEP_DELAY_S + 0.0025)


@pytest.mark.usefixtures('cpu_hog')
@pytest.mark.parametrize('level', ['force', 'thrust_rates'])
def test_quadrotor_circle(tmp_path, ros_env, console_script, level):
    r, result, s, out = _fly(tmp_path, ros_env, console_script, _short(tmp_path, f'quadrotor_circle_{level}'))
    assert r.returncode == 0, _explain(r, result)
    tr = s['vehicles']['/uav1']['tracking_error']
    tol = _tolerance(level)
    print(f'SITL circle {level}: RMS {1e3 * tr["rms_m"]:.1f} mm, max {1e3 * tr["max_m"]:.1f} mm '
          f'(in process {1e3 * INPROCESS_RMS_M[level]:.2f} mm, tolerance {1e3 * tol:.0f} mm)')
    assert tr['tracked_body'] == '/uav1' and tr['samples'] > 1000
    # the same metric as the in-process simulation, within what the SITL loop adds
    assert abs(tr['rms_m'] - INPROCESS_RMS_M[level]) < tol
    assert tr['rms_per_axis_m'][2] < 0.01          # altitude: the thrust path is exact
    sp = s['vehicles']['/uav1']['setpoints']
    assert sp['rate_hz'] > 150                      # the controller's 200 Hz arrived
    assert result['mission']['completed'] and result['mission']['disarmed']
    if level == 'thrust_rates':
        # the plant's rotor drag, identified back from the flight's bag (bags/drag_fit.py)
        from tps_sim_bridge.bags.drag_fit import fit_bag
        plant = yaml.safe_load((REPO / 'config' / 'sil_plant_quadrotor.yaml').read_text())['/**']['ros__parameters']
        fit = fit_bag(out / 'bag', '/uav1', mass=plant['vehicle.mass'], start_s=10.0)
        print(f'rotor drag from the bag: {np.round(fit.d, 4)} (plant {plant["realism.rotor_drag"]})')
        assert np.allclose(fit.d[:2], plant['realism.rotor_drag'][:2], rtol=0.1)


@pytest.mark.parametrize('engine', ['model', 'mujoco'])
def test_two_quadrotors_in_one_world(tmp_path, ros_env, console_script, engine):
    """Two quadrotors in one sil_plant world (two_quadrotors_circle.yaml), each its own
    emulated ArduCopter, MAVLink link, controller and bridge, half a circle apart: each tracks
    as one vehicle alone does (the thrust_rates tolerance), the two alike, never closer than
    1.5 m."""
    name = 'two_quadrotors_circle' + ('_mujoco' if engine == 'mujoco' else '')
    r, result, s, _ = _fly(tmp_path, ros_env, console_script, _short(tmp_path, name), vehicles=2)
    assert r.returncode == 0, _explain(r, result)
    rms = {}
    for ns in ('/uav1', '/uav2'):
        tr = s['vehicles'][ns]['tracking_error']
        assert tr['tracked_body'] == ns and tr['samples'] > 1000
        assert abs(tr['rms_m'] - INPROCESS_RMS_M['thrust_rates']) < _tolerance('thrust_rates'), (ns, tr)
        assert s['vehicles'][ns]['setpoints']['rate_hz'] > 150
        rms[ns] = tr['rms_m']
    print(f'SITL two quadrotors ({engine}): RMS {1e3 * rms["/uav1"]:.1f} / {1e3 * rms["/uav2"]:.1f} mm, '
          f'least separation {s["group"]["min_separation_m"]:.2f} m')
    assert abs(rms["/uav1"] - rms["/uav2"]) < 2e-3        # the same flight, mirrored
    assert s['group']['pair'] == '/uav1-/uav2' and s['group']['min_separation_m'] > 1.5
    m = result['mission']
    assert m['completed'] and m['disarmed'] and set(m['vehicles']) == {'uav1', 'uav2'}
    assert all(v['completed'] for v in m['vehicles'].values())


def _inprocess_two_quad_load(fly_s, settle_s):
    """The two-quadrotor flight in process on the thesis's force-input model (2.7.7), with what
    the SITL loop adds: each vehicle's attitude loop as the scenario plant's first-order model
    (2.5.26) (inner.k_theta_bar) and the lock-step's capture-to-setpoint delay, at the mocap
    rate; the controller's parameters from the scenario, from rest at the circle's centre with
    the cables at theta_star (where the SITL hold leaves them). (RMS, max) of the load error
    over [settle_s, fly_s] (m)."""
    from tps_control import trajectories
    from tps_control.two_quad_load import TwoQuadLoadController, TwoQuadLoadParams
    from tps_sim_bridge.plant.two_quad_point import TwoQuadPointModel
    from tps_sim_bridge.sil.closed_loop import fly_two_quad_load
    scn = yaml.safe_load((SCENARIOS / 'two_quadrotors_load.yaml').read_text())
    plant_p, over = scn['nodes']['plant']['parameters'], scn['nodes']['controller']['parameters']
    ctl = yaml.safe_load((REPO / 'config' / 'controller_two_quad_load.yaml').read_text())['/**']['ros__parameters']
    assert plant_p['inner.attitude_model'] == 'first_order' and plant_p['load.mass'] == ctl['load_mass']
    prm = TwoQuadLoadParams(M1=ctl['mass'], M2=ctl['vehicle2_mass'], m=ctl['load_mass'], L1=ctl['cable_length'],
                            L2=ctl['cable2_length'], w1=ctl['load_share'], w2=1.0 - ctl['load_share'])
    tr = ctl['trajectory']
    center = np.array(over['trajectory.center'], float)
    circle = trajectories.Circle(center=center, radius=tr['radius'], period=tr['period'],
                                 ramp_time=over['trajectory.ramp_time'])
    th = math.radians(ctl['cable_angle_deg'] / 2)
    n1, n2 = np.array((-math.sin(th), 0.0, math.cos(th))), np.array((math.sin(th), 0.0, math.cos(th)))
    y0 = np.concatenate((center, np.zeros(3), center + prm.L1 * n1, np.zeros(3), center + prm.L2 * n2, np.zeros(3)))
    model = TwoQuadPointModel(prm, y0, k_theta_bar=plant_p['inner.k_theta_bar'])
    log = fly_two_quad_load(TwoQuadLoadController(prm, circle, cable_angle=math.radians(ctl['cable_angle_deg'])),
                            model, fly_s, control_rate=200.0, physics_step=2.5e-3, log_every=2,
                            command_delay_s=LOCK_STEP_DELAY_S)
    return log.rms_position_error(settle_s, fly_s), log.max_position_error(settle_s, fly_s)


# what the SITL loop adds beyond that reference: the rigid-body vehicles under the emulated
# ArduCopter (thrust mapping, its tick), the mocap chain: 15 mm either side, as for Fig 2.10
TWO_QUAD_SITL_MARGIN_M = 0.015


def test_two_quadrotors_carry_one_load_with_one_controller(tmp_path, ros_env, console_script):
    """two_quadrotors_load.yaml: two emulated ArduCopters and bridges, ONE tps_controller
    (system two_quad_load) flying both through their force setpoints; they lift the load off
    the ground and fly it on the ramped circle of Fig 2.26 with the cables 30 deg apart. The
    load's RMS error is the in-process reference's (same attitude-loop model, same delay)
    within the margin; the cables keep their angle; the vehicles never come closer than the
    law's own 0.62 m minus the take-off's pull-in."""
    fly_s, settle_s = 30.0, 20.0
    scn = _short(tmp_path, 'two_quadrotors_load', fly_s, settle_s)
    r, result, s, _ = _fly(tmp_path, ros_env, console_script, scn, timeout=600, vehicles=2)
    assert r.returncode == 0, _explain(r, result)
    tr = s['vehicles']['/uav1']['tracking_error']
    rms_ip, max_ip = _inprocess_two_quad_load(fly_s, settle_s)
    print(f'SITL two quadrotors, one load: load RMS {1e3 * tr["rms_m"]:.1f} mm, max {1e3 * tr["max_m"]:.1f} mm '
          f'(in process, same attitude loop and delay: {1e3 * rms_ip:.1f} / {1e3 * max_ip:.1f} mm); least '
          f'separation {s["group"]["min_separation_m"]:.2f} m')
    assert tr['tracked_body'] == '/load' and tr['samples'] > 1000
    assert abs(tr['rms_m'] - rms_ip) < TWO_QUAD_SITL_MARGIN_M
    assert s['group']['min_separation_m'] > 0.5
    assert result['mission']['completed'] and result['mission']['disarmed']


def _spread_deg(fl, agents, t):
    """Largest angle between the synchronized directions of ``agents`` at sim time t (their
    newest sync messages at or before t)."""
    dirs = []
    for ns in agents:
        st, d = fl.sync[ns]
        dirs.append(d[max(0, int(np.searchsorted(st, t, side='right')) - 1)])
    return max(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))) for a in dirs for b in dirs)


@pytest.mark.parametrize('law', ['s2', 'so3'])
def test_six_attitude_stands_synchronize_and_survive_a_silent_neighbour(tmp_path, ros_env, console_script, law):
    """sync_six_stands.yaml: six stands, each its own sync_agent (kinematic S2 on a cycle; and
    the SO(3) law) and bridge, through the emulated ArduCopter's rate loop. The thrust axes
    align from 58 deg apart; while stand4 is silent (its mocap dark for 5 s) the other five --
    a path, still connected -- keep converging among themselves; at the end all six agree
    within 2 deg (SO(3): the whole attitudes)."""
    from tps_sim_bridge.bags import extract
    name = 'sync_six_stands' + ('_so3' if law == 'so3' else '')
    r, result, s, out = _fly(tmp_path, ros_env, console_script, SCENARIOS / f'{name}.yaml', vehicles=6)
    assert r.returncode == 0, _explain(r, result)
    di = s['synchronization']['directions']
    assert di['agents'] == [f'/stand{i}' for i in range(1, 7)]
    assert di['initial_max_deg'] > 40.0 and di['final_max_deg'] < 2.0, di
    fl = extract.load(out / 'bag')
    scn = yaml.safe_load((SCENARIOS / 'sync_six_stands.yaml').read_text())
    fault = scn['faults'][0]
    start, end = fault['start_s'], fault['start_s'] + fault['duration_s']
    st4 = fl.sync['/stand4'][0]
    assert not np.any((st4 > start + 0.1) & (st4 < end - 0.1))          # it was silent
    rest = [f'/stand{i}' for i in (1, 2, 3, 5, 6)]
    a, b = _spread_deg(fl, rest, start), _spread_deg(fl, rest, end)
    print(f'SITL six stands ({law}): {di["initial_max_deg"]:.1f} deg -> {di["final_max_deg"]:.2f} deg; the other five '
          f'while stand4 was silent: {a:.2f} -> {b:.2f} deg')
    assert b < a or b < 1.0                                                # the path kept converging
    if law == 'so3':
        assert s['synchronization']['final_max_angle_rad'] < np.radians(2.0)
    assert result['mission']['completed']


def test_ten_stands_synchronize_with_the_torque_law_through_the_plant_torque_input(tmp_path, ros_env, console_script):
    """sync_ten_stands_torque.yaml: Fig 3.19's graph, (3.4.34) per agent, the torques straight
    to the plant's torque input (no autopilot: ArduPilot has none). The thrust axes align from
    40-53 deg apart (the first messages may see some already turning); every torque sent stays
    within the bound (3.4.35) of the agent's own edges (Fig 3.20's tan_squared on edge 1,
    linear elsewhere), taken over the widest angle any two stands had in the flight."""
    from tps_sim_bridge.bags import io as bio
    from tps_sync.torque import linear, tan_squared, torque_bound
    r, result, s, out = _fly(tmp_path, ros_env, console_script, SCENARIOS / 'sync_ten_stands_torque.yaml',
                             vehicles=10)
    assert r.returncode == 0, _explain(r, result)
    di = s['synchronization']['directions']
    assert len(di['agents']) == 10 and di['initial_max_deg'] > 30.0 and di['final_max_deg'] < 2.0, di
    scn = yaml.safe_load((SCENARIOS / 'sync_ten_stands_torque.yaml').read_text())
    p = scn['nodes']['sync']['parameters']
    worst, dirs = {}, {}
    for rec in bio.read(out / 'bag'):
        a = rec.topic.split('/')[1]
        if rec.topic.endswith('/torque_command'):
            t = rec.decode().wrench.torque
            worst[a] = max(worst.get(a, 0.0), float(np.linalg.norm((t.x, t.y, t.z))))
        elif rec.topic.endswith('/sync/attitude'):
            m = rec.decode()
            dirs.setdefault(a, {})[(m.header.stamp.sec, m.header.stamp.nanosec)] = (
                m.pose.position.x, m.pose.position.y, m.pose.position.z)
    assert len(worst) == 10
    # the widest any two stands ever were (the sync messages' directions, frame by frame): the
    # envelope within which tan_squared edge 1's slope is bounded
    frames = set.intersection(*(set(d) for d in dirs.values()))
    s_max = max(1.0 - min(float(np.dot(dirs[a][f], dirs[b][f])) for a in dirs for b in dirs) for f in frames)
    assert len(frames) > 1000 and s_max < 1.0
    for v in scn['vehicles']:
        a, q = v['name'], {**p, **v['nodes']['sync']['parameters']}
        n = len(q['neighbours'])
        kinds = q.get('edge_distances', [q['distance']] * n)
        gammas = q.get('edge_distance_gammas', [q['distance_gamma']] * n)
        bound = torque_bound([(linear if k == 'linear' else tan_squared)(g) for k, g in zip(kinds, gammas)],
                             q['k_omega'], q['sigma_x'], s_max=s_max)
        assert worst[a] <= bound + 1e-9, (a, worst[a], bound)
    print(f'SITL ten stands, torque law: {di["initial_max_deg"]:.1f} -> {di["final_max_deg"]:.2f} deg; largest '
          f'torque {max(worst.values()):.3f} N m (stand1: {worst["stand1"]:.3f}, edge 1 tan_squared; widest '
          f'pair {math.degrees(math.acos(1 - s_max)):.1f} deg)')


def test_three_hovering_quadrotors_align_their_headings(tmp_path, ros_env, console_script):
    """sync_headings.yaml: each vehicle's sync_agent (law heading, from relative headings only)
    drives its tps_controller's yaw reference (yaw_reference_topic) while it hovers: from 126 deg
    apart to within 2 deg, measured while hovering (the fly step's end)."""
    from tps_control.geometry import heading
    from tps_sim_bridge.bags import extract
    r, result, s, out = _fly(tmp_path, ros_env, console_script, SCENARIOS / 'sync_headings.yaml', vehicles=3)
    assert r.returncode == 0, _explain(r, result)
    fl = extract.load(out / 'bag')

    def spread(t):
        hs = [heading(o.R[min(int(np.searchsorted(o.stamp, t)), len(o.stamp) - 1)]) for o in fl.odom.values()]
        return max(abs(np.degrees(np.remainder(a - b + np.pi, 2 * np.pi) - np.pi)) for a in hs for b in hs)

    fly = next(st for st in result['mission']['vehicles']['uav1']['steps'] if st['step'] == 'fly')
    first = min(o.stamp[0] for o in fl.odom.values())
    print(f'SITL headings: {spread(first):.1f} deg at the start, {spread(fly["end_s"]):.2f} deg at the end '
          f'of the hover')
    assert spread(first) > 100.0 and spread(fly['end_s']) < 2.0
    assert len(fl.odom) == 3 and all(ns in fl.sync for ns in ('/uav1', '/uav2', '/uav3'))


def _inprocess_fig_2_10(fly_s, settle_s, delay_s=0.0):
    """The same flight in process, with what the SITL plant and mocap add that the thesis's
    Fig 2.10 leaves out: the scenario's attitude inner loop (2.5.26) with its k_theta_bar,
    and the mocap chain (0.5 mm noise, mocap_ingest's velocity filters); ``delay_s`` of
    transport between measurement and plant. (RMS load error over [settle_s, fly_s] of
    trajectory time, final b_hat.)"""
    from tps_control import trajectories
    from tps_control.disturbance import ThrustDisturbanceEstimator
    from tps_control.slung_load import SlungLoadController, SlungLoadParams
    from tps_sim_bridge.sil.closed_loop import MocapMeasurement, fly_slung_load
    from tps_sim_bridge.plant.slung_load import SlungLoadPlant, SlungLoadState
    scn = yaml.safe_load((SCENARIOS / 'slung_load_circle.yaml').read_text())
    plant_p = scn['nodes']['plant']['parameters']
    assert plant_p['inner.attitude_model'] == 'first_order'
    ctl = yaml.safe_load((REPO / 'config' / 'controller_slung_load.yaml').read_text())['/**']['ros__parameters']
    prm = SlungLoadParams(M=ctl['mass'], m=plant_p['load.mass'], L=plant_p['load.cable_length'])
    tr = ctl['trajectory']
    circle = trajectories.Circle(center=(0.0, 0.0, 0.0), radius=tr['radius'], period=tr['period'])
    est = ThrustDisturbanceEstimator(ctl['estimator_k_b'], ctl['estimator_eps'], ctl['estimator_b_max'],
                                     regressor=ctl['estimator_regressor'])
    plant = SlungLoadPlant(prm, SlungLoadState.hanging((0, 0, 0), prm.L), disturbance=B_TRUE,
                           k_theta_bar=plant_p['inner.k_theta_bar'])
    log = fly_slung_load(SlungLoadController(prm, circle, estimator=est), plant, fly_s,
                         mocap=MocapMeasurement(2), command_delay_s=delay_s)
    return log.rms_position_error(settle_s, fly_s), float(log.b_hat[-1])


# SITL adds the lock-step's capture-to-setpoint delay to that in-process loop (in process the
# RMS grows by 2.5 mm per ms of command delay: 113 / 137 / 162 mm at 0 / 10 / 20 ms), so the
# reference is the in-process flight with that delay; what is left are the emulated
# ArduCopter's thrust mapping and its tick: 15 mm either side.
FIG_2_10_SITL_MARGIN_M = 0.015


@pytest.mark.usefixtures('cpu_hog')
def test_slung_load_circle_fig_2_10(tmp_path, ros_env, console_script):
    fly_s, settle_s = 25.0, 15.0
    scn = _short(tmp_path, 'slung_load_circle', fly_s, settle_s,
                 extra={'report': {'settle_time_s': settle_s, 'b_true': [B_TRUE]}})
    r, result, s, _ = _fly(tmp_path, ros_env, console_script, scn)
    assert r.returncode == 0, _explain(r, result)
    v = s['vehicles']['/uav1']
    tr, es = v['tracking_error'], v['estimator']
    rms_0, _ = _inprocess_fig_2_10(fly_s, settle_s)
    rms_ip, b_ip = _inprocess_fig_2_10(fly_s, settle_s, LOCK_STEP_DELAY_S)
    print(f'SITL Fig 2.10: load RMS {1e3 * tr["rms_m"]:.1f} mm (in process, same inner loop and mocap: '
          f'{1e3 * rms_ip:.1f} mm with the {1e3 * LOCK_STEP_DELAY_S:.0f} ms lock-step delay, '
          f'{1e3 * rms_0:.1f} mm without; thesis loop: 4.9 mm), b_hat {es["final_b_hat"]} (in process '
          f'{b_ip:.3f}, true {B_TRUE}), cable std {v["cable_angles"]["std_max_deg"]:.1f} deg')
    assert tr['tracked_body'] == '/load' and tr['samples'] > 1000
    assert abs(tr['rms_m'] - rms_ip) < FIG_2_10_SITL_MARGIN_M
    # b_hat also absorbs the bridge's thrust-model mismatch with the plant: 0.05 N
    assert abs(es['final_b_hat'][0] - B_TRUE) < 0.05
    assert result['mission']['completed'] and result['mission']['disarmed']


def _inprocess_fig_2_19(fly_s, settle_s, engine='model', delay_s=LOCK_STEP_DELAY_S, seed=0):
    """Fig 2.19 in process with what the SITL loop adds to the thesis's (where the quadrotor's
    rotation is an input): the scenario's plant -- the rigid-body quadrotor and its manipulator on
    ``engine`` (world_build's entry), the thrust disturbance -- the emulated autopilot's rate loop
    with the plant's gains (400 Hz, physics 1200 Hz), the mocap chain (0.5 mm noise and
    mocap_ingest's velocity filter, both bodies) and ``delay_s`` from capture to the plant; the
    controller is the node's adapter built from the scenario's controller parameters, TRACKING
    from t = 0 at rest at the circle's centre (sil.manipulator_loop). Returns (RMS, max |P - P*|
    m, RMS, max |n - n*|, final b_hat N, RMS of b_hat - b N) over [settle_s, fly_s] of trajectory
    time."""
    from tps_control.app.config import load_config
    from tps_control.app.supervisor import TRACKING_MODE
    from tps_control.app.systems import adapter_class
    from tps_shell.params import collect
    from tps_sim_bridge.plant.backends import make_backend
    from tps_sim_bridge.plant.quadrotor import QuadrotorState
    from tps_sim_bridge.sil import plant_params, world_build
    from tps_sim_bridge.sil.closed_loop import MocapMeasurement
    from tps_sim_bridge.sil.manipulator_loop import fly_manipulator_rate_loop
    from tps_sim_bridge.sitl import scenario as sc
    scn = sc.load(SCENARIOS / 'manipulator_circle.yaml')
    by = {s.executable: s for s in sc.build_nodes(scn, REPO, {n: 40000 + i for i, n in enumerate(sc.link_names(scn))})}
    p = plant_params.check(collect(plant_params.specs(), by['sil_plant'].parameters))
    ctl = by['tps_controller']
    adapter_cls = adapter_class(ctl.parameters['system'])
    adapter = adapter_cls(load_config(ctl.parameters, adapter_cls.params, ctl.namespace))
    adapter.set_mode(TRACKING_MODE)
    entry = world_build.entries(p)[0]
    center = np.array(ctl.parameters['trajectory.center'], float)
    plant = make_backend(engine, 'manipulator', params=entry.params, state=QuadrotorState(p=center), **entry.load)
    log = fly_manipulator_rate_loop(adapter.core, plant, fly_s, inner=world_build._inner(p),
                                    disturbance=p['realism.thrust_disturbance'], physics_rate_hz=p['physics_rate_hz'],
                                    autopilot_rate_hz=p['autopilot_rate_hz'], delay_s=delay_s,
                                    mocap=MocapMeasurement(2, position_noise_m=p['mocap.position_noise_m'], seed=seed))
    w = log.window(settle_s, fly_s)
    en, bh = log.orientation_error()[w], log.command_field('b_hat')
    b = p['realism.thrust_disturbance']
    return (log.rms_position_error(settle_s, fly_s), log.max_position_error(settle_s, fly_s),
            float(np.sqrt(np.mean(en ** 2))), float(en.max()), float(bh[-1]), float(np.sqrt(np.mean((bh[w] - b) ** 2))))


# What the SITL loop has beyond that in-process one: ArduCopter's estimate (yaw from external
# navigation), MAVLink's float32 and the thrust curve's round trip, the mocap's 2 mrad attitude
# noise in R (the body rates and the heading loop), the take-off's leftover motion at the start
# and b_hat's reset a few frames before it. In process the figures move by 0.3 mm and 0.0004 in
# |n - n*| from one mocap noise seed to the next, and the first SITL flights were within 0.5 mm
# and 0.001 of them: the margins are 10 % of the figures (RMS 47 mm, |n - n*| 0.066), the maxima
# twice that, b_hat (swinging +-0.08 N about b with the 10 s swing) 0.02 N in RMS and 0.05 N at
# the end.
FIG_2_19_MARGINS = {'rms_m': 0.005, 'max_m': 0.015, 'n_rms': 0.007, 'n_max': 0.025, 'b_rms': 0.02, 'b_final': 0.05}


@pytest.mark.parametrize('engine', ['model', 'mujoco'])
def test_manipulator_circle_fig_2_19(tmp_path, ros_env, console_script, request, engine):
    """manipulator_circle.yaml: the quadrotor circles while its manipulator swings (Fig 2.19),
    thrust + body rates through the emulated ArduCopter, the manipulator's torque to the plant's
    joint input, lock-step waiting for both answers of each frame. Its figures against the same
    flight in process (_inprocess_fig_2_19: same engine, plant, rate loop, mocap chain and
    lock-step delay), within FIG_2_19_MARGINS. The busy loop runs beside the model flight."""
    if engine == 'model':
        request.getfixturevalue('cpu_hog')
    fly_s, settle_s = 25.0, 15.0
    name = 'manipulator_circle' + ('_mujoco' if engine == 'mujoco' else '')
    scn = _short(tmp_path, name, fly_s, settle_s, extra={'report': {'settle_time_s': settle_s, 'b_true': [0.1]}})
    r, result, s, out = _fly(tmp_path, ros_env, console_script, scn)
    assert r.returncode == 0, _explain(r, result)
    v = s['vehicles']['/uav1']
    tr, ori, es = v['tracking_error'], v['orientation_error'], v['estimator']
    rms, mx, n_rms, n_max, b_fin, b_rms = _inprocess_fig_2_19(fly_s, settle_s, engine)
    rms_0, _, n_rms_0, *_ = _inprocess_fig_2_19(fly_s, settle_s, engine, delay_s=0.0)
    print(f'SITL Fig 2.19 ({engine}): |P - P*| RMS {1e3 * tr["rms_m"]:.1f} mm, max {1e3 * tr["max_m"]:.1f} mm '
          f'(in process {1e3 * rms:.1f} / {1e3 * mx:.1f} mm with the {1e3 * LOCK_STEP_DELAY_S:.0f} ms delay, '
          f'{1e3 * rms_0:.1f} mm without; thesis loop at 200 Hz: ~12 mm); |n - n*| RMS {ori["rms"]:.4f}, max '
          f'{ori["max"]:.4f} (in process {n_rms:.4f} / {n_max:.4f}, {n_rms_0:.4f} without the delay); b_hat final '
          f'{es["final_b_hat"][0]:.3f} N, RMS error {es["rms_error_after_settle"]:.3f} N (in process {b_fin:.3f} / '
          f'{b_rms:.3f}, b = 0.1 N)')
    assert tr['tracked_body'] == '/uav1' and tr['samples'] > 1000 and ori['samples'] > 1000
    mg = FIG_2_19_MARGINS
    assert abs(tr['rms_m'] - rms) < mg['rms_m'] and abs(tr['max_m'] - mx) < mg['max_m']
    assert abs(ori['rms'] - n_rms) < mg['n_rms'] and abs(ori['max'] - n_max) < mg['n_max']
    assert abs(es['rms_error_after_settle'] - b_rms) < mg['b_rms'] and abs(es['final_b_hat'][0] - b_fin) < mg['b_final']
    assert v['setpoints']['tracking_rate_hz'] > 190           # a setpoint (and a joint torque) per frame
    # the joint torques reached the plant: the bag's /uav1/joint_torque carries one per setpoint
    assert s['topics']['/uav1/joint_torque']['count'] > 0.95 * s['topics']['/uav1/setpoint/thrust_rates']['count']
    assert result['mission']['completed'] and result['mission']['disarmed']


# 2.5.7: the thesis's flights (real IRIS+, real mocap) had a cable-angle std of about 3.2 deg
# on the square and 5 deg on the circle (1.6 deg for perfect tracking of the circle); the
# in-process runs (attitude model k_theta_bar = 5 1/s, no noise) 0.64 and 1.84 deg.
THESIS_CABLE_STD_DEG = {'load_square': 3.2, 'load_circle': 5.0}


@pytest.mark.parametrize('name', ['load_hover_pushes', 'load_square', 'load_circle'])
def test_saturated_load_experiments_of_2_5_7(tmp_path, ros_env, console_script, name):
    """The three experiments of 2.5.7 through every node with the saturated law, behind the
    emulated ArduCopter attitude loop (the delay Theorem 2.5.3 is about). Hover and square
    fly the shipped mission; the circle a 25 s one (metrics after 15 s)."""
    scn = _short(tmp_path, name) if name == 'load_circle' else SCENARIOS / f'{name}.yaml'
    r, result, s, _ = _fly(tmp_path, ros_env, console_script, scn, timeout=400)
    assert r.returncode == 0, _explain(r, result)
    v = s['vehicles']['/uav1']
    tr, cb = v['tracking_error'], v['cable_angles']
    print(f'SITL 2.5.7 {name}: load RMS {1e3 * tr["rms_m"]:.1f} mm, max {1e3 * tr["max_m"]:.1f} mm, '
          f'cable-angle std x {cb["std_x_deg"]:.2f} y {cb["std_y_deg"]:.2f} deg, max {cb["max_total_deg"]:.1f} deg '
          f'(thesis flights: {THESIS_CABLE_STD_DEG.get(name, "-")} deg)')
    assert tr['tracked_body'] == '/load' and tr['samples'] > 1000
    assert result['mission']['completed'] and result['mission']['disarmed']
    if name == 'load_hover_pushes':
        # three pushes (load x, load y, vehicle x): the swing is damped, the load returns
        assert cb['max_total_deg'] < 15.0 and tr['max_m'] < 0.3
        assert tr['rms_m'] < 0.05
    else:
        assert cb['std_max_deg'] < THESIS_CABLE_STD_DEG[name]
        assert tr['rms_m'] < 0.2


def _stamps(bag, topic, clock=False):
    """Header stamps (or /clock values) of a recorded topic (s)."""
    out = []
    for rec in bag_io.read(bag, only=[topic]):
        m = rec.decode()
        t = m.clock if clock else m.header.stamp
        out.append(t.sec + 1e-9 * t.nanosec)
    return np.array(out)


@pytest.mark.usefixtures('cpu_hog')
def test_mocap_dropout_lands_through_the_failsafe_ladder(tmp_path, ros_env, console_script):
    r, result, s, out = _fly(tmp_path, ros_env, console_script, SCENARIOS / 'quadrotor_mocap_dropout.yaml')
    assert r.returncode == 0, _explain(r, result)
    mis = result['mission']
    assert mis['failsafe_land'] and mis['disarmed'] and mis['final_altitude_m'] < 0.1
    # the ladder acted within the dropout window [30, 31] s (sim), after tracking was lost
    assert 30.0 < mis['failsafe_land_t_s'] < 31.0, mis['failsafe_land_t_s']
    land = [e for e in s['events'] if e['topic'] == '/uav1/mavlink/failsafe' and '-> LAND' in e['text']]
    assert land and 'mocap' in land[0]['text'], s['events']
    lost = [e for e in s['events'] if e['topic'] == '/uav1/tracking_lost']
    assert lost, 'the report shows tracking_lost going true'
    bag = out / 'bag'
    # the injected gap: the mocap stream of uav1 stops for the 1 s window
    pose = _stamps(bag, '/mocap/uav1/pose')
    g = metrics.gaps(pose)
    assert g['gaps'] == 1 and 0.95 < g['longest_s'] < 1.1, g
    assert 29.9 < g['first_at'] < 30.05, g          # the last capture before the window
    # no other gap: the sim clock and the plant's ground truth run through it
    for topic, clock in (('/clock', True), ('/uav1/ground_truth', False)):
        st = _stamps(bag, topic, clock)
        assert st[-1] - st[0] > 20.0
        gg = metrics.gaps(st)
        assert gg['gaps'] == 0, (topic, gg)
    counts = s['dropped']['recorder']
    assert all(c['write_failed'] + c['dds_lost'] == 0 for c in counts.values()), counts
