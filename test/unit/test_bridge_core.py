"""mavlink_bridge core without ROS or sockets: thrust model, setpoint encoding, frames,
preflight refusals, failsafe ladder, external nav, command/ACK bookkeeping."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from tps_control.geometry import quat_to_rot
from tps_sim_bridge.mavlink import frames_ned
from tps_sim_bridge.mavlink import commands, extnav, failsafe, preflight, setpoints
from tps_sim_bridge.mavlink.thrust_model import (G, ThrustModel, ThrustModelError, calibrate_hover,
                                                stick_from_throttle, throttle_from_stick)

finite = st.floats(-50, 50, allow_nan=False)


# -- thrust model ---------------------------------------------------------------------------
def ardupilot_chain(u, expo, v):
    """Independent forward model: ArduPilot with MOT_THST_EXPO = expo and MOT_BAT_VOLT_MAX = 0
    maps u to the actuator a with the inverse of its thrust curve (throttle_ratio, lift_max =
    1, battery_scale = 1), solved here by bisection; the motor on
    a battery at voltage fraction v then gives F_max ((1-e) a v + e (a v)^2)."""
    lo, hi = 0.0, 1.0                      # a solves (1-e) a + e a^2 = u (monotone): bisection
    for _ in range(80):
        a = 0.5 * (lo + hi)
        lo, hi = (a, hi) if (1 - expo) * a + expo * a * a < u else (lo, a)
    x = a * v
    return (1 - expo) * x + expo * x * x


@given(f=st.floats(0.5, 25.0), expo=st.floats(-0.9, 0.9), volts=st.floats(13.0, 16.8))
@settings(max_examples=200, deadline=None)
@example(f=25.0, expo=-0.08734942263682, volts=13.0)   # curve(1.0) rounded to 1 - 1 ulp
def test_battery_compensated_thrust_reaches_the_requested_newtons(f, expo, volts):
    m = ThrustModel(max_thrust_n=30.0, expo=expo, battery_compensation=True,
                    batt_volt_max=16.8, batt_volt_min=13.2)
    u, sat = m.to_normalized(f, volts)
    v = m.voltage_fraction(volts)
    achieved = 30.0 * ardupilot_chain(u, expo, v)
    if not sat:
        assert achieved == pytest.approx(f, rel=1e-9, abs=1e-9)
        assert m.to_newtons(u, volts) == pytest.approx(f, rel=1e-9)
    else:
        assert u == 1.0 and achieved < f


def test_uncompensated_thrust_is_linear_and_saturates():
    m = ThrustModel(max_thrust_n=28.0)
    assert m.to_normalized(14.0) == (0.5, False)
    assert m.to_normalized(35.0) == (1.0, True)
    with pytest.raises(ThrustModelError, match="negative"):
        m.to_normalized(-1.0)
    with pytest.raises(ThrustModelError, match="not finite"):
        m.to_normalized(float("nan"))
    # voltage below a quarter of the minimum counts as no reading (ArduPilot's rule)
    mc = ThrustModel(28.0, battery_compensation=True, batt_volt_max=16.8, batt_volt_min=13.2)
    assert mc.voltage_fraction(2.0) == 1.0 and mc.voltage_fraction(None) == 1.0
    assert mc.voltage_fraction(10.0) == pytest.approx(13.2 / 16.8)


def test_bad_model_parameters_are_named():
    with pytest.raises(ThrustModelError, match="max_thrust_n"):
        ThrustModel(max_thrust_n=0.0)
    with pytest.raises(ThrustModelError, match="hover_throttle"):
        ThrustModel(20.0, hover_throttle=0.9)
    with pytest.raises(ThrustModelError, match="batt_volt_min"):
        ThrustModel(20.0, battery_compensation=True, batt_volt_max=12.0, batt_volt_min=13.0)


def test_rc_throttle_curve_matches_arducopter_and_inverts():
    # ArduCopter: hover 0.5 -> expo 0: linear; mid stick always gives 0.5 before expo
    assert throttle_from_stick(0.5, 0.5) == pytest.approx(0.5)
    hover = 0.35
    k = -(hover - 0.5) / 0.375
    assert throttle_from_stick(0.5, hover) == pytest.approx(0.5 * (1 - k) + k * 0.125)
    for u in np.linspace(0, 1, 41):
        s = stick_from_throttle(u, hover)
        assert throttle_from_stick(s, hover) == pytest.approx(u, abs=1e-8)


def test_hover_calibration_recovers_known_max_thrust():
    rng = np.random.default_rng(1)
    fmax, mass = 31.0, 1.442
    tilt = rng.uniform(0, 0.2, 400)
    u = mass * G / fmax / np.cos(tilt) + rng.normal(0, 0.01, 400)
    a_up = fmax * u * np.cos(tilt) / mass - G + rng.normal(0, 0.05, 400)
    cal = calibrate_hover(u, a_up, np.cos(tilt), mass)
    assert cal.max_thrust_n == pytest.approx(fmax, rel=2e-3)
    assert cal.hover_throttle == pytest.approx(mass * G / fmax, rel=2e-3)
    assert cal.residual_rms_n < 0.1
    with pytest.raises(ThrustModelError, match="samples"):
        calibrate_hover(u[:10], a_up[:10], np.cos(tilt[:10]), mass)


# -- setpoints and frames -------------------------------------------------------------------
MODEL = ThrustModel(max_thrust_n=30.0)


@given(fx=finite, fy=finite, fz=st.floats(0.5, 50), yaw=st.floats(-math.pi, math.pi))
@settings(max_examples=300, deadline=None)
def test_force_attitude_points_thrust_along_force_with_requested_heading(fx, fy, fz, yaw):
    f = np.array((fx, fy, fz))
    t = setpoints.force_attitude_target(f, yaw, MODEL)
    assert t.type_mask == 7
    R_ned_frd = quat_to_rot(frames_ned.from_wxyz(t.q_wxyz))
    # body -z (FRD up) in NED must be the force direction converted to NED
    up_ned = R_ned_frd @ np.array((0, 0, -1.0))
    assert np.allclose(up_ned, frames_ned.enu_to_ned(f / np.linalg.norm(f)), atol=1e-9)
    # heading: body x projected on the horizontal plane points along yaw (ENU) = pi/2 - yaw (NED)
    x_ned = R_ned_frd[:, 0]
    assert math.remainder(math.atan2(x_ned[1], x_ned[0]) - (math.pi / 2 - yaw), 2 * math.pi) \
        == pytest.approx(0, abs=1e-7)
    assert t.thrust == pytest.approx(min(np.linalg.norm(f) / 30.0, 1.0))


def test_force_below_horizon_or_zero_is_refused():
    with pytest.raises(setpoints.SetpointError, match="horizon"):
        setpoints.force_attitude_target((1.0, 0.0, -0.1), 0.0, MODEL)
    with pytest.raises(setpoints.SetpointError, match="magnitude"):
        setpoints.force_attitude_target((0.0, 0.0, 1e-5), 0.0, MODEL)
    with pytest.raises(setpoints.SetpointError, match="not finite"):
        setpoints.force_attitude_target((0.0, math.nan, 10.0), 0.0, MODEL)


def test_rates_target_converts_flu_to_frd_and_uses_mask_128():
    t = setpoints.rates_target(15.0, (0.1, 0.2, 0.3), MODEL)
    assert t.type_mask == 128 and t.body_rates_frd == (0.1, -0.2, -0.3)
    assert t.thrust == pytest.approx(0.5)
    setpoints.check_attitude_mask(t.type_mask)


@given(p=st.tuples(finite, finite, st.floats(0.2, 10)), yaw=st.floats(-3 * math.pi, 3 * math.pi))
@settings(max_examples=100, deadline=None)
def test_stale_hold_is_a_position_target_the_plant_holds_in_enu(p, yaw):
    """The bridge's stale-stream hold, packed to MAVLink bytes and parsed by the plant's
    ArduPilot model: position-only GUIDED target at the mocap position and heading."""
    from pymavlink.dialects.v20 import ardupilotmega as mav
    from sim.test_autopilot_copter import flying_guided   # the emulator tests' GUIDED set-up
    from tps_sim_bridge.autopilot.copter import Copter, CopterConfig
    h = setpoints.hold_position_target(p, yaw)
    assert h.type_mask == 56 | 448 | 2048 and h.coordinate_frame == 1
    link = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    wire = mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, h.coordinate_frame, h.type_mask, *h.position_ned, 0, 0, 0, 0, 0, 0, h.yaw_ned, 0).pack(link)
    msg = mav.MAVLink(None).decode(bytearray(wire))
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.handle(msg, 0.1)
    assert c.submode == "pos"
    assert np.allclose(c.pos.p_t, p, atol=1e-5)                       # float32 on the wire
    assert math.remainder(c._yaw_target - yaw, 2 * math.pi) == pytest.approx(0, abs=1e-6)
    assert c._yaw_rate == 0.0


def test_stale_hold_refuses_bad_position():
    with pytest.raises(setpoints.SetpointError, match="hold position .*not finite"):
        setpoints.hold_position_target((0.0, math.nan, 1.0), 0.0)
    with pytest.raises(setpoints.SetpointError, match="hold yaw .*not finite"):
        setpoints.hold_position_target((0.0, 0.0, 1.0), math.inf)
    with pytest.raises(setpoints.SetpointError, match=r"shape \(2,\)"):
        setpoints.hold_position_target((0.0, 1.0), 0.0)


@pytest.mark.parametrize("mask", [1, 2, 4, 3, 5, 6, 128 | 1, 128 | 6])
def test_partial_rate_masks_are_refused(mask):
    with pytest.raises(setpoints.SetpointError, match="partially set"):
        setpoints.check_attitude_mask(mask)


def test_throttle_ignore_mask_is_refused():
    with pytest.raises(setpoints.SetpointError, match="throttle ignored"):
        setpoints.check_attitude_mask(128 | 64)


def test_accel_target_excludes_gravity_in_ned():
    m = 1.5
    hover = setpoints.accel_target((0.0, 0.0, m * G), m)
    assert np.allclose(hover.accel_ned, 0.0, atol=1e-12) and hover.type_mask == 3135
    # 1 N east, 2 N north extra on a hover: a_ned = (north, east, -up)
    a = setpoints.accel_target((1.0, 2.0, m * G + 3.0), m)
    assert np.allclose(a.accel_ned, (2.0 / m, 1.0 / m, -3.0 / m))
    assert 3135 & setpoints.POSITION_TARGET_FORCE_SET == 0


def test_rc_override_signs_follow_arducopter_sticks():
    mp = setpoints.RcMapping(angle_max_rad=math.radians(30), pwm_min=1000, pwm_trim=1500, pwm_max=2000)
    m = ThrustModel(30.0, hover_throttle=0.5)
    hover = m.max_thrust_n * 0.5
    level = setpoints.rc_override((0, 0, hover), 0.0, 0.0, m, mp)
    assert (level.roll, level.pitch, level.yaw) == (1500, 1500, 1500)
    assert level.throttle == 1500       # hover throttle 0.5 -> mid stick
    # heading east (ENU yaw 0): force towards north (ENU +y) is a roll to the LEFT: roll < 0
    tilt = math.radians(10)
    left = setpoints.rc_override((0, hover * math.sin(tilt), hover * math.cos(tilt)), 0.0, 0.0, m, mp)
    assert left.roll == pytest.approx(1500 - 500 * 10 / 30, abs=1) and left.pitch == 1500
    # force towards east with heading east is nose down: pitch < 0 (stick forward, low PWM)
    fwd = setpoints.rc_override((hover * math.sin(tilt), 0, hover * math.cos(tilt)), 0.0, 0.0, m, mp)
    assert fwd.pitch == pytest.approx(1500 - 500 * 10 / 30, abs=1) and fwd.roll == 1500
    # desired yaw left of the current one (ENU +) is a negative NED yaw rate: low PWM
    turn = setpoints.rc_override((0, 0, hover), 0.3, 0.0, m, mp)
    assert turn.yaw < 1500


# -- external navigation --------------------------------------------------------------------
def test_odometry_uses_the_only_frames_ardupilot_accepts_and_converts():
    q = (0.0, 0.0, math.sin(0.25), math.cos(0.25))          # yaw 0.5 rad ENU
    cov = np.diag([1e-4, 4e-4, 9e-4, 1e-3, 2e-3, 3e-3]).ravel()
    o = extnav.odometry(5_000_000_123, (1.0, 2.0, 3.0), q, (0.5, 0.1, -0.2), (0.01, 0.02, 0.03),
                        cov, cov, reset_counter=3)
    assert (o.frame_id, o.child_frame_id) == (20, 12)
    assert o.xyz_ned == (2.0, 1.0, -3.0) and o.time_usec == 5_000_000
    assert o.vel_frd == (0.5, -0.1, 0.2) and o.rates_frd == (0.01, -0.02, -0.03)
    # ArduPilot's position error: sqrt(cov[0] + cov[6] + cov[11]) of the upper triangle
    pc = o.pose_covariance
    assert len(pc) == 21 and math.sqrt(pc[0] + pc[6] + pc[11]) == pytest.approx(math.sqrt(14e-4))
    assert (pc[0], pc[6]) == pytest.approx((4e-4, 1e-4))   # x_ned = north = ENU y
    R = quat_to_rot(frames_ned.from_wxyz(o.q_wxyz))
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(math.pi / 2 - 0.5)
    v = extnav.vision_position(5_000_000_123, (1.0, 2.0, 3.0), q, cov, 3)
    assert v.rpy[2] == pytest.approx(math.pi / 2 - 0.5) and v.xyz_ned == (2.0, 1.0, -3.0)


def test_extnav_rejects_bad_odometry():
    cov = np.eye(6).ravel() * 1e-4
    with pytest.raises(extnav.ExtNavError, match="not unit"):
        extnav.vision_position(1000, (0, 0, 0), (0, 0, 0, 0.9), cov, 0)
    with pytest.raises(extnav.ExtNavError, match="not finite"):
        extnav.vision_position(1000, (0, math.nan, 0), (0, 0, 0, 1), cov, 0)


def test_forwarder_decimates_and_counts_reacquisitions():
    fw = extnav.Forwarder(rate_hz=50)
    sent = [fw.due(k * 5_000_000) for k in range(40)]          # 200 Hz in
    assert sum(sent) == 10                                     # 50 Hz out
    fw.tracking(True)
    assert not fw.due(300_000_000)
    fw.tracking(False)
    assert fw.reset_counter == 1 and fw.due(301_000_000)


# -- preflight ------------------------------------------------------------------------------
GOOD = {"GUID_OPTIONS": 8, "ATC_ANGLE_BOOST": 0, "GUID_TIMEOUT": 3,
        "EK3_SRC1_POSXY": 6, "EK3_SRC1_POSZ": 6, "EK3_SRC1_YAW": 6, "EK3_SRC1_VELXY": 0,
        "EK3_SRC1_VELZ": 0}


def test_good_configuration_passes():
    cfg = preflight.PreflightConfig(path="rates", setpoint_timeout_s=0.25)
    assert preflight.check(GOOD, cfg, extnav_age_s=0.01) == []


@pytest.mark.parametrize("name,value,needed", [
    ("GUID_OPTIONS", 0, "bit 3 set (value 8)"), ("ATC_ANGLE_BOOST", 1, "0"),
    ("GUID_TIMEOUT", 0.2, "0.25 < value <= 3.0 s"), ("EK3_SRC1_POSXY", 3, "6"),
    ("EK3_SRC1_YAW", 1, "6"), ("EK3_SRC1_VELXY", 6, "0")])
def test_each_contradiction_is_named(name, value, needed):
    cfg = preflight.PreflightConfig(path="attitude", setpoint_timeout_s=0.25)
    refusals = preflight.check({**GOOD, name: value}, cfg, extnav_age_s=0.01)
    assert [r.parameter for r in refusals] == [name]
    assert needed in str(refusals[0]) and str(refusals[0]).startswith(f"{name} = {value}")


def test_missing_parameter_and_missing_extnav_refuse():
    cfg = preflight.PreflightConfig(path="rates", setpoint_timeout_s=0.25)
    params = dict(GOOD)
    del params["GUID_OPTIONS"]
    names = [r.parameter for r in preflight.check(params, cfg, extnav_age_s=None)]
    assert names == ["GUID_OPTIONS", "external navigation"]


def test_accel_path_does_not_need_thrust_options():
    cfg = preflight.PreflightConfig(path="accel", setpoint_timeout_s=0.25)
    assert preflight.check({**GOOD, "GUID_OPTIONS": 0, "ATC_ANGLE_BOOST": 1}, cfg, 0.0) == []


# -- failsafe ladder ------------------------------------------------------------------------
def _flying(t, **kw):
    base = dict(armed=True, last_setpoint_t=t, last_mocap_t=t, tracking_lost=False,
                last_heartbeat_t=t)
    base.update(kw)
    return failsafe.Inputs(**base)


def test_ladder_stale_setpoints_stop_forwarding_then_resume():
    lad = failsafe.Ladder(failsafe.LadderConfig(setpoint_timeout_s=0.25))
    lad.update(0.0, _flying(0.0))
    assert lad.state == "ACTIVE" and lad.forwarding and lad.link == "LINK_OK"
    tr = lad.update(0.3, _flying(0.3, last_setpoint_t=0.0))
    assert lad.state == "SETPOINT_STALE" and not lad.forwarding and tr[0].command is None
    lad.update(0.4, _flying(0.4))
    assert lad.state == "ACTIVE"


@pytest.mark.parametrize("kw,reason", [
    (dict(tracking_lost=True), "tracking lost"),
    (dict(last_mocap_t=0.0), "no mocap odometry"),
    (dict(abort_request="ABORT: geofence"), "controller request"),
    (dict(position_enu=(0.0, 0.0, 3.5)), "geofence breach: z")])
def test_ladder_lands_and_latches(kw, reason):
    cfg = failsafe.LadderConfig(fence_min=(-2, -2, -0.1), fence_max=(2, 2, 3))
    lad = failsafe.Ladder(cfg)
    lad.update(0.0, _flying(0.0))
    tr = lad.update(1.0, _flying(1.0, **kw))
    assert lad.state == "LAND" and tr[-1].command == "LAND" and reason in tr[-1].reason
    lad.update(1.1, _flying(1.1))          # all fine again: LAND stays latched
    assert lad.state == "LAND"
    lad.update(2.0, _flying(2.0, armed=False))
    assert lad.state == "DISARMED"


def test_ladder_brake_then_land_and_link_flag():
    lad = failsafe.Ladder(failsafe.LadderConfig(brake_s=1.0, link_timeout_s=2.0))
    lad.update(0.0, _flying(0.0))
    tr = lad.update(0.5, _flying(0.5, tracking_lost=True))
    assert lad.state == "BRAKE" and tr[-1].command == "BRAKE"
    assert lad.update(1.0, _flying(1.0, tracking_lost=True)) == []
    tr = lad.update(1.6, _flying(1.6, tracking_lost=True, last_heartbeat_t=-1.0))
    kinds = {(t.kind, t.to, t.command) for t in tr}
    assert ("link", "LINK_LOST", None) in kinds and ("flight", "LAND", "LAND") in kinds
    tr = lad.update(1.7, _flying(1.7, tracking_lost=True))
    assert [(t.kind, t.to) for t in tr] == [("link", "LINK_OK")]
    assert len(lad.history) == 6


# -- commands -------------------------------------------------------------------------------
def test_command_answers_only_on_ack_with_statustext_reason():
    tr = commands.CommandTracker(timeout_s=0.5, retries=1)
    assert tr.start(commands.arm(), "tok", 0.0) is None
    assert tr.start(commands.arm(), "tok2", 0.0) is not None
    assert [c.params[0] for c, _ in tr.to_send(0.0)] == [1]
    tr.on_statustext("PreArm: Need Position Estimate")
    out = tr.on_ack(400, 4, 0.1)
    assert out.token == "tok" and not out.success
    assert "FAILED" in out.message and "Need Position Estimate" in out.message


def test_command_retries_then_times_out():
    tr = commands.CommandTracker(timeout_s=0.5, retries=1)
    tr.start(commands.set_mode("LAND"), 1, 0.0)
    assert [n for _, n in tr.to_send(0.0)] == [0]
    assert tr.to_send(0.2) == [] and tr.expired(0.2) == []
    assert [n for _, n in tr.to_send(0.5)] == [1]
    [out] = tr.expired(1.0)
    assert not out.success and "no COMMAND_ACK after 2 attempts" in out.message


def test_command_values():
    assert commands.emergency_stop().params[:2] == (0, 21196)
    assert commands.set_mode("GUIDED").params[:2] == (1, 4)
    assert commands.takeoff(1.5).params[6] == 1.5
    with pytest.raises(ValueError, match="mode"):
        commands.set_mode("FLY")
