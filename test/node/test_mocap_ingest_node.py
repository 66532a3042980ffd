"""mocap_ingest end to end over real DDS: the console script as a separate process fed a
known circle (frames, velocities against the analytic truth with the filter's documented
lag and noise), the libmotioncapture mock backend, the Qualisys path through the real qtm_rt
client against a QTM RT protocol server on loopback, and start-up parameter errors."""
import cmath
import math
import signal

import numpy as np
import pytest
import yaml

from support.mocap_harness import Harness, odom_array, stamp_ns, stream
from support.qtm_rt_server import QtmRtTestServer
from support.ros_helpers import REPO, Proc
from tps_control.geometry import exp_so3, quat_to_rot, rot_to_quat
from tps_sim_bridge.mocap.velocity_filter import FilterParams, steady_state, velocity_response

pytestmark = pytest.mark.ros

YAML = REPO / 'config' / 'mocap_ingest.yaml'


def yaml_params():
    return yaml.safe_load(YAML.read_text())['/**']['ros__parameters']


def test_yaml_is_complete_for_the_node():
    p = yaml_params()
    assert p['source'] == 'topic' and p['bodies'] == ['uav1']
    assert len(p['output_namespaces']) == len(p['bodies'])
    assert set(p['body_offset']) == set(p['bodies'])


def test_circle_in_separate_process_frames_and_velocities(ros_env, console_script):
    cfg = yaml_params()
    rate, r, period, dur = 200.0, 1.0, 4.0, 4.0
    w = 2 * math.pi / period
    sig_p, sig_a = cfg['position_noise_m'], cfg['attitude_noise_rad']
    cmd = [console_script('mocap_ingest'), '--ros-args', '--params-file', YAML,
           '-r', '__ns:=/arena', '-p', 'body_offset.uav1:=[0.0, 0.0, -0.1, 0.0, 0.0, 0.0]']
    proc = Proc(cmd, ros_env)
    h = Harness(int(ros_env['ROS_DOMAIN_ID']))
    try:
        h.watch('arena/uav1')
        h.wait_matched('uav1', 'arena/uav1', timeout=20.0)
        rng = np.random.default_rng(42)
        t0 = h.now_ns()
        frames, truth = [], {}
        for k in range(int(rate * dur)):
            t = k / rate
            yaw = w * t + math.pi / 2                        # nose along the velocity
            R = exp_so3(np.array((0.0, 0.0, yaw)))
            p_rb = np.array((r * math.cos(w * t), r * math.sin(w * t), 1.0))
            R_meas = R @ exp_so3(rng.normal(0.0, sig_a, 3))
            stamp = t0 + round(t * 1e9)
            frames.append((stamp, p_rb + rng.normal(0.0, sig_p, 3), rot_to_quat(R_meas)))
            truth[stamp] = (t, p_rb + R @ np.array((0.0, 0.0, -0.1)), R)   # base_link
        stream(h, 'uav1', frames, rate)
        h.spin_for(0.5)
    finally:
        h.close()
        result = proc.stop(signal.SIGTERM)
    assert result.returncode == 0, result.stderr
    assert "['/arena/uav1/odom'], published on arrival" in result.stderr
    odom = h.odom['arena/uav1']
    assert len(odom) >= 0.95 * (len(frames) - cfg['recovery_frames'] + 1)
    assert all(m.header.frame_id == 'world' and m.child_frame_id == 'uav1/base_link'
               for m in odom)
    ts = [truth[stamp_ns(m.header.stamp)] for m in odom]     # stamps passed through exactly
    settled = np.array([t > 0.5 for t, _, _ in ts])
    p, q = odom_array(odom, 'p'), odom_array(odom, 'q')
    v, om = odom_array(odom, 'v'), odom_array(odom, 'w')
    # pose: base_link in world, 10 cm below the markers
    p_true = np.array([pt for _, pt, _ in ts])
    assert np.max(np.abs(p - p_true)) < 6 * sig_p + 0.1 * 6 * sig_a
    angles = [math.acos(min(1.0, (np.trace(quat_to_rot(qq).T @ Rt) - 1.0) / 2.0))
              for qq, (_, _, Rt) in zip(q, ts)]
    assert max(angles) < 6 * sig_a
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0.9)   # sign-continuous through yaw = pi
    # twist in the child frame: forward flight at r w, yaw rate w
    dt = 1.0 / rate
    pos_f = FilterParams(sig_p, cfg['jerk_psd'], cfg['max_speed'], 20.0)
    att_f = FilterParams(sig_a, cfg['angular_jerk_psd'], cfg['max_angular_rate'], 100.0)
    dyn = abs(velocity_response(dt, pos_f, w) - 1.0) * r * w      # documented lag/gain error
    v_noise = steady_state(dt, pos_f).noise_std[1]
    w_noise = steady_state(dt, att_f).noise_std[1]
    v_err = v[settled] - np.array((r * w, 0.0, 0.0))
    w_err = om[settled] - np.array((0.0, 0.0, w))
    v_rms = np.sqrt(np.mean(v_err ** 2, axis=0))
    w_rms = np.sqrt(np.mean(w_err ** 2, axis=0))
    print(f'circle: v_rms {v_rms} (bound {dyn + 1.3 * v_noise:.4f}), w_rms {w_rms} '
          f'(bound {1.3 * w_noise:.4f})')
    assert np.all(v_rms < dyn + 1.3 * v_noise)
    assert np.max(np.abs(v_err)) < dyn + 6 * v_noise
    assert np.all(w_rms < 1.3 * w_noise)
    assert abs(np.mean(v[settled][:, 0]) - r * w) < dyn + 0.01   # forward, not backward


def test_libmotioncapture_mock_frames_come_out_as_odometry(ros_env):
    h = Harness(int(ros_env['ROS_DOMAIN_ID']))
    try:
        h.start_node(source='libmotioncapture', bodies=['cf1'], output_namespaces=['uav3'],
                     libmotioncapture__type='mock', recovery_frames=3,
                     diagnostics_period_s=0.2, latency_s=0.004,
                     libmotioncapture__options=[
                         'rigid_bodies=cf1(1,2,3,0.7071068,0,0,0.7071068);cf9(0,0,0,1,0,0,0)',
                         'frequency=100'])
        h.watch('uav3')
        assert h.spin_until(lambda: len(h.odom['uav3']) >= 30, 10.0)
        assert h.spin_until(lambda: h.last_status('mocap_ingest: source') is not None and
                            'cf9' in h.last_status('mocap_ingest: source')[2][
                                'unknown_bodies'], 3.0)
    finally:
        h.close()
    odom = h.odom['uav3']
    np.testing.assert_allclose(odom_array(odom, 'p'), [[1.0, 2.0, 3.0]] * len(odom), atol=1e-6)
    # mock string is (x, y, z, qw, qx, qy, qz): 90 deg about z
    np.testing.assert_allclose(odom_array(odom, 'q'),
                               [[0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]] * len(odom),
                               atol=1e-6)
    assert np.max(np.abs(odom_array(odom, 'v'))) < 1e-9
    assert np.max(np.abs(odom_array(odom, 'w'))) < 1e-9
    assert odom[-1].child_frame_id == 'uav3/base_link'
    assert h.lost['uav3'][-1] is False
    level, _, values = h.last_status('mocap_ingest: cf1')
    assert level == 0 and 80.0 < float(values['rate_hz']) < 105.0
    assert float(values['latency_mean_ms']) == pytest.approx(4.0, abs=0.5)  # latency_s


def test_qualisys_through_qtm_rt_against_protocol_server(ros_env):
    """Ramp at 0.5 m/s east, heading north, 100 Hz, mm and column-major matrices; one
    frame with uav1 untracked (NaN), one repeated frame, three frame numbers skipped, an
    unknown body 'wand'. Odometry stamps must follow the QTM timestamps, not receipt."""
    R = exp_so3(np.array((0.0, 0.0, math.pi / 2)))
    frames, fn = [], 100
    for k in range(150):
        ts_us = 5_000_000 + 10_000 * k
        uav = ((500.0 * k / 100, 0.0, 1000.0), R)        # x = 0.5 m/s * t, in mm
        frames.append((ts_us, fn, [((0.0, 0.0, 0.0), np.eye(3)), None if k == 60 else uav]))
        if k == 80:
            frames.append(frames[-1])                    # a duplicate frame
        fn += 4 if k == 100 else 1                       # frames 201..203 never sent
    srv = QtmRtTestServer(['wand', 'uav1'], frames, rate_hz=100.0).start()
    h = Harness(int(ros_env['ROS_DOMAIN_ID']))
    try:
        h.start_node(source='qualisys', bodies=['uav1'], qualisys__port=srv.port,
                     qualisys__host='127.0.0.1', latency_s=0.001, recovery_frames=3,
                     diagnostics_period_s=0.2)
        h.watch('uav1')
        assert h.spin_until(lambda: srv.sent_frames == len(frames), 15.0), srv.commands
        h.spin_for(0.5)
    finally:
        h.close()
        srv.stop()
    assert srv.commands[:3] == ['version 1.25', 'getparameters 6d',
                                'streamframes allframes 6d']
    odom = h.odom['uav1']
    p = odom_array(odom, 'p')
    t_qtm = p[:, 0] / 0.5                                # QTM time of each frame, from x
    stamps = np.array([stamp_ns(m.header.stamp) for m in odom]) * 1e-9
    offset = stamps - t_qtm                              # node clock - QTM clock
    assert np.ptp(offset[5:]) < 0.003, np.ptp(offset)    # stamps follow QTM time
    np.testing.assert_allclose(p[:, 1:], [[0.0, 1.0]] * len(p), atol=1e-6)
    # flying east with the nose north: body-frame velocity (0, -0.5, 0)
    np.testing.assert_allclose(odom_array(odom, 'v')[10:], [[0.0, -0.5, 0.0]] * (len(p) - 10),
                               atol=2e-3)
    np.testing.assert_allclose(odom_array(odom, 'q')[0], rot_to_quat(R), atol=1e-6)
    assert len(odom) == 150 - 1 - 2                      # all but NaN and acquisition
    level, _, values = h.last_status('mocap_ingest: uav1')
    assert int(values['rejected_not_visible']) == 1
    assert int(values['rejected_duplicate']) == 1
    assert int(values['dropouts']) == 3
    src = h.last_status('mocap_ingest: source')
    assert src[2]['unknown_bodies'] == 'wand'


@pytest.mark.parametrize('override, name', [
    ('source:=vicon', 'source'),
    ('output_namespaces:=[a, b]', 'output_namespaces'),
    ('up_axis:=x', 'up_axis'),
    ('body_offset.uav1:=[0.0, 1.0]', 'body_offset.uav1'),
    ('stale_timeout_s:=0.0', 'stale_timeout_s'),
    ('max_speed:=5', 'max_speed'),                       # an integer where a double is declared
    ('input_topic_format:=/mocap/pose', 'input_topic_format'),
])
def test_bad_parameter_fails_start_up(ros_env, console_script, override, name):
    cmd = [console_script('mocap_ingest'), '--ros-args', '--params-file', YAML, '-p', override]
    r = Proc(cmd, ros_env).wait(timeout=30)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert f"invalid parameter '{name}'" in r.stderr


def test_missing_bodies_fails_start_up(ros_env, console_script):
    r = Proc([console_script('mocap_ingest')], ros_env).wait(timeout=30)   # no YAML
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "invalid parameter 'bodies': missing or empty" in r.stderr


def test_use_sim_time_stamps_are_checked_against_the_sim_clock(ros_env):
    """With use_sim_time, frames stamped at sim time 100 s are fresh (they would be ~56 years
    old against the wall clock and dropped as too old)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    h = Harness(int(ros_env['ROS_DOMAIN_ID']))
    try:
        h.start_node(source='topic', bodies=['uav1'], recovery_frames=3, use_sim_time=True)
        h.watch('uav1')
        clock = h.probe.create_publisher(Clock, '/clock', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        h.wait_matched('uav1', 'uav1')
        assert h.spin_until(lambda: clock.get_subscription_count() > 0, 10.0)
        frames = []
        for k in range(40):
            t_ns = 100_000_000_000 + 5_000_000 * k
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t_ns + 1_000_000, 1_000_000_000)
            clock.publish(c)
            h.spin_for(0.002)
            frames += stream(h, 'uav1', [(t_ns, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0))])
        h.spin_for(0.3)
    finally:
        h.close()
    got = [stamp_ns(m.header.stamp) for m in h.odom['uav1']]
    assert got == frames[2:]
