"""SITL flights: every node a separate process (sil_plant, mocap_ingest, tps_controller,
mavlink_bridge, bag_record), real DDS on loopback, real MAVLink over UDP, run by tps_sitl
from the shipped scenario files; the metrics come from flight_report on the recorded bag.

Each test flies a derived scenario (``base:`` the shipped file) with a shorter circle so a
test stays near a minute of wall time: 25 s of trajectory, metrics after 15 s (the
in-process figures are over [30, 40] s; these laws settle within ~5 s, see
test_core_quadrotor / test_core_slung_load).

They fly at real-time factor 1 (TPS_SITL_TEST_SPEED overrides): at 2 the five processes
saturate this 2-core machine and a descheduled mocap_ingest starves the failsafe ladder.

Tolerances against the in-process simulation (README "Results"): the SITL loop adds what the
in-process one leaves out -- ArduCopter's attitude and rate loops between the force/rate
command and the motors (the thesis assumes the attitude follows instantly at the force
level), MAVLink and DDS transport (5-20 ms median), the mocap's 5 ms latency, 0.5 mm / 2 mrad
noise and the velocity filter; see ``_tolerance``.
"""
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_helpers import REPO, Proc
from tps_sim_bridge.bags import io as bag_io
from tps_sim_bridge.bags import metrics

pytestmark = pytest.mark.ros
SCENARIOS = REPO / 'config' / 'scenarios'
SPEED = os.environ.get('TPS_SITL_TEST_SPEED', '1.0')   # real-time factor of the test flights

# in-process figures (README "Results", tested in test_closed_loop*/test_core_*)
INPROCESS_RMS_M = {'force': 0.047e-3, 'thrust_rates': 3.77e-3}   # torque level / rate level
INPROCESS_FIG_2_10_RMS_M = 4.9e-3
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


def _fly(tmp_path, ros_env, console_script, scenario, timeout=240):
    out = tmp_path / 'out'
    p = Proc([console_script('tps_sitl'), 'run', str(scenario), '--out', str(out), '--speed', SPEED,
              '--domain-id', ros_env['ROS_DOMAIN_ID']], ros_env, cwd=REPO)
    r = p.wait(timeout)
    print(r.stdout)
    result = json.loads((out / 'result.json').read_text())
    summary_path = out / 'report' / 'summary.json'
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return r, result, summary, out


def _explain(r, result):
    return f"exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}\nmission log: {result['mission']['log'][-15:]}"


def _tolerance(level):
    """How far the SITL RMS may be from the in-process one (m), from the loop it adds.

    force: the thrust direction follows ArduCopter's attitude loop, a first-order lag of
    1/ATC_ANG_P (inner.ang_p of the plant YAML, 4.5 -> 0.22 s); on a circle of radius R and
    rate w the vehicle then trails by about R w / ATC_ANG_P (0.14 m) -- plus 1 cm.
    thrust_rates: no attitude loop; the transport and mocap delays (~15 ms measured median
    setpoint latency + 5 ms mocap) at the circle's speed R w: R w 0.025 s (16 mm).
    """
    plant = yaml.safe_load((REPO / 'config' / 'sil_plant_quadrotor.yaml').read_text())['/**']['ros__parameters']
    traj = yaml.safe_load((REPO / 'config' / 'controller_quadrotor.yaml').read_text())['/**']['ros__parameters']['trajectory']
    speed = traj['radius'] * 2 * np.pi / traj['period']
    if level == 'force':
        return speed / plant['inner.ang_p'][0] + 0.01
    return speed * 0.025


@pytest.mark.parametrize('level', ['force', 'thrust_rates'])
def test_quadrotor_circle(tmp_path, ros_env, console_script, level):
    r, result, s, _ = _fly(tmp_path, ros_env, console_script, _short(tmp_path, f'quadrotor_circle_{level}'))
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


@pytest.mark.xfail(strict=True, reason='known: the Fig 2.10 law at the thesis gains (v_theta = v_omega = 50) '
                   'does not hold the load behind the emulated attitude loop + transport delay: the load '
                   'lags, b_hat runs to the wrong sign, the geofence aborts (README, tps_sitl)')
def test_slung_load_circle_fig_2_10(tmp_path, ros_env, console_script):
    scn = _short(tmp_path, 'slung_load_circle', extra={'report': {'settle_time_s': 15.0, 'b_true': [B_TRUE]}})
    r, result, s, _ = _fly(tmp_path, ros_env, console_script, scn)
    assert r.returncode == 0, _explain(r, result)
    v = s['vehicles']['/uav1']
    tr, es = v['tracking_error'], v['estimator']
    print(f'SITL Fig 2.10: load RMS {1e3 * tr["rms_m"]:.1f} mm (in process 4.9 mm), '
          f'b_hat {es["final_b_hat"]} (true {B_TRUE})')
    assert tr['tracked_body'] == '/load'
    assert abs(tr['rms_m'] - INPROCESS_FIG_2_10_RMS_M) < 0.03
    # b_hat also absorbs the bridge's thrust-model mismatch with the plant: 0.05 N
    assert abs(es['final_b_hat'][0] - B_TRUE) < 0.05


def _stamps(bag, topic, clock=False):
    """Header stamps (or /clock values) of a recorded topic (s)."""
    out = []
    for rec in bag_io.read(bag, only=[topic]):
        m = rec.decode()
        t = m.clock if clock else m.header.stamp
        out.append(t.sec + 1e-9 * t.nanosec)
    return np.array(out)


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
