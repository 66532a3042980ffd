"""Checks, per-body tracking state machine, link statistics and the QTM clock-offset
estimate of mocap_ingest (pure core, no ROS)."""
import math

import numpy as np
import pytest

from tps_control.geometry import exp_so3, rot_to_quat
from tps_sim_bridge.mocap.checks import (JumpLimits, Reject, StampLimits, check_jump,
                                         check_stamp, orientation_from_matrix,
                                         orientation_from_quat)
from tps_sim_bridge.mocap.frames import BodyOffset, WorldTransform
from tps_sim_bridge.mocap.sources.qualisys import (QtmClockOffset, parse_6d_body_names,
                                                   qtm_rotation)
from tps_sim_bridge.mocap.stats import LinkStats
from tps_sim_bridge.mocap.tracker import BodyTracker, RawPose, State, TrackerConfig
from tps_sim_bridge.mocap.velocity_filter import FilterParams

LIMITS = StampLimits(future_tolerance_s=0.05, max_age_s=0.5)
JUMPS = JumpLimits(max_speed=10.0, max_angular_rate=20.0, position_tolerance=0.01,
                   attitude_tolerance=0.05)
Q0 = np.array((0.0, 0.0, 0.0, 1.0))


def config(**kw):
    base = dict(world=WorldTransform(), offset=BodyOffset(), stamps=LIMITS, jumps=JUMPS,
                position_filter=FilterParams(5e-4, 1000.0, 10.0, 20.0),
                attitude_filter=FilterParams(2e-3, 1000.0, 20.0, 100.0),
                stale_timeout_s=0.1, recovery_frames=5)
    base.update(kw)
    return TrackerConfig(**base)


def pose(t, p=(0.0, 0.0, 1.0), q=Q0, **kw):
    return RawPose(stamp=t, position=np.array(p, dtype=float), quat_xyzw=np.array(q), **kw)


# -- checks ---------------------------------------------------------------------------

def test_quaternion_checks():
    assert orientation_from_quat((0, 0, 0, math.nan), 0.01) is Reject.NON_FINITE
    assert orientation_from_quat((0, 0, 0, 0), 0.01) is Reject.NON_UNIT_QUATERNION
    assert orientation_from_quat((0, 0, 0, 1.1), 0.01) is Reject.NON_UNIT_QUATERNION
    # float32-rounded unit quaternion (|q| - 1 ~ 4e-5) is renormalised and accepted
    R = orientation_from_quat((0.0, 0.0, 0.70709997, 0.70709997), 0.01)
    np.testing.assert_allclose(R, exp_so3(np.array((0, 0, math.pi / 2))), atol=1e-12)


def test_matrix_checks():
    R = exp_so3(np.array((0.1, 0.2, 0.3)))
    np.testing.assert_allclose(orientation_from_matrix(R + 1e-5, 0.01), R, atol=1e-4)
    assert orientation_from_matrix(np.diag((1.0, 1.0, -1.0)), 0.01) is Reject.BAD_ROTATION
    assert orientation_from_matrix(2 * R, 0.01) is Reject.BAD_ROTATION
    bad = R.copy()
    bad[0, 0] = math.nan
    assert orientation_from_matrix(bad, 0.01) is Reject.NON_FINITE


@pytest.mark.parametrize('stamp, last, reason', [
    (10.0, None, None), (10.04, None, None), (10.06, None, Reject.FUTURE_STAMP),
    (9.4, None, Reject.TOO_OLD), (9.9, 9.9, Reject.DUPLICATE),
    (9.8, 9.9, Reject.OUT_OF_ORDER), (math.nan, None, Reject.NON_FINITE)])
def test_stamp_checks(stamp, last, reason):
    assert check_stamp(stamp, 10.0, last, LIMITS) is reason


def test_jump_limit_grows_with_elapsed_time():
    ref = (np.zeros(3), np.eye(3), 0.0)
    far = np.array((0.5, 0.0, 0.0))                  # 0.5 m away
    assert check_jump(far, np.eye(3), 0.01, ref, JUMPS) is Reject.POSITION_JUMP   # 50 m/s
    assert check_jump(far, np.eye(3), 0.06, ref, JUMPS) is None                   # 8 m/s
    flip = exp_so3(np.array((0.0, 0.0, 1.0)))        # 1 rad in 10 ms: 100 rad/s
    assert check_jump(np.zeros(3), flip, 0.01, ref, JUMPS) is Reject.ATTITUDE_JUMP


# -- tracker --------------------------------------------------------------------------

def test_acquire_then_track_then_stale_then_recover():
    tr = BodyTracker('uav1', config())
    dt = 0.005
    outs = [tr.process(pose(k * dt, (0.01 * k, 0, 1)), k * dt + 0.001)[0] for k in range(5)]
    assert outs[:4] == [None] * 4 and outs[4] is not None     # recovery_frames = 5
    assert tr.state is State.TRACKING and not tr.tracking_lost
    assert not tr.check_stale(0.02 + 0.09)                  # 90 ms since the last frame
    assert tr.check_stale(0.02 + 0.11)                      # 110 ms: stale, changed
    assert tr.state is State.STALE and tr.tracking_lost
    # back, 3 m away (re-identified elsewhere): no jump reference, acquiring again
    t = 0.2
    est = [tr.process(pose(t + k * dt, (3.0, 0, 1)), t + k * dt)[0] for k in range(5)]
    assert est[:4] == [None] * 4
    np.testing.assert_allclose(est[4].position, (3.0, 0.0, 1.0))
    np.testing.assert_allclose(est[4].velocity_world, 0.0, atol=1e-9)   # filters re-initialised


def test_rejections_are_counted_and_not_published():
    tr = BodyTracker('uav1', config(recovery_frames=1))
    assert tr.process(pose(1.0), 1.0)[0] is not None
    cases = [
        (pose(1.005, (math.nan, 0, 1)), Reject.NON_FINITE),
        (pose(1.005, q=(0, 0, 0, 2.0)), Reject.NON_UNIT_QUATERNION),
        (pose(1.2, ), Reject.FUTURE_STAMP),
        (pose(0.4), Reject.TOO_OLD),
        (pose(1.0), Reject.DUPLICATE),
        (pose(0.99), Reject.OUT_OF_ORDER),
        (pose(1.005, (1.0, 0, 1)), Reject.POSITION_JUMP),
        (pose(1.005, q=rot_to_quat(exp_so3(np.array((0, 0, 2.0))))), Reject.ATTITUDE_JUMP),
        (pose(1.005, visible=False), Reject.NOT_VISIBLE),
    ]
    for raw, reason in cases:
        est, why = tr.process(raw, 1.01)
        assert est is None and why is reason, reason
    assert all(tr.rejected[r] == 1 for _, r in cases)
    assert tr.accepted == 1 and tr.state is State.TRACKING


def test_jump_while_acquiring_restarts_from_the_new_frame():
    tr = BodyTracker('uav1', config(recovery_frames=3))
    tr.process(pose(0.0, (5.0, 5.0, 5.0)), 0.0)               # an outlier first
    tr.process(pose(0.005, (0.0, 0.0, 1.0)), 0.005)           # jump: restart here
    assert tr.rejected[Reject.POSITION_JUMP] == 1
    tr.process(pose(0.010, (0.0, 0.0, 1.0)), 0.010)
    est, _ = tr.process(pose(0.015, (0.0, 0.0, 1.0)), 0.015)
    assert est is not None
    np.testing.assert_allclose(est.position, (0, 0, 1))


def test_estimate_frames_world_and_body_velocity():
    # heading +90 deg (body x = world north), flying north at 1 m/s: body-frame v = (1, 0, 0)
    q = rot_to_quat(exp_so3(np.array((0.0, 0.0, math.pi / 2))))
    tr = BodyTracker('uav1', config())
    dt = 0.005
    for k in range(300):
        est, _ = tr.process(pose(k * dt, (0.0, 1.0 * k * dt, 1.0), q), k * dt)
    np.testing.assert_allclose(est.velocity_world, (0, 1, 0), atol=1e-6)
    np.testing.assert_allclose(est.velocity_body, (1, 0, 0), atol=1e-6)
    np.testing.assert_allclose(est.omega_body, 0.0, atol=1e-6)


def test_velocity_follows_the_source_clock_not_the_offset_estimate():
    """QTM frames 10 ms apart on QTM's clock; the node's stamp carries an offset estimate
    that drops by 1 ms at frame 40 (a frame arrived with less delay). With source_time the
    filter sees exact intervals; without it, the 1 ms step is a 0.05 m/s error."""
    def run(with_source_time):
        tr, worst = BodyTracker('uav1', config()), 0.0
        for k in range(120):
            t_src = 5.0 + 0.01 * k
            stamp = 100.0 + 0.01 * k - (0.001 if k >= 40 else 0.0)
            raw = pose(stamp, (0.5 * 0.01 * k, 0.0, 1.0),
                       source_time=t_src if with_source_time else None)
            est, _ = tr.process(raw, stamp + 0.002)
            if est is not None and k >= 30:
                worst = max(worst, abs(est.velocity_world[0] - 0.5))
        return worst
    assert run(True) < 1e-6
    assert run(False) > 0.01


def test_source_clock_restart_reacquires():
    tr = BodyTracker('uav1', config())
    for k in range(20):
        tr.process(pose(100.0 + 0.01 * k, source_time=50.0 + 0.01 * k), 100.0 + 0.01 * k)
    assert tr.state is State.TRACKING
    est, why = tr.process(pose(100.2, source_time=0.0), 100.2)   # a new QTM measurement
    assert est is None and why is None and tr.state is State.ACQUIRING


# -- stats ----------------------------------------------------------------------------

def test_link_stats_rate_latency_jitter_dropouts():
    s = LinkStats(window_s=5.0)              # all 2.03 s of frames in the window
    t = 0.0
    for k in range(200):
        t += 0.01 if k != 100 else 0.05          # 100 Hz, one gap of 4 missing frames
        s.add(t, t + 0.003)
    f = s.figures()
    assert f.frames == 200 and f.dropouts == 4
    assert f.rate_hz == pytest.approx(199 / (t - 0.01), rel=1e-9)
    assert f.latency_mean_s == pytest.approx(0.003) and f.latency_max_s == pytest.approx(0.003)
    assert f.jitter_s > 0
    s2 = LinkStats()
    for n in (1, 2, 3, 7, 8):                     # frame numbers: 3 missing
        s2.add(n * 0.01, n * 0.01 + 0.001, frame_number=n)
    assert s2.dropouts == 3
    assert s2.figures(now=100.0).rate_hz == 0.0   # silent link


# -- Qualisys helpers -----------------------------------------------------------------

def test_qtm_clock_offset_uses_the_least_delayed_frame():
    rng = np.random.default_rng(0)
    off = QtmClockOffset(latency_s=0.002)
    true_offset = 1234.5
    stamps = []
    for k in range(500):
        t_qtm = 10.0 + k / 100
        delay = 0.002 + rng.exponential(0.003)       # min delay 2 ms, jitter above it
        stamps.append(off.stamp(t_qtm, t_qtm + true_offset + delay) - (t_qtm + true_offset))
    err = np.abs(np.array(stamps[50:]))
    assert err.max() < 2e-4                          # jitter does not reach the stamps
    # QTM restarted its measurement: timestamps start again from 0
    s = off.stamp(0.0, 20.0)
    assert off.resets == 1 and s == pytest.approx(20.0 - 0.002)


def test_qtm_matrix_is_column_major_and_names_parse():
    R = exp_so3(np.array((0.3, -0.2, 0.9)))
    np.testing.assert_allclose(qtm_rotation(R.flatten(order='F')), R)
    xml = ('<QTM_Parameters_Ver_1.25><The_6D><Bodies>2</Bodies>'
           '<Body><Name> uav1 </Name></Body><Body><Name>load</Name></Body>'
           '</The_6D></QTM_Parameters_Ver_1.25>')
    assert parse_6d_body_names(xml.encode()) == ['uav1', 'load']
