"""The emulated ArduCopter over real TCP: a plain pymavlink client and MAVProxy (PyPI) talk
to the ``sil_plant`` console script on a free loopback port."""
import os
import re
import subprocess
import threading
import time

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from support.ros_helpers import REPO, Proc  # noqa: E402

YAML = REPO / "config" / "sil_plant_quadrotor.yaml"
GUIDED = 4


def start_plant(ros_env, console_script, *params):
    cmd = [console_script("sil_plant"), "--ros-args", "--params-file", str(YAML),
           "-p", "mavlink.tcp_port:=0"] + [x for p in params for x in ("-p", p)]
    proc = Proc(cmd, ros_env)
    assert proc.wait_for_text("MAVLink TCP", 30), proc.output_so_far()
    port = int(re.search(r"MAVLink TCP 127\.0\.0\.1:(\d+)", proc.output_so_far()).group(1))
    return proc, port


def connect(port):
    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, source_component=190)
    hb = m.wait_heartbeat(timeout=10)
    assert hb is not None
    return m, hb


TEXTS = []


def command(m, cmd, *params, timeout=5.0):
    """Send COMMAND_LONG, return the ACK's result; STATUSTEXTs seen meanwhile go to TEXTS."""
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(1, 1, cmd, 0, *p)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = m.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
        if msg is not None and msg.get_type() == "STATUSTEXT":
            TEXTS.append(msg.text)
        elif msg is not None and msg.command == cmd:
            return msg.result
    raise AssertionError(f"no COMMAND_ACK for {cmd}")


def wait_msg(m, type_, cond, timeout):
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        msg = m.recv_match(type=type_, blocking=True, timeout=0.5)
        if msg is not None:
            last = msg
            if cond(msg):
                return msg
    raise AssertionError(f"{type_} never satisfied the condition; last {last}")


@pytest.mark.ros
def test_pymavlink_arm_refusal_takeoff_hover_land(ros_env, console_script):
    proc, port = start_plant(ros_env, console_script)
    try:
        m, hb = connect(port)
        assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
        assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert hb.custom_mode == 0 and not hb.base_mode & 128          # STABILIZE, disarmed
        m.set_mode(GUIDED)
        wait_msg(m, "HEARTBEAT", lambda h: h.custom_mode == GUIDED, 5)
        assert command(m, 400, 1) == 4                                # FAILED: no external nav
        assert any(t.startswith("PreArm") and "VisOdom" in t for t in TEXTS), TEXTS
        stop = threading.Event()

        def feed():   # external nav at 30 Hz: the vehicle sits at the origin, nose east
            while not stop.is_set():
                m.mav.vision_position_estimate_send(int(time.monotonic() * 1e6), 0.0, 0.0, 0.0, 0.0, 0.0, 1.5708)
                time.sleep(1 / 30)
        th = threading.Thread(target=feed, daemon=True)
        th.start()
        time.sleep(0.5)
        assert command(m, 400, 1) == 0                                # ACCEPTED
        wait_msg(m, "HEARTBEAT", lambda h: h.base_mode & 128, 3)
        stop.set()
        th.join()
        # a new plant without the external-nav requirement for the flight itself (the
        # estimate is then the true state, which this client cannot feed back)
    finally:
        proc.stop()
    proc, port = start_plant(ros_env, console_script, "mavlink.require_external_nav:=false")
    try:
        m, _ = connect(port)
        m.set_mode(GUIDED)
        wait_msg(m, "HEARTBEAT", lambda h: h.custom_mode == GUIDED, 5)
        assert command(m, 400, 1) == 0
        assert command(m, 22, 0, 0, 0, 0, 0, 0, 1.5) == 0              # take off to 1.5 m
        wait_msg(m, "LOCAL_POSITION_NED", lambda p: abs(p.z + 1.5) < 0.05 and abs(p.vz) < 0.05, 20)
        # hover: 3 s of LOCAL_POSITION_NED at the target
        deadline, zs = time.monotonic() + 3.0, []
        while time.monotonic() < deadline:
            p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.5)
            if p is not None:
                zs.append(p.z)
                assert abs(p.x) < 0.02 and abs(p.y) < 0.02
        assert len(zs) >= 20 and max(abs(z + 1.5) for z in zs) < 0.05
        assert command(m, 400, 0) == 4                                 # no disarm in flight
        assert command(m, 21) == 0                                     # NAV_LAND -> LAND
        wait_msg(m, "HEARTBEAT", lambda h: h.custom_mode == 9 and not h.base_mode & 128, 20)
    finally:
        r = proc.stop()
    assert r.returncode == 0, r.stderr


@pytest.mark.ros
def test_mavproxy_shows_mode_and_arms(ros_env, console_script, tmp_path):
    """MAVProxy as a ground station (commands on its stdin, loopback only, no --out):
    it detects the vehicle, shows STABILIZE, sets GUIDED and arms."""
    mavproxy = console_script("mavproxy.py")
    proc, port = start_plant(ros_env, console_script, "mavlink.require_external_nav:=false")
    try:
        env = dict(ros_env, HOME=str(tmp_path), PYTHONUNBUFFERED="1")
        p = subprocess.Popen([str(mavproxy), f"--master=tcp:127.0.0.1:{port}", f"--state-basedir={tmp_path}"],
                             env=env, cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        out = []
        reader = threading.Thread(target=lambda: out.extend(iter(p.stdout.readline, "")), daemon=True)
        reader.start()

        def wait_for(text, timeout):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                if text in "".join(out):
                    return True
                time.sleep(0.1)
            return False
        try:
            assert wait_for("Mode STABILIZE", 20), "".join(out)
            p.stdin.write("mode GUIDED\n")
            p.stdin.flush()
            assert wait_for("Mode GUIDED", 10), "".join(out)
            p.stdin.write("arm throttle\n")
            p.stdin.flush()
            assert wait_for("COMPONENT_ARM_DISARM: ACCEPTED", 10), "".join(out)
            assert wait_for("ARMED", 10), "".join(out)
        finally:
            p.stdin.close()     # EOF on stdin makes MAVProxy exit
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    finally:
        proc.stop()
