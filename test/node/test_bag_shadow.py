"""Shadow mode against a real tps_controller run.

tps_controller runs as a console-script process on sim time; the test drives /clock and
odometry (test/controller_ros.py), flies HOLD -> TRACKING -> HOLD (service) -> TRACKING
(restart), while bag_record (another process) records odometry, setpoints, state and
status. ``bag_replay BAG --shadow config/controller_quadrotor.yaml`` must then reproduce
every recorded setpoint to 1e-6, and a changed gain must be caught.
"""
import json
import os
import signal

import pytest

from conftest import BASE_DOMAIN_ID, FOREIGN
from support.controller_ros import NS, QUAD_YAML, Harness
from support.ros_helpers import Proc, console_script
from test_controller_node import DT, T0, fly, started

pytestmark = pytest.mark.ros
TOPICS = [f'{NS}/odom', f'{NS}/setpoint/thrust_rates', f'{NS}/controller/state',
          f'{NS}/controller/status']


@pytest.fixture(scope='module')
def recorded_flight(tmp_path_factory):
    """Record one flight, shared by the tests of this module (so ros_env, per test, is not
    used: the environment is built the same way with a domain id of its own)."""
    env = {k: v for k, v in os.environ.items() if k not in FOREIGN}
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1',
               ROS_DOMAIN_ID=str((BASE_DOMAIN_ID + 200) % 232 + 1))
    bag = tmp_path_factory.mktemp('shadow') / 'flight'
    ctrl = Proc([console_script('tps_controller'), '--ros-args', '--params-file', QUAD_YAML,
                 '-r', f'__ns:={NS}', '-p', 'use_sim_time:=true'], env)
    rec = Proc([console_script('bag_record'), '-o', bag, *TOPICS], env)
    h = Harness(int(env['ROS_DOMAIN_ID']), 'thrust_rates')
    try:
        h.wait_for_discovery(timeout=20.0)
        assert h.spin_until(lambda: h.odom_pub.get_subscription_count() >= 2, 15.0), \
            rec.output_so_far()                                  # controller + recorder
        assert h.spin_until(lambda: rec.output_so_far().count('bag_record: recording') == 4, 10.0), \
            rec.output_so_far()
        h.spin(1.5)  # the controller's writers match the recorder's readers
        h.hold_clock(T0 - DT)
        sent = {}
        started(h, sent)                       # HOLD at the first odometry, then TRACKING
        fly(h, 2, 90, sent)
        assert h.call('hold').success          # HOLD at the anchor then seen (service)
        fly(h, 90, 130, sent)
        assert h.call('start').success         # TRACKING again from t = 0
        fly(h, 130, 200, sent)
        h.spin(0.5)
        n_setpoints = len(h.setpoints)
    finally:
        h.close()
        rec_out = rec.stop(signal.SIGINT, timeout=20)
        ctrl.stop(signal.SIGINT)
    assert rec_out.returncode == 0, rec_out.stdout + rec_out.stderr
    return bag, rec_out.stdout, n_setpoints


def shadow(bag, *extra, tmp_path):
    out = tmp_path / 'shadow.json'
    r = Proc([console_script('bag_replay'), bag, '--shadow', QUAD_YAML, '--namespace', NS,
              '--json', out, *extra], env=None).wait(120)
    return r, (json.loads(out.read_text()) if out.exists() else None)


def test_shadow_reproduces_the_recorded_setpoints(recorded_flight, tmp_path):
    bag, rec_stdout, n_setpoints = recorded_flight
    assert f'bag_record summary: {NS}/setpoint/thrust_rates received=' in rec_stdout
    r, res = shadow(bag, tmp_path=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert res['passed'] and res['max_error'] <= 1e-6 and res['max_ref_error'] <= 1e-6, r.stdout
    assert [s['mode'] for s in res['segments']] == ['HOLD', 'TRACKING', 'HOLD', 'TRACKING']
    assert all(not s['skipped'] for s in res['segments'])
    # most ticks of the flight were compared: on this loaded 2-core machine the recorder's
    # best-effort subscriptions (like any) lose a few percent at times; those are counted
    assert res['compared'] >= 0.8 * 199 and res['compared'] >= 0.8 * n_setpoints, r.stdout
    assert res['unpaired_states'] + res['unpaired_setpoints'] <= 0.2 * res['compared']
    assert 'shadow PASS: compared=' in r.stdout
    print(r.stdout)


def test_shadow_catches_a_changed_gain(recorded_flight, tmp_path):
    bag, _, _ = recorded_flight
    r, res = shadow(bag, '--set', 'k_theta=1.5', tmp_path=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert not res['passed'] and res['max_error'] > 1e-3
    assert 'shadow FAIL' in r.stdout
    # the body rates differ, and the worst tick is reported with both values
    assert len(res['worst']['recorded']) == 4 and res['worst']['recorded'] != res['worst']['shadow']


def test_shadow_names_what_the_bag_lacks(tmp_path):
    from tps_sim_bridge.bags import io
    bag = tmp_path / 'odom_only'
    with io.BagWriter(bag) as w:
        w.add_topic(f'{NS}/odom', 'nav_msgs/msg/Odometry')
    r, res = shadow(bag, tmp_path=tmp_path)
    assert r.returncode == 2 and res is None
    assert "the bag lacks ['/uav1/setpoint/thrust_rates', '/uav1/controller/state', " \
           "'/uav1/controller/status']" in r.stderr
