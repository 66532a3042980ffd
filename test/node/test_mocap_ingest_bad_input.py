"""mocap_ingest (topic source, node in-process, real DDS on loopback): bad input, each
handled as documented -- dropped and counted in the diagnostics, never published, or the
body marked stale (tracking_lost, ERROR) and recovered."""
import math

import pytest

from support.mocap_harness import (Harness, finite_odometry, hover, odom_array, stamp_ns, stream,
                           yaw_quat)

pytestmark = pytest.mark.ros

BODY = 'uav1'
STATUS = 'mocap_ingest: uav1'
SOURCE = 'mocap_ingest: source'
PARAMS = dict(source='topic', bodies=[BODY], recovery_frames=3, stale_timeout_s=0.25,
              diagnostics_period_s=0.2, tracking_lost_period_s=0.5)
RATE = 100.0     # Hz: the node's input queue (keep last 5) then bridges a 50 ms stall here


@pytest.fixture
def h(ros_env):
    harness = Harness(int(ros_env['ROS_DOMAIN_ID']))
    harness.start_node(**PARAMS)
    harness.watch(BODY)
    harness.wait_matched(BODY, BODY)
    yield harness
    harness.close()


def run(h, bad_frames, n_before=20, n_after=20):
    """Valid hover frames, then ``bad_frames``, then valid ones; returns (good stamps,
    bad stamps, odometry received)."""
    good = stream(h, BODY, hover(n_before), RATE)
    bad = stream(h, BODY, bad_frames, RATE)
    good += stream(h, BODY, hover(n_after), RATE)
    h.spin_for(0.5)                                   # last messages and a diagnostics round
    return good, bad, list(h.odom[BODY])


def published_stamps(odom):
    return [stamp_ns(m.header.stamp) for m in odom]


def counter(h, key):
    return int(h.last_status(STATUS)[2][key])


def assert_only_good_published(good, bad, odom, recovery_frames=3):
    got = published_stamps(odom)
    assert not set(got) & set(bad), 'a rejected frame was published'
    # every good frame after the acquisition was published exactly once, in order
    assert got == good[recovery_frames - 1:]
    assert all(finite_odometry(m) for m in odom)


def test_nan_position_and_orientation_dropped(h):
    good, bad, odom = run(h, [(None, (math.nan, 0.0, 1.0), (0, 0, 0, 1)),
                              (None, (0.0, 0.0, 1.0), (0, 0, math.nan, 1.0))])
    assert_only_good_published(good, bad, odom)
    assert counter(h, 'rejected_non_finite') == 2


def test_non_unit_quaternion_dropped(h):
    good, bad, odom = run(h, [(None, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0)),
                              (None, (0.0, 0.0, 1.0), (0.0, 0.0, 0.6, 0.9))])   # |q| = 1.08
    assert_only_good_published(good, bad, odom)
    assert counter(h, 'rejected_non_unit_quaternion') == 2


def test_future_and_far_past_stamps_dropped(h):
    now = h.now_ns()
    good, bad, odom = run(h, [(now + 1_000_000_000, (0, 0, 1.0), (0, 0, 0, 1)),   # +1 s
                              (now - 10_000_000_000, (0, 0, 1.0), (0, 0, 0, 1))])  # -10 s
    assert_only_good_published(good, bad, odom)
    assert counter(h, 'rejected_future_stamp') == 1
    assert counter(h, 'rejected_too_old') == 1


def test_duplicate_and_out_of_order_frames_dropped(h):
    good = stream(h, BODY, hover(20), RATE)
    bad = stream(h, BODY, [(good[-1], (0, 0, 1.0), (0, 0, 0, 1)),               # duplicate
                           (good[-2], (0, 0, 1.0), (0, 0, 0, 1))], RATE)        # older
    good += stream(h, BODY, hover(10), RATE)
    h.spin_for(0.5)
    got = published_stamps(h.odom[BODY])
    assert got == good[2:]                         # each stamp once, increasing
    assert counter(h, 'rejected_duplicate') == 1
    assert counter(h, 'rejected_out_of_order') == 1


def test_position_and_attitude_jumps_rejected(h):
    good, bad, odom = run(h, [(None, (2.0, 0.0, 1.0), (0, 0, 0, 1)),            # 2 m in 5 ms
                              (None, (0.0, 0.0, 1.0), yaw_quat(math.pi))])      # 180 deg flip
    assert_only_good_published(good, bad, odom)
    assert counter(h, 'rejected_position_jump') == 1
    assert counter(h, 'rejected_attitude_jump') == 1
    assert max(abs(p[0]) for p in odom_array(odom, 'p')) < 1e-9


def test_dropout_burst_goes_stale_then_recovers(h):
    good = stream(h, BODY, hover(20), RATE)
    assert h.spin_until(lambda: h.lost[BODY] and h.lost[BODY][-1] is False, 3.0)
    h.spin_for(0.6)                                  # 60 frames missing: > stale_timeout_s
    assert h.lost[BODY][-1] is True
    level, message, values = h.last_status(STATUS)
    assert level == 2 and 'stale' in message and values['state'] == 'stale'
    assert published_stamps(h.odom[BODY]) == good[2:]   # odometry stopped with the frames
    more = stream(h, BODY, hover(20), RATE)
    assert h.spin_until(lambda: h.lost[BODY][-1] is False, 3.0)
    level, _, values = h.last_status(STATUS)         # sent on the change back to tracking
    assert level == 0 and values['state'] == 'tracking'
    assert int(values['dropouts']) >= 50
    h.spin_for(0.5)
    got = published_stamps(h.odom[BODY])
    assert got == good[2:] + more[2:]                # recovery_frames again after the gap


def test_unknown_and_never_seen_bodies_reported_not_published(ros_env):
    h = Harness(int(ros_env['ROS_DOMAIN_ID']))
    try:
        h.start_node(**dict(PARAMS, bodies=['uav1', 'uav2'], unknown_scan_period_s=0.2))
        h.watch('uav1')
        h.wait_matched('uav1', 'uav1')
        ghost = h.pose_pub('ghost')
        assert h.spin_until(lambda: ghost.get_subscription_count() == 0, 1.0)
        stream(h, 'ghost', hover(30), RATE)
        stream(h, 'uav1', hover(30), RATE)
        h.spin_for(0.5)
        level, message, values = h.last_status(SOURCE)
        assert values['unknown_bodies'] == 'ghost' and level == 1 and 'ghost' in message
        assert h.probe.count_publishers('/ghost/odom') == 0       # never published
        assert len(h.odom['uav1']) == 28
        level, message, values = h.last_status('mocap_ingest: uav2')
        assert level == 2 and values['state'] == 'never_seen' and 'never seen' in message
        assert values['tracking_lost'] == 'true'
    finally:
        h.close()
