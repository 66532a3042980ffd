"""flight_report on a synthetic slung-load flight whose metrics are known by construction
(test/flight_bag.py), on a bag with odometry only, and the metric functions on known truth."""
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from support import flight_bag as fb
from support.ros_helpers import Proc
from tps_sim_bridge.bags import io, metrics


@pytest.fixture(scope='module')
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp('report')
    bag = fb.write(d / 'flight')
    from support.ros_helpers import console_script
    r = Proc([console_script('flight_report'), bag, '--out', d / 'out', '--settle-time', '5',
              '--b-true', '0.2', '--progress'], env=None).wait(120)
    assert r.returncode == 0, r.stdout + r.stderr
    return d / 'out', r, json.loads((d / 'out' / 'summary.json').read_text())


def test_metrics_equal_the_constructed_truth(report):
    _, _, s = report
    v = s['vehicles']['/uav1']
    tr = v['tracking_error']
    assert tr['tracked_body'] == '/load'                     # the load, not the vehicle 0.5 m above
    assert abs(tr['samples'] - 3200) <= 1                    # t in [5, 37): 32 periods at 100 Hz
    assert tr['rms_m'] == pytest.approx(fb.A / math.sqrt(2), rel=1e-3)
    assert tr['max_m'] == pytest.approx(fb.A, rel=1e-6)
    cb = v['cable_angles']
    assert cb['std_x_deg'] == pytest.approx(math.degrees(fb.B) / math.sqrt(2), rel=1e-3)
    assert cb['std_y_deg'] == pytest.approx(0.0, abs=1e-9)
    assert cb['max_total_deg'] == pytest.approx(math.degrees(fb.B), rel=1e-6)
    assert cb['to_s'] == pytest.approx(fb.GAP[0], abs=0.02)   # the last TRACKING row
    es = v['estimator']
    assert es['final_error'] == pytest.approx(fb.B_TRUE * math.exp(-40.0 / 3.0), rel=1e-6)
    sp = v['setpoints']
    assert sp['latency']['median_s'] == pytest.approx(fb.LAT_SP, abs=1e-6)
    assert sp['latency']['max_s'] == pytest.approx(fb.LAT_SP, abs=1e-6)
    assert sp['count'] == 4051 - 100
    assert sp['rate_hz'] == pytest.approx((sp['count'] - 1) / fb.END_S, rel=1e-9)
    gaps = s['dropped']['stream_gaps']
    for topic in ('/uav1/odom', '/load/odom', '/uav1/setpoint/force'):
        assert (gaps[topic]['gaps'], gaps[topic]['missing']) == (1, 100)
        assert gaps[topic]['first_at'] == pytest.approx(fb.T0 + fb.GAP[0] - 0.01)
    assert s['dropped']['recorder']['/uav1/odom']['written'] == 4051 - 100


def test_events_on_the_time_axis(report):
    _, _, s = report
    ev = {(e['topic'], e['text']): e for e in s['events']}
    stale = ev[('/uav1/controller/abort', 'HOLD: odometry stale 0.10 s on /uav1/odom')]
    assert stale['t'] == pytest.approx(fb.GAP[0] + 0.1 + fb.LAT_SP, abs=1e-6)
    assert ev[('/uav1/bridge/status', 'SETPOINT_STALE')]['t'] == pytest.approx(
        fb.GAP[0] + 0.35 + fb.LAT_SP, abs=1e-6)
    sat = ev[('/uav1/controller/state', 'sat_tilt saturated')]
    assert (sat['t'], sat['t_end']) == (pytest.approx(0.5), pytest.approx(0.99))
    assert ('/uav1/controller/abort', 'NONE') not in ev          # no request is not an event
    assert s['clock_offset_s'] == 0.0


def test_plots_and_markdown(report):
    out, r, s = report
    want = {'path_3d_uav1.png', 'position_error_uav1.png', 'cable_angles_uav1.png',
            'estimator_uav1.png', 'commands_uav1.png', 'events.png'}
    assert set(s['plots']) == want
    for name in want:
        data = (out / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20_000, name
    assert s['not_plotted'] == ['sync_angles: not a multi-agent sync flight']
    md = (out / 'summary.md').read_text()
    assert 'tracking error (/load, TRACKING rows with t >= 5 s' in md
    assert 'RMS 1.414 mm, max 2 mm' in md
    assert '`/uav1/odom` stamp gaps: 1 (about 100 messages missing' in md
    assert 'reading bag [' in r.stderr and '100.0%' in r.stderr    # --progress


def test_odometry_only_bag_reports_what_it_lacks(tmp_path, console_script):
    bag = tmp_path / 'odom_only'
    T = io.typestore().types
    with io.BagWriter(bag) as w:
        w.add_topic('/uav1/odom', 'nav_msgs/msg/Odometry')
        for k in range(50):
            m = T['nav_msgs/msg/Odometry'](
                T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](5, k * 10_000_000), 'world'),
                'uav1/base_link',
                T['geometry_msgs/msg/PoseWithCovariance'](T['geometry_msgs/msg/Pose'](
                    T['geometry_msgs/msg/Point'](0.01 * k, 0.0, 1.0),
                    T['geometry_msgs/msg/Quaternion'](0.0, 0.0, 0.0, 1.0)), np.zeros(36)),
                T['geometry_msgs/msg/TwistWithCovariance'](T['geometry_msgs/msg/Twist'](
                    T['geometry_msgs/msg/Vector3'](0.0, 0.0, 0.0),
                    T['geometry_msgs/msg/Vector3'](0.0, 0.0, 0.0)), np.zeros(36)))
            w.write_msg('/uav1/odom', 5_000_000_000 + k * 10_000_000, m)
    r = Proc([console_script('flight_report'), bag, '--out', tmp_path / 'o'], env=None).wait(60)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert s['plots'] == ['path_3d_uav1.png']
    assert s['vehicles']['/uav1']['tracking_error']['available'] is False
    assert 'controller/state (reference, error, saturation)' in s['lacks']
    assert 'the bag lacks setpoints' in r.stderr
    assert 'reading bag' not in r.stderr                             # stderr is not a TTY
    r = Proc([console_script('flight_report'), tmp_path / 'nope', '--out', tmp_path / 'p'],
             env=None).wait(60)
    assert r.returncode == 2 and 'not a rosbag2 directory' in r.stderr


def test_metric_functions_on_known_truth():
    # cable: load displaced towards +x by 10 deg and towards +y by 0: (10, 0, 10) deg
    a = math.radians(10.0)
    P = np.zeros((1, 3))
    p = np.array([[0.5 * math.sin(a), 0.0, -0.5 * math.cos(a)]])
    np.testing.assert_allclose(metrics.cable_angles(P, p), [[a, 0.0, a]], atol=1e-12)
    # relative attitude: a 0.3 rad rotation about any axis
    Ra = Rotation.from_euler('ZYX', [0.2, -0.1, 0.4]).as_matrix()
    Rb = Ra @ Rotation.from_rotvec(0.3 * np.array([0.6, 0.0, 0.8])).as_matrix()
    assert metrics.relative_angle(Ra[None], Rb[None])[0] == pytest.approx(0.3, abs=1e-12)
    # synchronization: below 0.05 from t = 3 on (a blip above at t = 2)
    t = np.arange(6.0)
    ang = np.array([[0.5, 0.4], [0.04, 0.3], [0.01, 0.06], [0.01, 0.02], [0.0, 0.01], [0.0, 0.0]])
    assert metrics.time_to_sync(t, ang, 0.05) == 3.0
    assert math.isnan(metrics.time_to_sync(t, ang + 1.0, 0.05))
    # gaps: 10 Hz with the 5 messages 1.1 ... 1.5 s missing
    s = np.r_[np.arange(0, 11) * 0.1, np.arange(16, 30) * 0.1]
    g = metrics.gaps(s)
    assert (g['gaps'], g['missing'], g['first_at']) == (1, 5, pytest.approx(1.0))
    assert metrics.spans(np.arange(6.0), [0, 1, 1, 0, 1, 1]) == [(1.0, 2.0), (4.0, 5.0)]
    rms, mx = metrics.rms_max(np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]]))
    assert (rms, mx) == (pytest.approx(math.sqrt(12.5)), 5.0)


def test_synchronization_of_two_agents(tmp_path, console_script):
    """uav2's attitude differs from uav1's by 0.5 e^-t rad about z: synchronized (< 0.05 rad)
    from t = ln 10 = 2.303 s on."""
    T = io.typestore().types
    bag = tmp_path / 'sync'
    with io.BagWriter(bag) as w:
        for ns in ('/uav1', '/uav2'):
            w.add_topic(f'{ns}/odom', 'nav_msgs/msg/Odometry')
        w.add_topic('/uav1/sync/neighbours', 'std_msgs/msg/String')
        w.write_msg('/uav1/sync/neighbours', 1, T['std_msgs/msg/String']('uav2'))
        for k in range(500):
            t = k / 100.0
            for ns, yaw in (('/uav1', 0.1), ('/uav2', 0.1 + 0.5 * math.exp(-t))):
                q = T['geometry_msgs/msg/Quaternion'](0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
                m = T['nav_msgs/msg/Odometry'](
                    T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](*divmod(k * 10_000_000, 10**9)),
                                             'world'),
                    f'{ns[1:]}/base_link',
                    T['geometry_msgs/msg/PoseWithCovariance'](T['geometry_msgs/msg/Pose'](
                        T['geometry_msgs/msg/Point'](float(ns == '/uav2'), 0.0, 1.0), q), np.zeros(36)),
                    T['geometry_msgs/msg/TwistWithCovariance'](T['geometry_msgs/msg/Twist'](
                        T['geometry_msgs/msg/Vector3'](0.0, 0.0, 0.0),
                        T['geometry_msgs/msg/Vector3'](0.0, 0.0, 0.0)), np.zeros(36)))
                w.write_msg(f'{ns}/odom', k * 10_000_000 + 1, m)
    r = Proc([console_script('flight_report'), bag, '--out', tmp_path / 'o'], env=None).wait(60)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    sy = s['synchronization']
    assert sy['pairs'] == ['/uav1-/uav2']
    assert sy['time_to_sync_s'] == pytest.approx(math.log(10.0), abs=0.011)   # 100 Hz samples
    assert 'sync_angles.png' in s['plots']


def test_cable_plot_of_a_flight_that_ends_before_settling(tmp_path, console_script):
    """An aborted flight has no cable sample after the settling time: the report still
    writes every plot, with the std given as n/a (it once crashed on a None)."""
    assert metrics.format_deg(None) == "n/a" and metrics.format_deg(float("nan")) == "n/a"
    assert metrics.format_deg(1.234) == "1.23 deg"
    bag = fb.write(tmp_path / 'flight')
    r = Proc([console_script('flight_report'), bag, '--out', tmp_path / 'out', '--settle-time', '1000'],
             env=None).wait(120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / 'out' / 'cable_angles_uav1.png').stat().st_size > 10_000
