"""The Copter state machine, one ArduPilot rule per test (pure logic, no sockets).

Messages are real pymavlink MAVLink 2 message objects; expected values are worked out from
ArduPilot's rules (see tps_sim_bridge.autopilot.copter's docstring) and the frame maps."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tps_control.geometry import heading, rot_z
from tps_sim_bridge.mavlink import frames_ned as fn
from tps_sim_bridge.autopilot.copter import (BRAKE, GUIDED, LAND, STABILIZE, Copter, CopterConfig,
                                             VehicleTruth)

ACCEPTED, DENIED, FAILED, UNSUPPORTED = 0, 2, 4, 3
DT = 0.0025


def truth(p=(0.0, 0.0, 0.0), yaw=0.0, on_ground=True, v=(0.0, 0.0, 0.0)):
    return VehicleTruth(np.array(p, float), np.array(v, float), rot_z(yaw), np.zeros(3), on_ground)


def acks(c, command):
    return [f["result"] for n, f in c.outbox if n == "COMMAND_ACK" and f["command"] == command]


def cmd_long(command, *params):
    p = list(params) + [0.0] * (7 - len(params))
    return mav.MAVLink_command_long_message(1, 1, command, 0, *p)


def vision(x=0.0, y=0.0, z=0.0, yaw=0.0):
    return mav.MAVLink_vision_position_estimate_message(0, x, y, z, 0.0, 0.0, yaw)


def att_target(type_mask, q=(1.0, 0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), thrust=0.5):
    return mav.MAVLink_set_attitude_target_message(0, 1, 1, type_mask, q, *rates, thrust)


def pos_target(type_mask, frame=1, pos=(0, 0, 0), vel=(0, 0, 0), acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0):
    return mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, type_mask, *pos, *vel, *acc,
                                                             yaw, yaw_rate)


def flying_guided(c: Copter, t=0.0, alt=2.0):
    """A copter armed in GUIDED, in the air at alt, external nav fresh."""
    c.update(t, DT, truth((0, 0, 0)))
    c.handle(vision(0, 0, 0), t)
    c.set_mode(GUIDED, t)
    c.handle(cmd_long(400, 1), t)
    assert c.armed
    c.handle(cmd_long(22, 0, 0, 0, 0, 0, 0, alt), t)
    c.handle(vision(0, 0, -alt), t)
    c.update(t, DT, truth((0, 0, alt), on_ground=False))
    c.outbox.clear()
    return c


def test_mode_numbers_set_mode_message_and_do_set_mode():
    c = Copter()
    c.update(0.0, DT, truth())
    for number in (GUIDED, LAND, BRAKE, STABILIZE):
        c.handle(mav.MAVLink_set_mode_message(1, 1, number), 0.0)
        assert c.mode == number
    assert acks(c, 11) == [ACCEPTED] * 4          # ArduPilot acks SET_MODE as "command" 11
    c.outbox.clear()
    c.handle(cmd_long(176, 1, GUIDED), 0.0)
    assert acks(c, 176) == [ACCEPTED] and c.mode == GUIDED
    c.handle(cmd_long(176, 1, 3), 0.0)            # AUTO is not emulated
    c.handle(cmd_long(176, 0, LAND), 0.0)         # no CUSTOM_MODE_ENABLED flag
    assert acks(c, 176) == [ACCEPTED, FAILED, UNSUPPORTED] and c.mode == GUIDED


def test_arming_refused_without_external_nav_then_accepted():
    c = Copter(params={"EK3_SRC1_POSXY": 6})
    c.set_mode(GUIDED, 0.0)
    c.update(0.0, DT, truth())
    c.handle(cmd_long(400, 1), 0.0)
    assert acks(c, 400) == [FAILED] and not c.armed
    texts = [f["text"] for n, f in c.outbox if n == "STATUSTEXT"]
    assert texts and texts[0].startswith("PreArm:")
    c.handle(vision(), 0.1)
    c.handle(cmd_long(400, 1), 0.2)
    assert acks(c, 400)[-1] == ACCEPTED and c.armed
    # stale external nav counts as absent again: AP_VisualOdom_Backend::healthy is
    # (now - last_update_ms) < AP_VISUALODOM_TIMEOUT_MS = 300, strict
    d = Copter(params={"EK3_SRC1_POSXY": 6})
    d.set_mode(GUIDED, 0.0)
    d.handle(vision(), 0.0)
    d.handle(cmd_long(400, 1), 1.0)
    assert acks(d, 400) == [FAILED]
    assert d.ext_nav_healthy(0.299) and not d.ext_nav_healthy(0.3)


def test_force_arm_and_force_disarm_magic_values():
    c = Copter(params={"EK3_SRC1_POSXY": 6})
    c.update(0.0, DT, truth())
    c.handle(cmd_long(400, 1, 2989), 0.0)
    assert acks(c, 400) == [ACCEPTED] and c.armed
    c.land_complete = False                        # in the air
    c.handle(cmd_long(400, 0), 0.0)
    assert acks(c, 400)[-1] == FAILED and c.armed
    c.handle(cmd_long(400, 0, 21196), 0.0)
    assert acks(c, 400)[-1] == ACCEPTED and not c.armed
    c.handle(cmd_long(400, 0.5), 0.0)
    assert acks(c, 400)[-1] == UNSUPPORTED


def test_guided_requires_position_while_armed():
    c = Copter(params={"EK3_SRC1_POSXY": 6})
    c.update(0.0, DT, truth())
    c.handle(vision(), 0.0)
    c.handle(cmd_long(400, 1), 0.0)                # arms in STABILIZE
    assert c.armed
    # the EKF3 dead-reckons until posRetryTimeNoVel_ms = 7000 ms (NavEKF3_core::setAidingMode)
    assert not c.set_mode(GUIDED, 7.5)              # external nav 7.5 s old
    assert c.mode == STABILIZE
    assert c.set_mode(GUIDED, 6.9)                  # 6.9 s old: position still usable
    c.set_mode(STABILIZE, 6.9)
    c.handle(vision(), 7.5)
    assert c.set_mode(GUIDED, 7.5)


def test_set_attitude_target_ignored_outside_guided():
    c = Copter(CopterConfig(require_external_nav=False))
    c.update(0.0, DT, truth())
    c.handle(att_target(0b111), 0.0)
    assert c.submode != "angle" and c._ang is None


def test_mixed_body_rate_ignore_bits_rejected_and_vehicle_holds():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.handle(att_target(0b111, thrust=0.7), 0.1)
    assert c.submode == "angle"
    c.handle(att_target(0b011, thrust=0.7), 0.2)   # roll+pitch ignored, yaw rate not
    assert c.submode == "velaccel"                 # ModeGuided::init(true)
    assert np.allclose(c.pos.v_t, 0.0) and np.allclose(c.pos.a_t, 0.0)
    assert np.allclose(c.pos.p_t, (0.0, 0.0, 2.0))
    assert any("mixed" in e for e in c.events)


def test_body_rates_all_given_are_used_in_flu():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.handle(att_target(128, rates=(0.1, 0.2, 0.3), thrust=0.5), 0.1)   # attitude ignored
    d = c.update(0.1, DT, truth((0, 0, 2), on_ground=False))
    assert d.kind == "rates" and d.R_d is None
    assert np.allclose(d.omega_d, (0.1, -0.2, -0.3))


def test_non_unit_quaternion_rejected_unless_attitude_ignored():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.handle(att_target(0b111, q=(0.9, 0.0, 0.0, 0.0)), 0.1)
    assert c.submode == "velaccel"
    c.handle(att_target(0b111 | 128, q=(0.9, 0.0, 0.0, 0.0), rates=(0, 0, 0)), 0.2)
    assert c.submode == "angle"


def test_quaternion_target_frame():
    """NED/FRD quaternion of (roll 0.2, pitch 0, yaw 0) -> R_d raises the body y axis."""
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    R_ned = fn.rot_from_euler_zyx(0.2, 0.0, 0.0)
    from tps_control.geometry import rot_to_quat
    c.handle(att_target(0b111, q=fn.to_wxyz(rot_to_quat(R_ned))), 0.1)
    d = c.update(0.1, DT, truth((0, 0, 2), on_ground=False))
    assert d.kind == "attitude"
    assert math.isclose(d.R_d[2, 1], math.sin(0.2), abs_tol=1e-9)
    assert math.isclose(heading(d.R_d), math.pi / 2, abs_tol=1e-9)   # NED yaw 0 = north


def test_thrust_as_thrust_with_guid_options_bit3():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False), {"GUID_OPTIONS": 8}))
    c.handle(att_target(0b111, thrust=0.62), 0.1)
    d = c.update(0.1, DT, truth((0, 0, 2), on_ground=False))
    assert math.isclose(d.throttle, 0.62) and math.isclose(d.boost_cos_target, 1.0)
    c.handle(att_target(0b111, thrust=1.7), 0.2)    # clamped to 1
    assert math.isclose(c.update(0.2, DT, truth((0, 0, 2), on_ground=False)).throttle, 1.0)
    c.params["ATC_ANGLE_BOOST"] = 0
    assert c.update(0.2, DT, truth((0, 0, 2), on_ground=False)).boost_cos_target is None


@pytest.mark.parametrize("thrust,climb", [(0.5, 0.0), (1.0, 2.5), (0.75, 1.25), (0.0, -1.5), (0.25, -0.75)])
def test_thrust_as_climb_rate_when_bit3_clear(thrust, climb):
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.handle(att_target(0b111, thrust=thrust), 0.1)
    c.update(0.1, DT, truth((0, 0, 2), on_ground=False))
    assert math.isclose(c.pos.v_t[2], climb, abs_tol=1e-9)


def test_guid_timeout_levels_at_current_yaw_and_holds_altitude():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False), {"GUID_OPTIONS": 8, "GUID_TIMEOUT": 2.0}))
    R_ned = fn.rot_from_euler_zyx(0.3, 0.1, 0.0)   # tilted, nose north
    from tps_control.geometry import rot_to_quat
    c.handle(att_target(0b111, q=fn.to_wxyz(rot_to_quat(R_ned)), thrust=0.6), 1.0)
    d = c.update(2.9, DT, truth((0, 0, 2), on_ground=False))
    assert d.R_d[2, 2] < 0.96 and math.isclose(d.throttle, 0.6)
    d = c.update(3.01, DT, truth((0, 0, 2), on_ground=False))  # > 2 s after the setpoint
    assert np.allclose(d.R_d[:, 2], (0, 0, 1), atol=1e-12)      # level
    assert math.isclose(heading(d.R_d), math.pi / 2, abs_tol=1e-9)
    assert not c._ang[4] and math.isclose(c.pos.v_t[2], 0.0)    # climb-rate control, climb 0
    assert math.isclose(c.pos.p_t[2], 2.0, abs_tol=1e-6)


def test_accel_only_position_target_is_an_acceleration_demand_in_enu():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.handle(pos_target(3135, acc=(1.0, -0.5, -0.2)), 0.1)   # north 1, west 0.5, up 0.2
    assert c.submode == "accel"
    assert np.allclose(c.pos.a_t, (-0.5, 1.0, 0.2))
    c.handle(pos_target(3135 | 512, acc=(1.0, 0.0, 0.0)), 0.2)   # FORCE bit
    assert c.submode == "velaccel" and np.allclose(c.pos.a_t, 0.0)


def test_position_target_rules():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.handle(pos_target(0b110111111000, pos=(1.0, 2.0, -3.0)), 0.1)   # position only
    assert c.submode == "pos" and np.allclose(c.pos.p_t, (2.0, 1.0, 3.0))
    c.handle(pos_target(0b110111000111, vel=(0.0, 1.0, 0.0)), 0.2)    # velocity only: east 1
    assert c.submode == "velaccel" and np.allclose(c.pos.v_t, (1.0, 0.0, 0.0))
    c.handle(pos_target(0b110111000111, vel=(2000.0, 0, 0)), 0.3)     # insane velocity
    assert np.allclose(c.pos.v_t, 0.0)
    c.handle(pos_target(3135, frame=6, acc=(1, 0, 0)), 0.4)           # GLOBAL_RELATIVE_ALT_INT
    assert c.submode == "velaccel" and np.allclose(c.pos.a_t, 0.0)
    c.set_mode(LAND, 0.5)
    before = c.pos.a_t.copy()
    c.handle(pos_target(3135, acc=(1, 0, 0)), 0.6)                    # only in GUIDED
    assert c.mode == LAND and np.allclose(c.pos.a_t, before)


def test_takeoff_rules():
    c = Copter(CopterConfig(require_external_nav=False))
    c.update(0.0, DT, truth())
    c.set_mode(GUIDED, 0.0)
    c.handle(cmd_long(22, 0, 0, 0, 0, 0, 0, 2.0), 0.0)
    assert acks(c, 22) == [FAILED]                                    # disarmed
    c.handle(cmd_long(400, 1), 0.0)
    c.handle(mav.MAVLink_command_int_message(1, 1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 0, 2.0), 0.0)
    assert acks(c, 22)[-1] == DENIED                                  # COMMAND_INT, frame LOCAL_NED
    c.handle(cmd_long(22, 0, 0, 0, 0, 0, 0, -1.0), 0.0)
    assert acks(c, 22)[-1] == FAILED                                  # downwards
    c.handle(cmd_long(22, 0, 0, 0, 0, 0, 0, 2.0), 0.0)
    assert acks(c, 22)[-1] == ACCEPTED and c.submode == "takeoff"
    c.handle(cmd_long(22, 0, 0, 0, 0, 0, 0, 3.0), 0.0)
    assert acks(c, 22)[-1] == FAILED                                  # not landed any more
    c.handle(cmd_long(21), 0.1)
    assert acks(c, 21) == [ACCEPTED] and c.mode == LAND


def test_params_read_set_and_types():
    c = Copter()
    c.handle(mav.MAVLink_param_request_read_message(1, 1, b"GUID_TIMEOUT", -1), 0.0)
    c.handle(mav.MAVLink_param_set_message(1, 1, b"GUID_OPTIONS", 8.0, 6), 0.0)
    c.handle(mav.MAVLink_param_set_message(1, 1, b"EK3_SRC1_POSXY", 6.0, 2), 0.0)
    c.handle(mav.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, 9), 0.0)
    c.handle(mav.MAVLink_param_set_message(1, 1, b"MOT_THST_HOVER", float("nan"), 9), 0.0)
    vals = [(f["param_id"], f["param_value"], f["param_type"]) for n, f in c.outbox if n == "PARAM_VALUE"]
    assert vals == [("GUID_TIMEOUT", 3.0, 9), ("GUID_OPTIONS", 8.0, 6), ("EK3_SRC1_POSXY", 6.0, 2)]
    assert c.params["MOT_THST_HOVER"] == 0.35 and c.params["GUID_OPTIONS"] == 8
    c.handle(mav.MAVLink_param_set_message(9, 1, b"GUID_TIMEOUT", 1.0, 9), 0.0)  # other system
    assert c.params["GUID_TIMEOUT"] == 3.0


def test_odometry_only_local_frd_body_frd():
    c = Copter(params={"EK3_SRC1_POSXY": 6})
    c.update(0.0, DT, truth())
    odo = lambda frame, child: mav.MAVLink_odometry_message(0, frame, child, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0,
                                                            [0] * 21, [0] * 21)
    c.handle(odo(1, 8), 0.0)       # LOCAL_NED / BODY_NED: ignored
    assert not c.ext_nav_healthy(0.0)
    c.handle(odo(20, 12), 0.0)
    assert c.ext_nav_healthy(0.0)


def test_estimate_uses_external_nav_position_and_yaw():
    """A wrongly signed external nav shows up in the estimate (and so in the control)."""
    c = Copter(params={"EK3_SRC1_POSXY": 6, "EK3_SRC1_YAW": 6})
    c.update(0.0, DT, truth((1.0, 2.0, 0.0)))
    c.handle(vision(x=-2.0, y=1.0, z=0.0, yaw=math.pi / 2), 0.0)   # says 2 m south, 1 m east, nose east
    c.update(0.01, DT, truth((1.5, 2.0, 0.0)))                       # truly moved 0.5 m east since
    assert np.allclose(c.estimate.p, (1.5, -2.0, 0.0))
    assert math.isclose(heading(c.estimate.R), 0.0, abs_tol=1e-9)


def test_land_disarms_after_touchdown():
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    assert c.set_mode(LAND, 1.0)
    d = c.update(1.0, DT, truth((0, 0, 2), on_ground=False))
    assert d.kind == "attitude" and math.isclose(c.pos.v_t[2], -0.5)
    t, touchdown = 1.0, None
    while c.armed and t < 10.0:      # the vehicle follows the descending target to the ground
        t += DT
        z = max(c.pos.p_t[2], 0.0)
        if z == 0.0 and touchdown is None:
            touchdown = t
        c.update(t, DT, truth((0, 0, z), on_ground=z == 0.0, v=(0, 0, -0.5 if z > 0 else 0.0)))
    # 2 m at LAND_SPEED 0.5 m/s, then the land detector's 1 s on the ground, then disarm
    assert not c.armed and abs(touchdown - 5.0) < 0.05 and abs(t - touchdown - 1.0) < 0.05


def test_stabilize_rc_override():
    c = Copter(CopterConfig(require_external_nav=False), {"MOT_THST_HOVER": 0.5})
    c.update(0.0, DT, truth())
    c.handle(cmd_long(400, 1), 0.0)
    c.handle(mav.MAVLink_rc_channels_override_message(1, 1, 2000, 1500, 1500, 1500, 0, 0, 0, 0), 0.0)
    d = c.update(0.0, DT, truth())
    angle_max = math.radians(30.0)
    assert math.isclose(d.R_d[2, 1], math.sin(angle_max), abs_tol=1e-9)   # full right roll
    assert math.isclose(d.throttle, 0.5, abs_tol=1e-9)                    # mid stick = hover
    d = c.update(3.5, DT, truth())                                        # override lapsed
    assert d.kind == "idle"


def test_allows_arming_per_mode():
    """ArduCopter/mode.h: ModeLand / ModeBrake::allows_arming false, ModeStabilize true;
    ModeGuided::allows_arming true for GCS arming (mode_guided.cpp)."""
    for mode, ok in ((LAND, False), (BRAKE, False), (STABILIZE, True), (GUIDED, True)):
        c = Copter(CopterConfig(require_external_nav=False))
        c.update(0.0, DT, truth())
        c.set_mode(mode, 0.0)
        c.handle(cmd_long(400, 1), 0.0)
        assert c.armed is ok and acks(c, 400) == [ACCEPTED if ok else FAILED]


def test_default_parameters_and_types():
    """Parameters.cpp: LAND_ALT_LOW 1000 cm (AP_Int16 -> MAV_PARAM_TYPE_INT16 4); config.h
    PILOT_Y_RATE_DEFAULT 202.5 deg/s (REAL32), AUTO_DISARMING_DELAY 10 s (DISARM_DELAY,
    INT8), LAND_DETECTOR_TRIGGER_SEC 1 s; ModeGuided::get_timeout_ms max(GUID_TIMEOUT, 0.1)."""
    c = Copter()
    c.handle(mav.MAVLink_param_request_list_message(1, 1), 0.0)
    vals = {f["param_id"]: (f["param_value"], f["param_type"]) for n, f in c.outbox if n == "PARAM_VALUE"}
    assert vals["LAND_ALT_LOW"] == (1000.0, 4)
    assert vals["PILOT_Y_RATE"] == (202.5, 9)
    assert vals["DISARM_DELAY"] == (10.0, 2)
    assert c.cfg.land_detector_s == 1.0
    c.params["GUID_TIMEOUT"] = 0.0
    assert c.timeout_s() == 0.1


def test_auto_disarm_after_disarm_delay_when_landed_and_idle():
    """Copter::auto_disarm_check: armed, motors at ground idle, throttle low and landed for
    DISARM_DELAY (10 s) -> disarmed; DISARM_DELAY 0 disables it."""
    c = Copter(CopterConfig(require_external_nav=False))
    c.update(0.0, DT, truth())
    c.set_mode(GUIDED, 0.0)
    c.handle(cmd_long(400, 1), 0.0)                # armed, no take-off: motors idle
    assert c.update(9.9, DT, truth()).kind == "idle" and c.armed
    assert c.update(10.0, DT, truth()).kind == "off" and not c.armed
    d = Copter(CopterConfig(require_external_nav=False), {"DISARM_DELAY": 0})
    d.update(0.0, DT, truth())
    d.set_mode(GUIDED, 0.0)
    d.handle(cmd_long(400, 1), 0.0)
    d.update(30.0, DT, truth())
    assert d.armed


def test_land_detector_needs_low_descent_rate_and_no_large_lean_request():
    """land_detector.cpp: |v_z| < LAND_DETECTOR_VEL_Z_MAX (1 m/s) and a lean target below
    LAND_CHECK_LARGE_ANGLE_CD (15 deg), held LAND_DETECTOR_TRIGGER_SEC (1 s)."""
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c.update(0.0, DT, truth((0, 0, 2), on_ground=False))
    c.land_complete = False
    t = 0.0
    while t < 1.5:                                 # in contact but still sinking at 1.2 m/s
        t += 0.01
        c._last_throttle, c._last_R_d = 0.0, None
        c._land_detector(t, truth((0, 0, 0), on_ground=True, v=(0, 0, -1.2)))
    assert not c.land_complete
    R_lean = fn.rot_ned_frd_to_enu_flu(fn.rot_from_euler_zyx(math.radians(20.0), 0.0, 0.0))
    while t < 3.0:                                 # at rest but asked to lean 20 deg
        t += 0.01
        c._last_throttle, c._last_R_d = 0.0, R_lean
        c._land_detector(t, truth((0, 0, 0), on_ground=True))
    assert not c.land_complete
    t0 = t
    while not c.land_complete and t < 6.0:
        t += 0.01
        c._last_throttle, c._last_R_d = 0.0, None
        c._land_detector(t, truth((0, 0, 0), on_ground=True))
    assert c.land_complete and abs(t - t0 - 1.0) < 0.02


@pytest.mark.parametrize("options,expected", [(8, 0.0), (0, 0.0)])
def test_nan_thrust_is_constrained_to_the_middle(options, expected):
    """constrain_float(NaN, lo, hi) = (lo + hi) / 2: thrust-as-thrust 0, else thrust 0.5 =
    climb rate 0 (GCS_MAVLINK_Copter::handle_message_set_attitude_target)."""
    c = flying_guided(Copter(CopterConfig(require_external_nav=False), {"GUID_OPTIONS": options}))
    c.handle(att_target(0b111, thrust=float("nan")), 0.1)
    assert c.submode == "angle"
    R_d, omega, thrust, climb, use_thrust = c._ang
    assert (thrust if use_thrust else climb) == expected


def test_body_frame_yaw_is_relative_to_yaw_target_and_drops_yaw_rate():
    """ModeGuided::set_yaw_state_rad: use_yaw && relative -> AutoYaw::set_fixed_yaw_rad, rate
    ignored; an absolute yaw with a rate keeps the rate (ANGLE_RATE)."""
    c = flying_guided(Copter(CopterConfig(require_external_nav=False)))
    c._yaw_target = 1.0                             # ENU heading target
    c.handle(pos_target(0b000111000111, frame=8, vel=(0, 0, 0), yaw=0.2, yaw_rate=0.5), 0.1)
    assert math.isclose(c._yaw_target, 0.8) and c._yaw_rate == 0.0   # NED yaw +0.2 = right turn
    c.handle(pos_target(0b000111000111, frame=1, vel=(0, 0, 0), yaw=0.0, yaw_rate=0.5), 0.2)
    assert math.isclose(c._yaw_target, math.pi / 2) and c._yaw_rate == -0.5


def test_angle_boost_divides_by_the_current_lean_not_the_target():
    """AC_AttitudeControl_Multi::get_throttle_boosted uses cos(_thrust_angle), the current
    body lean (thrust_vector_rotation_angles), also for SET_ATTITUDE_TARGET thrust."""
    c = flying_guided(Copter(CopterConfig(require_external_nav=False), {"GUID_OPTIONS": 8}))
    from tps_control.geometry import rot_to_quat
    q = fn.to_wxyz(rot_to_quat(fn.rot_from_euler_zyx(0.3, 0.0, 0.0)))
    c.handle(att_target(0b111, q=q, thrust=0.6), 0.1)
    d = c.update(0.1, DT, truth((0, 0, 2), on_ground=False))       # vehicle still level
    assert math.isclose(d.boost_cos_target, 1.0)
    tilted = truth((0, 0, 2), on_ground=False)
    tilted.R = fn.rot_ned_frd_to_enu_flu(fn.rot_from_euler_zyx(0.2, 0.0, 0.0))
    d = c.update(0.11, DT, tilted)
    assert math.isclose(d.boost_cos_target, math.cos(0.2), rel_tol=1e-9)
