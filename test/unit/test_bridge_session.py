"""The bridge's session machine (tps_sim_bridge.mavlink.session) without ROS or sockets: fake
clocks, pymavlink messages in, the outbox packed by pymavlink out."""
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tps_sim_bridge.mavlink import commands, preflight
from tps_sim_bridge.mavlink.failsafe import LadderConfig
from tps_sim_bridge.mavlink.session import Session, SessionConfig

GOOD = {"GUID_OPTIONS": 8.0, "ATC_ANGLE_BOOST": 0.0, "GUID_TIMEOUT": 3.0, "EK3_SRC1_POSXY": 6.0,
        "EK3_SRC1_POSZ": 6.0, "EK3_SRC1_YAW": 6.0, "EK3_SRC1_VELXY": 0.0, "EK3_SRC1_VELZ": 0.0}


class Clocks:
    def __init__(self):
        self.node, self.wall = 100.0, 5000.0

    def advance(self, s):
        self.node += s
        self.wall += s


def make(**over):
    c = Clocks()
    cfg = SessionConfig(setpoint_max_age_s=0.2, takeoff_altitude_m=1.0, command_timeout_s=0.5,
                        command_retries=2, hold_resend_s=0.5,
                        ladder=LadderConfig(setpoint_timeout_s=0.25, mocap_timeout_s=0.5, link_timeout_s=2.0),
                        preflight=preflight.PreflightConfig("rates", 0.25), **over)
    s = Session(cfg, node_clock=lambda: c.node, wall_clock=lambda: c.wall)
    return s, c


def sent(s, name=None):
    """Drain the outbox; every entry must pack as the MAVLink message it names."""
    out, s.outbox = s.outbox, []
    enc = mav.MAVLink(None, srcSystem=255, srcComponent=191)
    for n, fields in out:
        getattr(mav, f"MAVLink_{n}_message")(**fields).pack(enc)
    return [f for n, f in out if name is None or n == name]


AUTOPILOT = mav.MAVLink(None, srcSystem=1, srcComponent=1)


def from_autopilot(msg):
    """The message as it arrives: packed by system 1 component 1, parsed back."""
    return mav.MAVLink(None).decode(bytearray(msg.pack(AUTOPILOT)))


def heartbeat(s, armed=False, mode=4):
    s.on_mavlink(from_autopilot(mav.MAVLink_heartbeat_message(2, 3, 128 if armed else 0, mode, 4, 3)))


def position(s, z, vz=0.0):
    s.on_mavlink(from_autopilot(mav.MAVLink_local_position_ned_message(0, 0, 0, -z, 0, 0, -vz)))


def ack(s, command, result=0):
    s.on_mavlink(from_autopilot(mav.MAVLink_command_ack_message(command, result)))


def mocap(s, c, p=(0.0, 0.0, 1.0)):
    s.on_odometry(c.node, p, 0.0)
    s.on_extnav_sent()


def fly(s, c, seconds, period=0.005):
    """Mocap and fresh setpoints every period; returns how many setpoints went out."""
    out = 0
    for _ in range(int(round(seconds / period))):
        c.advance(period)
        mocap(s, c)
        if s.accept_setpoint(c.node - 0.002):
            s.setpoint_sent()
            out += 1
        s.poll()
    return out


def answered():
    box = []
    return box, lambda ok, msg: box.append((ok, msg))


def arm(s, c, params=GOOD):
    box, reply = answered()
    s.arm(reply)
    reads = sent(s, "param_request_read")
    assert sorted(r["param_id"].decode() for r in reads) == sorted(preflight.required_parameters(s.cfg.preflight))
    for name, value in params.items():
        s.on_mavlink(from_autopilot(mav.MAVLink_param_value_message(name.encode(), value, 9, 20, 0)))
    return box


def test_refused_arm_names_the_parameter_and_sends_no_arm_command():
    s, c = make()
    mocap(s, c)
    box = arm(s, c, {**GOOD, "GUID_OPTIONS": 0.0})
    assert box == [(False, box[0][1])] and "GUID_OPTIONS = 0: needs bit 3 set (value 8)" in box[0][1]
    assert sent(s, "command_long") == []


def test_unanswered_parameter_reads_are_retried_then_named():
    s, c = make()
    mocap(s, c)
    box, reply = answered()
    s.arm(reply)
    first = len(sent(s, "param_request_read"))
    for _ in range(3):
        c.advance(0.6)
        s.poll()
    assert len(sent(s, "param_request_read")) == 2 * first      # command_retries = 2
    assert box and not box[0][0] and "no PARAM_VALUE from the autopilot" in box[0][1]


def test_arm_on_the_ground_withholds_setpoints_until_the_takeoff_completes():
    s, c = make()
    heartbeat(s)
    sent(s)
    mocap(s, c)
    box = arm(s, c)
    (cmd,) = sent(s, "command_long")
    assert cmd["command"] == commands.MAV_CMD_COMPONENT_ARM_DISARM and cmd["param1"] == 1
    ack(s, cmd["command"])
    assert box == [(True, "arm: ACCEPTED")]
    heartbeat(s, armed=True)
    assert fly(s, c, 0.1) == 0                  # armed on the ground: withheld
    tk, reply = answered()
    s.takeoff(reply)
    (cmd,) = sent(s, "command_long")
    assert cmd["command"] == commands.MAV_CMD_NAV_TAKEOFF and cmd["param7"] == 1.0
    ack(s, cmd["command"])
    assert tk == [(True, "take off to 1.0 m: ACCEPTED")]
    position(s, 0.5, vz=0.8)
    assert fly(s, c, 0.1) == 0                  # still climbing
    position(s, 0.97, vz=0.1)                   # within 5 cm and slower than 0.3 m/s
    assert fly(s, c, 0.1) == 20
    assert s.counts["setpoints_withheld"] >= 40


def test_stale_stream_holds_position_repeats_and_resumes():
    s, c = make()
    mocap(s, c)
    heartbeat(s, armed=True)
    assert fly(s, c, 0.2) == 40
    sent(s)
    stamps = []
    for _ in range(20):                          # 0.3 s without setpoints, mocap on
        c.advance(0.015)
        mocap(s, c, (1.0, 2.0, 1.5))
        stamps.append(int(math.floor(c.node * 1000 + 0.5)))
        s.poll()
    assert s.ladder.state == "SETPOINT_STALE"
    (hold,) = sent(s, "set_position_target_local_ned")
    assert (hold["x"], hold["y"], hold["z"]) == (2.0, 1.0, -1.5)     # NED
    # time_boot_ms: the stamp (ms) of the mocap sample the hold is at, 0.25 s after the stream
    assert hold["type_mask"] == 2552 and hold["time_boot_ms"] in stamps[15:18]
    for _ in range(70):                          # 1.05 s more: repeats every 0.5 s
        c.advance(0.015)
        mocap(s, c, (1.0, 2.0, 1.5))
        s.poll()
    assert len(sent(s, "set_position_target_local_ned")) == 2
    assert fly(s, c, 0.05) == 10 and s.ladder.state == "ACTIVE"
    c.advance(0.6)
    s.poll()
    assert sent(s, "set_position_target_local_ned") == []          # resumed: no more holds


def test_no_hold_outside_guided_or_before_any_setpoint_went_out():
    s, c = make()
    mocap(s, c)
    heartbeat(s, armed=True, mode=0)              # STABILIZE
    fly(s, c, 0.1)
    sent(s)
    for _ in range(30):
        c.advance(0.015)
        mocap(s, c)
        s.poll()
    assert s.ladder.state == "SETPOINT_STALE" and sent(s, "set_position_target_local_ned") == []


def test_link_loss_is_reported_and_mocap_loss_lands_once():
    s, c = make()
    mocap(s, c)
    heartbeat(s, armed=True)
    fly(s, c, 0.1)
    assert s.ladder.link == "LINK_OK"
    c.advance(2.5)
    s.poll()
    assert s.ladder.link == "LINK_LOST"
    assert any(e[0] == "failsafe" and "LINK_LOST" in e[1] for e in s.events)
    heartbeat(s, armed=True)
    assert s.ladder.link == "LINK_OK"
    s.events.clear()
    c.advance(0.6)                                # no mocap for 0.6 s > mocap_timeout_s
    s.poll()
    assert s.ladder.state == "LAND"
    (cmd,) = sent(s, "command_long")
    assert cmd["command"] == commands.MAV_CMD_DO_SET_MODE and cmd["param2"] == 9
    ack(s, cmd["command"])
    assert s.mode == "LAND" and ("state", "mode", "LAND") in s.events
    c.advance(0.1)
    s.poll()
    assert sent(s, "command_long") == []          # latched: no second LAND


def test_a_command_is_answered_on_its_ack_or_after_its_retries():
    s, c = make()
    box, reply = answered()
    s.command(commands.set_mode("BRAKE"), reply)
    assert len(sent(s, "command_long")) == 1
    s.on_mavlink(from_autopilot(mav.MAVLink_statustext_message(4, b"Mode change failed")))
    for _ in range(2):
        c.advance(0.55)
        s.poll()
    assert len(sent(s, "command_long")) == 2 and box == []     # command_retries = 2
    c.advance(0.55)
    s.poll()
    assert box == [(False, "set mode BRAKE: no COMMAND_ACK after 3 attempts; autopilot: Mode change failed")]
    box2, reply2 = answered()
    s.command(commands.disarm(), reply2)
    s.command(commands.disarm(), reply2)          # the same command again while pending
    assert box2 == [(False, "disarm still waiting for COMMAND_ACK")]


def test_old_setpoints_are_dropped_and_counted():
    s, c = make()
    mocap(s, c)
    heartbeat(s, armed=True)
    assert not s.accept_setpoint(c.node - 0.25)
    assert s.counts["setpoints_stale"] == 1


def test_diagnostics_levels_follow_the_link_and_the_ladder():
    from tps_sim_bridge.mavlink.link import LinkStats
    s, c = make()
    mocap(s, c)
    heartbeat(s, armed=True)
    fly(s, c, 0.1)
    level, message, values = s.diagnostics(LinkStats(), False, "rates", 0, "")
    d = dict(values)
    assert level == "OK" and message == "LINK_OK ACTIVE" and d["armed"] == "True" and d["heartbeat_age_s"] == "0.100"
    c.advance(2.5)                                # no heartbeat: link lost, and mocap is stale too
    s.poll()
    level, message, values = s.diagnostics(LinkStats(), True, "rates", 3, "bad setpoint")
    d = dict(values)
    assert level == "ERROR" and message.startswith("LINK_LOST") and d["heartbeat_age_s"] == "2.600"
    assert d["last_setpoint_error"] == "bad setpoint" and d["extnav_reset_counter"] == "3"
