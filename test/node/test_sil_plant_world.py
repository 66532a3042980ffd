"""``sil_plant`` hosting a world of six attitude stands (one process, one physics loop): six
MAVLink endpoints, each its own port and system id, answer pymavlink; a body-rate target sent
to one stand turns that stand only (its ATTITUDE telemetry), the others stay where they are;
every stand's mocap pose is published on its own topic."""
import math
import os
import re
import time

import pytest

from support.ros_helpers import REPO, Proc

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

YAML = REPO / "config" / "sil_plant_quadrotor.yaml"
N = 6
NAMES = [f"stand{i + 1}" for i in range(N)]
RATE_Z = 0.5          # rad/s, the yaw rate asked of stand 3


def _ports(proc) -> dict:
    assert proc.wait_for_text("(vehicles:", 30), proc.output_so_far()
    line = re.search(r"\(vehicles: ([^)]*)\)", proc.output_so_far()).group(1)
    return {name: int(port) for name, port in (item.split() for item in line.split(", "))}


def _attitude(conn, timeout=5.0):
    msg = conn.recv_match(type="ATTITUDE", blocking=True, timeout=timeout)
    assert msg is not None, "no ATTITUDE"
    return msg


@pytest.mark.ros
def test_six_stands_behind_six_endpoints(ros_env, console_script):
    positions = [c for i in range(N) for c in (2.0 * i, 0.0, 1.0)]
    proc = Proc([console_script("sil_plant"), "--ros-args", "--params-file", str(YAML),
                 "-p", "system:=attitude_stand", "-p", f"vehicle_names:={NAMES}",
                 "-p", f"vehicle.initial_positions:={positions}", "-p", "mavlink.tcp_port:=0",
                 "-p", "mavlink.require_external_nav:=false", "-p", "telemetry.ATTITUDE_hz:=20.0"], ros_env)
    conns = {}
    try:
        ports = _ports(proc)
        assert list(ports) == NAMES and len(set(ports.values())) == N
        for i, name in enumerate(NAMES):
            c = conns[name] = mavutil.mavlink_connection(f"tcp:127.0.0.1:{ports[name]}", source_system=255)
            hb = c.wait_heartbeat(timeout=10)
            assert hb is not None and c.target_system == 1 + i, (name, c.target_system)
            c.mav.param_request_read_send(c.target_system, 1, b"ANGLE_MAX", -1)
        for i, name in enumerate(NAMES):   # each answers for itself
            c = conns[name]
            msg = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
            assert msg is not None and msg.get_srcSystem() == 1 + i
        c3 = conns["stand3"]
        c3.set_mode("GUIDED")
        c3.mav.command_long_send(c3.target_system, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                 1, 21196, 0, 0, 0, 0, 0)
        ack = c3.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, ack
        yaw0 = {name: _attitude(c).yaw for name, c in conns.items()}
        end = time.monotonic() + 3.0
        t0 = time.monotonic()
        # body yaw rate, attitude ignored; thrust 0.6 is a climb demand (GUID_OPTIONS 0), so
        # GUIDED leaves its landed state -- a stand does not climb
        while time.monotonic() < end:
            c3.mav.set_attitude_target_send(int(1e3 * (time.monotonic() - t0)), c3.target_system, 1,
                                            0b10000000, [1, 0, 0, 0], 0.0, 0.0, RATE_Z, 0.6)
            time.sleep(0.05)
        for c in conns.values():           # the newest ATTITUDE of each
            while c.recv_match(type="ATTITUDE", blocking=False) is not None:
                pass
        att = {name: _attitude(c) for name, c in conns.items()}
    finally:
        for c in conns.values():
            c.close()
        r = proc.stop()
    assert r.returncode == 0, r.stderr
    assert att["stand3"].yawspeed == pytest.approx(RATE_Z, abs=0.05)    # asked and reported in FRD
    turned = math.remainder(att["stand3"].yaw - yaw0["stand3"], 2 * math.pi)
    assert abs(turned) > 0.5 * RATE_Z * 2.0, turned
    for name in NAMES:
        if name != "stand3":
            assert abs(att[name].yawspeed) < 1e-6 and abs(math.remainder(att[name].yaw - yaw0[name], 2 * math.pi)) < 1e-6
