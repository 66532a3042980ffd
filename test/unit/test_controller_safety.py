"""The controller node's rclpy-free logic: odometry acceptance and frame conversion, the
hold/abort verdict, output limits, and the mode supervisor."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from support.controller_ros import yaml_params
from tps_control import trajectories
from tps_control.app.config import load_config
from tps_control.app.odom_gate import OdometryGate, Rejected
from tps_control.app.safety import ABORT, HOLD, OK, Verdict, assess, limit
from tps_control.app.supervisor import Anchor, Supervisor, landing_trajectory

CFG = load_config(yaml_params(), namespace='/uav1')
CHECKS, LIMITS = CFG.checks, CFG.limits
BODY = 'uav1/base_link'
Q_ID = (0.0, 0.0, 0.0, 1.0)


def gate():
    return OdometryGate(CHECKS, BODY, '/uav1/odom')


def offer(g, now, t, p=(0.0, 0.0, 1.0), q=Q_ID, vb=(0.0, 0.0, 0.0), wb=(0.0, 0.0, 0.0),
          frame='world', child=BODY):
    return g.offer(now, int(round(t * 1e9)), frame, child, p, q, vb, wb)


# -- odometry gate --------------------------------------------------------------------------
def test_twist_in_child_frame_becomes_world_velocity_and_body_rates():
    # yaw +90 deg: body x (forward) points to world +y (north)
    q = Rotation.from_euler('z', 90, degrees=True).as_quat()
    s = offer(gate(), 10.0, 10.0, q=q, vb=(1.0, 0.0, 0.0), wb=(0.1, 0.2, 0.3))
    np.testing.assert_allclose(s.v, (0.0, 1.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(s.omega, (0.1, 0.2, 0.3))
    # a general attitude against scipy's rotation (an independent implementation)
    rot = Rotation.from_euler('ZYX', (0.7, -0.4, 0.9))
    vb, wb = np.array((0.5, -1.2, 0.3)), np.array((-0.3, 0.8, 1.1))
    s = offer(gate(), 10.0, 10.0, p=(0.1, 0.2, 1.3), q=rot.as_quat(), vb=vb, wb=wb)
    np.testing.assert_allclose(s.R, rot.as_matrix(), atol=1e-15)
    np.testing.assert_allclose(s.v, rot.apply(vb), atol=1e-15)
    np.testing.assert_allclose(s.omega, wb)  # body rates stay in the body frame
    assert s.stamp_ns == 10_000_000_000


def _rejects(g, reason, **kw):
    before, count = g.latest, g.rejected[reason]
    with pytest.raises(Rejected) as err:
        offer(g, **kw)
    assert err.value.reason == reason
    assert g.latest is before and g.rejected[reason] == count + 1
    return str(err.value)


def test_bad_messages_are_rejected_with_a_reason():
    g = gate()
    offer(g, 10.0, 10.0)
    assert 'NaN' in _rejects(g, 'nan', now=10.01, t=10.005, p=(math.nan, 0.0, 1.0))
    assert 'NaN' not in _rejects(g, 'frame', now=10.01, t=10.005, child='uav2/base_link')
    _rejects(g, 'frame', now=10.01, t=10.005, frame='map')
    msg = _rejects(g, 'quaternion', now=10.01, t=10.005, q=(0.0, 0.0, 0.0, 1.05))
    assert 'norm 1.05' in msg
    assert '0.490 s ahead' in _rejects(g, 'future', now=10.01, t=10.5)
    assert '0.510 s old' in _rejects(g, 'stale', now=10.51, t=10.0)
    _rejects(g, 'order', now=10.01, t=10.0)          # duplicate of the accepted one
    assert 'position jumped 1.000 m' in _rejects(g, 'jump', now=10.01, t=10.005, p=(1.0, 0.0, 1.0))
    q_flip = Rotation.from_euler('x', 90, degrees=True).as_quat()
    assert 'attitude jumped 1.571 rad' in _rejects(g, 'jump', now=10.01, t=10.005, q=q_flip)
    assert g.accepted == 1


def test_small_quaternion_error_is_normalised():
    q = np.array((0.1, 0.2, 0.3, 0.9))
    q = q / np.linalg.norm(q) * 1.0005
    s = offer(gate(), 10.0, 10.0, q=q)
    np.testing.assert_allclose(s.R @ s.R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(s.R, Rotation.from_quat(q).as_matrix(), atol=1e-12)


def test_plausible_motion_passes_the_jump_check_and_outage_reanchors():
    g = gate()
    offer(g, 10.0, 10.0)
    offer(g, 10.005, 10.005, p=(0.09, 0.0, 1.0))    # 0.09 m <= 10 m/s * 5 ms + 0.05 m
    with pytest.raises(Rejected):
        offer(g, 10.01, 10.01, p=(0.3, 0.0, 1.0))
    # after an outage longer than the timeout the first good message re-anchors the gate
    s = offer(g, 10.5, 10.5, p=(2.0, 0.0, 1.0))
    np.testing.assert_allclose(s.p, (2.0, 0.0, 1.0))


def test_clock_jumping_back_withholds_then_reanchors():
    g = gate()
    s = offer(g, 50.0, 50.0, p=(1.0, 0.0, 1.0))
    v = assess(2.0, {'/uav1/odom': s}, 0.1, {}, LIMITS, max_future=0.02)  # sim restarted at 0
    assert v.action == HOLD and v.reason.startswith('odometry stamped 48.00 s ahead of the clock')
    s2 = offer(g, 2.0, 2.0, p=(0.0, 0.0, 0.5))  # older stamp, far away: accepted as new anchor
    assert g.latest is s2 and assess(2.0, {'/uav1/odom': s2}, 0.1, {}, LIMITS, 0.02).action == OK


# -- verdicts and limits --------------------------------------------------------------------
def test_verdicts():
    g = gate()
    s = offer(g, 10.0, 10.0)
    tl = {'/uav1/tracking_lost': None}
    assert assess(10.0, {'/uav1/odom': None}, 0.1, tl, LIMITS).action == HOLD
    assert assess(10.05, {'/uav1/odom': s}, 0.1, tl, LIMITS).action == OK
    v = assess(10.31, {'/uav1/odom': s}, 0.1, tl, LIMITS)
    assert (v.action, v.reason) == (HOLD, 'odometry stale 0.31 s on /uav1/odom')
    v = assess(10.05, {'/uav1/odom': s}, 0.1, {'/uav1/tracking_lost': True}, LIMITS)
    assert (v.action, v.reason) == (HOLD, 'tracking lost (/uav1/tracking_lost)')
    out = offer(gate(), 10.0, 10.0, p=(3.2, 0.0, 1.0))
    v = assess(10.31, {'/uav1/odom': out}, 0.1, tl, LIMITS)  # outside beats stale
    assert (v.action, v.reason) == (ABORT, 'outside geofence x=3.200 > 2.5 (/uav1/odom)')
    low = offer(gate(), 10.0, 10.0, p=(0.0, 0.0, -0.2))
    assert assess(10.0, {'/uav1/odom': low}, 0.1, tl, LIMITS).reason.startswith(
        'outside geofence z=-0.200 < -0.1')


def test_force_level_limits_tilt_then_thrust():
    max_tilt = LIMITS.max_tilt
    f = np.array((10.0, 0.0, 10.0))  # 45 deg > 35 deg
    lim = limit(f, 0.0, LIMITS, shape_force=True)
    assert lim.tilt_saturated and not lim.thrust_saturated
    assert math.isclose(lim.tilt, math.pi / 4, rel_tol=1e-12)
    assert math.isclose(math.atan2(math.hypot(*lim.force_world[:2]), lim.force_world[2]), max_tilt,
                        rel_tol=1e-12)
    assert lim.force_world[2] == 10.0 and lim.force_world[1] == 0.0
    big = limit(np.array((0.0, 3.0, 40.0)), 0.0, LIMITS, shape_force=True)
    assert big.thrust_saturated and not big.tilt_saturated
    assert math.isclose(np.linalg.norm(big.force_world), LIMITS.thrust_max, rel_tol=1e-12)
    np.testing.assert_allclose(big.force_world / np.linalg.norm(big.force_world),
                               np.array((0.0, 3.0, 40.0)) / math.hypot(3.0, 40.0), rtol=1e-12)
    down = limit(np.array((0.0, 0.0, -5.0)), 0.0, LIMITS, shape_force=True)
    np.testing.assert_allclose(down.force_world, (0.0, 0.0, LIMITS.thrust_min))
    ok = limit(np.array((1.0, 2.0, 14.0)), 0.0, LIMITS, shape_force=True)
    assert not (ok.tilt_saturated or ok.thrust_saturated)
    np.testing.assert_array_equal(ok.force_world, (1.0, 2.0, 14.0))


def test_rate_levels_clip_thrust_and_only_flag_tilt():
    lim = limit(np.array((10.0, 0.0, 10.0)), 45.0, LIMITS, shape_force=False)
    assert lim.tilt_saturated and lim.thrust_saturated and lim.thrust == LIMITS.thrust_max
    np.testing.assert_array_equal(lim.force_world, (10.0, 0.0, 10.0))
    assert limit(np.zeros(3), -3.0, LIMITS, shape_force=False).thrust == LIMITS.thrust_min


# -- supervisor ----------------------------------------------------------------------------
OKV = Verdict(OK, '', '')
STALE = Verdict(HOLD, 'stale:/uav1/odom', 'odometry stale 0.31 s on /uav1/odom')
OUT = Verdict(ABORT, 'fence:/uav1/odom', 'outside geofence x=3.200 > 2.5 (/uav1/odom)')


def sup():
    return Supervisor(CFG.trajectory, land_z=0.0, land_speed=0.3, land_tolerance=0.05)


def here(p=(0.5, 0.5, 1.0), yaw=0.3):
    return lambda: Anchor(np.array(p, float), yaw)


def test_first_odometry_holds_then_start_tracks():
    s = sup()
    s.tick(1.0, STALE, here())
    assert (s.mode, s.output, s.request) == ('IDLE', False, 'NONE')
    s.tick(2.0, OKV, here())
    assert (s.mode, s.output) == ('HOLD', True)
    ref = s.trajectory.sample(123.0)
    np.testing.assert_array_equal(ref.pos, (0.5, 0.5, 1.0))
    assert ref.yaw[0] == 0.3
    ok, msg = s.start(3.0, OKV, here())
    assert ok and s.mode == 'TRACKING' and s.time(3.5) == 0.5
    np.testing.assert_allclose(s.trajectory.sample(0.0).pos, (1.0, 0.0, 1.0))


def test_stale_withholds_and_recovery_holds_where_the_vehicle_is():
    s = sup()
    s.tick(1.0, OKV, here())
    s.start(1.0, OKV, here())
    s.tick(2.0, STALE, here())
    assert (s.mode, s.output) == ('HOLD', False)
    assert s.request == 'HOLD: odometry stale 0.31 s on /uav1/odom'
    key = s.status_key
    s.tick(2.1, Verdict(HOLD, 'stale:/uav1/odom', 'odometry stale 0.41 s on /uav1/odom'), here())
    assert s.status_key == key  # the same cause is not a new status
    assert s.start(2.1, STALE, here()) == (False, 'cannot start: odometry stale 0.31 s on /uav1/odom')
    s.tick(2.2, OKV, here((1.5, 0.0, 1.2)))
    assert (s.mode, s.output, s.request) == ('HOLD', True, 'NONE')
    assert "recovered from 'odometry stale" in s.reason
    np.testing.assert_array_equal(s.trajectory.sample(0.0).pos, (1.5, 0.0, 1.2))


def test_geofence_abort_latches_until_a_service_call():
    s = sup()
    s.tick(1.0, OKV, here())
    s.start(1.0, OKV, here())
    s.tick(2.0, OUT, here())
    assert (s.mode, s.output) == ('ABORT', False)
    assert s.request == 'ABORT: outside geofence x=3.200 > 2.5 (/uav1/odom)'
    s.tick(2.1, OKV, here())  # back inside: still latched
    assert (s.mode, s.output) == ('ABORT', False)
    assert s.hold(2.2, OUT, here())[0] is False
    assert s.hold(2.3, OKV, here())[0] is True
    assert (s.mode, s.output, s.request) == ('HOLD', True, 'NONE')


def test_core_fault_withholds_without_flapping():
    s = sup()
    s.tick(1.0, OKV, here())
    s.fault('xi = 1.2 >= eps = 0.5')
    assert s.request == 'HOLD: controller error: xi = 1.2 >= eps = 0.5' and not s.output
    key = s.status_key
    s.tick(1.1, OKV, here())  # tries again: re-anchored hold ...
    assert s.output
    s.fault('xi = 1.2 >= eps = 0.5')  # ... which fails the same way: same status, no flapping
    assert s.status_key == key


def test_landing_descends_at_the_speed_limit_then_idles():
    traj = landing_trajectory(Anchor(np.array((0.3, -0.2, 1.2)), 0.5), land_z=0.0, speed=0.3)
    ts = np.linspace(0.0, traj.period, 4001)
    z = np.array([traj.sample(t).pos[2] for t in ts])
    vz = np.diff(z) / np.diff(ts)  # finite differences, independent of the smoothstep formula
    assert z[0] == 1.2 and abs(z[-1]) < 1e-12
    assert -0.3 * (1 + 1e-6) <= vz.min() <= -0.3 * 0.999 and vz.max() <= 1e-9
    np.testing.assert_allclose(traj.sample(traj.period + 5.0).pos, (0.3, -0.2, 0.0), atol=1e-12)
    s = sup()
    assert s.land(0.0, OKV, here())[0] is False  # IDLE: nothing to land
    s.tick(1.0, OKV, here())
    ok, _ = s.land(1.0, OKV, here((0.0, 0.0, 1.2)))
    assert ok and s.mode == 'LANDING'
    s.tick(1.0 + traj.period + 0.1, OKV, here((0.0, 0.0, 0.3)))  # descent over, not down yet
    assert s.mode == 'LANDING'
    s.tick(1.0 + traj.period + 0.2, OKV, here((0.0, 0.0, 0.02)))
    assert (s.mode, s.output) == ('IDLE', False) and s.reason == 'landed at z=0.02'
    s.tick(50.0, OKV, here())  # no automatic hold after landing
    assert s.mode == 'IDLE'


def test_landing_resumes_from_where_it_recovers():
    s = sup()
    s.tick(1.0, OKV, here())
    s.land(1.0, OKV, here((0.0, 0.0, 1.2)))
    s.tick(2.0, STALE, here())
    s.tick(3.0, OKV, here((0.0, 0.0, 0.9)))
    assert s.mode == 'LANDING' and s.output
    assert s.trajectory.sample(0.0).pos[2] == 0.9 and isinstance(s.trajectory, trajectories.Waypoints)
